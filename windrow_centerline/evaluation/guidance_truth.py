"""Guidance against ground truth: frames from a bag or a simulated drive through the
detector and the Follower, offline; look-ahead error, jitter, windrow state.

Jitter is the frame-to-frame noise of the look-ahead error a controller would get: of the
tracked line, of the fused line, of each sensor's own line (see _jitter).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.pipeline import CloudPipeline
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.io.bagread import BagClouds
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.settings import DetectorSettings, GuidanceSettings
from windrow_centerline.sim.render import Renderer, frame_schedule
from windrow_centerline.sim.scenarios import Scenario, build
from windrow_centerline.sim.sensors import OusterModel, ZedModel
from windrow_centerline.sim.truth import lateral_at


@dataclass(frozen=True)
class GuidanceFrame:
    sensor: str
    stamp: float
    points: np.ndarray  # (..., 3) float32, sensor frame
    mount: RigidTransform  # target <- sensor
    truth: np.ndarray | None  # (K, 3) truth centre in the target frame
    motion: tuple[float, float] | None = None  # odometry: (forward speed m/s, yaw rate rad/s)
    alpha: np.ndarray | None = None  # colour alpha per point, if the cloud has colour


@dataclass(frozen=True, kw_only=True)
class GuidanceRecord:
    sensor: str
    stamp: float
    state: str
    lateral: float  # tracked look-ahead lateral; NaN while lost
    raw: float  # this frame's own centerline at the look-ahead; NaN without one
    fused: float  # the fused line at the look-ahead; NaN without one
    truth: float  # truth at the look-ahead; NaN where there is no windrow
    in_view: bool  # the truth has windrow inside the grid


def line_at(forward: np.ndarray, lateral: np.ndarray, at: float) -> float:
    """A centerline's lateral position at ``at`` (linear between rows, NaN outside them)."""
    if forward.size == 0 or not forward[0] - 1e-9 <= at <= forward[-1] + 1e-9:
        return float('nan')
    return float(np.interp(at, forward, lateral))


def windrow_in_grid(truth: np.ndarray, detector: DetectorSettings) -> bool:
    """Whether the truth centre (x lateral, y forward) crosses the grid."""
    centre = np.asarray(truth, dtype=np.float64).reshape(-1, 3)
    lateral, forward = (centre[:, 0], centre[:, 1]) if detector.forward_axis == ForwardAxis.Y else (centre[:, 1], centre[:, 0])
    inside = ((forward >= detector.forward_min) & (forward <= detector.forward_max)
              & (lateral >= detector.lateral_min) & (lateral <= detector.lateral_max))
    return bool(inside.any())


def lookahead_errors(lateral_by_stamp: dict[float, float], truths: dict[float, np.ndarray], distance: float,
                     stamps: Iterable[float]) -> np.ndarray:
    """Published look-ahead lateral minus the truth at ``distance``, for those of ``stamps`` that
    have both (e.g. the node's ~/guidance, recorded by stamp, against a slice's truth)."""
    errors = []
    for stamp in stamps:
        if stamp in lateral_by_stamp and stamp in truths:
            truth = lateral_at(truths[stamp], np.array([distance]))[0]
            if np.isfinite(truth):
                errors.append(lateral_by_stamp[stamp] - truth)
    return np.array(errors)


def follow(frames: Iterable[GuidanceFrame], detector: DetectorSettings, settings: GuidanceSettings,
           sensors: Sequence[str] = ('ouster', 'zed')) -> list[GuidanceRecord]:
    """Every frame through detector and Follower as the node does (received = stamp)."""
    pipeline = CloudPipeline(sensors, detector, settings)
    distance = settings.lookahead_distance
    out = []
    for frame in frames:
        if frame.motion is not None:
            pipeline.follower.track.on_odometry(*frame.motion, frame.stamp)
        processed = pipeline.process(frame.sensor, frame.points, frame.mount, frame.stamp, frame.stamp, with_ridge=False,
                                     alpha=frame.alpha)
        line, result = processed.detection.centerline, processed.follow
        truth = np.nan
        in_view = False
        if frame.truth is not None and frame.truth.shape[0] >= 2:
            truth = float(lateral_at(frame.truth, np.array([distance]))[0])
            in_view = windrow_in_grid(frame.truth, detector)
        out.append(GuidanceRecord(
            sensor=frame.sensor, stamp=frame.stamp, state=result.state,
            lateral=result.guidance.lateral if result.guidance else np.nan,
            raw=line_at(line.forward, line.lateral, distance),
            fused=line_at(result.fused.forward, result.fused.lateral, distance),
            truth=truth, in_view=in_view))
    return out


def bag_frames(bag: Path, urdf_path: Path | None = None, target_frame: str = 'base_link') -> Iterator[GuidanceFrame]:
    """The clouds of a bag in recording order, with their truth where the bag has it."""
    for cloud in BagClouds(bag, urdf_path, target_frame):
        yield GuidanceFrame(cloud.sensor, cloud.stamp, cloud.points, cloud.mount, cloud.truth, alpha=cloud.alpha)


def drive_motion(scenario: Scenario, t: float, step: float = 0.01) -> tuple[float, float]:
    """(forward speed, yaw rate) of the simulated tractor at ``t``, as odometry would give them."""
    before = scenario.drive.vehicle_to_world(t - step, scenario.surface)
    after = scenario.drive.vehicle_to_world(t + step, scenario.surface)
    forward = before.rotation @ np.array([0.0, 1.0, 0.0])
    turned = after.rotation @ np.array([0.0, 1.0, 0.0])
    sine = forward[0] * turned[1] - forward[1] * turned[0]  # z of forward x turned, in the ground plane
    yaw_rate = float(np.arctan2(sine, forward[:2] @ turned[:2])) / (2 * step)
    speed = float(np.linalg.norm(after.translation[:2] - before.translation[:2])) / (2 * step)
    return speed, yaw_rate


def scenario_frames(scenario: Scenario, rates: dict[str, float], seed: int = 0, ouster_columns: int = 512,
                    off: dict[str, float] | None = None, odometry: bool = False) -> Iterator[GuidanceFrame]:
    """A simulated drive rendered frame by frame (sensor rates in Hz; ``off``: sensor -> time it
    stops; ``odometry``: each frame carries the tractor's true speed and yaw rate)."""
    renderer = Renderer(scenario, {'ouster': OusterModel(columns=ouster_columns), 'zed': ZedModel()})
    rng = np.random.default_rng(seed)
    for scheduled in frame_schedule(scenario.seconds, rates, off):
        frame = renderer.render(scheduled.sensor, scheduled.time, rng)
        yield GuidanceFrame(frame.sensor, frame.time, xyz_view(frame.layout, frame.data), frame.mount, frame.truth.centre,
                    drive_motion(scenario, frame.time) if odometry else None, alpha_view(frame.layout, frame.data))


JITTER_WINDOW = 0.25  # [s] either side: slower change is the line moving, faster is noise


def _jitter(stamps: np.ndarray, errors: np.ndarray) -> float:
    """Frame-to-frame noise of a look-ahead error sequence: the RMS of its difference from its
    own mean over +-JITTER_WINDOW (works with the sensors' uneven interleaving)."""
    finite = np.isfinite(errors)
    stamps, errors = stamps[finite], errors[finite]
    if errors.size < 5:
        return float('nan')
    cumulative = np.concatenate(([0.0], np.cumsum(errors)))
    low = np.searchsorted(stamps, stamps - JITTER_WINDOW, side='left')
    high = np.searchsorted(stamps, stamps + JITTER_WINDOW, side='right')
    local_mean = (cumulative[high] - cumulative[low]) / (high - low)
    return float(np.sqrt(np.mean((errors - local_mean) ** 2)))


def guidance_summary(records: Sequence[GuidanceRecord], speed: float) -> dict:
    """Look-ahead error of the tracked line (and of each frame's own line), jitter, and the
    windrow state against the truth: detection where the windrow is in view, the travel
    (at ``speed``) from the windrow leaving the grid to 'lost', frames falsely not lost."""
    stamp = np.array([r.stamp for r in records])
    tracked = np.array([r.lateral for r in records]) - np.array([r.truth for r in records])
    raw = np.array([r.raw for r in records]) - np.array([r.truth for r in records])
    fused = np.array([r.fused for r in records]) - np.array([r.truth for r in records])
    in_view = np.array([r.in_view for r in records])
    lost = np.array([r.state == State.LOST for r in records])

    def rmse(values: np.ndarray) -> float:
        finite = values[np.isfinite(values)]
        return float(np.sqrt(np.mean(finite**2))) if finite.size else float('nan')

    # what a controller would get every frame: the fused line as it stands, or the tracked one;
    # or, without fusion, one sensor's own line
    jitter = {'fused': _jitter(stamp, fused), 'tracked': _jitter(stamp, tracked)}
    for sensor in sorted({r.sensor for r in records}):
        mine = np.array([r.sensor == sensor for r in records])
        jitter[f'{sensor}_line'] = _jitter(stamp[mine], raw[mine])
    # travel from the last frame with windrow in the grid to the final change to 'lost'
    # (negative: lost before the last hay left the grid, when too few rows were left)
    lost_after = float('nan')
    if in_view.any() and not in_view[-1]:
        last_in_view = int(np.flatnonzero(in_view)[-1])
        not_lost = np.flatnonzero(~lost)
        if lost[-1]:
            final_lost = int(not_lost[-1]) + 1 if not_lost.size else 0
            lost_after = float((stamp[final_lost] - stamp[last_in_view]) * speed)
        else:
            lost_after = float('inf')
    return {
        'frames': len(records),
        'lookahead_rmse': rmse(tracked),
        'lookahead_bias': float(np.nanmean(tracked)) if np.isfinite(tracked).any() else float('nan'),
        'lookahead_max': float(np.nanmax(np.abs(tracked))) if np.isfinite(tracked).any() else float('nan'),
        'raw_rmse': rmse(raw),
        'fused_rmse': rmse(fused),
        'jitter': jitter,
        'in_view_frames': int(in_view.sum()),
        'detected_share_in_view': float(np.mean(~lost[in_view])) if in_view.any() else float('nan'),
        'not_lost_without_windrow': int(np.sum(~lost & ~in_view)),
        'lost_after_m': lost_after,
    }


# The scenarios the guidance figures are given on; the neighbour is only in a wide grid.
DEFAULT_SET = ('straight', 'curve', 'offset', 'yawed', 'irregular', 'slope', 'gaps', 'end', 'headland', 'two-windrows')
# The look-ahead lateral RMSE target [m], on the scenarios but these (reported, without a target).
LOOKAHEAD_RMSE_TARGET = 0.015
UNTARGETED = ('headland', 'irregular', 'irregular_stress', 'empty')
WIDE: dict[str, dict[str, Any]] = {'two-windrows': {'x_min': -6.0, 'x_max': 6.0}}


def scenario_guidance(name: str, seconds: float, seed: int, rate: float, odometry: bool,
                      sensors: Sequence[str] = ('ouster', 'zed')) -> dict:
    """guidance_summary of one scenario driven with the default parameters by a rig of ``sensors``
    (of the simulated ouster and zed; ``('zed',)``: a stereo-only rig), each at ``rate`` Hz."""
    scenario = build(name, seconds, seed)
    records = follow(scenario_frames(scenario, {sensor: rate for sensor in sensors}, seed, odometry=odometry),
                     DetectorSettings(**WIDE.get(name, {})), GuidanceSettings(), tuple(sensors))
    return guidance_summary(records, scenario.drive.speed)


def bag_guidance(bag: Path) -> dict:
    """guidance_summary of a bag's clouds with the default parameters (travel at vehicle_speed)."""
    settings = GuidanceSettings()
    return guidance_summary(follow(bag_frames(bag), DetectorSettings(), settings), settings.vehicle_speed)
