"""The tractor's motion: driving along a windrow with a wandering offset, yaw, roll and pitch."""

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

    def vehicle_to_world(self, t: float, surface: Field) -> RigidTransform:
        """T_world_vehicle at time t (base_link on the ground under the tractor)."""
        following = min(t, self.turn_start)
        y = self.start_y + self.speed * following
        direction = float(self.windrow.course_direction(y))
        heading = -math.atan(direction) + self.yaw(following)  # base_link y along the row, turned by yaw
        x = float(self.windrow.course(y)) + self.offset(following)
        if t > self.turn_start and self.turn_rate != 0.0:
            # on an arc: forward (base_link y) is (-sin h, cos h) in the world
            turned = heading + self.turn_rate * (t - self.turn_start)
            radius = self.speed / self.turn_rate
            x += radius * (math.cos(turned) - math.cos(heading))
            y += radius * (math.sin(turned) - math.sin(heading))
            heading = turned
        z = float(surface.ground(np.array(x), np.array(y)))
        # base_link: x right, y forward, z up; roll is about y (forward), pitch about x (lateral).
        rotation = (rotation_from_rpy(0.0, 0.0, heading) @ rotation_from_rpy(self.pitch(t), 0.0, 0.0)
                    @ rotation_from_rpy(0.0, self.roll(t), 0.0))
        return RigidTransform(rotation, np.array([x, y, z]))
