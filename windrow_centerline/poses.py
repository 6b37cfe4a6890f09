"""The vehicle's pose over a drive: base_link's position and yaw in a local frame, interpolated to
any stamp. East-north-up from a geodetic datum when the pose came from GNSS; else the frame the
poses were given in (an odometry frame: its x and y taken as east and north)."""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from windrow_centerline.choices import ForwardAxis


@dataclass(frozen=True)
class Datum:
    """The geodetic origin of a local east-north-up frame (WGS84)."""

    latitude: float  # [deg]
    longitude: float  # [deg]
    altitude: float  # [m] above the ellipsoid


@dataclass(frozen=True)
class PoseTrack:
    """base_link's pose at increasing stamps: ``position`` (N, 3) east, north, up [m]; ``yaw`` (N,)
    the angle of base_link's x axis from east, counter-clockwise [rad], unwrapped."""

    times: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    frame: str  # 'enu' from ``datum``, else the poses' frame_id
    source: str  # where the poses came from ('/novatel/oem7/odom (nav_msgs/msg/Odometry)')
    datum: Datum | None = None
    skipped: dict[str, int] = field(default_factory=dict)  # poses left out, by why

    def __post_init__(self) -> None:
        if self.times.size and np.any(np.diff(self.times) <= 0):
            msg = 'PoseTrack times must increase'
            raise ValueError(msg)

    def at(self, stamps: np.ndarray, max_gap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions (M, 3), yaws (M,), known (M,) bool) at ``stamps``, linear between the two
        poses around each; not known outside the track or where those two are over ``max_gap`` apart
        (unless it is one of them)."""
        stamps = np.asarray(stamps, dtype=np.float64)
        position = np.full((stamps.size, 3), np.nan)
        yaw = np.full(stamps.size, np.nan)
        if self.times.size < 2:
            return position, yaw, np.zeros(stamps.size, dtype=bool)
        after = np.clip(np.searchsorted(self.times, stamps, side='right'), 1, self.times.size - 1)
        before = after - 1
        t0, t1 = self.times[before], self.times[after]
        on_a_pose = (stamps == t0) | (stamps == t1)
        known = (stamps >= self.times[0]) & (stamps <= self.times[-1]) & ((t1 - t0 <= max_gap) | on_a_pose)
        weight = ((stamps - t0) / (t1 - t0))[known]
        b, a = before[known], after[known]
        position[known] = self.position[b] + weight[:, None] * (self.position[a] - self.position[b])
        yaw[known] = self.yaw[b] + weight * (self.yaw[a] - self.yaw[b])
        return position, yaw, known


def frame_yaw_of_heading(heading: np.ndarray, forward_axis: str) -> np.ndarray:
    """base_link's yaw (its x axis from east) for a vehicle heading (its direction of travel from
    east): the same with x forward, a quarter turn less with y forward (x then points right)."""
    return np.asarray(heading, dtype=np.float64) - (math.pi / 2 if forward_axis == ForwardAxis.Y else 0.0)


def quaternion_yaw(x: np.ndarray, y: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The yaw of orientations given as quaternions (rotation about z of the x axis)."""
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def to_world(points: np.ndarray, position: np.ndarray, yaw: float) -> np.ndarray:
    """(K, 3) base_link points into the track's frame at a pose (yaw only: roll and pitch are the
    ground's, which the points' heights already follow)."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.empty((points.shape[0], 3))
    out[:, 0] = position[0] + c * points[:, 0] - s * points[:, 1]
    out[:, 1] = position[1] + s * points[:, 0] + c * points[:, 1]
    out[:, 2] = position[2] + points[:, 2]
    return out
