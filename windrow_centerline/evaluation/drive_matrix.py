"""The drive matrix: every feature with every rig, in closed loop. Each cell is a simulated drive
whose tractor is steered by the pipeline's steering command (guidance/steering.py) through its
steering actuator (a 0.25 s lag, a rate limit), the sensors at their recorded rates with their own
stamps, and is held to the guidance targets and to where the tractor goes.

A cell's checks:
- ``settled``: the look-ahead RMSE on the windrow, once the tractor is on it, at most 1.5 cm;
- ``tractor``: the tractor's base_link cross-track from the windrow's course, once settled, at most
  the case's ``tractor_rmse`` (RMSE) and TRACTOR_MAX (max);
- ``settle``: settled within the case's ``settle_within`` [s] (of a switch asked for, or of the first
  command on the windrow);
- ``no guidance while lost or switching``, always;
- ``switch``: a switch asked for is confirmed within 1 s of stamps;
- ``lost``: lost within lost_distance of the windrow's end (the last hay leaving the grid);
- ``empty``: no guidance over a field without a windrow;
- ``mount``: the mount check warns of a stereo camera mounted off.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any, Iterator, Sequence

import numpy as np

from windrow_centerline.detection.mount_correction import MountCheck, MountCorrection, mount_problems
from windrow_centerline.evaluation.guidance_truth import LOOKAHEAD_RMSE_TARGET, windrow_in_grid
from windrow_centerline.evaluation.steering_truth import (
    SETTLE_AFTER,
    TractorFigures,
    cross_track,
    tractor_figures,
)
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.follower import FollowResult
from windrow_centerline.guidance.pipeline import CloudPipeline
from windrow_centerline.guidance.windrow_state import NO_GUIDANCE, State
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.params import SPECS
from windrow_centerline.settings import DetectorSettings, GuidanceSettings
from windrow_centerline.sim.motion import Drive, SteeredDrive, SteeringActuator
from windrow_centerline.sim.render import RenderedFrame, Renderer, ScheduledFrame, frame_schedule
from windrow_centerline.sim.scenarios import Scenario, build
from windrow_centerline.sim.sensors import OusterModel, ZedModel
from windrow_centerline.sim.slices import SliceOptions
from windrow_centerline.sim.truth import truth_in_vehicle

# The sensors at the dataset's recorded rates (the slices' too), each with its own stamps.
RATES = {'ouster': SliceOptions.ouster_rate, 'zed': SliceOptions.zed_rate}
RIGS: dict[str, tuple[str, ...]] = {'both': ('ouster', 'zed'), 'ouster': ('ouster',), 'zed': ('zed',)}
SWITCH_WITHIN = 1.0  # [s] of stamps from a switch asked for to its confirmation
# A grid that sees the windrows beside the followed one (4-8 m apart), for a switch to find them.
WIDE_GRID: dict[str, Any] = {'x_min': -9.0, 'x_max': 9.0}
ON_WINDROW = 0.5  # [m]: a guidance target this near a windrow's centre is on it
# Followed: the tractor within this of the windrow at the look-ahead, and turned to it within
# SETTLE_HEADING, as the guidance targets are measured (not while closing in on it).
SETTLE_LATERAL, SETTLE_HEADING = 0.3, 0.03
# The mount check compares the clouds' grounds this often [s] in the drives (the node: once a second,
# over mount_check_pairs), so a drive of seconds has pairs enough.
MOUNT_CHECK_PERIOD = 0.25
# The tractor's cross-track targets once settled [m]: RMSE on straight windrows, on curves, and the max.
TRACTOR_STRAIGHT_RMSE, TRACTOR_CURVE_RMSE, TRACTOR_MAX = 0.015, 0.02, 0.05


@dataclass(frozen=True)
class Case:
    """One row of the matrix: a scenario and what is asked of the pipeline on it."""

    name: str
    scenario: str
    seconds: float  # driven
    checks: tuple[str, ...]
    field_seconds: float | None = None  # the field built for a drive this long (default: ``seconds``)
    start: float = 0.0  # [s] the first frame: the sensors come on this far into the drive
    windrow: int = 0  # which of the field's windrows the guidance must end on
    seed: int = 3
    follow: str = 'nearest'
    selects: tuple[tuple[float, str], ...] = ()  # (time [s], side) switches asked for on ~/select
    steer_from: float | None = 0.0  # None: after the scenario's scripted turn
    odometry: bool = False
    outage: tuple[float, float] | None = None  # (from, to) [s]: the rig's first sensor sends nothing
    zed_mount_off: MountCorrection | None = None  # the ZED's URDF mount this far from where it sits
    raw_zed: bool = False  # the ZED's raw cloud (the node's filter on), not the dataset's filtered one
    wide: bool = False
    speed_kmh: float | None = None
    rigs: tuple[str, ...] = tuple(RIGS)
    no_target: str = ''  # why the settled RMSE is reported, not held to the target
    tractor_rmse: float = TRACTOR_STRAIGHT_RMSE  # with the 'tractor' check [m]
    settle_within: float = math.inf  # with the 'settle' check [s]
    settle_after: float = 0.0  # [s] of the drive before the tractor's figures count
    lag: float = 0.25  # [s] the steering actuator's lag


CASES: tuple[Case, ...] = (
    # the tractor starts where the scenario's wander puts it (up to 10 cm and 1.5 deg off, on the
    # bend): its figures count from SETTLE_AFTER on, as the S-curves'
    Case('straight', 'straight', 10.0, ('settled', 'tractor'), settle_after=SETTLE_AFTER),
    *(Case(name, name, 10.0, ('settled', 'tractor'), tractor_rmse=TRACTOR_CURVE_RMSE, settle_after=SETTLE_AFTER)
      for name in ('curve', 'slope')),
    Case('yawed', 'yawed', 6.0, ('settled',)),
    Case('irregular', 'irregular', 6.0, (), no_target='the centre meanders 6 cm over 2 m, and the tracked line, '
         'smooth over 1 m rows 4-10 m ahead, does not follow it'),
    # S-curves to a 30 m radius at 10 km/h, with odometry as a tractor steering itself has it, and without
    Case('S-curves', 's_curves', 25.0, ('settled', 'tractor'), odometry=True, tractor_rmse=TRACTOR_CURVE_RMSE,
         settle_after=SETTLE_AFTER),
    Case('S-curves without odometry', 's_curves', 25.0, ('tractor',), tractor_rmse=TRACTOR_CURVE_RMSE,
         settle_after=SETTLE_AFTER),
    # at 5 km/h 30 s (42 m, most of a bend and back), at 15 km/h the same 70 m as at 10 km/h
    *(Case(f'S-curves {kmh} km/h', 's_curves', seconds, ('tractor',), odometry=True, speed_kmh=float(kmh),
           tractor_rmse=TRACTOR_CURVE_RMSE, settle_after=SETTLE_AFTER) for kmh, seconds in ((5, 30.0), (15, 50 / 3))),
    Case('0.5 m off', 'offset', 10.0, ('settle', 'tractor'), odometry=True, settle_within=5.0),
    Case('headland', 'headland', 8.0, ('settled', 'lost'), odometry=True),
    # from the first windrow's last metres (lost at about 4.5 s), through the headland turn (9-14 s),
    # to 13 s past it: the controller takes 10 s to steer the tractor, across the next windrow as
    # the turn ends, onto it
    Case('next_windrow left', 'next_windrow', 27.0, ('settled',), field_seconds=27.0, start=3.0, windrow=1, seed=0,
         follow='left', steer_from=None),
    Case('next_windrow right', 'next_windrow', 27.0, ('settled',), field_seconds=27.0, start=3.0, windrow=2, seed=0,
         follow='right', steer_from=None),
    # the windrows run 40 m: long enough to close in on the neighbour (4.9 m left); a tractor that
    # switches windrows has odometry, as it needs for the headland
    Case('select left mid-row', 'next_windrow', 15.0, ('switch', 'settled', 'settle'), field_seconds=60.0,
         windrow=1, seed=0, selects=((1.0, 'right'), (1.5, 'left')), odometry=True, settle_within=8.0),
    Case('sensor stops and comes back', 'straight', 10.0, ('settled', 'tractor'), outage=(2.5, 4.5), settle_after=4.5),
    Case('ZED mounted 2 deg off', 'straight', 6.0, ('mount', 'settled'),
         zed_mount_off=MountCorrection(0.0, math.radians(2.0), 0.0, 0.0, 0.0), rigs=('both',)),
    Case('raw ZED, filtered', 'curve', 10.0, ('settled', 'tractor'), raw_zed=True, rigs=('both', 'zed'),
         tractor_rmse=TRACTOR_CURVE_RMSE, settle_after=SETTLE_AFTER),
    Case('100 m of empty field', 'empty', 100.0 / (15 / 3.6), ('empty',), speed_kmh=15.0),
)
CASE_BY_NAME = {case.name: case for case in CASES}
CASE_NAMES = tuple(CASE_BY_NAME)


@dataclass(frozen=True, kw_only=True)
class DriveFrame:
    sensor: str
    stamp: float
    state: str
    guidance: float  # the look-ahead target's lateral [m]; NaN while there is none
    heading: float  # the windrow's heading there [rad]; NaN as guidance
    truths: tuple[float, ...]  # each windrow's true lateral at the look-ahead [m]; NaN: not there
    in_view: bool  # the followed windrow (``Case.windrow``) crosses the grid
    odometer: float  # [m] driven
    cross_track: float = math.nan  # the followed windrow's course across from the tractor's base_link [m]; NaN: no hay
    hay_cross_track: float = math.nan  # the hay's centre there (the course and the hay's meander) [m]
    commanded: bool = False  # a steering command was sent after this frame

    @property
    def on(self) -> int | None:
        """The windrow the guidance target is on (the nearest within ON_WINDROW), None: none."""
        if not math.isfinite(self.guidance):
            return None
        gaps = [abs(self.guidance - truth) if math.isfinite(truth) else math.inf for truth in self.truths]
        return int(np.argmin(gaps)) if min(gaps) <= ON_WINDROW else None


@dataclass
class CellResult:
    case: str
    rig: str
    frames: int = 0
    settled_rmse_m: float = math.nan
    settled_frames: int = 0
    guidance_while_lost_or_switching: int = 0
    switch_s: float = math.nan  # from the switch asked for to its confirmation
    lost_after_m: float = math.nan  # from the windrow's last hay leaving the grid to lost
    guidance_frames: int = 0
    mount_warning: str = ''
    tractor_rmse_m: float = math.nan  # the tractor's cross-track once settled
    tractor_p95_m: float = math.nan
    tractor_max_m: float = math.nan
    tractor_hay_rmse_m: float = math.nan  # the same samples from the hay's centre (reported, not held to a target)
    settle_s: float = math.nan  # from the switch asked for, or the first command on the windrow, to settled
    switch_asked_s: float = math.nan  # [s] when the switch was asked for
    commands: int = 0
    commands_while_lost_or_switching: int = 0
    selections: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)  # the checks missed, each with its figure

    @property
    def passed(self) -> bool:
        return not self.failed


def _scenario(case: Case) -> Any:
    return build(case.scenario, case.field_seconds or case.seconds, case.seed, speed_kmh=case.speed_kmh)


def _controller_curvature(base: Drive, t: float, guidance_curvature: float | None) -> float:
    """The driver: pure pursuit on the guidance; through a scripted headland turn, the turn itself."""
    if math.isfinite(base.turn_start) and base.turn_rate and t >= base.turn_start:
        turned = (t - base.turn_start) * abs(base.turn_rate)
        if turned < abs(base.turn_angle):
            return base.turn_rate / base.speed
        return 0.0
    return guidance_curvature if guidance_curvature is not None else 0.0


def drive(case: Case, rig: str) -> tuple[list[DriveFrame], CellResult]:
    """One cell: ``case`` driven by ``rig`` in closed loop."""
    scenario, steered, driver_turns = _steered_scenario(case)
    sensors = RIGS[rig]
    detector = DetectorSettings(**(WIDE_GRID if case.wide or case.scenario == 'next_windrow' else {}))
    renderer, given_mount = _rig_of(case, scenario, sensors, detector)
    # without odometry the tractor's speed is vehicle_speed, as a user without odometry sets it
    assumed_speed: dict[str, Any] = {} if case.odometry else {'vehicle_speed': steered.base.speed}
    guidance_settings = GuidanceSettings(follow=case.follow, **assumed_speed)
    pipeline = CloudPipeline(sensors, detector, guidance_settings)
    mount_check = MountCheck(detector.stereo_sensors, MOUNT_CHECK_PERIOD, int(SPECS['mount_check_pairs'].default))
    pending = sorted(case.selects)
    rng = np.random.default_rng(case.seed)
    frames: list[DriveFrame] = []
    result = CellResult(case.name, rig)
    switch_asked: float | None = None
    for scheduled in _frames_sent(case, sensors):
        while pending and pending[0][0] <= scheduled.time:
            accepted, text = pipeline.follower.select(pending.pop(0)[1])
            result.selections.append(text)
            if accepted and 'switching' in text:
                switch_asked = scheduled.time
        frame = renderer.render(scheduled.sensor, scheduled.time, rng)
        if case.odometry:
            pipeline.follower.track.on_odometry(steered.speed, steered.yaw_rate(frame.time, scenario.surface), frame.time)
        points = xyz_view(frame.layout, frame.data)
        mount = given_mount[frame.sensor]
        processed = pipeline.process(frame.sensor, points, mount, frame.time, frame.time, with_ridge=False,
                                     alpha=alpha_view(frame.layout, frame.data))
        follow = processed.follow
        mount_check.on_cloud(frame.sensor, frame.time, points, mount, processed.detection.centerline,
                             detector.for_sensor(frame.sensor))
        command = processed.steering
        if command is not None:  # the controller engaged: every command is sent
            pipeline.steering.commanded(command)
        commanded = command.curvature if command is not None else None
        base = steered.base
        curvature = _controller_curvature(base, frame.time, commanded) if driver_turns else (commanded or 0.0)
        steered.steer(frame.time, curvature, scenario.surface)
        frames.append(_drive_frame(case, scenario, frame, follow, command is not None, steered, detector,
                                   guidance_settings.lookahead_distance, driver_turns))
        result.switch_asked_s = switch_asked if switch_asked is not None else math.nan
        if switch_asked is not None and math.isnan(result.switch_s) and follow.state == State.DETECTED:
            result.switch_s = frame.time - switch_asked
    score_cell(case, frames, result, mount_check)
    return frames, result


def _steered_scenario(case: Case) -> tuple[Scenario, SteeredDrive, bool]:
    """The case's scenario with its drive steered from ``steer_from`` on, and whether a driver
    takes the headland's turn (the commands then steer only up to it)."""
    scenario = _scenario(case)
    base = scenario.drive
    if not isinstance(base, Drive):
        raise TypeError(f'{case.scenario}: a scripted drive to steer, got {type(base).__name__}')
    driver_turns = case.steer_from == 0.0 and math.isfinite(base.turn_start) and case.scenario == 'headland'
    steer_from = case.steer_from
    if steer_from is None:
        steer_from = base.turn_start + abs(base.turn_angle / base.turn_rate) if base.turn_rate else 0.0
    steered = SteeredDrive(base, min(steer_from, case.seconds), SteeringActuator(lag=case.lag))
    return replace(scenario, drive=steered), steered, driver_turns


def _rig_of(case: Case, scenario: Scenario, sensors: Sequence[str], detector: DetectorSettings
            ) -> tuple[Renderer, dict[str, RigidTransform]]:
    """The rig's sensors rendering the scenario, and the mounts the pipeline is given (the ZED's
    off where the case says so)."""
    models: dict[str, OusterModel | ZedModel] = {'ouster': OusterModel(columns=512), 'zed': ZedModel(raw=case.raw_zed)}
    renderer = Renderer(scenario, {s: models[s] for s in sensors})
    given_mount = {s: renderer.mounts[s] for s in sensors}
    if case.zed_mount_off is not None and 'zed' in given_mount:
        axes = (detector.lateral_axis_index, detector.forward_axis_index)
        given_mount['zed'] = case.zed_mount_off.corrected(given_mount['zed'], axes)
    return renderer, given_mount


def _frames_sent(case: Case, sensors: Sequence[str]) -> Iterator[ScheduledFrame]:
    """The rig's frames at the sensors' rates, from the case's start, but the first sensor's during its outage."""
    silent = sensors[0]
    for scheduled in frame_schedule(case.seconds, {s: RATES[s] for s in sensors}):
        if scheduled.time < case.start:
            continue
        if case.outage is not None and scheduled.sensor == silent and case.outage[0] <= scheduled.time < case.outage[1]:
            continue
        yield scheduled


def _drive_frame(case: Case, scenario: Scenario, frame: RenderedFrame, follow: FollowResult, commanded: bool,
                 steered: SteeredDrive, detector: DetectorSettings, distance: float, driver_turns: bool) -> DriveFrame:
    """What one frame did, against the truth: the guidance and every windrow's lateral at the
    look-ahead ``distance``, the tractor's cross-track to the followed windrow."""
    guidance = follow.guidance
    windrows = scenario.surface.windrows
    truths = tuple(float(truth_in_vehicle(w, scenario.surface, frame.vehicle).lateral_at(np.array([distance]))[0])
                   for w in windrows)
    followed = truth_in_vehicle(windrows[case.windrow], scenario.surface, frame.vehicle).centre
    course, hay = cross_track(windrows[case.windrow], scenario.surface, frame.vehicle)
    if driver_turns and frame.time >= steered.base.turn_start:  # the driver's turn off the windrow is not scored
        course = hay = math.nan
    return DriveFrame(sensor=frame.sensor, stamp=frame.time, state=follow.state,
                      guidance=guidance.lateral if guidance is not None else math.nan,
                      heading=guidance.heading if guidance is not None else math.nan, truths=truths,
                      in_view=followed.shape[0] >= 2 and windrow_in_grid(followed, detector),
                      odometer=steered.speed * frame.time, cross_track=course, hay_cross_track=hay,
                      commanded=commanded)


def score_cell(case: Case, frames: Sequence[DriveFrame], result: CellResult, mount_check: MountCheck) -> None:
    """Fill ``result`` with the drive's figures and the checks it missed (``result.failed``)."""
    settings = GuidanceSettings()
    result.frames = len(frames)
    result.guidance_frames = sum(1 for f in frames if math.isfinite(f.guidance))
    result.guidance_while_lost_or_switching = sum(1 for f in frames if f.state in NO_GUIDANCE
                                                  and math.isfinite(f.guidance))
    settled = [f.guidance - f.truths[case.windrow] for f in frames if f.on == case.windrow
               and abs(f.guidance) <= SETTLE_LATERAL and abs(f.heading) <= SETTLE_HEADING]
    result.settled_frames = len(settled)
    result.settled_rmse_m = float(np.sqrt(np.mean(np.square(settled)))) if settled else math.nan
    tractor = tractor_on_windrow(case, frames, result.switch_asked_s)
    result.tractor_rmse_m, result.tractor_p95_m, result.tractor_max_m = tractor.rmse, tractor.p95, tractor.max
    result.settle_s = tractor.settle_s
    result.tractor_hay_rmse_m = tractor.hay_rmse
    result.commands = sum(f.commanded for f in frames)
    result.commands_while_lost_or_switching = sum(1 for f in frames if f.commanded and f.state in NO_GUIDANCE)
    in_view = np.array([f.in_view for f in frames])
    if in_view.any() and not in_view[-1]:
        last_in_view = int(np.flatnonzero(in_view)[-1])
        lost = [f for f in frames[last_in_view:] if f.state == State.LOST]
        result.lost_after_m = lost[0].odometer - frames[last_in_view].odometer if lost else math.inf
    for sensor in ('zed',):
        offset, _ = mount_check.estimate(sensor)
        if offset is not None:
            result.mount_warning = '; '.join(mount_problems(offset, SPECS['mount_warn_height'].default,
                                                            SPECS['mount_warn_angle'].default))
    failed = result.failed
    if result.commands_while_lost_or_switching:
        failed.append(f'{result.commands_while_lost_or_switching} steering commands while lost or switching')
    if 'tractor' in case.checks and not (result.tractor_rmse_m <= case.tractor_rmse and result.tractor_max_m <= TRACTOR_MAX):
        failed.append(f'tractor cross-track RMSE {result.tractor_rmse_m * 100:.2f} cm / max {result.tractor_max_m * 100:.2f} '
                      f'cm > {case.tractor_rmse * 100:g} / {TRACTOR_MAX * 100:g} cm')
    if 'settle' in case.checks and not result.settle_s <= case.settle_within:
        failed.append(f'settled after {result.settle_s:.1f} s > {case.settle_within:g} s')
    if result.guidance_while_lost_or_switching:
        failed.append(f'guidance in {result.guidance_while_lost_or_switching} frames while lost or switching')
    if 'settled' in case.checks and not result.settled_rmse_m <= LOOKAHEAD_RMSE_TARGET:
        failed.append(f'settled look-ahead RMSE {result.settled_rmse_m * 100:.2f} cm > '
                      f'{LOOKAHEAD_RMSE_TARGET * 100:g} cm ({result.settled_frames} frames)')
    if 'switch' in case.checks and not result.switch_s <= SWITCH_WITHIN:
        failed.append(f'switch confirmed after {result.switch_s:.2f} s > {SWITCH_WITHIN:g} s')
    if 'lost' in case.checks and not result.lost_after_m <= settings.lost_distance:
        failed.append(f'lost {result.lost_after_m:.2f} m after the windrow left the grid > {settings.lost_distance:g} m')
    if 'empty' in case.checks and result.guidance_frames:
        failed.append(f'guidance in {result.guidance_frames} frames without a windrow')
    if 'mount' in case.checks and 'zed' in RIGS[result.rig] and not result.mount_warning:
        failed.append('the mount check did not warn')


def tractor_on_windrow(case: Case, frames: Sequence[DriveFrame], switch_asked: float) -> TractorFigures:
    """The tractor's cross-track from the case's windrow: from the switch asked for, else from the
    first command while the guidance was on that windrow (and not before ``case.settle_after``)."""
    commanded_on = [f.stamp for f in frames if f.commanded and f.on == case.windrow]
    if not commanded_on:
        return TractorFigures(math.nan, math.nan, math.nan, math.inf, 0)
    since = switch_asked if math.isfinite(switch_asked) else commanded_on[0]
    times = np.array([f.stamp for f in frames])
    offsets = np.array([f.cross_track for f in frames])
    figures = tractor_figures(times, offsets, max(since, case.settle_after), np.array([f.hay_cross_track for f in frames]))
    return replace(figures, settle_s=figures.settle_s + max(case.settle_after - since, 0.0))


def followed_windrows(frames: Sequence[DriveFrame]) -> list[tuple[int, float, float]]:
    """The stretches the guidance stayed on one windrow: (windrow, from, to) stamps."""
    out: list[tuple[int, float, float]] = []
    for frame in frames:
        on = frame.on
        if on is None:
            continue
        if out and out[-1][0] == on:
            out[-1] = (on, out[-1][1], frame.stamp)
        else:
            out.append((on, frame.stamp, frame.stamp))
    return out


def cells(cases: Sequence[str] | None = None, rigs: Sequence[str] | None = None) -> list[tuple[str, str]]:
    """The (case, rig) pairs of the matrix, in order: every rig a case applies to."""
    chosen = [c for c in CASES if cases is None or c.name in cases]
    return [(c.name, rig) for c in chosen for rig in c.rigs if rigs is None or rig in rigs]


def run_cell(case_name: str, rig: str) -> CellResult:
    """One cell by name (for a cluster's workers)."""
    return drive(CASE_BY_NAME[case_name], rig)[1]
