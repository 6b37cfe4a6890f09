"""The height grid: a cloud's points near it in the target frame, binned into (forward row,
lateral cell) cells with their counts and heights, and row-wise helpers over cell labels.

Index arithmetic is done in float64 like the reference node (float32 points, double bounds), so
cell membership matches it point for point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.settings import DetectorSettings

# float32 rounding of the cheap pre-filter is far below this [m]; exact tests follow in float64.
_PREFILTER_SLACK = 1e-3


@dataclass(frozen=True)
class RegionPoints:
    """The points near the grid, in the target frame: (M, 3) float32 plus float64 coordinates."""

    points: np.ndarray
    lateral: np.ndarray
    forward: np.ndarray
    height: np.ndarray
    index: np.ndarray | None = None  # each point's index in the flattened cloud (when asked for)

    def subset(self, keep: np.ndarray, with_index: bool = True) -> RegionPoints:
        """The points ``keep`` (a mask or indices) selects; ``with_index`` False leaves out their index."""
        chosen = np.flatnonzero(keep) if keep.dtype == bool else keep
        # np.take copies whole rows; indexing (M, 3) rows costs four times as much
        return RegionPoints(np.take(self.points, chosen, axis=0), self.lateral[chosen], self.forward[chosen],
                            self.height[chosen], None if self.index is None or not with_index else self.index[chosen])


@dataclass(frozen=True)
class HeightGrid:
    """Per-cell point counts and heights, shape (forward_cells, lateral_cells)."""

    counts: np.ndarray
    heights: np.ndarray  # NaN where the cell is empty
    cell_of_point: np.ndarray  # flat cell index per RegionPoints point, -1 outside the grid
    forward_mean: np.ndarray  # mean forward coordinate of each cell's points

    @property
    def points_in_grid(self) -> int:
        return int(self.counts.sum())


def region_points(points: np.ndarray, transform: RigidTransform, settings: DetectorSettings,
                  with_index: bool = False) -> RegionPoints:
    """Transform the points near the grid into the target frame; drop NaN and no-returns.
    ``with_index``: keep each point's index in the flattened cloud (to read its other fields).

    ``points`` is (..., 3) float32 in the sensor frame, usually a view of the cloud
    buffer. Only the lateral and forward coordinates of all points are computed (one
    small matrix product), then the full transform of the few points near the grid.
    """
    flat = points.reshape(-1, 3)
    rotation = transform.rotation.astype(np.float32)
    translation = transform.translation.astype(np.float32)
    lat_i, fwd_i = settings.lateral_axis_index, settings.forward_axis_index
    margin = settings.ridge_radius + _PREFILTER_SLACK
    lateral_lo = settings.lateral_min - margin
    lateral_hi = settings.lateral_min + settings.lateral_cells * settings.lateral_resolution + margin
    forward_lo = settings.forward_min - margin
    forward_hi = settings.forward_min + settings.forward_cells * settings.forward_resolution + margin
    plane = rotation[[lat_i, fwd_i]] @ flat.T  # (2, N) contiguous
    lateral, forward = plane[0], plane[1]
    # NaN fails every comparison, so non-finite points drop out here.
    near = lateral >= lateral_lo - translation[lat_i]
    near &= lateral <= lateral_hi - translation[lat_i]
    near &= forward >= forward_lo - translation[fwd_i]
    near &= forward <= forward_hi - translation[fwd_i]
    # gathered and tested a column at a time: on (N, 3) rows numpy loops over each point's 3 values
    index = np.flatnonzero(near)
    x, y, z = flat[:, 0][index], flat[:, 1][index], flat[:, 2][index]
    returned = x != 0  # all-zero points are no-returns (Ouster)
    returned |= y != 0
    returned |= z != 0
    x, y, z = x[returned], y[returned], z[returned]
    # each target coordinate as r0 x + r1 y + r2 z + t in float32, in the reference's order
    # (pcl::transformPointCloud); a (M, 3) @ (3, 3) product costs twice as much here
    target = np.empty((x.size, 3), dtype=np.float32)
    columns = []
    for axis in range(3):
        r = rotation[axis]
        column = x * r[0]
        column += y * r[1]
        column += z * r[2]
        column += translation[axis]
        target[:, axis] = column
        columns.append(column)
    return RegionPoints(
        target,
        columns[lat_i].astype(np.float64),
        columns[fwd_i].astype(np.float64),
        columns[2].astype(np.float64),
        index[returned] if with_index else None,
    )


def build_grid(region: RegionPoints, settings: DetectorSettings) -> HeightGrid:
    """Bin points into cells (bounds inclusive, indices clamped, as the reference)."""
    n_lateral, n_forward = settings.lateral_cells, settings.forward_cells
    lateral, forward = region.lateral, region.forward
    inside = (
        (lateral >= settings.lateral_min)
        & (lateral <= settings.lateral_max)
        & (forward >= settings.forward_min)
        & (forward <= settings.forward_max)
    )
    lateral_index = ((lateral[inside] - settings.lateral_min) / settings.lateral_resolution).astype(np.int64)
    forward_index = ((forward[inside] - settings.forward_min) / settings.forward_resolution).astype(np.int64)
    clamped(lateral_index, 0, n_lateral - 1, out=lateral_index)  # as the reference clamps
    clamped(forward_index, 0, n_forward - 1, out=forward_index)
    cell = forward_index * n_lateral + lateral_index
    n_cells = n_lateral * n_forward
    counts = np.bincount(cell, minlength=n_cells)
    heights_in = region.height[inside]
    with np.errstate(invalid='ignore', divide='ignore'):
        if settings.use_median:
            heights = _cell_medians(cell, region.points[inside, 2], counts)
        else:
            heights = np.bincount(cell, weights=heights_in, minlength=n_cells) / counts
        forward_mean = np.bincount(cell, weights=forward[inside], minlength=n_cells) / counts
    cell_of_point = np.full(lateral.shape, -1, dtype=np.int64)
    cell_of_point[inside] = cell
    shape = (n_forward, n_lateral)
    return HeightGrid(counts.reshape(shape), heights.reshape(shape), cell_of_point, forward_mean.reshape(shape))


def _cell_medians(cell: np.ndarray, height32: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Median height per cell; NaN for empty cells. Even counts average the middle pair in
    float32 first, as the reference does."""
    order = np.lexsort((height32, cell))
    sorted_heights = height32[order]
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    medians = np.full(counts.shape, np.nan)
    filled = counts > 0
    low = starts[filled] + (counts[filled] - 1) // 2
    high = starts[filled] + counts[filled] // 2
    pair_sum = sorted_heights[low] + sorted_heights[high]  # float32 + float32
    medians[filled] = pair_sum.astype(np.float64) / 2.0
    return medians


def cell_centres(settings: DetectorSettings) -> np.ndarray:
    """Lateral position [m] of each grid column's centre (read-only)."""
    return settings.lateral_centres


def clamped(values: np.ndarray, low: float, high: float | np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``values`` limited to [low, high]: np.clip's numbers without its wrapper, which costs more
    than the work on the detector's small arrays."""
    return np.minimum(np.maximum(values, low, out=out), high, out=out)


def nearest_marked(marked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per element of each row, the column of the nearest ``marked`` one at or left of it (-1:
    none) and at or right of it (the row length: none)."""
    n = marked.shape[1]
    column = np.arange(n)
    left = np.maximum.accumulate(np.where(marked, column, -1), axis=1)
    right = np.minimum.accumulate(np.where(marked, column, n)[:, ::-1], axis=1)[:, ::-1]
    return left, right


def grown_labels(labels: np.ndarray) -> np.ndarray:
    """Labels with each unlabelled cell beside a labelled one given its label (left first)."""
    grown = labels.copy()
    grown[:, 1:] = np.where(grown[:, 1:] < 0, labels[:, :-1], grown[:, 1:])
    grown[:, :-1] = np.where(grown[:, :-1] < 0, labels[:, 1:], grown[:, :-1])
    return grown
