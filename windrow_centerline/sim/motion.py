"""The tractor's motion: driving along a windrow with a wandering offset, yaw, roll and pitch; or,
from a time on, steered by a controller's commands (closed loop)."""

from __future__ import annotations

import bisect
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


@dataclass(frozen=True)
class SteeringActuator:
    """How the tractor's steering answers a commanded curvature: a first-order lag of ``lag`` [s],
    at most ``rate`` [1/m/s] of change, at most ``maximum`` [1/m] (a 5 m turning radius)."""

    lag: float = 0.25
    rate: float = 0.15  # about 25 deg/s of wheel angle on a 2.9 m wheelbase
    maximum: float = 0.2

    def answer(self, actual: float, commanded: float, dt: float) -> float:
        """The curvature driven ``dt`` [s] after ``actual``, steering to ``commanded``."""
        commanded = max(-self.maximum, min(self.maximum, commanded))
        change = (commanded - actual) * (1.0 - math.exp(-dt / self.lag)) if self.lag > 0 else commanded - actual
        step = self.rate * dt
        return actual + max(-step, min(step, change))


# The steered drive is integrated in steps of this [s] (the actuator's answer within 0.1 mm).
STEP = 0.005


class SteeredDrive:
    """``base``'s drive until ``start`` [s], then steered: each steer() sets the curvature a
    controller commands (CCW positive), which the tractor drives through ``actuator`` (lag, rate
    limit) at ``base``'s speed, until the next. Times asked for must not go back before the last
    steer()."""

    def __init__(self, base: Drive, start: float, actuator: SteeringActuator | None = None) -> None:
        self.base, self.start = base, start
        self.actuator = actuator if actuator is not None else SteeringActuator()
        self.windrow, self.speed, self.start_y, self.turn_start = base.windrow, base.speed, base.start_y, base.turn_start
        self.commanded = 0.0
        # the integrated states (t, x, y, heading, curvature driven), from ``start`` on
        self._states: list[tuple[float, float, float, float, float]] = []

    def _first(self, surface: Field) -> tuple[float, float, float, float, float]:
        pose = self.base.vehicle_to_world(self.start, surface)
        heading = math.atan2(-pose.rotation[0, 1], pose.rotation[1, 1])  # forward is (-sin h, cos h)
        return self.start, float(pose.translation[0]), float(pose.translation[1]), heading, 0.0

    def _integrate(self, state: tuple[float, float, float, float, float], t: float,
                   kept: list | None = None) -> tuple[float, float, float, float, float]:
        """``state`` carried on to ``t`` with the command standing (each step appended to ``kept``)."""
        now, x, y, heading, curvature = state
        while now < t - 1e-12:
            dt = min(STEP, t - now)
            driven = self.actuator.answer(curvature, self.commanded, dt)
            turned = heading + 0.5 * (curvature + driven) * self.speed * dt
            middle = 0.5 * (heading + turned)
            x, y = x - math.sin(middle) * self.speed * dt, y + math.cos(middle) * self.speed * dt
            now, heading, curvature = now + dt, turned, driven
            if kept is not None:
                kept.append((now, x, y, heading, curvature))
        return now, x, y, heading, curvature

    def _state(self, t: float, surface: Field) -> tuple[float, float, float, float, float]:
        """The state at ``t``: up to the last steer() as driven, beyond it as it would be with the
        command standing (not kept: a look ahead, as the field's raster takes, must not fix the drive)."""
        if not self._states:
            self._states.append(self._first(surface))
        if t >= self._states[-1][0] - 1e-9:
            return self._integrate(self._states[-1], t)
        index = bisect.bisect_left(self._states, t, key=lambda state: state[0])  # an earlier time: the step at it
        return self._states[min(index, len(self._states) - 1)]

    def steer(self, t: float, curvature: float, surface: Field) -> None:
        """From ``t`` on (at least ``start``), the controller commands ``curvature`` [1/m]."""
        if t < self.start:
            return
        if not self._states:
            self._states.append(self._first(surface))
        if t > self._states[-1][0]:
            self._integrate(self._states[-1], t, self._states)
        self.commanded = curvature

    def curvature(self, t: float, surface: Field) -> float:
        """The curvature [1/m] the tractor drives on at ``t`` (its steering's answer)."""
        return self._state(t, surface)[4] if t > self.start else 0.0

    def yaw_rate(self, t: float, surface: Field | None = None) -> float:
        """The yaw rate [rad/s] at ``t`` (odometry's): the curvature driven times the speed."""
        if t < self.start:
            return self.base.turn_rate if self.base.turn_start < t < self.start else 0.0
        if surface is None:
            return self.speed * (self._states[-1][4] if self._states else 0.0)
        return self.speed * self.curvature(t, surface)

    def vehicle_to_world(self, t: float, surface: Field) -> RigidTransform:
        if t <= self.start:
            return self.base.vehicle_to_world(t, surface)
        _, x, y, heading, _ = self._state(t, surface)
        return vehicle_pose(x, y, heading, self.base.roll(t), self.base.pitch(t), surface)
