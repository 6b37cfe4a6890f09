"""Accuracy of detector settings on the simulated scenarios: each scenario rendered once per seed
(both sensors), every candidate settings scored against the truth on the same frames, and the
seeds' errors pooled per scenario and over the set."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from windrow_centerline.detection.lending import GroundLender
from windrow_centerline.evaluation.metrics import FrameErrors, rmse_difference, rmse_spread, seed_squares
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.params import FILTER_PARAMETERS, SPECS
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.render import Renderer
from windrow_centerline.sim.scenarios import Scenario, build
from windrow_centerline.sim.sensors import OusterModel, SurfaceSampler, ZedModel

# How a scenario is observed: its sensor models, the same with the ZED's raw cloud (before the
# dataset's filter, lens artifacts and all), the same with the ZED's depth exact (no disparity
# error: what its view and sampling alone cost), or the true surface itself (the method's own error).
OBSERVATIONS = ('sensors', 'raw_stereo', 'exact_depth', 'perfect')
SENSORS = ('ouster', 'zed')  # the LiDAR first: it lends its ground to the stereo camera

PAPER = DetectorSettings.paper()
IMPROVED = DetectorSettings()  # the defaults: points centroid, quadratic fit, LiDAR row_line / stereo lidar_rows
# the defaults with one thing changed: the cell centroid; one ground model for both sensors; no edge tilt
CANDIDATES = {'paper': PAPER, 'cells': DetectorSettings(row_centroid='cells'),
              'grid_slope': DetectorSettings(ground_model='grid_slope', stereo_ground_model='grid_slope'),
              'row_line': DetectorSettings(stereo_ground_model='row_line'),
              'no_edge_tilt': DetectorSettings(edge_ground_tilt=False), 'default': IMPROVED}
DEFAULT_SET = ('straight', 'offset', 'yawed', 'curve', 'irregular', 'slope', 'irregular_stress')
# Scenarios reported without a target: a windrow lumpier than a real one measured.
UNTARGETED = ('irregular_stress',)


def targeted(names: Sequence[str]) -> list[str]:
    """Of the scenarios ``names``, those with a target (not UNTARGETED), in order."""
    return [name for name in names if name not in UNTARGETED]


def score_scenario(job: tuple[str, float, int, int, str, tuple[DetectorSettings, ...], dict[str, float | None]]
         ) -> tuple[tuple[str, int], list]:
    """One (scenario, seed) job: (scenario name, seconds, seed, frames, observation, the candidate
    settings, build's irregularity arguments) -> ((name, seed), one {sensor: FrameErrors} per candidate)."""
    name, seconds, seed, frames, observation, candidates, irregularity = job
    return (name, seed), scenario_frame_errors(build(name, seconds, seed, **irregularity), list(candidates),
                                               np.linspace(0, seconds, frames), seed, observation=observation)


def pooled(results: dict[tuple[str, int], list], names: Sequence[str], seeds: list[int]) -> list[dict[str, dict]]:
    """Per candidate, {sensor: FrameErrors.summary} over the frames of all ``seeds`` of the
    scenarios ``names`` (with 'bands': per distance band; 'rmse_spread': how far the RMSE moves
    over the seeds drawn again)."""
    out = []
    for index in range(len(results[names[0], seeds[0]])):
        per_sensor = {}
        for sensor in ('ouster', 'zed'):
            frames = FrameErrors()
            for seed in seeds:
                for name in names:
                    frames.extend(results[name, seed][index][sensor])
            per_sensor[sensor] = {**frames.summary(len(frames.errors)),
                                  'rmse_spread': rmse_spread(squares_of(results, names, seeds, index, sensor))}
        out.append(per_sensor)
    return out


def squares_of(results: dict[tuple[str, int], list], names: Sequence[str], seeds: list[int], index: int,
               sensor: str) -> np.ndarray:
    """seed_squares of candidate ``index``'s ``sensor`` errors on the scenarios ``names``, one row
    per seed (a seed's scenarios drawn again together)."""
    return seed_squares([[e for name in names for e in results[name, seed][index][sensor].errors] for seed in seeds])


def against_default(results: dict[tuple[str, int], list], names: list[str], seeds: list[int],
                    labels: list[str]) -> dict[str, dict[str, dict[str, dict]]]:
    """Per candidate but 'default' (which must be among ``labels``), sensor and scenario: its
    RMSE minus the defaults' on the same frames, with the spread of that over the seeds drawn
    again for both (rmse_difference)."""
    reference = labels.index('default')
    return {label: {sensor: {name: rmse_difference(squares_of(results, [name], seeds, index, sensor),
                                                   squares_of(results, [name], seeds, reference, sensor))
                             for name in names}
                    for sensor in ('ouster', 'zed')}
            for index, label in enumerate(labels) if index != reference}


def scenario_frame_errors(scenario: Scenario, settings_list: Sequence[DetectorSettings], times: Sequence[float] | np.ndarray,
                          seed: int = 0, urdf_path: str | Path | None = None,
                          observation: str = 'sensors') -> list[dict[str, FrameErrors]]:
    """Simulate ``scenario`` at ``times`` and score each DetectorSettings against the truth:
    one {sensor: FrameErrors} per settings. Frames are rendered once and shared.

    ``observation``: ``sensors`` renders each sensor's cloud (``raw_stereo``: the ZED's raw,
    ZedModel.raw; ``exact_depth``: the ZED without disparity error); ``perfect`` gives both
    sensors' settings the true surface sampled densely (SurfaceSampler): the method's own error."""
    if observation not in OBSERVATIONS:
        msg = f"observation '{observation}' is not one of {', '.join(OBSERVATIONS)}"
        raise ValueError(msg)
    zed = ZedModel(raw=observation == 'raw_stereo')
    if observation == 'exact_depth':
        zed = replace(zed, disparity_noise_px=0.0)
    renderer = Renderer(scenario, {'ouster': OusterModel(), 'zed': zed},
                        load_urdf(urdf_path or config_file(DEFAULT_URDF)))
    rng = np.random.default_rng(seed)
    errors = [{sensor: FrameErrors() for sensor in SENSORS} for _ in settings_list]
    lenders = [GroundLender() for _ in settings_list]
    for t in times:
        if observation == 'perfect':
            vehicle, truth = renderer.pose(float(t))
            surface_points = SurfaceSampler().sample(scenario.surface, vehicle, rng)
        for sensor in SENSORS:
            if observation == 'perfect':
                points, mount, alpha = surface_points, RigidTransform.identity(), None
            else:
                frame = renderer.render(sensor, float(t), rng)
                points, mount, truth = xyz_view(frame.layout, frame.data), frame.mount, frame.truth
                alpha = alpha_view(frame.layout, frame.data)
            grids: dict = {}  # the candidates with the same grid share the frame's points, grid and grounds
            for index, settings in enumerate(settings_list):
                line = lenders[index].detect(points, mount, settings, sensor, float(t), with_ridge=False,
                                             alpha=alpha, grids=grids).centerline
                errors[index][sensor].add(line.xyz(), truth.centre, line.crest)
    return errors


def scenario_errors(scenario: Scenario, settings_list: Sequence[DetectorSettings], times: Sequence[float],
                    seed: int = 0, urdf_path: str | Path | None = None,
                    observation: str = 'sensors') -> list[dict[str, dict]]:
    """As scenario_frame_errors, summarised: one {sensor: FrameErrors.summary} per settings."""
    errors = scenario_frame_errors(scenario, settings_list, times, seed, urdf_path, observation)
    return [{sensor: frames.summary(len(times)) for sensor, frames in e.items()} for e in errors]


def changed_values(settings: DetectorSettings) -> dict:
    """The settings' values that differ from the defaults (what the JSON names a candidate by)."""
    values = {item.name: getattr(settings, item.name) for item in fields(settings)  # not the cached figures
              if item.name in SPECS}
    changed = {k: v for k, v in values.items() if getattr(IMPROVED, k) != v}
    for sensor, cloud_filter in settings.filters:  # as the per sensor parameters that differ
        default = IMPROVED.filter_of(sensor)
        changed.update({f'{sensor}.{name}': getattr(cloud_filter, key) for name, key in FILTER_PARAMETERS.items()
                        if getattr(cloud_filter, key) != getattr(default, key)})
    return changed
