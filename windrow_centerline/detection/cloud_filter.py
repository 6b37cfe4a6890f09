"""A sensor's cloud filter on the points near the grid: the steps the dataset's tooling applied to
the raw ZED cloud (lens wear and stereo matching leave smeared and isolated points).

Every step tests a point on its own or with its neighbours near it, so all run after the crop
(region_points), on the few thousand points the detector looks at rather than the whole cloud:
full colour alpha (the ZED wrapper's confidence; a cloud without a colour field skips it), the
range limit from the sensor, then the isolated-point test on voxels of the points that are left
(both in the sensor's frame). A cloud whose points near the grid all have full alpha came
filtered and is left as it is: filtered twice, a stereo cloud's sparse far rows lose points
(on the simulator's filtered ZED 1.60 cm held-out RMSE against 1.36). A voxel across the crop's edge counts only its points inside:
the crop reaches ridge_radius past the grid, so that edge lies outside the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from windrow_centerline.detection.grid import RegionPoints
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.params import CloudFilter

FULL_ALPHA = 255
# Voxel grids with more cells than this (or 8 a point) are counted by sorting instead of one table
# (a table this long costs about as much as sorting 20k points).
_DENSE_VOXELS = 1 << 20


@dataclass(frozen=True)
class FilterCounts:
    """What the filter took of one cloud's points near the grid."""

    near_grid: int  # points it was given
    alpha: int  # removed: colour alpha not full
    range: int  # removed: beyond max_range
    isolated: int  # removed: in voxels with fewer than min_points
    came_filtered: bool = False  # every point near the grid had full alpha: filtered before, left as it is

    @property
    def removed(self) -> int:
        return self.alpha + self.range + self.isolated

    @property
    def removed_share(self) -> float:
        return self.removed / self.near_grid if self.near_grid else 0.0


def filter_region(region: RegionPoints, cloud_filter: CloudFilter, mount: RigidTransform, axes: tuple[int, int],
                  alpha: np.ndarray | None = None) -> tuple[RegionPoints, FilterCounts]:
    """The points of ``region`` (made with_index when ``alpha`` is given) that pass
    ``cloud_filter``. ``mount``: target <- sensor; ``axes``: the target frame's lateral and
    forward axis (0 x, 1 y); ``alpha``: the cloud's colour alpha per point (any shape, flattened
    as the cloud), or None."""
    given = region.points.shape[0]
    chosen, n_alpha = None, 0  # the points kept so far (None: all)
    if alpha is not None and given:
        chosen = np.flatnonzero(alpha.reshape(-1)[region.index] == FULL_ALPHA)
        if chosen.size == given:
            # a raw stereo cloud always holds low-confidence points: with none it was filtered before
            # (the dataset's tooling kept full alpha only), and the voxel test would only thin its far rows
            return region, FilterCounts(given, 0, 0, 0, came_filtered=True)
        n_alpha = given - chosen.size
    # range and voxels in the sensor's frame, as the dataset's tooling ran on the camera's cloud
    sensor = sensor_columns(region, mount, axes, chosen)
    n_range = 0
    if cloud_filter.max_range > 0 and sensor[0].size:
        near = sensor[0] * sensor[0] + sensor[1] * sensor[1] + sensor[2] * sensor[2] <= cloud_filter.max_range ** 2
        n_range = sensor[0].size - int(np.count_nonzero(near))
        if n_range:
            chosen = np.flatnonzero(near) if chosen is None else chosen[near]
            sensor = [column[near] for column in sensor]
    n_isolated = 0
    if cloud_filter.min_points > 1 and sensor[0].size:
        alone = isolated(sensor, cloud_filter.voxel, cloud_filter.min_points)
        n_isolated = int(np.count_nonzero(alone))
        if n_isolated:
            chosen = np.flatnonzero(~alone) if chosen is None else chosen[~alone]
    kept = region if chosen is None else region.subset(chosen, with_index=False)  # alpha is read
    return kept, FilterCounts(given, n_alpha, n_range, n_isolated)


def sensor_columns(region: RegionPoints, mount: RigidTransform, axes: tuple[int, int],
                   chosen: np.ndarray | None) -> list[np.ndarray]:
    """x, y, z in the sensor's frame of the region's points (``chosen`` of them, None: all),
    from its contiguous float64 columns (the (M, 3) rows would be strided)."""
    target = [np.empty(0)] * 3
    target[axes[0]], target[axes[1]], target[2] = region.lateral, region.forward, region.height
    offsets = [(column if chosen is None else column[chosen]) - shift
               for column, shift in zip(target, mount.translation)]
    rotation = mount.rotation  # sensor = rotation^T (target - translation)
    return [offsets[0] * rotation[0, k] + offsets[1] * rotation[1, k] + offsets[2] * rotation[2, k]
            for k in range(3)]


def isolated(columns: list[np.ndarray], voxel: float, min_points: int) -> np.ndarray:
    """Per point (its three coordinates in ``columns``): whether its voxel (cubes of ``voxel`` m)
    holds fewer than ``min_points`` of the points."""
    flat = np.zeros(columns[0].shape, dtype=np.int64)
    total = 1
    for column in columns:
        cell = np.floor(column * (1.0 / voxel)).astype(np.int64)
        low, high = cell.min(), cell.max()
        cell -= low
        flat *= high - low + 1
        flat += cell
        total *= int(high - low + 1)
    if total <= max(_DENSE_VOXELS, 8 * flat.size):
        counts = np.bincount(flat, minlength=total)
        return counts[flat] < min_points
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    return counts[inverse.reshape(-1)] < min_points
