"""The followed line over time: the track of the fused rows, carried between clouds by odometry (or
the assumed speed), and what is read off it (no rclpy). Signs: ``lateral`` is the target's
coordinate on the target frame's lateral axis (Vario base_link x: right; REP-103 y: left);
``heading`` and ``curvature`` are counter-clockwise positive (REP-103 yaw), so a positive
curvature steers left."""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.guidance.tracking import LineTracker
from windrow_centerline.settings import DetectorSettings, GuidanceSettings


@dataclass(frozen=True)
class GridRows:
    """What the follower needs of the detector's grid: where its rows lie along the forward axis."""

    forward_axis: str  # 'x' or 'y' of the target frame
    centres: np.ndarray  # [m] forward position of each row's centre, near to far
    lateral_span: tuple[float, float] = (-2.0, 2.0)  # [m] the grid's lateral extent
    forward_max: float = 10.0  # [m] its far edge

    @classmethod
    def of(cls, settings: DetectorSettings) -> GridRows:
        return cls(settings.forward_axis, settings.row_centres, (settings.lateral_min, settings.lateral_max),
                   settings.forward_max)

    @property
    def lateral_sign(self) -> float:
        """+1 where the lateral axis points right of forward (forward y), -1 where left (forward x)."""
        return 1.0 if self.forward_axis == ForwardAxis.Y else -1.0


@dataclass(frozen=True)
class Guidance:
    """The look-ahead target on the tracked line and the errors a controller steers by."""

    stamp: float
    lateral: float  # [m] on the target frame's lateral axis
    forward: float  # [m], the look-ahead distance
    heading: float  # [rad] of the windrow at the target, relative to forward, CCW positive
    curvature: float  # [1/m] pure pursuit: 2 * left offset / distance^2, CCW positive
    lateral_sigma: float  # [m] standard deviation of ``lateral``


def lookahead(tracker: LineTracker, distance: float, stamp: float) -> Guidance:
    lateral = float(tracker.lateral_at(np.array([distance]))[0])
    sign = tracker.lateral_sign
    left = -sign * lateral  # how far left of the vehicle's forward axis the target lies
    heading = -sign * math.atan(tracker.slope_at(distance))
    curvature = 2.0 * left / (left * left + distance * distance)
    return Guidance(stamp, lateral, distance, heading, curvature, tracker.lateral_sigma_at(distance))


@dataclass(frozen=True)
class OdometryReading:
    """The latest odometry the track is carried by (read from a nav_msgs/Odometry by the node)."""

    speed: float  # [m/s] forward
    yaw_rate: float  # [rad/s] CCW positive
    received: float  # [s] on the clock the lines are received by


class TrackedLine:
    """The track of the followed line, the odometry it is carried by and the newest stamp."""

    def __init__(self, rows: GridRows, settings: GuidanceSettings) -> None:
        self.rows, self.settings = rows, settings
        self.tracker = self._new_tracker()
        self.odometry: OdometryReading | None = None
        self.odometer = 0.0  # [m] travelled along the stamps
        self.stamp: float | None = None  # the newest stamp of any sensor

    def _new_tracker(self) -> LineTracker:
        s = self.settings
        return LineTracker(s.track_offset_noise, s.track_heading_noise, s.track_curvature_noise,
                           self.rows.lateral_sign)

    def configure(self, rows: GridRows, settings: GuidanceSettings) -> bool:
        """New settings; returns whether the track restarted (a changed forward axis)."""
        restart = rows.forward_axis != self.rows.forward_axis
        self.rows, self.settings = rows, settings
        state, covariance, stamp = self.tracker.state, self.tracker.covariance, self.tracker.stamp
        self.tracker = self._new_tracker()
        if not restart:
            self.tracker.state, self.tracker.covariance, self.tracker.stamp = state, covariance, stamp
        return restart

    def restart(self) -> None:
        """The track and the newest stamp forgotten (the stamps of another time)."""
        self.tracker.reset()
        self.stamp = None

    def on_odometry(self, speed: float, yaw_rate: float, received: float) -> None:
        self.odometry = OdometryReading(speed, yaw_rate, received)

    def odometry_fresh(self, now: float) -> bool:
        return self.odometry is not None and now - self.odometry.received <= self.settings.odometry_timeout

    def motion(self, received: float) -> tuple[float, float]:
        """(forward speed, yaw rate) to predict with: fresh odometry, else the assumed speed."""
        odometry = self.odometry
        if odometry is not None and self.odometry_fresh(received):
            return odometry.speed, odometry.yaw_rate
        return self.settings.vehicle_speed, 0.0

    def advance(self, stamp: float, received: float) -> tuple[float, float]:
        """A line stamped ``stamp``: the odometer driven on to it, the newest stamp kept; returns
        the motion to predict with."""
        speed, yaw_rate = self.motion(received)
        if self.stamp is not None and stamp > self.stamp:
            self.odometer += speed * (stamp - self.stamp)
        self.stamp = stamp if self.stamp is None else max(self.stamp, stamp)
        return speed, yaw_rate

    def lateral_at_rows(self, stamp: float, received: float) -> np.ndarray:
        """The track carried to ``stamp``, at each grid row centre."""
        state, _ = self.tracker.predicted(stamp, *self.motion(received))
        return self.tracker.lateral_at(self.rows.centres, state)

    def lateral_ahead(self) -> float:
        """The track's lateral at the look-ahead distance [m]."""
        return float(self.tracker.lateral_at(np.array([self.settings.lookahead_distance]))[0])

    def sigma_ahead(self) -> float:
        """The standard deviation of that lateral [m]; infinite before the track starts."""
        return self.tracker.lateral_sigma_at(self.settings.lookahead_distance) if self.tracker.started else math.inf

    def shift(self, lateral: float, variance: float) -> None:
        """Moved sideways by ``lateral`` [m], as uncertain as ``variance`` [m^2] more (a switch)."""
        self.tracker.state = self.tracker.state + np.array([lateral, 0.0, 0.0])
        self.tracker.covariance = self.tracker.covariance + np.diag([variance, 0.0, 0.0])

    def guidance(self, stamp: float) -> Guidance:
        return lookahead(self.tracker, self.settings.lookahead_distance, stamp)

    def centerline(self) -> Centerline:
        """The track at the grid's row centres (height 0: a line on the ground); empty before it starts."""
        axis = self.rows.forward_axis
        if not self.tracker.started:
            return Centerline.empty(axis)
        forward = self.rows.centres
        lateral = self.tracker.lateral_at(forward)
        return Centerline(rows=np.arange(forward.size), forward=forward, lateral=lateral,
                          height=np.zeros_like(forward), lateral_raw=lateral, forward_axis=axis)
