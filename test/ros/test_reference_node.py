"""The node run the way the reference C++ node is run: one process per sensor in /ouster and /zed,
its topic parameters, its outputs and QoS, and its agreement analyzer listening."""

from __future__ import annotations

from dataclasses import asdict
import json
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest

from windrow_centerline import topics
from windrow_centerline.evaluation.bags import PAIR_MAX_DIFF, analyzer_score
from windrow_centerline.io.bagread import (
    CLOUD_TYPE,
    connections_of,
    header_stamp,
    open_reader,
    pair_by_time,
    raw_messages,
)
from windrow_centerline.io.cloud import XYZ_FIELDS, XYZ_POINT_STEP, CloudLayout, decode_xyz
from windrow_centerline.io.message_builders import REFERENCE_MARKER_NAMESPACES
from windrow_centerline.io.pcd import read_pcd
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.ros_tools.node_harness import stamp, stamp_seconds
from windrow_centerline.settings import DetectorSettings

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'detection'))
from reference_port import reference_centerline

PAPER_PARAMS = str(config_file('windrow_centerline_paper.yaml'))
INPUTS = {'ouster': topics.OUSTER_TOPIC, 'zed': topics.ZED_TOPIC}
REAL_FRAMES = {'ouster': ('ouster_frame_000.pcd', 'os_sensor'), 'zed': ('zed2i_frame_000.pcd', 'zed_left_camera_frame')}
ANSWER_TIMEOUT = 10.0


def reference_args(sensor: str, urdf: str, params_file: str | None = None) -> list[str]:
    """The reference's launch script's arguments for one sensor, the rig's URDF, and every
    reference parameter that means nothing here. A params file goes first: ROS lets a later
    one override the -p before it."""
    first = ['--params-file', params_file] if params_file else []
    return [*first, '-r', f'__ns:=/{sensor}', '-p', f'input_topic:={INPUTS[sensor]}',
            '-p', f'output_centerline_topic:=/{sensor}/windrow_centerline', '-p', 'target_frame:=base_link',
            '-p', 'grid_resolution:=0.1', '-p', f'urdf_file:={urdf}']


def analyzer_probe(ros):
    """A node that publishes the sensors' clouds and subscribes as the reference's analyzer does
    (PoseArray on /ouster/windrow_centerline and /zed/windrow_centerline, depth 10), and to the
    reference's ridge points and markers."""
    from geometry_msgs.msg import PoseArray  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from rclpy.qos import qos_profile_sensor_data  # noqa: PLC0415
    from sensor_msgs.msg import PointCloud2  # noqa: PLC0415
    from visualization_msgs.msg import MarkerArray  # noqa: PLC0415

    class AnalyzerProbe(Node):
        def __init__(self) -> None:
            super().__init__('centerline_agreement_analyzer')
            self.cloud_pubs = {s: self.create_publisher(PointCloud2, t, qos_profile_sensor_data) for s, t in INPUTS.items()}
            self.lines: dict[str, list] = {s: [] for s in INPUTS}
            self.ridge: dict[str, list] = {s: [] for s in INPUTS}
            self.markers: dict[str, list] = {s: [] for s in INPUTS}
            for sensor, topic in topics.REFERENCE_ANALYZER_TOPICS.items():
                self.create_subscription(PoseArray, topic, self.lines[sensor].append, 10)
                self.create_subscription(PointCloud2, f'/{sensor}/ridge_points', self.ridge[sensor].append,
                                         qos_profile_sensor_data)
                self.create_subscription(MarkerArray, f'/{sensor}/windrow_markers', self.markers[sensor].append, 10)

        def spin_until(self, done, timeout: float) -> bool:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and not done():
                ros.spin_once(self, timeout_sec=0.02)
            return done()

        def answer(self, sensor: str, seconds: float):
            return next((m for m in self.lines[sensor] if abs(stamp_of(m) - seconds) < 1e-6), None)

        def send(self, sensor: str, message, seconds: float):
            """Publish one cloud (a message or its serialized bytes); the PoseArray answering it."""
            self.cloud_pubs[sensor].publish(message)
            assert self.spin_until(lambda: self.answer(sensor, seconds) is not None, ANSWER_TIMEOUT), \
                f'no PoseArray for the {sensor} cloud stamped {seconds}'
            return self.answer(sensor, seconds)

        def wait_for_nodes(self, processes, timeout: float = 30.0) -> bool:
            """Until both nodes answer an empty cloud (then no cloud of the test is lost to discovery)."""
            from windrow_centerline.ros_tools.node_harness import PRIME_STAMP  # noqa: PLC0415

            deadline = time.monotonic() + timeout
            for sensor in INPUTS:
                while self.answer(sensor, PRIME_STAMP) is None:
                    if time.monotonic() > deadline or not all(p.running() for p in processes):
                        return False
                    self.cloud_pubs[sensor].publish(cloud(CloudLayout.packed(XYZ_FIELDS, XYZ_POINT_STEP, 1, 0), b'',
                                                          'base_link', PRIME_STAMP))
                    self.spin_until(lambda s=sensor: self.answer(s, PRIME_STAMP) is not None, 0.2)
            return True

    return AnalyzerProbe()


def stamp_of(message) -> float:
    return stamp_seconds(message.header.stamp)


def cloud(layout: CloudLayout, data: bytes, frame_id: str, seconds: float):
    from std_msgs.msg import Header  # noqa: PLC0415

    from windrow_centerline.ros.rclpy_messages import cloud_message  # noqa: PLC0415

    return cloud_message(layout, data, Header(stamp=stamp(seconds), frame_id=frame_id))


def poses_xyz(message) -> np.ndarray:
    return np.array([[p.position.x, p.position.y, p.position.z] for p in message.poses]).reshape(-1, 3)


@pytest.fixture
def reference_nodes(ros, real_dir, tmp_path, request):
    """Two nodes, /ouster and /zed, as the reference's launch script starts them (``request.param``:
    the rig, 'msa' or 'packaged', and a params file or None); the analyzer probe."""
    from windrow_centerline.ros_tools.node_harness import NodeProcess  # noqa: PLC0415

    rig, params_file = request.param
    urdf = str(real_dir / 'vario700_sensorrig_msa.urdf') if rig == 'msa' else str(config_file(DEFAULT_URDF))
    for sensor in INPUTS:
        (tmp_path / sensor).mkdir()
    with NodeProcess(reference_args('ouster', urdf, params_file), env=loopback_environment(),
                     log_dir=tmp_path / 'ouster') as ouster, \
         NodeProcess(reference_args('zed', urdf, params_file), env=loopback_environment(),
                     log_dir=tmp_path / 'zed') as zed:
        probe = analyzer_probe(ros)
        assert probe.wait_for_nodes((ouster, zed)), ouster.log() + zed.log()
        yield probe, {'ouster': ouster, 'zed': zed}
        probe.destroy_node()
    for process in (ouster, zed):
        assert 'Traceback' not in process.log()


@pytest.mark.parametrize('reference_nodes', [('msa', PAPER_PARAMS)], indirect=True)
def test_paper_settings_give_the_reference_poses_on_the_real_frames(real_dir, reference_nodes):
    from rclpy.qos import QoSReliabilityPolicy  # noqa: PLC0415

    probe, processes = reference_nodes
    tree = load_urdf(real_dir / 'vario700_sensorrig_msa.urdf')
    for index, (sensor, (name, frame)) in enumerate(REAL_FRAMES.items()):
        pcd = read_pcd(real_dir / name)
        seconds = 100.0 + index
        poses = probe.send(sensor, cloud(pcd.layout, pcd.data, frame, seconds), seconds)
        # the reference: the cloud moved into base_link in float32, r0 x + r1 y + r2 z + t in that
        # order (pcl::transformPointCloud without SSE, as on the rig's ARM computer), then its method
        mount = tree.transform('base_link', frame)
        xyz, rotation, translation = pcd.xyz(), mount.rotation.astype(np.float32), mount.translation.astype(np.float32)
        points = np.stack([xyz[:, 0] * r[0] + xyz[:, 1] * r[1] + xyz[:, 2] * r[2] + t
                           for r, t in zip(rotation, translation)], axis=1)
        line, ridge = reference_centerline(points.astype(np.float32), asdict(DetectorSettings.paper()))
        assert len(line) >= 5
        np.testing.assert_allclose(poses_xyz(poses), np.array(line), rtol=0, atol=1e-6)
        assert poses.header.frame_id == 'base_link'
        assert {(p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) for p in poses.poses} == {(0, 0, 0, 1)}
        # its ridge points, to the float32 bit, and its markers
        assert probe.spin_until(lambda s=sensor, t=seconds: any(abs(stamp_of(m) - t) < 1e-6 for m in probe.ridge[s]), 5)
        ridge_cloud = next(m for m in probe.ridge[sensor] if abs(stamp_of(m) - seconds) < 1e-6)
        assert ridge_cloud.header.frame_id == 'base_link'
        np.testing.assert_array_equal(decode_xyz(CloudLayout.from_msg(ridge_cloud), ridge_cloud.data),
                                      np.array(ridge, dtype=np.float32))
        assert probe.spin_until(lambda s=sensor, t=seconds: any(abs(stamp_of(m.markers[0]) - t) < 1e-6
                                                     for m in probe.markers[s]), 5)
        markers = next(m for m in probe.markers[sensor] if abs(stamp_of(m.markers[0]) - seconds) < 1e-6).markers
        assert tuple(m.ns for m in markers) == REFERENCE_MARKER_NAMESPACES
        assert [len(m.points) for m in markers] == [len(line)] * 2
        # the reference's QoS: the PoseArray reliable, the ridge points best effort
        namespace = f'/{sensor}'
        (poses_info,) = probe.get_publishers_info_by_topic(f'{namespace}/windrow_centerline')
        (ridge_info,) = probe.get_publishers_info_by_topic(f'{namespace}/ridge_points')
        assert poses_info.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
        assert ridge_info.qos_profile.reliability == QoSReliabilityPolicy.BEST_EFFORT
        assert poses_info.node_namespace == namespace and poses_info.node_name == topics.NODE_NAME
    for sensor, process in processes.items():
        log = process.log()
        assert f'one sensor ({sensor}) on {INPUTS[sensor]}' in log, log
        assert 'meaning nothing here either: grid_resolution=0.1' in log, log
        assert 'ground_model none' in log, log  # the paper's settings reached the namespaced node


def scored_through_the_nodes(probe, bag: Path) -> tuple[float, int]:
    """Every cloud of the bag sent to its node in recording order, each answered before the
    next; the analyzer's score of each Ouster line with the ZED line nearest in recording time
    (within 50 ms, as windrow_centerline_eval pairs them): (mean, pairs)."""
    lines: dict[str, list[tuple[float, np.ndarray]]] = {s: [] for s in INPUTS}
    sensor_of = {topic: sensor for sensor, topic in INPUTS.items()}
    with open_reader(bag) as reader:
        for topic, recorded, raw in raw_messages(reader, connections_of(reader, list(sensor_of), CLOUD_TYPE)):
            sensor = sensor_of[topic]
            lines[sensor].append((recorded * 1e-9, poses_xyz(probe.send(sensor, raw, header_stamp(raw)))))
    ouster, zed = lines['ouster'], lines['zed']
    scores = [analyzer_score(zed[j][1], ouster[i][1])
              for i, j in pair_by_time([t for t, _ in ouster], [t for t, _ in zed], PAIR_MAX_DIFF)]
    scores = [s for s in scores if s is not None]
    return float(np.mean(scores)), len(scores)


@pytest.mark.parametrize('reference_nodes', [('packaged', None)], indirect=True)
def test_the_reference_analyzer_hears_both_lines_and_scores_as_the_offline_tool(reference_nodes, slices, tmp_path):
    probe, _ = reference_nodes
    bag = Path(slices['db3']['path'])
    through_nodes, n_pairs = scored_through_the_nodes(probe, bag)
    out = tmp_path / 'eval.json'
    subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.evaluate', str(bag), '--score', 'analyzer',
                    '--json', str(out)], check=True, capture_output=True, timeout=300)
    (offline,) = json.loads(out.read_text())
    assert n_pairs == offline['agreement']['frames'] > 10
    # the one difference: offline, a ZED cloud is lent the Ouster's ground (one process sees both);
    # each reference-style node sees its own sensor only
    assert through_nodes == pytest.approx(offline['agreement']['mean'], abs=0.01)
    assert through_nodes > 0.9


def test_a_params_file_written_for_the_reference_reaches_the_renamed_node(tmp_path):
    from windrow_centerline.ros_tools.node_harness import NodeProcess  # noqa: PLC0415

    params_file = tmp_path / 'reference.yaml'
    params_file.write_text(f"/ouster/{topics.REFERENCE_NODE_NAME}:\n  ros__parameters:\n"
                           f"    input_topic: /ouster/points\n    y_max: 9.0\n    grid_resolution: 0.2\n")
    args = ['-r', '__ns:=/ouster', '-r', f'__node:={topics.REFERENCE_NODE_NAME}', '--params-file', str(params_file),
            '-p', f'urdf_file:={config_file(DEFAULT_URDF)}']
    with NodeProcess(args, env=loopback_environment(), log_dir=tmp_path) as process:
        deadline = time.monotonic() + 30
        while 'forward axis' not in process.log() and process.running() and time.monotonic() < deadline:
            time.sleep(0.1)
        log = process.log()
    assert 'one sensor (ouster) on /ouster/points' in log and 'y [4.0, 9.0]' in log, log
    assert 'grid_resolution=0.2' in log, log
