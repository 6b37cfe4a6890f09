"""A stereo camera's mount corrected against a LiDAR's from the field both see: the ground (height,
pitch, roll) and the windrow's centerline (yaw, lateral), one estimate per frame pair, the median
over many.

The correction is a small rigid motion of the camera's points in the target frame, about the
camera's own position: rotated by (roll, pitch, yaw) about the target frame's forward, lateral and
up axes, then moved by (lateral, height). Along the windrow nothing tells the sensors apart, so the
forward shift is not estimated. Each pair is solved by Gauss-Newton on the stereo ground plane's
heights over the reference plane and the stereo line's rows against the reference line.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
import re
from typing import Sequence

import numpy as np

from windrow_centerline.detection.agreement import PAIR_MAX_DIFF, lateral_on_line
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.geometry import RigidTransform, rodrigues
from windrow_centerline.settings import DetectorSettings

# The ground either side of the windrow within this [m] of the vehicle's axis is fitted (both
# sensors see it there), points within WINDROW_HALF_WIDTH of the reference line left out.
GROUND_HALF_WIDTH = 4.0
WINDROW_HALF_WIDTH = 1.2
# A plane from fewer ground points, or whose points scatter more than MAX_GROUND_SIGMA, is not used.
# The limit passes a stereo camera at its specified depth noise: the ZED2i's, about 5 % of the
# range at 10 m and growing with its square, moves a ground point at range r by 0.005 r^2 along the
# ray, and its height by that times (camera height / r): 0.005 r h, 5.6-14 cm from 4 to 10 m for a
# camera 2.8 m up (the Vario rig's). The robust scatter over the grid's 4-10 m is below the far
# edge's 14 cm; 15 cm still refuses what is no ground plane (straw lying across it, a wrong frame).
MIN_GROUND_POINTS = 200
MAX_GROUND_SIGMA = 0.15
# A plane is fitted to at most about this many of the points (evenly spread), and the live check
# transforms at most about MOUNT_CHECK_POINTS of a cloud: its cost stays a few ms on any cloud.
GROUND_FIT_POINTS = 8000
MOUNT_CHECK_POINTS = 20000
# The stereo plane is compared with the reference one at these points (lateral, forward offsets
# from the grid's lateral centre and near edge) [m].
_SAMPLE_LATERAL = np.arange(-3.0, 3.01, 1.0)
# A line fit pair needs this many rows both lines have.
MIN_COMMON_ROWS = 3
COMPONENTS = ('roll', 'pitch', 'yaw', 'lateral', 'height')


@dataclass(frozen=True)
class GroundPlane:
    """height = offset + lateral_slope * lateral + forward_slope * forward (target frame)."""

    offset: float
    lateral_slope: float
    forward_slope: float
    points: int
    sigma: float  # robust scatter of its points about it [m]

    def height_at(self, lateral: np.ndarray, forward: np.ndarray) -> np.ndarray:
        return self.offset + self.lateral_slope * lateral + self.forward_slope * forward


@dataclass(frozen=True)
class NoGround:
    """Why a cloud gave no ground plane, with the figure that decided it."""

    reason: str  # e.g. 'ground scatter 9.1 cm > 15 cm'


@dataclass(frozen=True)
class MountCorrection:
    """Roll, pitch, yaw [rad] about the target frame's forward, lateral and up axes at the
    camera; lateral and height [m] along the target frame's axes."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    lateral: float = 0.0
    height: float = 0.0

    def vector(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in COMPONENTS])

    @classmethod
    def from_vector(cls, values: Sequence[float] | np.ndarray) -> MountCorrection:
        return cls(*(float(v) for v in values))

    def motion(self, pivot: np.ndarray, axes: tuple[int, int]) -> RigidTransform:
        """The rigid motion in the target frame (target <- target) that corrects the camera's
        points; ``pivot``: the camera's position, ``axes``: the lateral and forward axis index."""
        lateral_axis, forward_axis = axes
        rotation_vector = np.zeros(3)
        rotation_vector[forward_axis], rotation_vector[lateral_axis], rotation_vector[2] = (
            self.roll, self.pitch, self.yaw)
        rotation = rodrigues(rotation_vector)
        shift = np.zeros(3)
        shift[lateral_axis], shift[2] = self.lateral, self.height
        return RigidTransform(rotation, pivot - rotation @ pivot + shift)

    def corrected(self, mount: RigidTransform, axes: tuple[int, int]) -> RigidTransform:
        """``mount`` (target <- camera) with the correction applied."""
        return self.motion(mount.translation, axes) @ mount


def ground_plane(points: np.ndarray, settings: DetectorSettings, line: Centerline | None = None
                 ) -> GroundPlane | NoGround:
    """The ground plane under the grid's forward range from target-frame ``points`` (N, 3), the
    windrow left out: points near ``line`` (the reference line), then, iteratively, points
    standing above the plane (the windrow's flanks, straw). NoGround: too few points or too rough."""
    lateral_axis, forward_axis = settings.lateral_axis_index, settings.forward_axis_index
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lateral, forward, height = points[:, lateral_axis], points[:, forward_axis], points[:, 2]
    middle = 0.5 * (settings.lateral_min + settings.lateral_max)
    near = ((forward >= settings.forward_min) & (forward <= settings.forward_max)
            & (np.abs(lateral - middle) <= GROUND_HALF_WIDTH) & np.isfinite(height))
    if line is not None and len(line):
        near &= np.abs(lateral - lateral_on_line(line, forward)) > WINDROW_HALF_WIDTH
    chosen = np.flatnonzero(near)
    if chosen.size < MIN_GROUND_POINTS:
        return NoGround(f'{chosen.size} ground points beside the windrow 4-10 m ahead < {MIN_GROUND_POINTS}')
    chosen = chosen[::max(1, chosen.size // GROUND_FIT_POINTS)]  # a plane needs no more: evenly thinned
    lateral, forward, height = lateral[chosen], forward[chosen], height[chosen]
    design = np.column_stack([np.ones_like(lateral), lateral, forward])
    keep = np.ones(lateral.size, dtype=bool)
    for _ in range(8):
        coef = np.linalg.lstsq(design[keep], height[keep], rcond=None)[0]
        residual = height - design @ coef
        sigma = max(1.4826 * float(np.median(np.abs(residual[keep]))), 1e-3)
        # asymmetric: what stands above is straw or windrow, what lies below is ground noise
        updated = (residual < 2.0 * sigma + 0.01) & (residual > -4.0 * sigma - 0.02)
        if np.array_equal(updated, keep) or np.count_nonzero(updated) < MIN_GROUND_POINTS:
            break
        keep = updated
    points_used = int(np.count_nonzero(keep))
    if points_used < MIN_GROUND_POINTS:
        return NoGround(f'{points_used} ground points on the plane < {MIN_GROUND_POINTS}')
    if sigma > MAX_GROUND_SIGMA:
        return NoGround(f'ground scatter {sigma * 100:.1f} cm > {MAX_GROUND_SIGMA * 100:g} cm')
    return GroundPlane(float(coef[0]), float(coef[1]), float(coef[2]), points_used, sigma)


@dataclass(frozen=True)
class PairEstimate:
    """One frame pair's correction, or why there is none."""

    correction: MountCorrection | None
    sigma: np.ndarray | None = None  # its standard deviation per component, from the fit's residuals
    ground_offset: float = math.nan  # stereo ground minus reference ground before, mean over the area [m]
    lateral_offset: float = math.nan  # stereo line minus reference line before, mean over common rows [m]
    reason: str = ''


def sample_points(plane: GroundPlane, settings: DetectorSettings) -> np.ndarray:
    """Points on ``plane`` over the area both planes are compared on, (M, 3) in the target frame."""
    middle = 0.5 * (settings.lateral_min + settings.lateral_max)
    forward = np.arange(settings.forward_min + 0.5, settings.forward_max, 1.0)
    lateral, forward = np.meshgrid(middle + _SAMPLE_LATERAL, forward)
    out = np.zeros((lateral.size, 3))
    out[:, settings.lateral_axis_index] = lateral.ravel()
    out[:, settings.forward_axis_index] = forward.ravel()
    out[:, 2] = plane.height_at(lateral.ravel(), forward.ravel())
    return out


def pair_correction(reference_plane: GroundPlane | NoGround, stereo_plane: GroundPlane | NoGround,
                    reference_line: Centerline, stereo_line: Centerline, pivot: np.ndarray,
                    settings: DetectorSettings) -> PairEstimate:
    """The correction that puts the stereo camera's ground on the reference's and its line on the
    reference's, from one frame pair (planes and lines in the target frame with the current
    mount; ``pivot``: the camera's position there)."""
    if isinstance(reference_plane, NoGround):
        return PairEstimate(None, reason=f'no ground plane from the reference cloud: {reference_plane.reason}')
    if isinstance(stereo_plane, NoGround):
        return PairEstimate(None, reason=f'no ground plane from the stereo cloud: {stereo_plane.reason}')
    rows = np.intersect1d(reference_line.rows, stereo_line.rows)
    if rows.size < MIN_COMMON_ROWS:
        return PairEstimate(None, reason=f'{rows.size} rows in both lines, {MIN_COMMON_ROWS} needed')
    lateral_axis, forward_axis = settings.lateral_axis_index, settings.forward_axis_index
    axes = (lateral_axis, forward_axis)
    ground = sample_points(stereo_plane, settings)
    in_both = np.isin(stereo_line.rows, rows)
    line = np.zeros((int(np.count_nonzero(in_both)), 3))
    line[:, lateral_axis] = stereo_line.lateral[in_both]
    line[:, forward_axis] = stereo_line.forward[in_both]
    line[:, 2] = stereo_line.height[in_both]  # the ridge's height: the lever of roll and pitch

    def residuals(values: np.ndarray) -> np.ndarray:
        motion = MountCorrection.from_vector(values).motion(pivot, axes)
        moved_ground, moved_line = motion.apply(ground), motion.apply(line)
        heights = moved_ground[:, 2] - reference_plane.height_at(moved_ground[:, lateral_axis],
                                                                 moved_ground[:, forward_axis])
        laterals = moved_line[:, lateral_axis] - lateral_on_line(reference_line, moved_line[:, forward_axis])
        return np.concatenate([heights, laterals])

    values = np.zeros(len(COMPONENTS))
    before = current = residuals(values)
    step = 1e-6
    for _ in range(6):
        jacobian = np.column_stack([(residuals(values + step * unit) - current) / step
                                    for unit in np.eye(len(COMPONENTS))])
        delta = np.linalg.lstsq(jacobian, -current, rcond=None)[0]
        values = values + delta
        current = residuals(values)
        if np.max(np.abs(delta)) < 1e-9:
            break
    final = current
    dof = max(final.size - len(COMPONENTS), 1)
    covariance = float(final @ final) / dof * np.linalg.pinv(jacobian.T @ jacobian)
    return PairEstimate(MountCorrection.from_vector(values), np.sqrt(np.clip(np.diag(covariance), 0.0, None)),
                        float(np.mean(before[:ground.shape[0]])), float(np.mean(before[ground.shape[0]:])))


@dataclass(frozen=True)
class CombinedCorrection:
    """The pairs' corrections combined: the median per component and its standard error."""

    correction: MountCorrection
    uncertainty: np.ndarray  # standard error per component (COMPONENTS order)
    pairs_used: int
    pairs_refused: dict[str, int]  # reason -> pairs


_FIGURE = re.compile(r'-?\d+(?:\.\d+)?')


def refusals(estimates: Sequence[PairEstimate]) -> dict[str, int]:
    """How many pairs were refused for each reason; the reasons that differ only in their first
    figure are one, with the range of that figure ('ground scatter 8.7-9.6 cm > 15 cm')."""
    figures: dict[str, list[tuple[float, str]]] = {}
    for estimate in estimates:
        if estimate.correction is None:
            found = _FIGURE.search(estimate.reason)
            key = estimate.reason if found is None else _FIGURE.sub('{}', estimate.reason, count=1)
            figures.setdefault(key, []).append((float(found.group()) if found else math.nan,
                                                found.group() if found else ''))
    out = {}
    for key, values in figures.items():
        if '{}' not in key:
            out[key] = len(values)
            continue
        low, high = min(values), max(values)
        out[key.replace('{}', low[1] if low[1] == high[1] else f'{low[1]}-{high[1]}', 1)] = len(values)
    return out


def combine(estimates: Sequence[PairEstimate]) -> CombinedCorrection | None:
    """The median over the pairs that gave a correction (robust to pairs where a sensor was poor);
    its standard error from their spread (1.25 x 1.48 MAD / sqrt(n)), at least the pairs' own fit
    error over sqrt(n). None: no pair gave one."""
    used = [e for e in estimates if e.correction is not None]
    refused = refusals(estimates)
    if not used:
        return None
    values = np.array([e.correction.vector() for e in used if e.correction is not None])
    median = np.median(values, axis=0)
    n = len(used)
    own = np.median(np.array([e.sigma for e in used]), axis=0) / math.sqrt(n)
    spread = 1.2533 * 1.4826 * np.median(np.abs(values - median), axis=0) / math.sqrt(n) if n >= 3 else own
    return CombinedCorrection(MountCorrection.from_vector(median), np.maximum(spread, own), n, refused)


@dataclass(frozen=True)
class GroundOffset:
    """A stereo camera's ground against the reference's at the grid's centre: what a camera
    knocked out of place shows first."""

    height: float  # stereo minus reference [m]
    pitch: float  # difference of the slope along the forward axis [rad]; positive: the stereo ground rises more
    roll: float  # difference of the slope along the lateral axis [rad]


def ground_offset(reference: GroundPlane, stereo: GroundPlane, settings: DetectorSettings) -> GroundOffset:
    lateral = np.array([0.5 * (settings.lateral_min + settings.lateral_max)])
    forward = np.array([0.5 * (settings.forward_min + settings.forward_max)])
    return GroundOffset(float((stereo.height_at(lateral, forward) - reference.height_at(lateral, forward))[0]),
                        math.atan(stereo.forward_slope) - math.atan(reference.forward_slope),
                        math.atan(stereo.lateral_slope) - math.atan(reference.lateral_slope))


class MountCheck:
    """Live, each stereo sensor's ground against a LiDAR's from clouds of the same moment (within
    PAIR_MAX_DIFF), at most once every ``period`` seconds of stamps: the median of the last
    ``pairs`` offsets. Costs a ground fit of two clouds a period."""

    def __init__(self, stereo_sensors: Sequence[str], period: float = 1.0, pairs: int = 30) -> None:
        self.stereo_sensors = tuple(stereo_sensors)
        self.period, self.pairs = period, pairs
        self.reference: tuple[str, float, GroundPlane] | None = None  # the LiDAR, its stamp, its ground
        self.offsets: dict[str, deque[GroundOffset]] = {}
        self.without_ground: dict[str, int] = {}
        self.no_ground: dict[str, str] = {}  # per stereo sensor, why its last cloud without a ground had none
        self._compared: dict[str, float] = {}  # per stereo sensor, the reference stamp it was compared with

    def configure(self, stereo_sensors: Sequence[str], period: float, pairs: int) -> None:
        if pairs != self.pairs:
            self.offsets = {sensor: deque(kept, maxlen=pairs) for sensor, kept in self.offsets.items()}
        self.stereo_sensors, self.period, self.pairs = tuple(stereo_sensors), period, pairs

    def on_cloud(self, sensor: str, stamp: float, points: np.ndarray, mount: RigidTransform, line: Centerline,
                 settings: DetectorSettings) -> bool:
        """One cloud (``points`` in its frame, ``mount`` target <- sensor, ``line`` its centerline);
        True when it was used."""
        if self.period <= 0:
            return False
        reference = self.reference
        if sensor not in self.stereo_sensors:
            if reference is not None and (reference[0] != sensor or 0.0 <= stamp - reference[1] < self.period):
                return False  # one LiDAR is the reference; its ground is taken once a period
            plane = cloud_ground(points, mount, line, settings)
            self.reference = (sensor, stamp, plane) if isinstance(plane, GroundPlane) else None
            return True
        if reference is None or abs(stamp - reference[1]) > PAIR_MAX_DIFF or self._compared.get(sensor) == reference[1]:
            return False
        self._compared[sensor] = reference[1]
        plane = cloud_ground(points, mount, line, settings)
        if isinstance(plane, NoGround):
            self.without_ground[sensor] = self.without_ground.get(sensor, 0) + 1
            self.no_ground[sensor] = plane.reason
        else:
            kept = self.offsets.setdefault(sensor, deque(maxlen=self.pairs))
            kept.append(ground_offset(reference[2], plane, settings))
        return True

    def estimate(self, sensor: str) -> tuple[GroundOffset | None, int]:
        """The median offset of ``sensor`` over its kept pairs (None: none yet) and how many."""
        kept = self.offsets.get(sensor, ())
        if not kept:
            return None, 0
        values = np.median(np.array([[o.height, o.pitch, o.roll] for o in kept]), axis=0)
        return GroundOffset(*(float(v) for v in values)), len(kept)


def mount_problems(offset: GroundOffset, warn_height: float, warn_angle: float) -> list[str]:
    """What of a stereo sensor's ground offset passes the limits (height [m], angles [rad]), as
    the mount check warns of it ('height +6.1 cm', 'pitch +2.00 deg'); empty: within them."""
    off = [f'height {offset.height * 100:+.1f} cm'] if abs(offset.height) > warn_height else []
    off += [f'{label} {math.degrees(angle):+.2f} deg' for label, angle in (('pitch', offset.pitch), ('roll', offset.roll))
            if abs(angle) > warn_angle]
    return off


def cloud_ground(points: np.ndarray, mount: RigidTransform, line: Centerline,
                 settings: DetectorSettings) -> GroundPlane | NoGround:
    """The mount check's ground plane of one cloud (``points`` in its frame): of every k-th point,
    at most about MOUNT_CHECK_POINTS, so it costs a few ms on any cloud."""
    flat = points.reshape(-1, 3)
    return ground_plane(mount.apply(flat[::max(1, flat.shape[0] // MOUNT_CHECK_POINTS)]), settings, line)


__all__ = ['COMPONENTS', 'CombinedCorrection', 'GroundOffset', 'GroundPlane', 'MountCheck', 'MountCorrection', 'NoGround',
           'PairEstimate', 'cloud_ground', 'combine', 'ground_offset', 'mount_problems', 'refusals',
           'ground_plane', 'pair_correction', 'sample_points']
