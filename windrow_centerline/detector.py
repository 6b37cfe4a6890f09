"""The windrow detector: height grid, per-row weighted centroid, smoothing, ridge points.

Reproduces the reference C++ node (Gunreben et al. 2025) step by step, vectorized:
points in the target frame are binned into a (forward row, lateral cell) grid; per
row, cells whose height exceeds the row's ``height_threshold_percentile`` pull the
lateral centre towards them with weight (height - threshold); the row centres are
smoothed with a shrinking moving average; the ridge points are the highest
``ridge_keep_percent`` of points near each centerline point (DetectorSettings.paper()).

The defaults change what the figures showed to fall short: heights above a ground model,
ridges per row (the one followed kept), each ridge's centre from its points in a symmetric
window (``row_centroid: points``) tilted by the ground beside its edges (``edge_ground_tilt``),
and a robust fit of the row centres instead of the average, which also gives the rows hidden
behind a nearer part of the windrow (``shadow_point_ratio``).

Index arithmetic is done in float64 like the reference (float32 points, double
bounds), so cell membership matches it point for point.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import time
from typing import MutableMapping

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.params import DetectorSettings

# Lateral strips per cell in the points centroid (see _point_centroids).
_STRIPS_PER_CELL = 2
# Width [m] of the bins the points centroid's window passes run over.
_BIN_WIDTH = 0.01
# float32 rounding of the cheap pre-filter is far below this [m]; exact tests follow in float64.
_PREFILTER_SLACK = 1e-3
# A row's cells this near its centre [m] are the windrow's crest, this far or further its ground
# (windrows are 1-2 m wide): see shadowed_rows.
_SHADOW_CREST = 0.6
_SHADOW_GROUND = 1.2
# A row's ground line needs ground cells this far apart [m] for a slope of its own (see _row_lines).
_MIN_GROUND_SPAN = 1.5
# The ground beside a ridge's edges (edge_ground_tilt, see _edge_tilts): strips [m] the edges are
# looked for in; a strip this far [m] above the row threshold or more is still hay (stubble and
# sensor noise stay within about 2 cm); strips of ground read each side.
_EDGE_STRIP = 0.1
_EDGE_LEVEL = 0.02
_EDGE_BAND = 2
# A side whose lowest strip lies more than this [m] below the row's ground line shows that the
# line was lifted (a windrow wider than half the grid puts its flanks among the row's lower
# cells): there the edge is looked for _EDGE_LEVEL above that side's lowest strip instead.
_EDGE_LIFTED_LINE = 0.07
# The two grounds at least this far apart [m] (windrows are 1-2 m wide: nearer, the "edges" are a
# low spot inside one), and a tilt of at most this (ground beside a windrow is not steeper).
_EDGE_MIN_WIDTH = 0.8
_EDGE_MAX_TILT = 0.15
# A section of width W and height H leans by about W^2 / (8 H) per unit of tilt; the windrows
# measured lean by up to 2 m per unit (1.5 m wide, 0.2 m above the threshold). A tilt that moves
# a centre further than this [m per unit] has found a row seen in part (measured: 3.9).
_EDGE_MAX_LEAN = 2.5


@dataclass(frozen=True)
class RegionPoints:
    """The points near the grid, in the target frame: (M, 3) float32 plus float64 coordinates."""

    points: np.ndarray
    lateral: np.ndarray
    forward: np.ndarray
    height: np.ndarray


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


@dataclass(frozen=True)
class Centerline:
    """One centerline point per forward row that has a windrow, near to far."""

    rows: np.ndarray  # row index in the grid
    forward: np.ndarray  # where the centre is read [m]: the row's middle, or (row_centroid points) its points' mean
    lateral: np.ndarray  # fitted (smoothed) lateral position [m]
    height: np.ndarray  # weighted mean cell height [m]
    lateral_raw: np.ndarray  # per-row weighted centroid before smoothing
    forward_axis: str = 'y'
    forward_raw: np.ndarray | None = None  # where in the row the centroid's points lie (mean forward)
    points: np.ndarray | None = None  # points in the ridge's cells above the threshold
    crest: np.ndarray | None = None  # highest cell of the ridge above the row's ground line [m]
    ridges: np.ndarray | None = None  # ridges found in the row (more than one: a neighbour)
    neighbour: np.ndarray | None = None  # lateral centroid of the nearest other ridge; NaN: none
    shadowed: np.ndarray | None = None  # the row lies in the shadow of a nearer part (see shadowed_rows)

    def __len__(self) -> int:
        return int(self.rows.size)

    def xyz(self) -> np.ndarray:
        """(K, 3) float64 points in the target frame."""
        out = np.empty((len(self), 3))
        lateral_index, forward_index = (0, 1) if self.forward_axis == 'y' else (1, 0)
        out[:, lateral_index] = self.lateral
        out[:, forward_index] = self.forward
        out[:, 2] = self.height
        return out

    def take(self, keep: np.ndarray) -> Centerline:
        """The rows where ``keep`` (a bool per row) holds."""
        arrays = ('rows', 'forward', 'lateral', 'height', 'lateral_raw', 'forward_raw', 'points', 'crest',
                  'ridges', 'neighbour', 'shadowed')
        return replace(self, **{name: getattr(self, name)[keep] for name in arrays if getattr(self, name) is not None})

    @classmethod
    def empty(cls, forward_axis: str = 'y') -> Centerline:
        nothing = np.empty(0)
        no_rows = np.empty(0, dtype=np.int64)
        return cls(no_rows, nothing, nothing, nothing, nothing, forward_axis, nothing, nothing, nothing, no_rows, nothing,
                   np.empty(0, dtype=bool))


@dataclass(frozen=True)
class Detection:
    centerline: Centerline
    ridge_points: np.ndarray  # (P, 3) float32, target frame
    points_in_grid: int
    # per grid row: how much the ground line's cross slope differs from the cloud's mean cross
    # slope (NaN: no line); a LiDAR cloud's lends a stereo cloud the ground's roughness
    row_tilt: np.ndarray | None = None


class _StageClock:
    """Adds the time of each stage to ``timings[stage]`` (milliseconds) when asked to."""

    def __init__(self, timings: MutableMapping[str, float] | None) -> None:
        self.timings = timings
        self.last = time.perf_counter()

    def lap(self, stage: str) -> None:
        if self.timings is None:
            return
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + (now - self.last) * 1e3
        self.last = now


def region_points(points: np.ndarray, transform: RigidTransform, settings: DetectorSettings) -> RegionPoints:
    """Transform the points near the grid into the target frame; drop NaN and no-returns.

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
    picked = flat[np.flatnonzero(near)]
    picked = picked[picked.any(axis=1)]  # all-zero points are no-returns (Ouster)
    target = picked @ rotation.T + translation
    return RegionPoints(
        target,
        target[:, lat_i].astype(np.float64),
        target[:, fwd_i].astype(np.float64),
        target[:, 2].astype(np.float64),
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
    np.clip(lateral_index, 0, n_lateral - 1, out=lateral_index)
    np.clip(forward_index, 0, n_forward - 1, out=forward_index)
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


def _row_lines(heights: np.ndarray, chosen: np.ndarray, cell_lateral: np.ndarray) -> np.ndarray:
    """Least-squares line across each row through its ``chosen`` cells.

    A row whose chosen cells span less than _MIN_GROUND_SPAN (the ground seen on one side of
    the windrow only, or one cell) takes the slope of the rows that span it, pooled: a slope from
    a metre of ground is mostly noise, and extrapolated across the row it lifts the far side into
    a ridge. With no row that wide, such a row keeps its own slope (a single cell: a constant)."""
    weight = chosen.astype(np.float64)
    x = np.broadcast_to(cell_lateral, heights.shape)
    y = np.where(chosen, heights, 0.0)
    s0 = weight.sum(axis=1)
    s1 = (weight * x).sum(axis=1)
    s2 = (weight * x * x).sum(axis=1)
    sy = y.sum(axis=1)
    sxy = (y * x).sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        sxx_centred = s2 - s1 * s1 / s0
        sxy_centred = sxy - s1 * sy / s0
        slope = np.where(sxx_centred > 1e-12, sxy_centred / sxx_centred, 0.0)
        span = np.where(chosen, x, -np.inf).max(axis=1) - np.where(chosen, x, np.inf).min(axis=1)
        wide = (s0 > 0) & (span >= _MIN_GROUND_SPAN)
        if wide.any():
            pooled = float(sxy_centred[wide].sum() / max(float(sxx_centred[wide].sum()), 1e-12))
            slope = np.where(wide, slope, pooled)
        offset = np.where(s0 > 0, (sy - slope * s1) / s0, 0.0)
    return offset[:, None] + slope[:, None] * cell_lateral[None, :]


def _grid_slope_lines(heights: np.ndarray, chosen: np.ndarray, cell_lateral: np.ndarray,
                      cell_weight: np.ndarray) -> np.ndarray:
    """A height per row and one cross slope for the whole grid, weighted least squares through
    the ``chosen`` cells (a row without any gets the slope through 0)."""
    weight = np.where(chosen, cell_weight, 0.0)
    x = np.broadcast_to(cell_lateral, heights.shape)
    total = weight.sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        x_mean = np.nan_to_num((weight * x).sum(axis=1) / total)
        z_mean = np.nan_to_num((weight * np.where(chosen, heights, 0.0)).sum(axis=1) / total)
    dx = np.where(chosen, x - x_mean[:, None], 0.0)
    dz = np.where(chosen, heights - z_mean[:, None], 0.0)
    slope = (weight * dx * dz).sum() / max(float((weight * dx * dx).sum()), 1e-12)
    return (z_mean - slope * x_mean)[:, None] + slope * cell_lateral[None, :]


def row_ground(heights: np.ndarray, usable: np.ndarray, cell_lateral: np.ndarray, refits: int = 2,
               cell_weight: np.ndarray | None = None) -> np.ndarray:
    """Per row, the ground as a straight line across it: first through the lower half of the
    cells, then (``refits`` times) through the half lying lowest relative to that line, which
    drops the windrow's flanks and takes the ground on both sides of it. (rows, cells).

    With ``cell_weight`` the rows share one cross slope, fitted with those weights per cell."""
    def fit(chosen: np.ndarray) -> np.ndarray:
        if cell_weight is None:
            return _row_lines(heights, chosen, cell_lateral)
        return _grid_slope_lines(heights, chosen, cell_lateral, cell_weight)

    masked = np.where(usable, heights, np.nan)
    chosen = usable & (np.nan_to_num(masked, nan=np.inf) <= _row_median(masked)[:, None])
    ground = fit(chosen)
    for _ in range(refits):
        residual = np.where(usable, heights - ground, np.nan)
        chosen = usable & (np.nan_to_num(residual, nan=np.inf) <= _row_median(residual)[:, None])
        ground = fit(chosen)
    return ground


def _row_median(values: np.ndarray) -> np.ndarray:
    """Median of each row's non-NaN values; NaN for rows that have none (a sort: nanmedian goes
    through masked arrays and costs ten times as much on a grid this small)."""
    ordered = np.sort(values, axis=1)  # NaN sorts last
    valid = np.count_nonzero(~np.isnan(values), axis=1)
    low = np.maximum((valid - 1) // 2, 0)[:, None]
    high = np.maximum(valid // 2, 0)[:, None]
    if values.shape[1] == 0:
        return np.full(values.shape[0], np.nan)
    median = 0.5 * (np.take_along_axis(ordered, low, axis=1)[:, 0] + np.take_along_axis(ordered, high, axis=1)[:, 0])
    return np.where(valid > 0, median, np.nan)


def _nearest_marked(marked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per element of each row, the column of the nearest ``marked`` one at or left of it (-1:
    none) and at or right of it (the row length: none)."""
    n = marked.shape[1]
    column = np.arange(n)
    left = np.maximum.accumulate(np.where(marked, column, -1), axis=1)
    right = np.minimum.accumulate(np.where(marked, column, n)[:, ::-1], axis=1)[:, ::-1]
    return left, right


def _ridge_runs(above: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """Label each row's runs of adjacent cells above the threshold. Bridged into one run: a
    single cell below it between two above (a hole in the cloud), and any cells without enough
    points between two above (the crest or a flank in shadow: no evidence of ground between).
    -1 elsewhere; labels count up row by row, near to far, left to right."""
    bridged = above.copy()
    bridged[:, 1:-1] |= above[:, :-2] & above[:, 2:]
    n_cells = above.shape[1]
    left, right = _nearest_marked(usable)
    rows = np.arange(above.shape[0])[:, None]
    padded = np.concatenate([above, np.zeros((above.shape[0], 1), dtype=bool)], axis=1)  # index -1 / n: False
    bridged |= ~usable & padded[rows, left] & padded[rows, np.where(right < n_cells, right, -1)]
    starts = bridged.copy()
    starts[:, 1:] &= ~bridged[:, :-1]
    labels = np.cumsum(starts.ravel()).reshape(above.shape) - 1
    return np.where(bridged, labels, -1)


def _grown(labels: np.ndarray) -> np.ndarray:
    """Labels with each unlabelled cell beside a labelled one given its label (left first)."""
    grown = labels.copy()
    grown[:, 1:] = np.where(grown[:, 1:] < 0, labels[:, :-1], grown[:, 1:])
    grown[:, :-1] = np.where(grown[:, :-1] < 0, labels[:, 1:], grown[:, :-1])
    return grown


def _point_centroids(region: RegionPoints, grid: HeightGrid, labels: np.ndarray, reference: np.ndarray,
                     threshold: np.ndarray, cell_lateral: np.ndarray, start: np.ndarray,
                     settings: DetectorSettings, passes: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(lateral, forward) per ridge label from its points (row_centroid points).

    The ridge's extent is its cells, the sparse (shadowed) cells beside them and one cell more
    either side. Each point there weighs its height above the ground reference and the row
    threshold, shared with the other points of its strip (half a cell wide). The first pass
    takes the whole extent; each further pass only the points within a window about the last
    centre as wide as the extent allows on its nearer side, so the window is symmetric about the
    centre: a symmetric section then gives its centre wherever the cells cut it. With
    ``edge_ground_tilt`` the heights are then tilted by the ground just outside the ridge's
    edges (see _edge_tilts, which also reads the next cell out) and the passes run again.
    ``start``: the cell-level centroids, kept for ridges without weight (forward: NaN for those).
    """
    n_labels = start.size
    lateral, forward = start.copy(), np.full(n_labels, np.nan)
    n_rows, n_cells = labels.shape
    # each sparse cell takes the label of the nearest cell with points enough or a label, left
    # first, then right: a ridge's extent reaches through shadow up to where the ground shows
    decided = (labels >= 0) | (grid.counts >= settings.min_points_per_cell)
    rows = np.arange(n_rows)[:, None]
    left, right = _nearest_marked(decided)
    padded = np.concatenate([labels, np.full((n_rows, 1), -1, dtype=labels.dtype)], axis=1)
    extended = np.where(decided, labels, padded[rows, left])
    extended = np.where(extended >= 0, extended, padded[rows, np.where(right < n_cells, right, -1)])
    # and one cell more either side: a flank whose cell mean fell below the threshold still has
    # points above it, and the window must not end where the cells happen to
    extended = _grown(extended)
    flat = extended.ravel()
    on = flat >= 0
    half = settings.lateral_resolution / 2
    low = np.full(n_labels, np.inf)
    high = np.full(n_labels, -np.inf)
    column_lateral = np.broadcast_to(cell_lateral, labels.shape).ravel()[on]
    np.minimum.at(low, flat[on], column_lateral - half)
    np.maximum.at(high, flat[on], column_lateral + half)

    # the points of the extent and, for the ground beside the edges, of one cell more
    reach_labels = (_grown(extended) if settings.edge_ground_tilt else extended).ravel()
    point = np.flatnonzero(grid.cell_of_point >= 0)
    cell = grid.cell_of_point[point]
    label = reach_labels[cell]
    point, cell, label = point[label >= 0], cell[label >= 0], label[label >= 0]
    if label.size == 0:
        return lateral, forward
    row, column = np.divmod(cell, n_cells)
    x = region.lateral[point]
    # the reference is a straight line across each row: read it at the point, not the cell centre
    cross_slope = (reference[:, 1] - reference[:, 0]) / settings.lateral_resolution if n_cells > 1 else np.zeros(n_rows)
    relief = region.height[point] - reference[row, column] - cross_slope[row] * (x - cell_lateral[column])
    beside = relief, row, x, label  # with the next cell out, for _edge_tilts
    in_extent = flat[cell] >= 0
    point, row, x, label, relief = point[in_extent], row[in_extent], x[in_extent], label[in_extent], relief[in_extent]
    point_forward = region.forward[point]
    # a strip counts once however densely the sensor sampled it (range, shadow): the sampling
    # pattern does not move the centre
    strip_width = settings.lateral_resolution / _STRIPS_PER_CELL
    n_strips = n_cells * _STRIPS_PER_CELL
    strip = np.clip(((x - settings.lateral_min) / strip_width).astype(np.int64), 0, n_strips - 1)
    key = label * n_strips + strip
    count = np.bincount(key, minlength=n_labels * n_strips)
    # the passes run over 1 cm bins of the weighted points (their weighted mean lateral decides
    # whether a bin is in the window), not over every point: the ZED puts tens of thousands there
    n_bins = int(np.ceil((settings.lateral_max - settings.lateral_min) / _BIN_WIDTH)) + 2
    bin_key = label * n_bins + np.clip(((x - settings.lateral_min) / _BIN_WIDTH).astype(np.int64), 0, n_bins - 1)
    size = n_labels * n_bins

    def centres(relief: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        weight = np.nan_to_num(np.maximum(relief - threshold[row], 0.0) / count[key], nan=0.0, posinf=0.0)
        # a strip without points between two with points (the flank behind a nearer part of the
        # windrow, a crest in shadow) counts with the height interpolated across the hole, at its
        # centre; else the visible side alone would pull the centre over
        with np.errstate(invalid='ignore', divide='ignore'):
            strip_relief = (np.bincount(key, weights=relief, minlength=n_labels * n_strips) / count).reshape(n_labels, -1)
        hole_x, hole_label, hole_weight = _interpolated_holes(strip_relief, threshold, label, row, settings, strip_width)
        seen_weight = np.bincount(bin_key, weights=weight, minlength=size)
        seen_x = np.bincount(bin_key, weights=weight * x, minlength=size)
        seen_y = np.bincount(bin_key, weights=weight * point_forward, minlength=size)
        occupied = np.flatnonzero(seen_weight > 0)
        bin_label = np.concatenate([occupied // n_bins, hole_label])
        bin_weight = np.concatenate([seen_weight[occupied], hole_weight])
        bin_wx = np.concatenate([seen_x[occupied], hole_weight * hole_x])
        bin_seen = np.concatenate([seen_weight[occupied], np.zeros(hole_x.size)])  # forward: points seen only
        bin_wy = np.concatenate([seen_y[occupied], np.zeros(hole_x.size)])
        with np.errstate(invalid='ignore', divide='ignore'):
            bin_x = bin_wx / bin_weight
        centre, along = start.copy(), np.full(n_labels, np.nan)
        reach = np.full(n_labels, np.inf)  # the first pass takes the whole extent
        for _ in range(passes):
            inside = np.abs(bin_x - centre[bin_label]) <= reach[bin_label]
            total = np.bincount(bin_label, weights=np.where(inside, bin_weight, 0.0), minlength=n_labels)
            has = total > 0
            centre = np.where(has, np.bincount(bin_label, weights=np.where(inside, bin_wx, 0.0), minlength=n_labels)
                              / np.where(has, total, 1.0), centre)
            seen_total = np.bincount(bin_label, weights=np.where(inside, bin_seen, 0.0), minlength=n_labels)
            has_seen = seen_total > 0
            along = np.where(has_seen, np.bincount(bin_label, weights=np.where(inside, bin_wy, 0.0), minlength=n_labels)
                             / np.where(has_seen, seen_total, 1.0), along)
            reach = np.minimum(centre - low, high - centre)
        return centre, along

    lateral, forward = centres(relief)
    if not settings.edge_ground_tilt:
        return lateral, forward
    beside_relief, beside_row, beside_x, beside_label = beside
    tilt = _edge_tilts(beside_relief - threshold[beside_row], beside_x, beside_label, lateral, settings)
    if not np.any(tilt != 0.0):
        return lateral, forward
    tilted, tilted_forward = centres(relief - tilt[label] * (x - lateral[label]))
    # a centre the tilt moves further than a windrow's section leans (_EDGE_MAX_LEAN) is not a
    # whole section seen (a low, flat or half-hidden row): it keeps the untilted centre
    leans = np.abs(tilted - lateral) <= _EDGE_MAX_LEAN * np.abs(tilt) + 1e-3
    return np.where(leans, tilted, lateral), np.where(leans, tilted_forward, forward)


def _edge_tilts(relief: np.ndarray, x: np.ndarray, label: np.ndarray, centre: np.ndarray,
                settings: DetectorSettings) -> np.ndarray:
    """Per ridge label, the cross slope of the ground just outside its two edges, against the
    row's ground line; 0 where that ground does not show on both sides.

    ``relief``: the points' heights above the ground line and the row threshold. Walking out
    from the centre in _EDGE_STRIP strips, an edge is the first strip whose mean is below
    _EDGE_LEVEL (above that side's lowest strip where the line was lifted, _EDGE_LIFTED_LINE;
    empty strips are walked through: shadow); the ground is the _EDGE_BAND strips after the next
    one, each with points. The slope runs between the two grounds' mean points."""
    n_labels = centre.size
    n_fine = int(np.ceil((settings.lateral_max - settings.lateral_min) / _EDGE_STRIP)) + 1
    key = label * n_fine + np.clip(((x - settings.lateral_min) / _EDGE_STRIP).astype(np.int64), 0, n_fine - 1)
    shape = (n_labels, n_fine)
    count = np.bincount(key, minlength=n_labels * n_fine).reshape(shape)
    relief_sum = np.bincount(key, weights=relief, minlength=n_labels * n_fine).reshape(shape)
    lateral_sum = np.bincount(key, weights=x, minlength=n_labels * n_fine).reshape(shape)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean = relief_sum / count  # NaN where a strip has no points
    strip = np.arange(n_fine)[None, :]
    # (a ridge without weight has no centre: its NaN reads as the grid's side, and no ground is found)
    centre_strip = np.clip(((np.nan_to_num(centre, nan=settings.lateral_min) - settings.lateral_min)
                            / _EDGE_STRIP).astype(np.int64), 0, n_fine - 1)[:, None]
    on_left = strip < centre_strip
    known = np.where(count > 0, mean, np.inf)
    lowest_left = np.where(on_left, known, np.inf).min(axis=1, keepdims=True)
    lowest_right = np.where(on_left, np.inf, known).min(axis=1, keepdims=True)
    lowest = np.where(on_left, lowest_left, lowest_right)
    floor = np.where(lowest < -_EDGE_LIFTED_LINE, lowest, 0.0)
    left, right = _nearest_marked(mean < floor + _EDGE_LEVEL)  # NaN (no points) is not below
    ridges = np.arange(n_labels)[:, None]
    # the strip after the edge may still hold the last of the hay: the ground starts one further out
    left_edge, right_edge = left[ridges, centre_strip], right[ridges, centre_strip]
    left_ground = (strip <= left_edge - 1) & (strip > left_edge - 1 - _EDGE_BAND) & (left_edge >= 0)
    right_ground = (strip >= right_edge + 1) & (strip < right_edge + 1 + _EDGE_BAND)

    def mean_point(ground: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per label: whether its ground has points in every strip, their mean lateral and height."""
        n = np.where(ground, count, 0).sum(axis=1)
        with np.errstate(invalid='ignore', divide='ignore'):
            return ((ground & (count > 0)).sum(axis=1) == _EDGE_BAND,
                    np.where(ground, lateral_sum, 0.0).sum(axis=1) / n, np.where(ground, relief_sum, 0.0).sum(axis=1) / n)

    left_ok, left_x, left_z = mean_point(left_ground)
    right_ok, right_x, right_z = mean_point(right_ground)
    with np.errstate(invalid='ignore', divide='ignore'):
        tilt = (right_z - left_z) / (right_x - left_x)
    usable = left_ok & right_ok & (right_x - left_x >= _EDGE_MIN_WIDTH) & (np.abs(tilt) <= _EDGE_MAX_TILT)
    return np.where(usable, tilt, 0.0)


def _interpolated_holes(strip_relief: np.ndarray, threshold: np.ndarray, label: np.ndarray, row: np.ndarray,
                        settings: DetectorSettings, strip_width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lateral, label, weight) of each empty strip lying between two strips with points of the
    same ridge, its height interpolated linearly between them. ``strip_relief``: (labels,
    strips) mean height above the ground reference, NaN where empty."""
    n_labels, n_strips = strip_relief.shape
    filled = ~np.isnan(strip_relief)
    left, right = _nearest_marked(filled)
    hole = ~filled & (left >= 0) & (right < n_strips)
    ridge, strip = np.nonzero(hole)
    if ridge.size == 0:
        return np.empty(0), np.empty(0, dtype=np.int64), np.empty(0)
    lo, hi = left[ridge, strip], right[ridge, strip]
    share = (strip - lo) / (hi - lo)
    relief = strip_relief[ridge, lo] * (1 - share) + strip_relief[ridge, hi] * share
    label_row = np.zeros(n_labels, dtype=np.int64)
    label_row[label] = row
    weight = np.maximum(relief - threshold[label_row[ridge]], 0.0)
    return settings.lateral_min + (strip + 0.5) * strip_width, ridge, weight


def cell_centres(settings: DetectorSettings) -> np.ndarray:
    """Lateral position [m] of each grid column's centre."""
    return settings.lateral_min + (np.arange(settings.lateral_cells) + 0.5) * settings.lateral_resolution


def _cell_weights(grid: HeightGrid, settings: DetectorSettings) -> np.ndarray:
    # the near rows weigh most in a shared slope: more points, and stereo height noise grows with range^2
    return grid.counts / np.maximum(np.abs(settings.row_centres), 1.0)[:, None] ** 4


def ground_lines(grid: HeightGrid, settings: DetectorSettings) -> np.ndarray:
    """The ground as a straight line across each row (see row_ground), (rows, cells)."""
    return row_ground(grid.heights, grid.counts >= settings.min_points_per_cell, cell_centres(settings))


def row_tilts(grid: HeightGrid, ground_line: np.ndarray, settings: DetectorSettings) -> np.ndarray:
    """Per row, its ground line's cross slope minus the mean over the rows, weighted as the
    grid_slope fit weighs them (the near rows most): the ground's roughness, without the
    sensor's own roll. NaN for rows with fewer than two usable cells (no line)."""
    usable = grid.counts >= settings.min_points_per_cell
    if ground_line.shape[1] < 2:
        return np.full(ground_line.shape[0], np.nan)
    slope = (ground_line[:, 1] - ground_line[:, 0]) / settings.lateral_resolution
    lined = usable.sum(axis=1) >= 2
    weight = np.where(lined, np.where(usable, _cell_weights(grid, settings), 0.0).sum(axis=1), 0.0)
    if weight.sum() <= 0:
        return np.full(slope.shape, np.nan)
    mean = float((weight * slope).sum() / weight.sum())
    return np.where(lined, slope - mean, np.nan)


def row_centroids(grid: HeightGrid, settings: DetectorSettings,
                  prior: np.ndarray | None = None, region: RegionPoints | None = None,
                  ground_line: np.ndarray | None = None, lent_tilt: np.ndarray | None = None) -> Centerline:
    """Per forward row: height-weighted lateral centroid of the cells above the row threshold
    (row_centroid cells), or of their points (points; needs ``region``, the grid's points).

    ridge_selection all (the paper): one centroid of all those cells. nearest: each run of
    adjacent cells is a ridge of its own, and the row keeps the one nearest ``prior`` (the
    lateral position per row of the line being followed; NaN or None: the vehicle's centre).
    Ridges whose crest is less than min_ridge_height above the row's ground line are dropped.
    ``ground_line``: ground_lines(grid, settings), if already at hand. ``lent_tilt``: for
    ground_model lidar_rows, another (LiDAR) cloud's Detection.row_tilt.
    """
    usable = grid.counts >= settings.min_points_per_cell
    n_rows, n_cells = usable.shape
    cell_lateral = cell_centres(settings)
    # The ground line across each row: the reference for the crest height whatever ground_model
    # says, so a cross slope is not taken for a ridge.
    if ground_line is None:
        ground_line = ground_lines(grid, settings)
    above_ground = grid.heights - ground_line
    reference = np.zeros_like(grid.heights)  # ground_model none: heights as they are
    if settings.ground_model == 'row_line':
        reference = ground_line
    elif settings.ground_model in ('grid_slope', 'lidar_rows'):
        reference = row_ground(grid.heights, usable, cell_lateral, cell_weight=_cell_weights(grid, settings))
        if settings.ground_model == 'lidar_rows' and lent_tilt is not None:
            # each row tilted as the LiDAR saw its ground tilt against the mean (a constant per
            # row does not matter: the threshold is per row)
            reference = reference + np.nan_to_num(lent_tilt)[:, None] * cell_lateral[None, :]
    relief = grid.heights - reference
    heights = np.where(usable, relief, np.inf)
    n_usable = usable.sum(axis=1)
    rows_with_cells = n_usable > 0
    ranked = np.sort(heights, axis=1)
    pick = np.minimum((n_usable * settings.height_threshold_percentile).astype(np.int64), n_usable - 1)
    threshold = np.take_along_axis(ranked, np.maximum(pick, 0)[:, None], axis=1)[:, 0]
    above = usable & rows_with_cells[:, None] & (heights > threshold[:, None])
    with np.errstate(invalid='ignore'):  # inf - inf in rows without usable cells; masked out
        weights = np.where(above, heights - threshold[:, None], 0.0)

    cut_off = None
    if settings.ridge_selection == 'all':
        labels = np.where(above, np.arange(n_rows)[:, None], -1)
    else:
        # On a wide grid the threshold falls to the ground: a ridge is the cells that stand out
        # of it and one flank cell either side, not the stubble above the row's median next to it.
        core = above & (np.nan_to_num(above_ground, nan=-np.inf) >= settings.min_ridge_height / 2)
        flank = np.zeros_like(core)
        flank[:, 1:] |= core[:, :-1]
        flank[:, :-1] |= core[:, 1:]
        above &= core | flank
        weights = np.where(above, weights, 0.0)
        labels = _ridge_runs(above, usable)
        # a ridge still 60 % of its crest high at the grid's side is cut off there: its centroid
        # lies inward of the windrow's centre (a windrow leaving the grid in a turn): not used
        edge = np.zeros_like(core)
        edge[:, [0, -2, -1]] = True  # the last column only takes points on the bound itself
        cut_off = above & edge
    inside = labels >= 0
    label = labels[inside]
    n_labels = int(label.max()) + 1 if label.size else 0
    row_index = np.broadcast_to(np.arange(n_rows)[:, None], labels.shape)[inside]
    cell_weight = weights[inside]

    def per_ridge(values: np.ndarray) -> np.ndarray:
        return np.bincount(label, weights=values, minlength=n_labels)

    weight_sum = per_ridge(cell_weight)
    ridge_row = np.full(n_labels, -1, dtype=np.int64)
    ridge_row[label] = row_index
    crest = np.full(n_labels, -np.inf)
    np.maximum.at(crest, label, np.where(above[inside], above_ground[inside], -np.inf))
    keep = weight_sum > 0
    if settings.min_ridge_height > 0:
        keep &= crest >= settings.min_ridge_height
    if cut_off is not None:
        at_side = np.full(n_labels, -np.inf)
        np.maximum.at(at_side, label, np.where(cut_off[inside], above_ground[inside], -np.inf))
        keep &= ~(at_side > 0.6 * crest)
    with np.errstate(invalid='ignore', divide='ignore'):
        ridge_lateral = per_ridge(cell_weight * np.broadcast_to(cell_lateral, labels.shape)[inside]) / weight_sum
        ridge_height = per_ridge(cell_weight * np.where(above, grid.heights, 0.0)[inside]) / weight_sum
        ridge_forward = per_ridge(cell_weight * np.where(above, grid.forward_mean, 0.0)[inside]) / weight_sum
    ridge_points = per_ridge(np.where(above, grid.counts, 0)[inside].astype(np.float64))
    if settings.row_centroid == 'points' and region is not None:
        ridge_lateral, point_forward = _point_centroids(region, grid, labels, reference, threshold, cell_lateral,
                                                        ridge_lateral, settings)
        ridge_forward = np.where(np.isnan(point_forward), ridge_forward, point_forward)

    kept = np.flatnonzero(keep)
    rows_of_kept = ridge_row[kept]
    wanted = np.zeros(n_rows) if prior is None else np.nan_to_num(np.asarray(prior, dtype=np.float64), nan=0.0)
    distance = np.abs(ridge_lateral[kept] - wanted[rows_of_kept])
    order = np.lexsort((distance, rows_of_kept))
    rows, first, ridges = np.unique(rows_of_kept[order], return_index=True, return_counts=True)
    if rows.size < settings.min_line_rows:
        return Centerline.empty(settings.forward_axis)
    chosen = kept[order[first]]
    # the nearest other ridge of each row: a neighbouring windrow, reported, never followed
    neighbour = np.full(rows.size, np.nan)
    second = first + 1
    has_second = ridges > 1
    neighbour[has_second] = ridge_lateral[kept[order[second[has_second]]]]
    lateral = ridge_lateral[chosen]
    # a row's points are not spread evenly along it (rings, range, shadow): its centre is read
    # where they lie, not at the row's middle (the paper's cells keep the middle)
    forward = ridge_forward[chosen] if settings.row_centroid == 'points' and region is not None \
        else settings.row_centres[rows]
    # only a fit has something better to give a shadowed row (the moving average is the paper's)
    shadow_ratio = 0.0 if settings.centerline_fit == 'moving_average' else settings.shadow_point_ratio
    shadowed = shadowed_rows(grid.counts[rows], lateral, cell_lateral, shadow_ratio, settings.min_points_per_cell)
    return Centerline(rows, forward, lateral, ridge_height[chosen], lateral, settings.forward_axis,
                      ridge_forward[chosen], ridge_points[chosen], crest[chosen], ridges, neighbour, shadowed)


def shadowed_rows(row_counts: np.ndarray, lateral: np.ndarray, cell_lateral: np.ndarray, ratio: float,
                  min_points: int = 1) -> np.ndarray:
    """Per row (``row_counts``: its cells' point counts; ``lateral``: its centre), whether its
    cells within _SHADOW_CREST of the centre hold, per cell, fewer than ``ratio`` times the
    points of its cells _SHADOW_GROUND or further out that have ``min_points`` (cells outside
    the sensor's view do not count as ground). A windrow faces the sensor and gets more
    points than the ground beside it; far fewer means a nearer, taller part hides it, and the
    centroid is only the edges that show past that part (0: never)."""
    if ratio <= 0 or row_counts.size == 0:
        return np.zeros(lateral.shape, dtype=bool)
    distance = np.abs(cell_lateral[None, :] - lateral[:, None])
    crest, ground = distance <= _SHADOW_CREST, (distance >= _SHADOW_GROUND) & (row_counts >= min_points)
    with np.errstate(invalid='ignore', divide='ignore'):
        crest_mean = np.where(crest, row_counts, 0).sum(axis=1) / crest.sum(axis=1)
        ground_mean = np.where(ground, row_counts, 0).sum(axis=1) / ground.sum(axis=1)
    return (ground_mean > 0) & (crest_mean < ratio * ground_mean)  # NaN (no such cells) compares False


def _weighted_polyfit(x: np.ndarray, y: np.ndarray, degree: int, weights: np.ndarray) -> np.ndarray:
    """Weighted least-squares polynomial (highest power first) by its normal equations: a few
    rows and three unknowns, where np.polyfit's SVD costs ten times as much."""
    vandermonde = np.vander(x, degree + 1)
    weighted = vandermonde * weights[:, None]
    normal, target = weighted.T @ vandermonde, weighted.T @ y
    try:
        return np.linalg.solve(normal, target)
    except np.linalg.LinAlgError:  # rows all at one forward position: the minimum-norm answer
        return np.linalg.lstsq(normal, target, rcond=None)[0]


def robust_polyfit(x: np.ndarray, y: np.ndarray, degree: int, iterations: int = 4) -> np.ndarray:
    """Least-squares polynomial coefficients (highest first) with Huber reweighting, so a row
    pulled off by clutter does not bend the line."""
    weights = np.ones_like(y)
    coefficients = _weighted_polyfit(x, y, degree, weights)
    for _ in range(iterations):
        residual = y - np.polyval(coefficients, x)
        scale = 1.4826 * np.median(np.abs(residual - np.median(residual)))
        limit = 1.345 * max(scale, 0.01)  # 1 cm floor: no reweighting below sensor noise
        weights = np.where(np.abs(residual) <= limit, 1.0, limit / np.maximum(np.abs(residual), 1e-12))
        coefficients = _weighted_polyfit(x, y, degree, weights)
    return coefficients


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average whose window shrinks at the ends (the reference's smoothing).

    Fewer than three values are returned unchanged; an even window is widened by one.
    """
    n = values.size
    if n < 3:
        return values.copy()
    window = max(1, window)
    if window % 2 == 0:
        window += 1
    half = window // 2
    index = np.arange(n)
    start = np.maximum(index - half, 0)
    stop = np.minimum(index + half, n - 1) + 1
    cumulative = np.concatenate(([0.0], np.cumsum(values)))
    return (cumulative[stop] - cumulative[start]) / (stop - start)


def fit_line(centerline: Centerline, settings: DetectorSettings) -> Centerline:
    """The row centroids made into the line, as ``centerline_fit`` says.

    moving_average: the reference's shrinking moving average over the rows found. line /
    quadratic: a robust fit of the centroids against where their points lie along the row,
    read off at the row centres (a quadratic needs four rows, a line two; fewer: as found);
    of each row's residual r the part r^2 / (r^2 + fit_residual_sigma^2) is kept, none of a
    shadowed row's (its centroid is what shows past a nearer part, not the windrow's centre).
    """
    raw = centerline.lateral_raw
    if settings.centerline_fit == 'moving_average':
        lateral = moving_average(raw, settings.smoothing_window)
    else:
        degree = 2 if settings.centerline_fit == 'quadratic' and raw.size >= 4 else 1
        if raw.size >= degree + 1:
            along = centerline.forward_raw if centerline.forward_raw is not None else centerline.forward
            coefficients = robust_polyfit(along, raw, degree)
            lateral = np.polyval(coefficients, centerline.forward)
            sigma = settings.fit_residual_sigma
            if sigma > 0:
                # keep what a row says beyond noise: a real bend of the windrow is not smoothed away
                residual = raw - np.polyval(coefficients, along)
                kept = residual**2 / (residual**2 + sigma**2)
                if centerline.shadowed is not None:
                    kept = np.where(centerline.shadowed, 0.0, kept)
                lateral = lateral + kept * residual
        else:
            lateral = raw.copy()
    return replace(centerline, lateral=lateral)


def ridge_points(
    region: RegionPoints, grid: HeightGrid, centerline: Centerline, settings: DetectorSettings
) -> np.ndarray:
    """Points within ridge_radius (in the ground plane) of a centerline point and at least as
    high as the ridge_keep_percent highest points of the cell under it.

    Like the reference, a point near two centerline points is listed under both.
    """
    if len(centerline) == 0 or region.points.shape[0] == 0:
        return np.empty((0, 3), dtype=np.float32)
    n_lateral, n_forward = settings.lateral_cells, settings.forward_cells
    cell_lateral = np.trunc((centerline.lateral - settings.lateral_min) / settings.lateral_resolution)
    cell_forward = np.trunc((centerline.forward - settings.forward_min) / settings.forward_resolution)
    height32 = region.points[:, 2]
    # z threshold per centerline point: the k-th highest z in its cell (one pass per row).
    z_floor = np.full(len(centerline), np.inf, dtype=np.float32)
    for k in range(len(centerline)):
        if not (0 <= cell_lateral[k] < n_lateral and 0 <= cell_forward[k] < n_forward):
            continue
        cell = int(cell_forward[k]) * n_lateral + int(cell_lateral[k])
        cell_heights = height32[grid.cell_of_point == cell]
        n = cell_heights.size
        if n == 0:
            continue
        keep = min(max(1, int(n * settings.ridge_keep_percent / 100.0)), n)
        z_floor[k] = np.partition(cell_heights, n - keep)[n - keep]
    # A centerline point lies in its row (at its middle, or where the row's points lie), so a
    # point can only be near those of its own row and, within half a row of radius, of the row
    # beside its nearer end; the radius reaches 0.7 rows on square cells: both rows beside it.
    row_of = np.full(n_forward + 2, -1, dtype=np.int64)
    row_of[centerline.rows + 1] = np.arange(len(centerline))
    position = (region.forward - settings.forward_min) / settings.forward_resolution
    own = np.clip(np.floor(position), -1, n_forward).astype(np.int64)
    radius = settings.ridge_radius
    if radius <= 0.5 * settings.forward_resolution:
        candidates = (own, np.where(position - own >= 0.5, own + 1, own - 1))
    else:
        candidates = (own - 1, own, own + 1)
    chosen_point, chosen_line = [], []
    for candidate_row in candidates:
        line = row_of[np.clip(candidate_row, -1, n_forward) + 1]
        has_line = np.flatnonzero(line >= 0)
        line = line[has_line]
        d_lateral = region.lateral[has_line] - centerline.lateral[line]
        d_forward = region.forward[has_line] - centerline.forward[line]
        hit = (np.sqrt(d_lateral * d_lateral + d_forward * d_forward) <= radius) & (
            height32[has_line] >= z_floor[line]
        )
        chosen_point.append(has_line[hit])
        chosen_line.append(line[hit])
    point_index = np.concatenate(chosen_point)
    line_index = np.concatenate(chosen_line)
    order = np.lexsort((point_index, line_index))  # by centerline point, then cloud order
    return region.points[point_index[order]]


def detect(
    points: np.ndarray,
    transform: RigidTransform,
    settings: DetectorSettings,
    timings: MutableMapping[str, float] | None = None,
    *,
    with_ridge: bool = True,
    prior: np.ndarray | None = None,
    lent_tilt: np.ndarray | None = None,
) -> Detection:
    """The whole detector on one cloud's (..., 3) sensor-frame points.

    ``timings``, when given, gets the milliseconds of each stage added under
    'transform', 'grid', 'centroid', 'ridge'. ``prior``: the followed line's lateral position
    per grid row (see row_centroids). ``lent_tilt``: a LiDAR cloud's row_tilt, for
    ground_model lidar_rows (see GroundLender).
    """
    clock = _StageClock(timings)
    region = region_points(points, transform, settings)
    clock.lap('transform')
    grid = build_grid(region, settings)
    clock.lap('grid')
    ground_line = ground_lines(grid, settings)
    centerline = fit_line(row_centroids(grid, settings, prior, region, ground_line, lent_tilt), settings)
    tilt = row_tilts(grid, ground_line, settings)
    clock.lap('centroid')
    ridge = ridge_points(region, grid, centerline, settings) if with_ridge else np.empty((0, 3), np.float32)
    clock.lap('ridge')
    return Detection(centerline, ridge, grid.points_in_grid, tilt)
