"""Sensor models: Ouster OS0-128 and ZED2i by ray casting the field from their poses; and a
sampler of the true surface, to tell the detector's own error from the sensors'."""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import CloudLayout
from windrow_centerline.sim.field import Field, HeightRaster
from windrow_centerline.sim.synthetic import ouster_cloud, zed_cloud


def _stubble_lift(surface: Field, world: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Ground returns come from somewhere up the cut stalks: up to ``stubble`` above the soil."""
    bare = surface.hay(world[:, 0], world[:, 1]) < 0.01
    return np.where(bare, rng.uniform(0.0, surface.stubble, world.shape[0]), 0.0)


@dataclass(frozen=True)
class OusterModel:
    """OS0-128: ``rows`` beams evenly over a 90 degree vertical field, ``columns`` azimuths.

    Row 0 is the top beam (+45 degrees). Column j looks at azimuth pi - 2 pi j / columns in
    os_sensor (column 0 backwards, turning clockwise seen from above, as the sensor spins).
    """

    rows: int = 128
    columns: int = 1024
    vertical_fov_deg: float = 90.0
    rate_hz: float = 18.3
    max_range: float = 50.0
    min_range: float = 0.3
    range_noise: float = 0.01  # 1 sigma [m]
    dropout: float = 0.01  # fraction of valid returns lost anyway

    def elevations(self) -> np.ndarray:
        half = math.radians(self.vertical_fov_deg) / 2
        return np.linspace(half, -half, self.rows)

    def azimuths(self) -> np.ndarray:
        return np.pi - 2 * np.pi * np.arange(self.columns) / self.columns

    def directions(self) -> np.ndarray:
        """(rows, columns, 3) unit vectors in os_sensor."""
        elevation = self.elevations()[:, None]
        azimuth = self.azimuths()[None, :]
        return np.stack(np.broadcast_arrays(np.cos(elevation) * np.cos(azimuth),
                                            np.cos(elevation) * np.sin(azimuth),
                                            np.sin(elevation)), axis=-1)

    def capture(self, surface: Field, raster: HeightRaster, sensor_to_world: RigidTransform,
                rng: np.random.Generator) -> tuple[CloudLayout, bytes]:
        """One organized frame in the driver's layout; no-returns are all-zero points."""
        local = self.directions().reshape(-1, 3)
        world = local @ sensor_to_world.rotation.T
        distance = raster.cast(sensor_to_world.translation, world, self.max_range)
        distance = distance + rng.normal(0.0, self.range_noise, distance.shape)
        valid = np.isfinite(distance) & (distance >= self.min_range) & (distance <= self.max_range)
        valid &= rng.random(distance.shape) >= self.dropout
        points = np.zeros_like(local)
        points[valid] = local[valid] * distance[valid, None]
        hits = sensor_to_world.apply(points[valid])
        lift = _stubble_lift(surface, hits, rng)
        points[valid] += lift[:, None] * sensor_to_world.rotation[2]  # world up, in sensor axes
        return ouster_cloud(points.astype(np.float32), self.rows, self.columns)


@dataclass(frozen=True)
class ZedModel:
    """ZED2i left camera as a pinhole (zed_left_camera_frame: x forward, y left, z up) with
    stereo depth noise sigma_z = z^2 * disparity_noise / (focal * baseline).

    The disparity error has a smooth part (stereo matching errs in patches) and a white part.
    ``columns`` x ``rows`` rays stand for the wrapper's downsampled cloud; returns beyond
    ``max_depth`` are clipped and isolated points removed, as the dataset's filter did.

    ``raw``: the cloud as the wrapper sends it, before that filter, with a worn lens's artifacts
    after the surface's points: in smudged patches of the image a second point per pixel pulled
    towards the lens (hanging between the surface and the camera, mostly with low alpha),
    isolated speckle at random depths, and low alpha on some good points; depth up to
    ``raw_max_depth``.
    """

    columns: int = 440
    rows: int = 248
    horizontal_fov_deg: float = 110.0
    vertical_fov_deg: float = 70.0
    focal_px: float = 448.0  # at the native 1280 px width
    native_width: int = 1280
    baseline: float = 0.12
    disparity_noise_px: float = 0.08
    smooth_fraction: float = 0.8  # of the disparity error that is spatially smooth
    rate_hz: float = 23.5
    max_depth: float = 10.0
    min_depth: float = 0.3
    voxel: float = 0.15  # isolated-point filter: voxels with fewer than 2 points are dropped
    raw: bool = False
    raw_max_depth: float = 20.0  # the ZED2i's depth range
    smudges: int = 6  # smudged patches on the lens, each a disc of the image
    smudge_radius: tuple[float, float] = (0.04, 0.12)  # of the image width
    smear_depth: tuple[float, float] = (0.3, 0.9)  # a smudged pixel's depth, of the surface's
    smear_full_alpha: float = 0.1  # share of smeared points the wrapper still gives full alpha
    speckle: float = 0.03  # share of pixels that also return a random depth
    speckle_full_alpha: float = 0.5
    low_alpha: float = 0.1  # share of good points with low alpha anyway (texture-poor patches)

    def directions(self) -> np.ndarray:
        """(rows, columns, 3) rays (x = 1) in zed_left_camera_frame."""
        half_h = math.tan(math.radians(self.horizontal_fov_deg) / 2)
        half_v = math.tan(math.radians(self.vertical_fov_deg) / 2)
        left = np.linspace(half_h, -half_h, self.columns)[None, :]
        up = np.linspace(half_v, -half_v, self.rows)[:, None]
        return np.stack(np.broadcast_arrays(np.ones_like(left * up), left, up), axis=-1)

    def depth_sigma(self, depth: np.ndarray) -> np.ndarray:
        """1-sigma depth error [m] at ``depth``: grows with its square."""
        return depth**2 * self.disparity_noise_px / (self.focal_px * self.baseline)

    def capture(self, surface: Field, raster: HeightRaster, sensor_to_world: RigidTransform,
                rng: np.random.Generator) -> tuple[CloudLayout, bytes]:
        rays = self.directions()
        norms = np.linalg.norm(rays, axis=-1)
        unit = (rays / norms[..., None]).reshape(-1, 3)
        world = unit @ sensor_to_world.rotation.T
        reach = self.raw_max_depth if self.raw else self.max_depth
        distance = raster.cast(sensor_to_world.translation, world, reach * norms.max())
        depth = distance / norms.reshape(-1)  # along the optical axis (x)
        # disparity error: smooth over the image plus white
        v, u = np.meshgrid(np.linspace(0, 1, self.rows), np.linspace(0, 1, self.columns), indexing='ij')
        smooth = np.zeros_like(u)
        for _ in range(4):
            k = rng.uniform(2, 8, 2) * 2 * np.pi
            smooth += np.cos(k[0] * u + k[1] * v + rng.uniform(0, 2 * np.pi)) / math.sqrt(2)
        error = (self.smooth_fraction * smooth / 2 + (1 - self.smooth_fraction) * rng.normal(size=u.shape))
        depth = depth + self.depth_sigma(depth) * error.reshape(-1)
        returned = np.isfinite(depth) & (depth >= self.min_depth)
        valid = returned & (depth <= self.max_depth)
        points = self._on_surface(rays.reshape(-1, 3)[valid] * depth[valid, None], surface, sensor_to_world, rng)
        if not self.raw:
            keep = self._not_isolated(points)
            return zed_cloud(points[keep].astype(np.float32), self._colour(points[keep], surface, sensor_to_world))
        # the raw cloud's own draws come from a stream split off this one, which they leave as
        # the filtered cloud leaves it: raw and filtered clouds of a drive share their noise
        extra = np.random.Generator(rng.bit_generator.jumped())  # type: ignore[attr-defined]  # PCG64's, untyped
        far = returned & (depth > self.max_depth) & (depth <= self.raw_max_depth)
        points = np.concatenate([points, self._on_surface(rays.reshape(-1, 3)[far] * depth[far, None], surface,
                                                          sensor_to_world, extra)])
        seen = np.concatenate([valid.nonzero()[0], far.nonzero()[0]])
        points, source, alpha = self._worn(points, u.reshape(-1)[seen], v.reshape(-1)[seen], extra)
        colour = self._colour(points[:seen.size], surface, sensor_to_world)  # of each surface point
        return zed_cloud(points.astype(np.float32), colour[source], alpha)

    @staticmethod
    def _on_surface(points: np.ndarray, surface: Field, sensor_to_world: RigidTransform,
                    rng: np.random.Generator) -> np.ndarray:
        """``points`` (sensor frame) lifted as the stubble lifts ground returns."""
        hits = sensor_to_world.apply(points)
        return points + _stubble_lift(surface, hits, rng)[:, None] * sensor_to_world.rotation[2]

    @staticmethod
    def _colour(points: np.ndarray, surface: Field, sensor_to_world: RigidTransform) -> np.ndarray:
        """0xRRGGBB of each point: straw on brown stubble."""
        hits = sensor_to_world.apply(points)
        return np.where(surface.hay(hits[:, 0], hits[:, 1]) > 0.02, 0xD8B040, 0x6B5B3A)

    def _worn(self, points: np.ndarray, u: np.ndarray, v: np.ndarray, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``points`` (pixel positions ``u``, ``v`` in [0, 1]) with the raw cloud's artifacts after
        them, the point of ``points`` each comes from (for its colour), and the alpha of all (255 full)."""
        count = points.shape[0]
        # a pixel under a smudge sees its surface point and, blurred, one pulled towards the lens
        aspect = self.rows / self.columns
        smudged = np.zeros(count, dtype=bool)
        for centre_u, centre_v, radius in zip(rng.random(self.smudges), rng.random(self.smudges),
                                              rng.uniform(*self.smudge_radius, self.smudges)):
            smudged |= (u - centre_u) ** 2 + ((v - centre_v) * aspect) ** 2 <= radius**2
        smudged_at = smudged.nonzero()[0]
        smeared = points[smudged_at] * rng.uniform(*self.smear_depth, (smudged_at.size, 1))
        speckle = np.flatnonzero(rng.random(count) < self.speckle)
        speckled = points[speckle] * (rng.uniform(self.min_depth, self.raw_max_depth, speckle.size)
                                      / points[speckle, 0])[:, None]
        full = np.concatenate([rng.random(count) >= self.low_alpha, rng.random(len(smeared)) < self.smear_full_alpha,
                               rng.random(len(speckled)) < self.speckle_full_alpha])
        alpha = np.where(full, 255, rng.integers(0, 255, full.size)).astype(np.uint8)
        return (np.concatenate([points, smeared, speckled]), np.concatenate([np.arange(count), smudged_at, speckle]),
                alpha)

    def _not_isolated(self, points: np.ndarray) -> np.ndarray:
        if points.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        cells = np.floor(points / self.voxel).astype(np.int64)
        cells -= cells.min(axis=0)
        span = cells.max(axis=0) + 1
        # one integer per voxel: a 1-D unique is several times faster than one over rows
        keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        return counts[inverse.reshape(-1)] >= 2


@dataclass(frozen=True)
class SurfaceSampler:
    """Not a sensor: the true surface (soil and hay, no stubble) sampled on a jittered grid over
    the ground about the detector's region, with no occlusion, noise or range limit.

    What the detector gives on it is the method's own error (rows, ground model, fit); what a
    sensor adds on top is the sensor's share. The region covers the default grid (x +-2 m, y 4-10
    m) and a metre beyond it.
    """

    spacing: float = 0.03  # [m]; 0.02 or 0.05 change the RMSEs by <= 0.02 cm, maxima by 0.1 cm
    lateral: tuple[float, float] = (-3.0, 3.0)  # base_link x [m]
    forward: tuple[float, float] = (3.0, 11.0)  # base_link y [m]

    def sample(self, surface: Field, vehicle_to_world: RigidTransform, rng: np.random.Generator) -> np.ndarray:
        """(N, 3) points in base_link: for each grid position the surface's height there."""
        lateral, forward = np.meshgrid(np.arange(*self.lateral, self.spacing), np.arange(*self.forward, self.spacing))
        ground = np.column_stack([lateral.ravel(), forward.ravel(), np.zeros(lateral.size)])
        # jitter: a regular grid would beat with the cells and rows
        ground[:, :2] += rng.uniform(-self.spacing / 2, self.spacing / 2, (ground.shape[0], 2))
        world = vehicle_to_world.apply(ground)
        world[:, 2] = surface.height(world[:, 0], world[:, 1])
        return vehicle_to_world.inverse().apply(world)
