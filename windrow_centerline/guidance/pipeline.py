"""One cloud through the whole core: the followed line's prior, the detector with a LiDAR's ground
lent to stereo clouds, the follower's update. The node's callback, the offline guidance
evaluation and the benchmark all run a cloud through this, and nothing else."""

from __future__ import annotations

from dataclasses import dataclass, replace
import time
from typing import MutableMapping, Sequence

import numpy as np

from windrow_centerline.detection.detector import Detection
from windrow_centerline.detection.lending import GroundLender
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.follower import Follower, FollowResult
from windrow_centerline.guidance.steering import Steering, SteeringCommand
from windrow_centerline.guidance.tracked_line import GridRows
from windrow_centerline.settings import DetectorSettings, GuidanceSettings


@dataclass(frozen=True)
class CloudResult:
    detection: Detection  # the cloud's centerline and ridge points
    follow: FollowResult  # the fused line, the windrow state and the guidance after it

    @property
    def steering(self) -> SteeringCommand | None:
        return self.follow.steering


class CloudPipeline:
    """The per-cloud pipeline for a set of sensors; feed it clouds in arrival order."""

    def __init__(self, sensors: Sequence[str], detector_settings: DetectorSettings,
                 guidance_settings: GuidanceSettings) -> None:
        self.detector_settings = detector_settings  # the one owner: every cloud is detected with these
        self.follower = Follower(sensors, GridRows.of(detector_settings), guidance_settings)
        self.lender = GroundLender()  # the latest LiDAR ground, for the stereo clouds
        self.steering = Steering(guidance_settings, GridRows.of(detector_settings))

    def configure(self, detector_settings: DetectorSettings, guidance_settings: GuidanceSettings) -> None:
        """New settings from the next cloud on (see Follower.configure)."""
        self.detector_settings = detector_settings
        self.follower.configure(GridRows.of(detector_settings), guidance_settings)
        self.steering.configure(guidance_settings, GridRows.of(detector_settings))

    def restart(self, reason: str) -> None:
        """Everything of another time forgotten (the node's clock jumped back): the follower's
        track, lines and odometry (received on the old clock), the steering's trail and limits."""
        self.follower.restart(reason)
        self.follower.track.odometry = None
        self.steering.reset()

    def process(self, sensor: str, points: np.ndarray, mount: RigidTransform, stamp: float, received: float,
                timings: MutableMapping[str, float] | None = None, with_ridge: bool = True,
                alpha: np.ndarray | None = None) -> CloudResult:
        """The cloud of ``sensor`` stamped ``stamp`` (received at ``received``, any monotonic
        clock): ``points`` (..., 3) in its frame, ``mount`` target <- sensor, ``alpha`` its colour
        alpha per point if it has one (for the sensor's cloud filter). ``timings`` gets the
        milliseconds of each detector stage and of 'guidance'."""
        detection = self.detect(sensor, points, mount, stamp, received, timings, with_ridge, alpha)
        return CloudResult(detection, self.follow(sensor, detection, stamp, received, timings))

    def detect(self, sensor: str, points: np.ndarray, mount: RigidTransform, stamp: float, received: float,
               timings: MutableMapping[str, float] | None = None, with_ridge: bool = True,
               alpha: np.ndarray | None = None) -> Detection:
        """process's first step: the cloud's own line (a node publishes it before the second)."""
        # the followed line tells the detector which ridge is ours when there are several
        prior = self.follower.prior(stamp, received, sensor)
        return self.lender.detect(points, mount, self.detector_settings, sensor, stamp,
                                  timings=timings, with_ridge=with_ridge, prior=prior, alpha=alpha)

    def follow(self, sensor: str, detection: Detection, stamp: float, received: float,
               timings: MutableMapping[str, float] | None = None) -> FollowResult:
        """process's second step: the follower's update with the cloud's line, and the steering
        law's curvature after it (``FollowResult.steering``; the caller decides whether it is sent)."""
        started = time.perf_counter()
        follow = self.follower.on_line(sensor, detection.centerline, stamp, received)
        speed, yaw_rate = self.follower.track.motion(received)
        command = self.steering.on_frame(follow, self.follower.track.tracker, stamp, speed, yaw_rate,
                                         self.follower.track.odometry_fresh(received))
        follow = replace(follow, steering=command)
        if timings is not None:
            timings['guidance'] = (time.perf_counter() - started) * 1e3
        return follow
