"""Steering laws compared on where the tractor goes, with the perception taken out: each frame's
rows are the true windrow centre at the grid's rows (plus a sensor's row noise), through the same
follower and steering the node runs, the tractor moved by its steering actuator. What this loop
gives is the law's own error; the drive matrix gives it through the rendered sensors."""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.follower import Follower
from windrow_centerline.guidance.steering import Steering
from windrow_centerline.guidance.tracked_line import GridRows
from windrow_centerline.settings import DetectorSettings, GuidanceSettings
from windrow_centerline.sim.field import Field, Windrow, Wobble
from windrow_centerline.sim.motion import Drive, SteeredDrive, SteeringActuator
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.truth import truth_in_vehicle

ROW_NOISE = 0.01  # [m] each row's lateral noise, a LiDAR row's (detection/noise.py)
# The drives score the tractor from this far [s] into the drive: the first seconds are its start
# off the windrow (on the S-curves, on a bend at full curvature), before the trail reaches it.
SETTLE_AFTER = 5.0


@dataclass(frozen=True)
class TractorFigures:
    """The tractor's cross-track from the windrow's course at base_link, once settled [m]."""

    rmse: float
    p95: float
    max: float
    settle_s: float  # from the first command to staying within SETTLED of the windrow
    frames: int
    hay_rmse: float = math.nan  # the same samples' RMSE from the hay's centre, when given


# Settled: the tractor's base_link within this of the windrow's course [m] (twice the straight
# RMSE target: within it the tractor holds the windrow rather than closing in on it) for
# SETTLE_HOLD [s] on end; its figures are taken over everything from then on.
SETTLED, SETTLE_HOLD = 0.03, 2.0


def cross_track(windrow: Windrow, surface: Field, vehicle_to_world: RigidTransform) -> tuple[float, float]:
    """How far across from the tractor's base_link (its forward 0) the windrow lies [m]: its course
    (the line it was laid along, which the tractor is to follow) and the hay's centre (the course
    plus the hay's meander, which no tractor chases); NaN where the windrow has no hay there."""
    def left_at_base(of: Windrow) -> float:
        truth = truth_in_vehicle(of, surface, vehicle_to_world, behind=3.0, ahead=3.0, step=0.05)
        return float(truth.lateral_at(np.array([0.0]))[0])

    return left_at_base(replace(windrow, meander=Wobble())), left_at_base(windrow)


def tractor_figures(times: np.ndarray, offsets: np.ndarray, since: float = 0.0,
                    hay: np.ndarray | None = None) -> TractorFigures:
    """Figures of a drive's cross-track samples from ``since`` [s] on: settled at the first sample
    from which it stays within SETTLED for SETTLE_HOLD, its figures over all samples after
    (``hay``: the same samples from the hay's centre)."""
    keep = np.isfinite(offsets) & (times >= since)
    times, offsets = times[keep], offsets[keep]
    hay = hay[keep] if hay is not None else np.full(offsets.shape, math.nan)
    outside = np.abs(offsets) > SETTLED
    for start in range(times.size):
        if outside[start]:
            continue
        held = (times >= times[start]) & (times <= times[start] + SETTLE_HOLD)
        if times[-1] >= times[start] + SETTLE_HOLD and not outside[held].any():
            settled = np.abs(offsets[start:])
            return TractorFigures(float(np.sqrt(np.mean(settled**2))), float(np.percentile(settled, 95)),
                                  float(settled.max()), float(times[start] - since), int(settled.size),
                                  float(np.sqrt(np.nanmean(hay[start:] ** 2))) if np.isfinite(hay[start:]).any()
                                  else math.nan)
    return TractorFigures(math.nan, math.nan, math.nan, math.inf, 0)


def truth_loop(scenario_name: str, settings: GuidanceSettings, seconds: float = 25.0, rate: float = 20.0,
               speed_kmh: float = 10.0, actuator: SteeringActuator | None = None, odometry: bool = True,
               seed: int = 3, meander: float | None = None, since: float = 0.0) -> TractorFigures:
    """``scenario_name`` driven ``seconds`` at ``speed_kmh`` by ``settings``' steering law on
    the true rows at ``rate`` Hz (``meander``: the hay's wander about the course, RMS [m]), the
    tractor scored from ``since`` [s] on."""
    scenario = build(scenario_name, seconds, seed, speed_kmh=speed_kmh, meander=meander)
    base = scenario.drive
    if not isinstance(base, Drive):
        raise TypeError(f'{scenario_name}: a scripted drive to steer, got {type(base).__name__}')
    steered = SteeredDrive(replace(base, offset=replace(base.offset, amplitude=0.0),
                                   yaw=replace(base.yaw, amplitude=0.0)), 0.0, actuator)
    detector = DetectorSettings()
    rows = GridRows.of(detector)
    follower = Follower(('lidar',), rows, settings)
    steering = Steering(settings, rows)
    rng = np.random.default_rng(seed)
    windrow, surface = scenario.followed, scenario.surface
    times, offsets = [], []
    for index in range(int(seconds * rate)):
        t = index / rate
        truth = truth_in_vehicle(windrow, surface, steered.vehicle_to_world(t, surface))
        lateral = truth.lateral_at(rows.centres) + rng.normal(0.0, ROW_NOISE, rows.centres.size)
        seen = np.isfinite(lateral)
        forward = rows.centres[seen]
        line = Centerline(rows=np.flatnonzero(seen), forward=forward, lateral=lateral[seen],
                          height=np.zeros(forward.size), lateral_raw=lateral[seen], forward_axis='y',
                          sigma=np.full(forward.size, ROW_NOISE))
        if odometry:
            follower.track.on_odometry(steered.speed, steered.yaw_rate(t, surface), t)
        result = follower.on_line('lidar', line, t, t)
        speed, yaw_rate = follower.track.motion(t)
        command = steering.on_frame(result, follower.track.tracker, t, speed, yaw_rate, follower.track.odometry_fresh(t))
        if command is not None:
            steering.commanded(command)
            steered.steer(t, command.curvature, surface)
        times.append(t)
        offsets.append(cross_track(windrow, surface, steered.vehicle_to_world(t, surface))[0])
    return tractor_figures(np.array(times), np.array(offsets), since)


@dataclass(frozen=True)
class LawRow:
    """One row of the steering law comparison: a law's settings on a drive."""

    name: str
    changes: dict[str, Any]  # GuidanceSettings fields
    speed_kmh: float = 10.0
    lag: float = 0.25  # [s] the actuator's
    odometry: bool = True


# The comparison in docs/guidance.md: S-curves to a 30 m radius (the hay meandering about 2 cm).
LAW_ROWS = (
    LawRow('pure pursuit, 6 m (the paper)', {'steering_law': 'pure_pursuit'}),
    LawRow('pure pursuit, 4 m', {'steering_law': 'pure_pursuit', 'lookahead_distance': 4.0}),
    *(LawRow(f'pure pursuit, 4 m, {kmh:g} km/h', {'steering_law': 'pure_pursuit', 'lookahead_distance': 4.0},
             speed_kmh=kmh) for kmh in (5.0, 15.0)),
    LawRow('pure pursuit, 4 m, 0.4 s lag', {'steering_law': 'pure_pursuit', 'lookahead_distance': 4.0}, lag=0.4),
    LawRow('vehicle, odometry', {}),
    LawRow('vehicle, no odometry', {}, odometry=False),
    LawRow('vehicle, steering_distance 3 m', {'steering_distance': 3.0}),
    *(LawRow(f'vehicle, {kmh:g} km/h', {}, speed_kmh=kmh) for kmh in (5.0, 15.0)),
    *(LawRow(f'vehicle, {lag:g} s lag, steering_lag {lag:g}', {'steering_lag': lag}, lag=lag) for lag in (0.1, 0.4)),
    *(LawRow(f'vehicle, {lag:g} s lag, steering_lag left at 0.25', {}, lag=lag) for lag in (0.1, 0.4)),
)


def law_figures(row: LawRow, seconds: float = 25.0) -> TractorFigures:
    """``row`` on the S-curves, scored after SETTLE_AFTER."""
    return truth_loop('s_curves', replace(GuidanceSettings(), **row.changes), seconds * 10.0 / row.speed_kmh,
                      speed_kmh=row.speed_kmh, actuator=SteeringActuator(lag=row.lag), odometry=row.odometry,
                      since=SETTLE_AFTER)
