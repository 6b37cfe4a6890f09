"""windrow_centerline_demo: the node on a built-in scene (or the real frames), end to end.

Starts the node in its own process on loopback DDS, publishes an Ouster-layout and
a ZED-layout cloud of a generated windrow (or of the real PCD frames with --real),
and prints what the node answered: per row the centerline of each sensor against
the truth, the agreement score and the node's processing time.
"""

from __future__ import annotations

import argparse
from pathlib import Path as FilePath
import sys
import time

import numpy as np

from windrow_centerline import params
from windrow_centerline.dds import apply_loopback_environment, loopback_environment
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.synthetic import RidgeScene, into_sensor, ouster_cloud, zed_cloud
from windrow_centerline.urdf import load_urdf

SENSOR_FRAMES = {'ouster': 'os_sensor', 'zed': 'zed_left_camera_frame'}
REAL_FILES = {'ouster': 'ouster_frame_000.pcd', 'zed': 'zed2i_frame_000.pcd'}
REAL_URDF = 'vario700_sensorrig_msa.urdf'
# A gently curving windrow 0.3 m right of the tractor, 1.6 m wide and 0.4 m high.
DEMO_SCENE = RidgeScene(offset=0.3, heading=0.02, curvature=0.004, width=1.6, height=0.4, ground_noise=0.01)


def generated_clouds(urdf_path: str, seed: int) -> dict[str, tuple]:
    tree = load_urdf(urdf_path)
    rng = np.random.default_rng(seed)
    clouds = {}
    for sensor, n_points, pack in (('ouster', 100_000, ouster_cloud), ('zed', 66_000, zed_cloud)):
        frame = SENSOR_FRAMES[sensor]
        points = into_sensor(DEMO_SCENE.scatter(n_points, rng), tree.transform('base_link', frame))
        clouds[sensor] = (*pack(points), frame)
    return clouds


def real_clouds(folder: FilePath) -> dict[str, tuple]:
    from windrow_centerline.pcd import read_pcd  # noqa: PLC0415

    clouds = {}
    for sensor, name in REAL_FILES.items():
        cloud = read_pcd(folder / name)
        clouds[sensor] = (cloud.layout, cloud.data, SENSOR_FRAMES[sensor])
    return clouds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='windrow_centerline_demo', description=__doc__.split('\n')[0])
    parser.add_argument('--real', type=FilePath, metavar='DIR',
                        help='folder with ouster_frame_000.pcd, zed2i_frame_000.pcd and the msa URDF')
    parser.add_argument('--frames', type=int, default=10, help='clouds per sensor (default 10)')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    apply_loopback_environment()
    import rclpy  # noqa: PLC0415 (after the DDS environment is set)

    from windrow_centerline.ros.harness import NodeProcess, Probe  # noqa: PLC0415

    if args.real:
        urdf_path = str(args.real / REAL_URDF)
        clouds = real_clouds(args.real)
        truth = None
        print(f'real frames from {args.real}, extrinsics {urdf_path}')
    else:
        urdf_path = str(config_file(DEFAULT_URDF))
        clouds = generated_clouds(urdf_path, args.seed)
        truth = DEMO_SCENE
        print('generated windrow: centre 0.30 m right of the tractor, curving right; '
              'Ouster 128 x 1024 and ZED 66k-point clouds')
    topics = {s: params.sensor_topic_default(s) for s in clouds}
    rclpy.init()
    probe = Probe(topics, probe_name='windrow_demo')
    with NodeProcess(['-p', f'urdf_file:={urdf_path}'], env=loopback_environment()) as node:
        if not probe.wait_for_node(30.0, node):
            print('the node did not come up:\n' + node.log(), file=sys.stderr)
            return 1
        for frame in range(args.frames):
            for sensor, (layout, data, frame_id) in clouds.items():
                probe.publish_cloud(sensor, layout, data, frame_id, 1000.0 + frame * 0.1)
            probe.spin_for(0.1)
        probe.spin_until(lambda: all(len(probe.paths[s]) >= args.frames for s in clouds), 10.0)
        probe.spin_until(lambda: len(probe.diagnostics) > 0 and probe.latest_diagnostics('zed') is not None
                         and probe.latest_diagnostics('zed')[2].get('messages_processed') != '0', 3.0)
        diagnostics = {s: probe.latest_diagnostics(s) for s in clouds}
    ok = report(probe, clouds, truth, diagnostics, args.frames)
    probe.destroy_node()
    rclpy.try_shutdown()
    return 0 if ok else 1


def report(probe, clouds, truth, diagnostics, frames: int) -> bool:
    ok = True
    lines = {}
    for sensor in clouds:
        answered = len(probe.paths[sensor])
        ok &= answered == frames
        if not answered:
            print(f'{sensor}: no centerline received')
            continue
        path = probe.paths[sensor][-1][1]
        lines[sensor] = np.array([[p.pose.position.x, p.pose.position.y] for p in path.poses])
        diag = diagnostics.get(sensor)
        timing = f"{diag[2].get('processing_ms_mean')} ms mean, {diag[2].get('processing_ms_max')} ms max" if diag else 'n/a'
        print(f'{sensor}: {answered}/{frames} clouds answered; node processing {timing}')
    print('\n forward [m] | ' + ' | '.join(f'{s} lateral [m]' for s in lines) + (' | truth [m]' if truth else ''))
    rows = sorted({round(y, 3) for line in lines.values() for y in line[:, 1]})
    errors = []
    for y in rows:
        cells = []
        for line in lines.values():
            match = line[np.isclose(line[:, 1], y)]
            cells.append(f'{match[0, 0]:+.3f}' if match.size else '   -  ')
            if match.size and truth is not None:
                errors.append(match[0, 0] - float(truth.centre(y)))
        true = f' | {float(truth.centre(y)):+.3f}' if truth is not None else ''
        print(f'   {y:5.1f}     | ' + ' | '.join(f'{c:>14}' for c in cells) + true)
    if probe.agreement:
        print(f'\nagreement (paper score, 1 = identical): {probe.agreement[-1]:.3f}')
    if errors:
        rmse = float(np.sqrt(np.mean(np.square(errors))))
        print(f'lateral error against the truth: RMSE {rmse * 100:.1f} cm, max {np.max(np.abs(errors)) * 100:.1f} cm')
        ok &= rmse < 0.10
    print('\nOK' if ok else '\nFAILED: see above')
    return ok


if __name__ == '__main__':
    sys.exit(main())
