"""windrow_centerline_benchmark: milliseconds per stage, median and p90, per frame kind.

Stages: decode (serialized PointCloud2 to a points view, see cdr.py), transform (to the target
frame, cropped to the grid), grid, centroid (row centroids and smoothing), ridge,
messages (Path, ridge cloud, markers). 'core' is decode to ridge; 'callback' is
the node's whole cloud callback including publishing, measured on a node in this
process with a subscriber attached. A stereo frame is timed as the default settings run it:
lent the ground of the LiDAR frame of the same scene (stereo_ground_model lidar_rows).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path as FilePath
import sys
import time
from typing import TYPE_CHECKING

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.files import write_atomically
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.params import DEFAULT_SENSOR_FRAMES, DetectorSettings, GuidanceSettings
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import apply_loopback_environment
from windrow_centerline.sim.frames import sensor_frame, zed_model_for
from windrow_centerline.sim.scenarios import build

if TYPE_CHECKING:  # rclpy and the node are imported once the DDS environment is set
    from std_msgs.msg import Header

    from windrow_centerline.guidance.pipeline import CloudPipeline
    from windrow_centerline.ros.node import WindrowCenterlineNode

STAGES = ('decode', 'transform', 'grid', 'centroid', 'ridge', 'messages')


def frames(real_dir: FilePath | None) -> list[tuple[str, str, object, bytes, str]]:
    """(name, sensor, layout, data, urdf) of every frame to time."""
    out = []
    if real_dir is not None:
        from windrow_centerline.io.pcd import read_pcd  # noqa: PLC0415

        urdf = str(real_dir / 'vario700_sensorrig_msa.urdf')
        for name, sensor, file in (('real Ouster', 'ouster', 'ouster_frame_000.pcd'),
                                   ('real ZED', 'zed', 'zed2i_frame_000.pcd')):
            cloud = read_pcd(real_dir / file)
            out.append((f'{name} ({cloud.layout.n_points} pts)', sensor, cloud.layout, cloud.data, urdf))
    urdf = str(config_file(DEFAULT_URDF))
    scenario = build('straight', 2.0, seed=1)
    layout, data = sensor_frame(scenario, 'ouster')
    out.append(('sim Ouster 128x1024 (131072 pts)', 'ouster', layout, data, urdf))
    layout, data = sensor_frame(scenario, 'zed', model=zed_model_for(230_000))
    out.append((f'sim ZED ({layout.n_points} pts)', 'zed', layout, data, urdf))
    return out


def percentiles(samples: list[float]) -> tuple[float, float]:
    return float(np.median(samples)), float(np.percentile(samples, 90))


def time_core(pipeline: CloudPipeline, sensor: str, raw: bytes, transform: RigidTransform, header: Header,
              repeats: int) -> dict[str, list[float]]:
    """Milliseconds per stage of ``repeats`` runs of one serialized cloud through decode and the
    pipeline, and of building its messages; 'core' is decode to ridge points (the reference
    node's part: without the guidance stage)."""
    from visualization_msgs.msg import MarkerArray  # noqa: PLC0415

    from windrow_centerline.io.cdr import parse_pointcloud2  # noqa: PLC0415
    from windrow_centerline.io.cloud import xyz_view  # noqa: PLC0415
    from windrow_centerline.ros import messages  # noqa: PLC0415

    samples: dict[str, list[float]] = {s: [] for s in (*STAGES, 'core')}
    for _ in range(repeats):
        timings: dict[str, float] = {}
        started = time.perf_counter()
        cloud = parse_pointcloud2(raw)
        points = xyz_view(cloud.layout, cloud.data)
        timings['decode'] = (time.perf_counter() - started) * 1e3
        # stamped as the scene's LiDAR frame: a stereo frame is lent its ground (a LiDAR's own
        # frame only replaces what it keeps to lend)
        detection = pipeline.process(sensor, points, transform, 1.0, time.monotonic(), timings=timings).detection
        core_done = time.perf_counter()
        messages.centerline_path(detection.centerline, header)
        messages.xyz_cloud(detection.ridge_points, header)
        MarkerArray(markers=messages.centerline_markers(sensor, 0, detection.centerline, header, 1.0))
        timings['messages'] = (time.perf_counter() - core_done) * 1e3
        timings['core'] = (core_done - started) * 1e3 - timings.pop('guidance')
        for stage, value in timings.items():
            samples[stage].append(value)
    return samples


def time_callback(samples: dict[str, list[float]], sensor: str, raw: bytes, urdf: str,
                  lidar_first: tuple[str, bytes] | None, repeats: int) -> WindrowCenterlineNode:
    """Add 'callback': the node's whole cloud callback, with a subscriber on its outputs, after
    ``lidar_first`` (sensor, cloud) gave it a LiDAR ground to lend. Returns the node, destroyed."""
    from rclpy.parameter import Parameter  # noqa: PLC0415

    from windrow_centerline.ros.harness import Probe  # noqa: PLC0415
    from windrow_centerline.ros.node import WindrowCenterlineNode  # noqa: PLC0415

    node = WindrowCenterlineNode(parameter_overrides=[Parameter('urdf_file', value=urdf)])
    listener = Probe({sensor: '/unused'}, probe_name='benchmark_listener')
    if lidar_first is not None:
        node.on_cloud(node.sensors[lidar_first[0]], lidar_first[1])  # the LiDAR ground to lend, same stamp
    samples['callback'] = []
    for _ in range(repeats):
        started = time.perf_counter()
        node.on_cloud(node.sensors[sensor], raw)
        samples['callback'].append((time.perf_counter() - started) * 1e3)
    listener.destroy_node()
    node.destroy_node()
    return node


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='windrow_centerline_benchmark', description=__doc__.split('\n')[0])
    parser.add_argument('--real', type=FilePath, metavar='DIR', help='folder with the real PCD frames and URDFs')
    parser.add_argument('--repeats', type=int, default=300)
    parser.add_argument('--json', type=FilePath, help='also write the figures here')
    args = parser.parse_args(argv)
    apply_loopback_environment()
    from windrow_centerline.ros.process import tune_process  # noqa: PLC0415

    tune_process()
    import rclpy  # noqa: PLC0415
    from rclpy.serialization import serialize_message  # noqa: PLC0415
    from std_msgs.msg import Header  # noqa: PLC0415

    from windrow_centerline.guidance.pipeline import CloudPipeline  # noqa: PLC0415
    from windrow_centerline.ros import messages  # noqa: PLC0415
    from windrow_centerline.ros.harness import stamp  # noqa: PLC0415

    rclpy.init()
    rclpy.logging.set_logger_level('windrow_centerline', rclpy.logging.LoggingSeverity.WARN)
    settings = DetectorSettings()
    results = {}
    guidance = GuidanceSettings()
    lidar_of_scene: dict[str, tuple[str, bytes, CloudPipeline]] = {}  # by URDF: the scene's LiDAR frame
    print(f'{args.repeats} repeats; milliseconds, median / p90\n')
    print(f"{'frame':32s}" + ''.join(f'{s:>14s}' for s in (*STAGES, 'core', 'callback')))
    for name, sensor, layout, data, urdf in frames(args.real):
        frame_id = DEFAULT_SENSOR_FRAMES[sensor]
        transform = load_urdf(urdf).transform('base_link', frame_id)
        msg = messages.cloud_message(layout, data, Header(stamp=stamp(1.0), frame_id=frame_id))
        raw = serialize_message(msg)  # what the node's raw subscription hands it
        header = Header(stamp=msg.header.stamp, frame_id='base_link')
        stereo = sensor in settings.stereo_sensors
        if not stereo:  # its timing runs below keep its ground for the scene's stereo frames
            lidar_of_scene[urdf] = (sensor, raw, CloudPipeline(('ouster', 'zed'), settings, guidance))
        lidar, lidar_raw, pipeline = lidar_of_scene.get(urdf, (None, None, CloudPipeline(('ouster', 'zed'), settings,
                                                                                          guidance)))
        samples = time_core(pipeline, sensor, raw, transform, header, args.repeats)
        node = time_callback(samples, sensor, raw, urdf, (lidar, lidar_raw) if stereo and lidar else None,
                             args.repeats)
        if stereo and not (pipeline.lender.lent_last and node.pipeline.lender.lent_last):
            name += ' (no LiDAR ground lent)'
        figures = {stage: percentiles(values) for stage, values in samples.items()}
        results[name] = {stage: {'median_ms': m, 'p90_ms': p} for stage, (m, p) in figures.items()}
        print(f'{name:32s}' + ''.join(f'{figures[s][0]:7.3f}/{figures[s][1]:<6.3f}' for s in (*STAGES, 'core', 'callback')))
    rclpy.try_shutdown()
    if args.json:
        write_atomically(args.json, json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == '__main__':
    sys.exit(main())
