"""The tractor's motion: driving along a windrow with a wandering offset, yaw, roll and pitch; or,
from a time on, steered by a controller's commands (closed loop)."""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from windrow_centerline.geometry import RigidTransform, rotation_from_rpy
from windrow_centerline.sim.field import Field, Windrow


@dataclass(frozen=True)
class Oscillation:
    """mean + amplitude * sin(2 pi t / period + phase)."""

    mean: float = 0.0
    amplitude: float = 0.0
    period: float = 10.0
    phase: float = 0.0

    def __call__(self, t: float) -> float:
        return self.mean + self.amplitude * math.sin(2 * math.pi * t / self.period + self.phase)


@dataclass(frozen=True)
class Drive:
    """Follows ``windrow`` at ``speed`` from Y = start_y; offsets and angles in the vehicle's terms:
    offset > 0 puts the tractor to the right (+X) of the windrow centre, yaw > 0 turns its nose
    left (counter-clockwise), roll > 0 lifts its left side, pitch > 0 lifts its nose."""

    windrow: Windrow
    speed: float = 2.8  # m/s (10 km/h); 5-15 km/h is 1.4-4.2 m/s
    start_y: float = 0.0
    offset: Oscillation = Oscillation()
    yaw: Oscillation = Oscillation()  # rad, relative to the windrow direction
    roll: Oscillation = Oscillation()
    pitch: Oscillation = Oscillation()
    turn_start: float = math.inf  # [s] when the tractor leaves the row in a turn (a headland)
    turn_rate: float = 0.0  # [rad/s] of that turn, positive to the left
    turn_angle: float = math.inf  # [rad] turned, after which it drives straight on (pi: round onto the next row)

    def vehicle_to_world(self, t: float, surface: Field) -> RigidTransform:
        """T_world_vehicle at time t (base_link on the ground under the tractor)."""
        following = min(t, self.turn_start)
        y = self.start_y + self.speed * following
        direction = float(self.windrow.course_direction(y))
        heading = -math.atan(direction) + self.yaw(following)  # base_link y along the row, turned by yaw
        x = float(self.windrow.course(y)) + self.offset(following)
        if t > self.turn_start and self.turn_rate != 0.0:
            # on an arc: forward (base_link y) is (-sin h, cos h) in the world
            turning = min(t - self.turn_start, abs(self.turn_angle / self.turn_rate))
            turned = heading + self.turn_rate * turning
            radius = self.speed / self.turn_rate
            x += radius * (math.cos(turned) - math.cos(heading))
            y += radius * (math.sin(turned) - math.sin(heading))
            onwards = self.speed * (t - self.turn_start - turning)  # straight on after the turn
            x -= math.sin(turned) * onwards
            y += math.cos(turned) * onwards
            heading = turned
        return vehicle_pose(x, y, heading, self.roll(t), self.pitch(t), surface)


def vehicle_pose(x: float, y: float, heading: float, roll: float, pitch: float, surface: Field) -> RigidTransform:
    """T_world_vehicle of a tractor at (x, y) heading ``heading`` (forward is (-sin h, cos h)), on
    the ground there. base_link: x right, y forward, z up; roll is about y (forward), pitch about x."""
    z = float(surface.ground(np.array(x), np.array(y)))
    rotation = (rotation_from_rpy(0.0, 0.0, heading) @ rotation_from_rpy(pitch, 0.0, 0.0)
                @ rotation_from_rpy(0.0, roll, 0.0))
    return RigidTransform(rotation, np.array([x, y, z]))


class SteeredDrive:
    """``base``'s drive until ``start`` [s], then steered: each steer() sets the curvature it
    drives on (a controller's command, CCW positive), at ``base``'s speed, until the next. Times
    asked for must not go back before the last steer()."""

    def __init__(self, base: Drive, start: float, max_curvature: float = 0.2) -> None:
        self.base, self.start, self.max_curvature = base, start, max_curvature
        self.windrow, self.speed, self.start_y, self.turn_start = base.windrow, base.speed, base.start_y, base.turn_start
        self._segment: tuple[float, float, float, float, float] | None = None  # (t, x, y, heading, curvature)

    def _from_base(self, surface: Field) -> tuple[float, float, float, float, float]:
        pose = self.base.vehicle_to_world(self.start, surface)
        heading = math.atan2(-pose.rotation[0, 1], pose.rotation[1, 1])  # forward is (-sin h, cos h)
        return self.start, float(pose.translation[0]), float(pose.translation[1]), heading, 0.0

    def _pose(self, t: float, surface: Field) -> tuple[float, float, float]:
        t0, x, y, heading, curvature = self._segment or self._from_base(surface)
        travelled = self.speed * (t - t0)
        if abs(curvature) < 1e-9:
            return x - math.sin(heading) * travelled, y + math.cos(heading) * travelled, heading
        turned = heading + curvature * travelled
        return (x + (math.cos(turned) - math.cos(heading)) / curvature,
                y + (math.sin(turned) - math.sin(heading)) / curvature, turned)

    def steer(self, t: float, curvature: float, surface: Field) -> None:
        """From ``t`` on (at least ``start``), drive on ``curvature`` [1/m] (limited to max_curvature)."""
        if t < self.start:
            return
        x, y, heading = self._pose(t, surface)
        self._segment = (t, x, y, heading, max(-self.max_curvature, min(self.max_curvature, curvature)))

    def yaw_rate(self, t: float) -> float:
        """The yaw rate [rad/s] at ``t`` (odometry's): the curvature driven times the speed."""
        if t < self.start:
            return self.base.turn_rate if self.base.turn_start < t < self.start else 0.0
        return self.speed * (self._segment[4] if self._segment else 0.0)

    def vehicle_to_world(self, t: float, surface: Field) -> RigidTransform:
        if t <= self.start:
            return self.base.vehicle_to_world(t, surface)
        x, y, heading = self._pose(t, surface)
        return vehicle_pose(x, y, heading, self.base.roll(t), self.base.pitch(t), surface)
