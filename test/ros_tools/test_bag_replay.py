"""Bag slices replayed through the running node over loopback DDS, checked by value."""

from __future__ import annotations

import json
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from windrow_centerline import topics
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.lending import LEND_MAX_AGE
from windrow_centerline.evaluation.hil import (
    ProcessSample,
    SensorTimes,
    add_core_ratios,
    cpu_split,
    summarize,
    table,
    unaccounted_drops,
)
from windrow_centerline.evaluation.metrics import error_summary, lateral_errors
from windrow_centerline.io.bagread import CLOUD_TYPE, connections_of, open_reader, raw_messages, read_paths
from windrow_centerline.io.cloud import CloudLayout, alpha_view, xyz_view
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.settings import DetectorSettings

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_bag_replay')

URDF = config_file(DEFAULT_URDF)
TOPICS = {topics.OUSTER_TOPIC: 'ouster', topics.ZED_TOPIC: 'zed'}


@pytest.fixture(scope='module')
def node(ros, real_dir, tmp_path_factory):
    from windrow_centerline.ros_tools.node_harness import NodeProcess  # noqa: PLC0415

    # the simulated slices use the packaged rig URDF; the real one the msa calibration, which
    # agrees with it for the two sensor frames (test_urdf checks that)
    with NodeProcess(['-p', f'urdf_file:={URDF}'], env=loopback_environment(),
                     log_dir=tmp_path_factory.mktemp('replay_node')) as process:
        time.sleep(1.0)
        assert process.running(), process.log()
        yield process
    assert 'Traceback' not in process.log()


def expected_lines(bag: Path) -> dict[tuple[str, float], list[np.ndarray]]:
    """The detector run in this process on every cloud of the bag: per cloud the lines it may
    give. A LiDAR cloud: one. A stereo cloud is lent the ground of the LiDAR cloud the node
    handled last (LEND_MAX_AGE), which depends on the order the clouds arrive in over DDS: its
    line without one and with each LiDAR cloud stamped near enough."""
    tree = load_urdf(URDF)
    base = DetectorSettings()
    clouds = []
    with open_reader(bag) as reader:
        for topic, _, raw in raw_messages(reader, connections_of(reader, list(TOPICS), CLOUD_TYPE)):
            message = reader.deserialize(raw, CLOUD_TYPE)
            stamp = round(message.header.stamp.sec + message.header.stamp.nanosec * 1e-9, 6)
            transform = tree.transform('base_link', message.header.frame_id)
            layout = CloudLayout.from_msg(message)
            clouds.append((TOPICS[topic], stamp, xyz_view(layout, message.data), transform,
                           alpha_view(layout, message.data)))  # the node reads alpha for the ZED's filter
    lidar = {}
    for sensor, stamp, points, transform, _ in clouds:
        if sensor not in base.stereo_sensors:
            lidar[stamp] = detect(points, transform, base.for_sensor(sensor))
    out = {}
    for sensor, stamp, points, transform, alpha in clouds:
        if sensor not in base.stereo_sensors:
            out[sensor, stamp] = [lidar[stamp].centerline.xyz()]
            continue
        lenders = [None] + [d.row_tilt for s, d in lidar.items() if abs(s - stamp) <= LEND_MAX_AGE]
        out[sensor, stamp] = [detect(points, transform, base.for_sensor(sensor), lent_tilt=tilt,
                                     alpha=alpha).centerline.xyz() for tilt in lenders]
    return out


def assert_one_of(line: np.ndarray, candidates: list[np.ndarray]) -> None:
    """``line`` is one of the core's answers (to 1e-9 m)."""
    assert any(line.shape == c.shape and np.allclose(line, c, rtol=0, atol=1e-9) for c in candidates), \
        (line, candidates[:2])


def hil(bag: Path, rate: float = 1.0):
    from windrow_centerline.ros_tools.bag_replay import ReplayOptions, run_hil, sensor_topics  # noqa: PLC0415

    report, recorder = run_hil(bag, ReplayOptions(rate=rate, warmup=0.5, progress=False), sensor_topics([]))
    recorder.close()
    return report, recorder


# Bounds of the paper's method from the scene's geometry (the defaults, quadratic fit and ground
# slope, stay well inside them; test_sim and the accuracy command measure them): row centroids of 0.4 m cells are off by
# up to a quarter cell (0.1 m) on a ridge two or more cells wide; the shrinking moving average
# pulls the end rows by one row of relative slope (the tractor's +-1.5 degree yaw: 2.6 cm); the
# 1 % cross slope tilts the per-row threshold (about 2.5 cm, from the 'slope' scenario's 15 cm at
# 6 %). On the curve (curvature k up to 2 m * (2 pi / 60 m)^2 = 0.022 / m) the line seen from the
# tractor turns away: its slope at the far row (9.5 m) is k * 9.5 = 0.21, which the end row's
# one-row pull turns into up to 21 cm (half of that on the next row; the near end 10 cm, 5 cm):
# an RMSE over the six rows of about 11 cm before quantization.
CURVATURE = 2.0 * (2 * np.pi / 60.0) ** 2
BOUNDS = {'db3': {'max': 0.15, 'rmse': 0.06}, 'mcap': {'max': 0.1 + CURVATURE * 9.5 * 1.0, 'rmse': 0.13}}


@pytest.mark.parametrize('kind', ['db3', 'mcap'])
def test_simulated_slice_every_frame_answered_and_on_the_truth(node, slices, kind):
    bag = Path(slices[kind]['path'])
    report, recorder = hil(bag)
    frames = slices[kind]['frames']
    for sensor in ('ouster', 'zed'):
        row = report[sensor]
        assert row['frames_in'] == frames[sensor], report
    assert not unaccounted_drops(report), report  # a busy machine may lose clouds at 1x: counted, then
    for sensor in ('ouster', 'zed'):
        row = report[sensor]
        latency = row['latency_ms']
        assert 0 < latency['p50'] <= latency['p99'] <= latency['max'] < 1000
        assert 0 < row['node_processing_ms']['mean'] <= row['node_processing_ms']['max']
        # the clouds' transport and wait in the node before its callback, from the node's diagnostics
        # (this rclpy gives the message info): means over the node's recent clouds, the warm-up's
        # included, so they are held to a second (a busy machine takes tens of ms), not to this run's latency
        assert 0 <= row['transport_ms_mean'] < 1000
        assert 0 <= row['wait_ms_mean'] < 1000
        assert row['answer_ms_mean'] == pytest.approx(latency['mean'] - row['transport_ms_mean'])
    want = expected_lines(bag)
    with open_reader(bag) as reader:
        truth = read_paths(reader, topics.TRUTH)
    for sensor, times in recorder.times.items():
        errors = []
        for stamp, line in times.lines.items():
            assert_one_of(line, want[sensor, stamp])  # exactly the core's answer
            errors.append(lateral_errors(line, truth[stamp]))
        answered = len(errors)  # the clouds a loaded machine lost on the way are counted above
        summary = error_summary(errors, answered)
        # at least 4 of the 6 rows every frame: on the curve the far rows' windrow runs off the
        # grid's side (x = 2 m), and a ridge cut off there is not used (its centroid lies inward)
        assert answered > 0 and summary['frames_with_line'] == 1.0 and summary['points'] >= 4 * answered
        assert summary['points'] >= 5 * answered - 5
        assert summary['max'] < BOUNDS[kind]['max'] and summary['rmse'] < BOUNDS[kind]['rmse'], summary


def test_real_frames_slice_through_the_node(node, slices):
    bag = Path(slices['real']['path'])
    report, recorder = hil(bag)
    assert all(report[s]['frames_in'] == slices['real']['frames'][s] for s in ('ouster', 'zed'))
    assert not unaccounted_drops(report), report
    want = expected_lines(bag)
    for sensor, times in recorder.times.items():
        for stamp, line in times.lines.items():
            assert_one_of(line, want[sensor, stamp])  # exactly the core's answer
            # well inside the windrow (x from about +0.1 at 4.5 m to +0.5 at 9.5 m, data README; about
            # 1.5 m wide at half height); test_real_data checks the centre itself to 0.1 m
            assert np.all(np.floor(line[:, 1]) == np.arange(4.0, 10.0)), line[:, 1]  # a point in each row
            assert np.max(np.abs(line[:, 0] - (0.1 + (line[:, 1] - 4.5) * 0.08))) < 0.15


def test_as_fast_as_the_node_keeps_up(node, slices):
    # each cloud waits for the node's answer to the one before: none is lost, however busy the
    # machine (how fast that is, is a figure of `make hil`, not a test's)
    report, _ = hil(Path(slices['db3']['path']), rate=0.0)
    assert all(row['dropped'] == 0 and row['output_rate_hz'] > 0 for row in report.values())


def node_received(ros, after: float) -> dict[str, int]:
    """Clouds the module's node has received per sensor, from its first diagnostics after ``after``
    (monotonic seconds)."""
    from diagnostic_msgs.msg import DiagnosticArray  # noqa: PLC0415

    listener = ros.create_node('received_listener')
    got: dict[str, int] = {}

    def on_diagnostics(array) -> None:
        if time.monotonic() > after:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if 'messages_received' in values:
                    got[status.hardware_id] = int(values['messages_received'])

    listener.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 10)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not {'ouster', 'zed'} <= set(got):
        ros.spin_once(listener, timeout_sec=0.1)
    listener.destroy_node()
    return got


def test_a_plain_replay_delivers_every_cloud_before_it_exits(ros, node, slices):
    # no recorder waits for answers: the replay lingers before its publishers go, so the node
    # receives the last cloud of each sensor too (it was lost now and then)
    from windrow_centerline.ros_tools.bag_replay import ReplayOptions, replay  # noqa: PLC0415

    before = node_received(ros, time.monotonic())
    result = replay(Path(slices['real']['path']), ReplayOptions(rate=2.0, progress=False))
    after = node_received(ros, time.monotonic())
    for topic, sensor in TOPICS.items():
        assert after[sensor] - before[sensor] == result['published'][topic], (sensor, before, after, result)


def replay_command(*args: str) -> list[str]:
    return [sys.executable, '-m', 'windrow_centerline.cli.replay', *args]


def test_replay_command_writes_the_hil_report(node, slices, tmp_path):
    bag = slices['real']['path']
    result = subprocess.run(replay_command(bag, '--hil', '--no-progress', '--json', str(tmp_path / 'r.json'),
                                           '--csv', str(tmp_path / 'r.csv')),
                            env=loopback_environment(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'latency ms' in result.stdout
    report = json.loads((tmp_path / 'r.json').read_text())
    assert report['sensors']['ouster']['frames_in'] == 19 and not unaccounted_drops(report['sensors'])
    rows = (tmp_path / 'r.csv').read_text().splitlines()
    assert rows[0].startswith('sensor,frames_in,frames_out,dropped') and len(rows) == 3
    assert rows[0].endswith(',transport_ms_mean,wait_ms_mean,answer_ms_mean') and 'wait' in result.stdout
    assert 'node process:' in result.stdout and 'node_cpu_percent' in report['sensors']['ouster']
    assert 'taking messages and the executor' in result.stdout and 'the core on the same clouds' in result.stdout
    assert report['sensors']['ouster']['callback_over_core'] > 0


def test_the_floor_listener_takes_every_cloud_of_a_replay(slices):
    """make hil's floor: a node that only takes the clouds counts them and gives its CPU per cloud."""
    listener = subprocess.Popen([sys.executable, '-m', 'windrow_centerline.cli.listen_floor', '--timeout', '60'],
                                env=loopback_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert listener.stdout is not None and 'listening' in listener.stdout.readline()
        # three passes: the replay starts as soon as any subscriber (this module's node) is there,
        # and the listener, just discovered, may miss the first clouds
        played = subprocess.run(replay_command(slices['real']['path'], '--no-progress', '--passes', '3'),
                                env=loopback_environment(), capture_output=True, text=True, timeout=120)
        out, err = listener.communicate(timeout=60)
    finally:
        listener.kill()
    assert played.returncode == 0, played.stderr
    assert listener.returncode == 0, err
    # counted from the first cloud taken: at most the passes' 3 x 43 less that one (best effort: a
    # busy machine may lose some on the way, which this does not judge)
    found = re.search(r'a node that only takes the clouds: (\d+) clouds, [\d.]+ ms a cloud .* % of one core', out)
    assert found is not None and 0 < int(found.group(1)) <= 3 * 43 - 1, out


def test_a_floor_listener_without_clouds_says_so():
    result = subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.listen_floor', '--timeout', '0.5'],
                            env=loopback_environment(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and 'no cloud came' in result.stderr


def test_cpu_split_from_the_node_diagnostics():
    # only what arrived while the bag played counts: from the sample at 1.5 to the one at 3.5
    samples = [ProcessSample(0.5, 10.0, 100.0, 8.0, 5.0, 0), ProcessSample(1.5, 10.2, 101.0, 8.1, 5.05, 10),
               ProcessSample(2.5, 10.5, 102.0, 8.3, 5.2, 30), ProcessSample(3.5, 10.6, 103.0, 8.4, 5.25, 50),
               ProcessSample(9.0, 20.0, 108.0, 9.0, 6.0, 60)]
    split = cpu_split(samples, 1.0, 4.0)
    assert split['node_cpu_percent'] == pytest.approx(100.0 * 0.4 / 2.0)
    assert split['callbacks_percent'] == pytest.approx(100.0 * 0.2 / 2.0)
    assert split['executor_rest_percent'] == pytest.approx(100.0 * 0.1 / 2.0)
    assert split['other_threads_percent'] == pytest.approx(100.0 * 0.1 / 2.0)
    assert split['callback_ms_per_cloud'] == pytest.approx(200.0 / 40)
    assert np.isnan(cpu_split(samples[:2], 1.0, 4.0)['node_cpu_percent'])
    assert np.isnan(cpu_split([], 0.0, 1.0)['other_threads_ms_per_cloud'])


def test_callback_over_the_core_on_the_same_clouds():
    times = SensorTimes(sent={1.0: 0.0}, answered={1.0: 0.01}, node_ms_mean=6.0,
                        stage_ms={'decode': 0.5, 'centroid': 3.5, 'guidance': 0.5, 'publish': 1.0})
    report = summarize({'ouster': times}, 1.0)
    add_core_ratios(report, {'ouster': 3.0}, {'ouster': 5.0})
    row = report['ouster']
    assert row['callback_over_core'] == pytest.approx(2.0) and row['core_ms_paced'] == 5.0
    # the core's stages as the node timed them: all but the guidance and the publishing
    assert row['core_ms_in_node'] == pytest.approx(4.0) and row['callback_over_core_in_node'] == pytest.approx(1.5)
    assert 'ouster: callback 6.00 ms = 2.00x the core on the same clouds back to back' in table(report)


def test_answer_time_is_the_latency_less_the_transport():
    # a cloud sent at 0 and answered 12 ms later, 5 ms of it on the way: answered 7 ms after it arrived
    times = SensorTimes(sent={1.0: 0.0, 2.0: 1.0}, answered={1.0: 0.010, 2.0: 1.014}, transport_ms_mean=5.0,
                        wait_ms_mean=1.5)
    row = summarize({'ouster': times}, 2.0)['ouster']
    assert row['latency_ms']['mean'] == pytest.approx(12.0) and row['answer_ms_mean'] == pytest.approx(7.0)
    assert row['wait_ms_mean'] == 1.5  # reported as the node says, part of the answer
    assert table({'ouster': row}).splitlines()[1].endswith('5.00   1.50    7.00')
    # Humble's node cannot tell the transport: both unknown, never a made-up figure
    row = summarize({'ouster': SensorTimes(sent={1.0: 0.0}, answered={1.0: 0.01})}, 1.0)['ouster']
    assert np.isnan(row['transport_ms_mean']) and np.isnan(row['answer_ms_mean'])


def test_replay_command_errors_and_ctrl_c(slices, tmp_path):
    result = subprocess.run(replay_command(str(tmp_path / 'missing')), env=loopback_environment(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and 'does not exist' in result.stderr
    result = subprocess.run(replay_command(slices['real']['path'], '--topics', '/not/there'),
                            env=loopback_environment(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and 'bag has no topic /not/there' in result.stderr
    process = subprocess.Popen(replay_command(slices['real']['path'], '--loop', '--no-progress'),
                               env=loopback_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=20)
    assert process.returncode == 130 and 'interrupted' in stderr and 'Traceback' not in stderr
