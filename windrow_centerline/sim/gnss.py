"""The simulated drives' GNSS/INS: an RTK receiver with an inertial heading, as the dataset's
Novatel OEM7 records it (nav_msgs/Odometry, sensor_msgs/NavSatFix and sensor_msgs/Imu at 20 Hz).

The simulator's world is the east-north-up frame of a fixed datum. The errors are what RTK with an
INS gives: position 1 cm each axis and heading 0.1 deg (1 sigma), each wandering slowly (a first-order
Gauss-Markov process, 10 s correlation time), since a receiver's error does not jump sample to
sample.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.poses import Datum, PoseTrack

# The fields of the dataset's drives near Leipzig, on the ellipsoid: the simulated world's origin.
DATUM = Datum(51.3397, 12.3731, 150.0)


@dataclass(frozen=True)
class GnssModel:
    rate_hz: float = 20.0
    position_sigma: float = 0.01  # [m] horizontal, each axis (1.4 cm horizontal RMS: RTK)
    height_sigma: float = 0.02  # [m]
    heading_sigma: float = math.radians(0.1)  # [rad]
    correlation_s: float = 10.0  # [s] of the errors' first-order Gauss-Markov process


GNSS_MODEL = GnssModel()


def _gauss_markov(rng: np.random.Generator, count: int, step: float, sigma: float, correlation: float) -> np.ndarray:
    """``count`` samples ``step`` s apart of a stationary first-order Gauss-Markov process."""
    keep = math.exp(-step / correlation)
    drive = sigma * math.sqrt(1.0 - keep * keep)
    out = np.empty(count)
    value = rng.normal(0.0, sigma)
    for index in range(count):  # a few thousand samples a drive: not a hot path
        out[index] = value
        value = keep * value + rng.normal(0.0, drive)
    return out


def true_track(vehicle_to_world: Callable[[float], RigidTransform], times: np.ndarray) -> PoseTrack:
    """base_link's true pose at ``times`` (simulated seconds from the drive's start)."""
    poses = [vehicle_to_world(float(t)) for t in times]
    position = np.array([pose.translation for pose in poses])
    yaw = np.unwrap(np.array([math.atan2(pose.rotation[1, 0], pose.rotation[0, 0]) for pose in poses]))
    return PoseTrack(np.asarray(times, dtype=np.float64), position, yaw, 'enu', 'the simulator', DATUM)


def measured_track(truth: PoseTrack, model: GnssModel, rng: np.random.Generator) -> PoseTrack:
    """What the receiver gives of ``truth`` (sampled at its rate): the true pose plus its errors."""
    count, step = truth.times.size, 1.0 / model.rate_hz
    error = np.column_stack([_gauss_markov(rng, count, step, sigma, model.correlation_s)
                             for sigma in (model.position_sigma, model.position_sigma, model.height_sigma)])
    heading = _gauss_markov(rng, count, step, model.heading_sigma, model.correlation_s)
    return PoseTrack(truth.times, truth.position + error, truth.yaw + heading, 'enu', 'the simulated GNSS/INS', DATUM)


def sample_times(seconds: float, model: GnssModel) -> np.ndarray:
    """The receiver's sample times over a drive of ``seconds`` (from 0, both ends included)."""
    return np.arange(0.0, seconds + 1e-9, 1.0 / model.rate_hz)
