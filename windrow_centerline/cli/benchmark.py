"""windrow_centerline_benchmark: milliseconds per stage, median and p90, per frame, beside the
reference node's C++ core built -O2 on the same points.

Stages: decode (serialized PointCloud2 to a points view, see cdr.py), transform (to the target
frame, cropped to the grid), filter (a stereo sensor's cloud filter, on the cropped points; the
raw ZED frame is the simulator's before the dataset's filter), grid, centroid (row centroids and
smoothing), ridge,
messages (Path, ridge cloud, markers). 'core' is decode to ridge; 'callback' is
the node's whole cloud callback including publishing, measured on a node in this
process with a subscriber attached; 'mount_check' the node's ground fit of the cloud for its mount
check, once a second, not in the core. A stereo frame is timed as the default settings run it:
lent the ground of the LiDAR frame of the same scene (stereo_ground_model lidar_rows).
'paper' is the core with the paper's settings; 'C++' the reference core (reference_core.cpp),
timed inside its own process. Each is timed in rounds taken in turn, so a machine that slows
down in between slows all of them alike. A second table gives each core less its centroid stage
over the C++ core: the part no faster centroid stage could take away.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import functools
import json
from pathlib import Path as FilePath
import sys
import time
from typing import Any

import numpy as np
import rclpy
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from windrow_centerline import params
from windrow_centerline.cli_support.arguments import params_file_values
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.cli_support.ros_life import run_ros_tool
from windrow_centerline.detection.mount_correction import cloud_ground
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation import reference_core
from windrow_centerline.evaluation.core_time import run_core
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.pipeline import CloudPipeline
from windrow_centerline.io.cdr import parse_pointcloud2
from windrow_centerline.io.cloud import CloudLayout, xyz_view
from windrow_centerline.io.files import write_atomically
from windrow_centerline.io.pcd import read_pcd
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.params import DEFAULT_SENSOR_FRAMES
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros import rclpy_messages as messages
from windrow_centerline.ros.node import WindrowCenterlineNode
from windrow_centerline.ros_tools.node_harness import Probe, stamp
from windrow_centerline.settings import DetectorSettings, GuidanceSettings
from windrow_centerline.sim.frames import sensor_cloud, zed_model_for
from windrow_centerline.sim.scenarios import build

PROG = 'windrow_centerline_benchmark'

STAGES = ('decode', 'transform', 'filter', 'grid', 'centroid', 'ridge', 'messages')
COLUMNS = (*STAGES, 'core', 'callback', 'mount_check', 'paper', 'C++')
# over the C++ core, paired per round: the cores, and each less its centroid stage
RATIOS = ('core', 'paper', 'core_without_centroid', 'paper_without_centroid')


@dataclass(frozen=True)
class BenchmarkFrame:
    name: str
    sensor: str
    layout: CloudLayout
    data: bytes
    urdf: str
    frame_id: str


def frames(real_dir: FilePath | None) -> list[BenchmarkFrame]:
    """The real frame pair (with ``real_dir``) and the full-size simulated ones."""
    out = []
    if real_dir is not None:
        urdf = str(real_dir / 'vario700_sensorrig_msa.urdf')
        for name, sensor, file in (('real Ouster', 'ouster', 'ouster_frame_000.pcd'),
                                   ('real ZED', 'zed', 'zed2i_frame_000.pcd')):
            cloud = read_pcd(real_dir / file)
            out.append(BenchmarkFrame(f'{name} ({cloud.layout.n_points} pts)', sensor, cloud.layout, cloud.data, urdf,
                             DEFAULT_SENSOR_FRAMES[sensor]))
    urdf = str(config_file(DEFAULT_URDF))
    scenario = build('straight', 2.0, seed=1)
    layout, data = sensor_cloud(scenario, 'ouster')
    out.append(BenchmarkFrame('sim Ouster 128x1024 (131072 pts)', 'ouster', layout, data, urdf, DEFAULT_SENSOR_FRAMES['ouster']))
    layout, data = sensor_cloud(scenario, 'zed', model=zed_model_for(230_000))
    out.append(BenchmarkFrame(f'sim ZED ({layout.n_points} pts)', 'zed', layout, data, urdf, DEFAULT_SENSOR_FRAMES['zed']))
    layout, data = sensor_cloud(scenario, 'zed', model=zed_model_for(230_000, raw=True))
    out.append(BenchmarkFrame(f'sim raw ZED ({layout.n_points} pts)', 'zed', layout, data, urdf, DEFAULT_SENSOR_FRAMES['zed']))
    return out


def pcd_frames(paths: list[FilePath], frame_id: str, urdf: str, sensor: str | None) -> list[BenchmarkFrame]:
    """Frames from PCD files whose points are in ``frame_id``; ``sensor``: whose settings they
    are detected with (default: the sensor that frame belongs to on the rig, else ouster)."""
    if sensor is None:
        sensor = next((name for name, frame in DEFAULT_SENSOR_FRAMES.items() if frame == frame_id), 'ouster')
    out = []
    for path in paths:
        cloud = read_pcd(path)
        out.append(BenchmarkFrame(f'{path.name} ({cloud.layout.n_points} pts)', sensor, cloud.layout, cloud.data, urdf, frame_id))
    return out


def percentiles(samples: list[float]) -> tuple[float, float]:
    return float(np.median(samples)), float(np.percentile(samples, 90))


def time_core(pipeline: CloudPipeline, sensor: str, raw: bytes, transform: RigidTransform, header: Header,
              repeats: int, samples: dict[str, list[float]], prefix: str = '') -> None:
    """Add to ``samples`` the milliseconds per stage of ``repeats`` runs of one serialized cloud
    through decode and the pipeline, and of building its messages; 'core' is decode to ridge
    points (the reference node's part: without the guidance stage). ``prefix`` names them."""
    for _ in range(repeats):
        timings: dict[str, float] = {}
        started = time.perf_counter()
        # stamped as the scene's LiDAR frame: a stereo frame is lent its ground (a LiDAR's own
        # frame only replaces what it keeps to lend)
        result, points = run_core(pipeline, sensor, raw, transform, 1.0, timings)
        detection = result.detection
        core_done = time.perf_counter()
        messages.serialized_centerline_path(detection.centerline, header.stamp, header.frame_id)
        messages.xyz_cloud(detection.ridge_points, header)
        MarkerArray(markers=messages.centerline_markers(sensor, 0, detection.centerline, header, 1.0))
        timings['messages'] = (time.perf_counter() - core_done) * 1e3
        timings['core'] = (core_done - started) * 1e3 - timings.pop('guidance')
        if not prefix:  # the node's mount check, once a second (not part of the core)
            checked = time.perf_counter()
            cloud_ground(points, transform, detection.centerline, pipeline.detector_settings)
            timings['mount_check'] = (time.perf_counter() - checked) * 1e3
        for stage, value in timings.items():
            samples.setdefault(prefix + stage, []).append(value)


def time_callback(samples: dict[str, list[float]], frame: BenchmarkFrame, raw: bytes, overrides: list,
                  lidar_first: tuple[str, bytes] | None, repeats: int) -> WindrowCenterlineNode:
    """Add 'callback': the node's whole cloud callback, with a subscriber on its outputs, after
    ``lidar_first`` (sensor, cloud) gave it a LiDAR ground to lend. Returns the node, destroyed."""
    node = WindrowCenterlineNode(parameter_overrides=[Parameter('urdf_file', value=frame.urdf), *overrides])
    listener = Probe({frame.sensor: '/unused'}, probe_name='benchmark_listener')
    if lidar_first is not None:
        node.on_cloud(lidar_first[0], lidar_first[1])  # the LiDAR ground to lend, same stamp
    samples['callback'] = []
    for _ in range(repeats):
        started = time.perf_counter()
        node.on_cloud(frame.sensor, raw)
        samples['callback'].append((time.perf_counter() - started) * 1e3)
    listener.destroy_node()
    node.destroy_node()
    return node


def node_overrides(values: dict, sensor: str) -> list:
    """The node parameters for ``values`` (detector values of a params file), with ``sensor``
    among its sensors."""
    out = [Parameter(name, value=list(value) if isinstance(value, (list, tuple)) else value)
           for name, value in values.items()]
    sensors = list(params.SPECS['sensors'].default)
    if sensor not in sensors:
        out.append(Parameter('sensors', value=[*sensors, sensor]))
    return out


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--real', type=FilePath, metavar='DIR', help='folder with the real PCD frames and URDFs')
    parser.add_argument('--pcd', type=FilePath, action='append', default=[], metavar='FILE',
                        help='time this PCD cloud instead of the built-in frames (repeatable)')
    parser.add_argument('--frame', metavar='FRAME', help="the frame the --pcd cloud's points are in (its frame_id)")
    parser.add_argument('--urdf', type=FilePath, metavar='URDF', help='rig URDF for --pcd (default: the packaged rig)')
    parser.add_argument('--sensor', metavar='NAME',
                        help='whose settings a --pcd cloud is detected with (default: by --frame, else ouster)')
    parser.add_argument('--params', type=FilePath, metavar='YAML', help="node params file: the detector's settings")
    parser.add_argument('--repeats', type=int, default=300, help='runs per figure (default 300)')
    parser.add_argument('--rounds', type=int, default=3, help='rounds the runs are taken in, in turn (default 3)')
    parser.add_argument('--no-reference', action='store_true', help='leave out the C++ reference core')
    parser.add_argument('--json', type=FilePath, help='also write the figures here')
    args = parser.parse_args(argv)
    if args.pcd and not args.frame:
        parser.error("--pcd needs --frame: the frame its points are in (its header.frame_id), e.g. os_sensor")
    if args.repeats < 1 or args.rounds < 1:
        parser.error('--repeats and --rounds must be at least 1')
    return args


@dataclass(frozen=True, kw_only=True)
class Plan:
    """What a benchmark run times: the frames with their mounts, the settings, the C++ core."""

    values: dict  # the detector values of --params
    settings: DetectorSettings
    paper: DetectorSettings  # the paper's method on the same grid, as the C++ core runs it
    frames: list[BenchmarkFrame]
    mounts: list[RigidTransform]
    program: FilePath | None  # the C++ core, built; None: left out
    why_not: str  # why it was left out ('' when built)
    per_round: int
    rounds: int


def plan_of(args: argparse.Namespace) -> Plan:
    """The run the arguments ask for; WindrowError names a file or frame that is wrong."""
    values = params_file_values(args.params) if args.params else {}
    paper = DetectorSettings.paper(**{k: v for k, v in values.items() if k in reference_core.GRID_VALUES})
    if args.pcd:
        urdf = str(args.urdf or config_file(DEFAULT_URDF))
        chosen = pcd_frames(args.pcd, args.frame, urdf, args.sensor) + (frames(args.real) if args.real else [])
    else:
        chosen = frames(args.real)
    mounts = [load_urdf(frame.urdf).transform('base_link', frame.frame_id) for frame in chosen]
    program, why_not = (None, 'left out (--no-reference)') if args.no_reference else reference_core.build()
    return Plan(values=values, settings=DetectorSettings.from_values(values), paper=paper, frames=chosen, mounts=mounts,
                program=program, why_not=why_not or '',
                per_round=max(1, args.repeats // args.rounds), rounds=args.rounds)


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    try:
        plan = plan_of(args)
    except WindrowError as err:
        return refuse(PROG, err)
    return run_ros_tool(PROG, functools.partial(run_benchmark, plan, args.json))


def run_benchmark(plan: Plan, json_path: FilePath | None) -> int:
    """Every frame timed, a line of the table each; the ratios to the C++ core; the JSON."""
    rclpy.logging.set_logger_level('windrow_centerline', rclpy.logging.LoggingSeverity.WARN)
    print(f'{plan.per_round * plan.rounds} repeats in {plan.rounds} rounds; milliseconds, median / p90; '
          f'C++: the reference core -O2 ({plan.why_not or "built here"})\n')
    print(f"{'frame':32s}" + ''.join(f'{s:>14s}' for s in COLUMNS) + f"{'core/C++':>10s}{'paper/C++':>10s}")
    sensors = tuple(dict.fromkeys((*params.SPECS['sensors'].default, *(frame.sensor for frame in plan.frames))))
    lidar_of_scene: dict[str, tuple[str, bytes, CloudPipeline]] = {}  # by URDF: the scene's LiDAR frame
    results: dict[str, dict[str, Any]] = {}
    for frame, transform in zip(plan.frames, plan.mounts):
        name, figures, line = time_frame(plan, frame, transform, sensors, lidar_of_scene)
        results[name] = figures
        print(f'{name:32s}' + line)
    print_ratios(results)
    if plan.program is None:
        print(f'\nC++ reference: {plan.why_not}')
    if json_path:
        write_atomically(json_path, json.dumps(results, indent=2) + "\n")
    return 0


def time_frame(plan: Plan, frame: BenchmarkFrame, transform: RigidTransform, sensors: tuple[str, ...],
               lidar_of_scene: dict[str, tuple[str, bytes, CloudPipeline]]) -> tuple[str, dict[str, Any], str]:
    """One frame's stages, core, callback, paper and C++ times: (its name, its figures, its table line).
    A LiDAR frame's pipeline is kept in ``lidar_of_scene`` to lend its ground to its scene's stereo frames."""
    msg = messages.cloud_message(frame.layout, frame.data, Header(stamp=stamp(1.0), frame_id=frame.frame_id))
    raw = serialize_message(msg)  # what the node's raw subscription hands it
    header = Header(stamp=msg.header.stamp, frame_id='base_link')
    guidance = GuidanceSettings()
    stereo = frame.sensor in plan.settings.stereo_sensors
    if not stereo:  # its timing runs below keep its ground for the scene's stereo frames
        lidar_of_scene[frame.urdf] = (frame.sensor, raw, CloudPipeline(sensors, plan.settings, guidance))
    scene = lidar_of_scene.get(frame.urdf)
    pipeline = scene[2] if scene is not None else CloudPipeline(sensors, plan.settings, guidance)
    paper_pipeline = CloudPipeline(sensors, plan.paper, guidance)
    samples: dict[str, list[float]] = {}
    reference = None
    for _ in range(plan.rounds):
        time_core(pipeline, frame.sensor, raw, transform, header, plan.per_round, samples)
        time_core(paper_pipeline, frame.sensor, raw, transform, header, plan.per_round, samples, prefix='paper ')
        if plan.program is not None:
            reference = reference_core.run(plan.program, xyz_view(frame.layout, frame.data), transform, plan.paper,
                                           plan.per_round)
            samples.setdefault('C++', []).extend(reference.times_ms)
    samples = _without_centroid(samples)
    node = time_callback(samples, frame, raw, node_overrides(plan.values, frame.sensor),
                         (scene[0], scene[1]) if stereo and scene is not None else None, plan.per_round * plan.rounds)
    name = frame.name
    if stereo and not (pipeline.lender.lent_last and node.pipeline.lender.lent_last):
        name += ' (no LiDAR ground lent)'
    figures = {stage: percentiles(values) for stage, values in samples.items()}
    results: dict[str, Any] = {stage: {'median_ms': m, 'p90_ms': p} for stage, (m, p) in figures.items()}
    line = ''.join(f'{figures[s][0]:7.3f}/{figures[s][1]:<6.3f}' if s in figures else f"{'-':>14s}" for s in COLUMNS)
    if reference is not None:
        # the ratios per round, so a change of the machine's pace between rounds cancels out
        ratio = {key: _paired_ratio(samples[key], samples['C++'], plan.rounds) for key in RATIOS}
        results['ratio_to_reference'] = ratio
        results['reference_agrees_m'] = _agreement(paper_pipeline, frame, raw, transform, reference)
        line += f"{ratio['core']:9.2f}x{ratio['paper']:9.2f}x"
    return name, results, line


def _without_centroid(samples: dict[str, list[float]]) -> dict[str, list[float]]:
    """Each run's core less its centroid stage (what no faster centroid stage could take away); the
    paper's core as 'paper', its stages left out."""
    samples['core_without_centroid'] = list(np.subtract(samples['core'], samples['centroid']))
    samples['paper_without_centroid'] = list(np.subtract(samples['paper core'], samples['paper centroid']))
    samples['paper'] = samples.pop('paper core')
    return {k: v for k, v in samples.items() if not k.startswith('paper ')}


def print_ratios(results: dict[str, dict[str, Any]]) -> None:
    ratios = {name: figures['ratio_to_reference'] for name, figures in results.items()
              if 'ratio_to_reference' in figures}
    if ratios:
        print('\nThe core less its centroid stage, over the C++ core (what a faster centroid stage leaves)\n'
              f"{'frame':32s}{'defaults':>13s}{'paper':>13s}")
        for name, ratio in ratios.items():
            print(f"{name:32s}{ratio['core_without_centroid']:12.2f}x{ratio['paper_without_centroid']:12.2f}x")


def _paired_ratio(ours: list[float], reference: list[float], rounds: int) -> float:
    """Median over the rounds of (our median / the reference's median) in that round."""
    ours_rounds, reference_rounds = np.array_split(np.asarray(ours), rounds), np.array_split(np.asarray(reference), rounds)
    return float(np.median([np.median(a) / np.median(b) for a, b in zip(ours_rounds, reference_rounds)]))


def _agreement(pipeline: CloudPipeline, frame: BenchmarkFrame, raw: bytes, transform: RigidTransform,
               reference: reference_core.ReferenceRun) -> float | None:
    """Largest distance [m] between the paper settings' centerline and the C++ core's on this
    frame (None: not the same rows): the two run the same method, so this is a check."""
    cloud = parse_pointcloud2(raw)
    line = pipeline.process(frame.sensor, xyz_view(cloud.layout, cloud.data), transform, 1.0,
                            time.monotonic()).detection.centerline.xyz()
    if line.shape != reference.line.shape:
        return None
    return float(np.abs(line - reference.line).max()) if line.size else 0.0


if __name__ == '__main__':
    sys.exit(main())
