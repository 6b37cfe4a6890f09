"""Switching windrows against ground truth: a simulated field of parallel windrows driven in closed
loop (the tractor steered by the guidance, as a controller would), with switch requests at
given times; per frame, which windrow the guidance is on and how far off it is."""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Mapping, Sequence

import numpy as np

from windrow_centerline.guidance.pipeline import CloudPipeline
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.settings import DetectorSettings, GuidanceSettings
from windrow_centerline.sim.motion import Drive, SteeredDrive
from windrow_centerline.sim.render import Renderer, frame_schedule
from windrow_centerline.sim.scenarios import Scenario
from windrow_centerline.sim.sensors import OusterModel, ZedModel
from windrow_centerline.sim.truth import truth_in_vehicle

# A grid that sees the windrows beside the followed one (4-8 m apart), for the switch to find them.
WIDE_GRID: dict[str, Any] = {'x_min': -9.0, 'x_max': 9.0}
# A guidance target this near [m] a windrow's centre is on it (windrows are 1-2 m wide).
ON_WINDROW = 0.5


@dataclass(frozen=True)
class SwitchRecord:
    sensor: str
    stamp: float
    state: str
    guidance: float  # the look-ahead target's lateral [m]; NaN while lost or switching
    heading: float  # the windrow's heading there [rad]; NaN as guidance
    truths: tuple[float, ...]  # each windrow's true lateral at the look-ahead distance [m]; NaN: not there

    @property
    def on(self) -> int | None:
        """The windrow the guidance target lies on: the nearest, if within ON_WINDROW (None: no guidance,
        or on none)."""
        if not math.isfinite(self.guidance):
            return None
        gaps = [abs(self.guidance - truth) if math.isfinite(truth) else math.inf for truth in self.truths]
        return int(np.argmin(gaps)) if min(gaps) <= ON_WINDROW else None

    @property
    def error(self) -> float:
        """The target's error against the windrow it is on [m] (NaN: none)."""
        on = self.on
        return math.nan if on is None else self.guidance - self.truths[on]


def drive_field(scenario: Scenario, follow: str = 'nearest', selects: Mapping[float, str] | None = None,
                sensors: Sequence[str] = ('ouster', 'zed'), rate: float = 10.0, seed: int = 0,
                ouster_columns: int = 512, steer_from: float | None = None, seconds: float | None = None
                ) -> tuple[list[SwitchRecord], list[str]]:
    """Drive ``scenario`` (its first ``seconds``; None: all) with ``follow`` set, steered by the
    guidance from ``steer_from`` [s] (None: the end of its turn; before, as scripted); at each time
    of ``selects`` (s -> side) a switch is asked for. Returns the records and what each request did
    (Follower.select's text)."""
    drive = scenario.drive if isinstance(scenario.drive, Drive) else scenario.drive.base  # steered anew
    if steer_from is None:
        steer_from = drive.turn_start + abs(drive.turn_angle / drive.turn_rate) if drive.turn_rate else 0.0
    steered = SteeredDrive(drive, min(steer_from, scenario.seconds))
    scenario = replace(scenario, drive=steered)
    renderer = Renderer(scenario, {'ouster': OusterModel(columns=ouster_columns), 'zed': ZedModel()})
    pipeline = CloudPipeline(sensors, DetectorSettings(**WIDE_GRID), GuidanceSettings(follow=follow))
    distance = pipeline.follower.settings.lookahead_distance
    pending = dict(sorted((selects or {}).items()))
    rng = np.random.default_rng(seed)
    records, answers = [], []
    for scheduled in frame_schedule(seconds or scenario.seconds, {sensor: rate for sensor in sensors}):
        for at in [at for at in pending if at <= scheduled.time]:
            answers.append(pipeline.follower.select(pending.pop(at))[1])
        frame = renderer.render(scheduled.sensor, scheduled.time, rng)
        pipeline.follower.on_odometry(steered.speed, steered.yaw_rate(frame.time), frame.time)
        result = pipeline.process(frame.sensor, xyz_view(frame.layout, frame.data), frame.mount, frame.time,
                                  frame.time, with_ridge=False, alpha=alpha_view(frame.layout, frame.data)).follow
        guidance = result.guidance
        # the controller: pure pursuit on the target; straight on while there is none
        steered.steer(frame.time, guidance.curvature if guidance is not None else 0.0, scenario.surface)
        truths = tuple(float(truth_in_vehicle(windrow, scenario.surface, frame.vehicle).lateral_at(
            np.array([distance]))[0]) for windrow in scenario.surface.windrows)
        records.append(SwitchRecord(frame.sensor, frame.time, result.state,
                                    guidance.lateral if guidance is not None else math.nan,
                                    guidance.heading if guidance is not None else math.nan, truths))
    return records, answers


def followed_windrows(records: Sequence[SwitchRecord]) -> list[tuple[int, float, float]]:
    """The stretches the guidance stayed on one windrow: (windrow, from, to) stamps."""
    out: list[tuple[int, float, float]] = []
    for record in records:
        on = record.on
        if on is None:
            continue
        if out and out[-1][0] == on:
            out[-1] = (on, out[-1][1], record.stamp)
        else:
            out.append((on, record.stamp, record.stamp))
    return out


def settled_rmse(records: Sequence[SwitchRecord], windrow: int, settle: float = 0.3,
                 settle_heading: float = 0.03) -> float:
    """Look-ahead RMSE [m] on ``windrow`` over the frames the guidance is on it and the controller
    has steered onto it (the target within ``settle`` m of the tractor's axis, the windrow within
    ``settle_heading`` rad of its heading): following, as the guidance targets are measured."""
    errors = [r.error for r in records
              if r.on == windrow and abs(r.guidance) <= settle and abs(r.heading) <= settle_heading]
    return float(np.sqrt(np.mean(np.square(errors)))) if errors else math.nan


def guidance_while(records: Sequence[SwitchRecord], state: str) -> int:
    """How many frames in ``state`` gave guidance (none should while lost or switching)."""
    return sum(1 for r in records if r.state == state and math.isfinite(r.guidance))

