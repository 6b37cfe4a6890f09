"""Ground truth per frame: the followed windrow's centre, crest height and edges in the vehicle frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.sim.field import Field, Windrow

# Where a windrow has less than this share of its height (gap, end), there is no truth.
PRESENT = 0.5


@dataclass(frozen=True)
class Truth:
    """Samples along the windrow, near to far, in base_link (x lateral, y forward, z up)."""

    centre: np.ndarray  # (K, 3): centre at the crest
    left: np.ndarray  # (K, 3): left edge on the ground
    right: np.ndarray  # (K, 3)

    def lateral_at(self, forward: np.ndarray) -> np.ndarray:
        """Centre lateral position at the forward distances; NaN where there is no windrow."""
        return lateral_at(self.centre, forward)


def lateral_at(centre: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Interpolate a sampled centreline (K, 3), sorted by forward (y), at ``forward``; NaN past
    its ends and across holes in the samples (a gap in the windrow)."""
    forward = np.asarray(forward, dtype=np.float64)
    if centre.shape[0] < 2:
        return np.full(forward.shape, np.nan)
    y, x = centre[:, 1], centre[:, 0]
    out = np.interp(forward, y, x)
    index = np.searchsorted(y, forward)
    spacing = np.median(np.diff(y))
    hole = np.ones(forward.shape, dtype=bool)
    inner = (index > 0) & (index < y.size)
    hole[inner] = (y[index[inner]] - y[index[inner] - 1]) > 2.5 * spacing
    return np.where(hole, np.nan, out)


def truth_in_vehicle(windrow: Windrow, surface: Field, vehicle_to_world: RigidTransform,
                     behind: float = 2.0, ahead: float = 25.0, step: float = 0.1) -> Truth:
    """Sample the windrow over world Y around the vehicle and express it in the vehicle frame
    (``behind`` and ``ahead`` along world Y the way the vehicle faces: turned round, the other way)."""
    y0 = vehicle_to_world.translation[1]
    facing_back = vehicle_to_world.rotation[1, 1] < 0  # base_link y (forward) points down world Y
    y = np.arange(y0 - ahead, y0 + behind, step) if facing_back else np.arange(y0 - behind, y0 + ahead, step)
    width, height = windrow.section(y)
    keep = windrow.presence(y) >= PRESENT
    y, width, height = y[keep], width[keep], height[keep]
    x = windrow.centre(y)
    half = width / 2 * np.sqrt(1 + windrow.course_direction(y) ** 2)
    ground = surface.ground(x, y)
    to_vehicle = vehicle_to_world.inverse()
    centre = to_vehicle.apply(np.column_stack([x, y, ground + height]))
    left = to_vehicle.apply(np.column_stack([x - half, y, surface.ground(x - half, y)]))
    right = to_vehicle.apply(np.column_stack([x + half, y, surface.ground(x + half, y)]))
    order = np.argsort(centre[:, 1])
    return Truth(centre[order], left[order], right[order])
