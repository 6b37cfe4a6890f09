"""Synthetic windrow surfaces with a known centreline, packed as sensor clouds.

Not a sensor simulator: points are sampled on the scene surface (on a lattice,
or at random), moved into a sensor frame with the rig extrinsics and packed in
the Ouster or ZED driver layout. The detector's answer follows from geometry,
which is what tests and benchmarks need.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import (
    OUSTER_FIELDS,
    OUSTER_POINT_STEP,
    ZED_FIELDS,
    ZED_POINT_STEP,
    CloudLayout,
    encode_points,
)


@dataclass(frozen=True)
class RidgeScene:
    """Flat ground (z = 0 at the vehicle) with one windrow of parabolic cross-section.

    Coordinates are (lateral, forward, up) of the vehicle; the windrow centre is at
    lateral = offset + forward * tan(heading) + curvature * forward**2 / 2.
    """

    offset: float = 0.0
    heading: float = 0.0  # rad, windrow direction relative to forward
    curvature: float = 0.0  # 1/m
    width: float = 1.4
    height: float = 0.4
    ground_noise: float = 0.0  # std of ground and windrow surface height [m]
    lateral_span: tuple[float, float] = (-4.0, 4.0)
    forward_span: tuple[float, float] = (2.0, 14.0)
    ridge_start: float = -np.inf  # windrow only where forward is in [ridge_start, ridge_end]
    ridge_end: float = np.inf
    cross_slope: float = 0.0  # ground height gained per metre to the right (+lateral)

    def centre(self, forward: np.ndarray) -> np.ndarray:
        forward = np.asarray(forward, dtype=np.float64)
        return self.offset + forward * np.tan(self.heading) + 0.5 * self.curvature * forward**2

    def surface(self, lateral: np.ndarray, forward: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        half = self.width / 2.0
        across = (lateral - self.centre(forward)) * np.cos(self.heading)
        ridge = self.height * np.clip(1.0 - (across / half) ** 2, 0.0, None)
        ridge = np.where((forward >= self.ridge_start) & (forward <= self.ridge_end), ridge, 0.0)
        if rng is not None and self.ground_noise > 0:
            ridge = ridge + rng.normal(0.0, self.ground_noise, np.shape(lateral))
        return ridge + self.cross_slope * lateral

    def lattice(self, lateral_step: float, forward_step: float, rng: np.random.Generator | None = None) -> np.ndarray:
        """(N, 3) (lateral, forward, up) points on a lattice offset by half a step from 0, so that
        no point lies on a cell boundary and a centre on a cell centre or boundary is symmetric."""
        lateral = np.arange(np.ceil(self.lateral_span[0] / lateral_step),
                            np.floor(self.lateral_span[1] / lateral_step) + 1) * lateral_step
        lateral = lateral + lateral_step / 2.0  # symmetric about every cell boundary
        forward = np.arange(np.ceil(self.forward_span[0] / forward_step),
                            np.floor(self.forward_span[1] / forward_step)) * forward_step
        forward = forward + forward_step / 2.0  # no point on a row boundary
        lat, fwd = np.meshgrid(lateral, forward)
        return np.column_stack([lat.ravel(), fwd.ravel(), self.surface(lat, fwd, rng).ravel()])

    def scatter(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) vehicle-frame points uniformly at random over the spans."""
        lateral = rng.uniform(*self.lateral_span, n)
        forward = rng.uniform(*self.forward_span, n)
        return np.column_stack([lateral, forward, self.surface(lateral, forward, rng)])


def to_vehicle_axes(points: np.ndarray, forward_axis: str = 'y') -> np.ndarray:
    """(lateral, forward, up) -> target-frame (x, y, z): forward y (x lateral) or forward x (y left)."""
    if forward_axis == ForwardAxis.Y:
        return points.copy()
    return np.column_stack([points[:, 1], points[:, 0], points[:, 2]])


def into_sensor(points_vehicle: np.ndarray, sensor_to_vehicle: RigidTransform) -> np.ndarray:
    """Vehicle-frame points into the sensor frame, float32."""
    return sensor_to_vehicle.inverse().apply(points_vehicle).astype(np.float32)


def ouster_cloud(points_sensor: np.ndarray, rows: int = 128, columns: int = 1024) -> tuple[CloudLayout, bytes]:
    """An organized rows x columns cloud in the Ouster driver's 48-byte layout; points beyond
    the given ones are no-returns (all zero), as the driver sends them."""
    total = rows * columns
    count = min(points_sensor.shape[0], total)
    xyz = np.zeros((total, 3), dtype=np.float32)
    xyz[:count] = points_sensor[:count]
    distance = np.linalg.norm(xyz, axis=1)
    values = {
        'x': xyz[:, 0].reshape(rows, columns),
        'y': xyz[:, 1].reshape(rows, columns),
        'z': xyz[:, 2].reshape(rows, columns),
        'intensity': np.full((rows, columns), 100.0, np.float32),
        'ring': np.repeat(np.arange(rows, dtype=np.uint16), columns).reshape(rows, columns),
        'range': (distance * 1000).astype(np.uint32).reshape(rows, columns),
    }
    layout = CloudLayout.packed(OUSTER_FIELDS, OUSTER_POINT_STEP, rows, columns)
    return layout, encode_points(OUSTER_FIELDS, OUSTER_POINT_STEP, values)


def zed_cloud(points_sensor: np.ndarray, colour: np.ndarray | None = None,
              alpha: np.ndarray | None = None) -> tuple[CloudLayout, bytes]:
    """An unorganized cloud in the ZED wrapper's x y z rgb layout (16 bytes a point).

    ``colour``: 0xRRGGBB per point (default straw yellow); packed with ``alpha`` (default 255,
    full) in the top byte as the wrapper does, so the float32 'rgb' is a NaN bit pattern, as in
    real data.
    """
    count = points_sensor.shape[0]
    rgb24 = np.full(count, 0xD8B040, dtype=np.uint32) if colour is None else colour.astype(np.uint32)
    top = np.uint32(0xFF000000) if alpha is None else alpha.astype(np.uint32) << np.uint32(24)
    rgb = ((rgb24 & 0xFFFFFF) | top).view(np.float32)
    values = {'x': points_sensor[:, 0], 'y': points_sensor[:, 1], 'z': points_sensor[:, 2], 'rgb': rgb}
    layout = CloudLayout.packed(ZED_FIELDS, ZED_POINT_STEP, 1, count)
    return layout, encode_points(ZED_FIELDS, ZED_POINT_STEP, values)

