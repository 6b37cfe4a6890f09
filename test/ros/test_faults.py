"""Node faults: a sensor that stops and returns, odd stamps, bursts, a URDF that changes or
goes missing, parameters changed while clouds stream. The node stays up and says so."""

from __future__ import annotations

import itertools
import shutil
import threading
import time

import numpy as np
import pytest

from windrow_centerline import topics
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.sim.frames import sensor_cloud
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.synthetic import RidgeScene, into_sensor, ouster_cloud

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_faults')

TOPICS = {'ouster': topics.sensor_topic_default('ouster'), 'zed': topics.sensor_topic_default('zed')}
STAMPS = itertools.count(5000)
ODOMETRY = '/faults/odom'


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp('rig')
    path = folder / 'rig.urdf'
    shutil.copy(config_file(DEFAULT_URDF), path)
    return path


@pytest.fixture(scope='module')
def node(ros, rig, tmp_path_factory):
    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    args = ['-p', f'urdf_file:={rig}', '-p', 'diagnostics_period:=0.2', '-p', f'odometry_topic:={ODOMETRY}']
    with NodeProcess(args, env=loopback_environment(), log_dir=tmp_path_factory.mktemp('faults')) as process:
        probe = Probe(TOPICS, probe_name='faults_probe')
        assert probe.wait_for_windrow_node(30.0, process), process.log()
        yield probe, process
        probe.destroy_node()
    assert 'Traceback' not in process.log()


def cloud(offset=0.2):
    tree = load_urdf(config_file(DEFAULT_URDF))
    points = into_sensor(RidgeScene(offset=offset).lattice(0.05, 0.05), tree.transform('base_link', 'os_sensor'))
    return ouster_cloud(points, 128, 512)


def send(probe, layout, data, seconds=None, sensor='ouster', frame='os_sensor'):
    seconds = float(next(STAMPS)) if seconds is None else seconds
    count = len(probe.answers(sensor, seconds))
    probe.publish_cloud(sensor, layout, data, frame, seconds)
    assert probe.spin_until(lambda: len(probe.answers(sensor, seconds)) > count, 10), 'no answer'
    return probe.answers(sensor, seconds)[-1]


def lateral(path):
    return np.array([p.pose.position.x for p in path.poses])


def diagnostics(probe, name, predicate, timeout=5.0):
    probe.diagnostics.clear()
    found = {}

    def ready():
        for array in reversed(probe.diagnostics):
            for status in array.status:
                if status.name == f'windrow_centerline: {name}':
                    found['status'] = (status.level[0], status.message, {kv.key: kv.value for kv in status.values})
                    return predicate(*found['status'])
        return False
    assert probe.spin_until(ready, timeout), found.get('status')
    return found['status']


def test_sensor_that_stops_and_comes_back(node):
    probe, _ = node
    layout, data = cloud()
    send(probe, layout, data)
    level, message, _ = diagnostics(probe, 'ouster', lambda lvl, msg, v: lvl == 3, timeout=6)
    assert message.startswith('no input for')
    np.testing.assert_allclose(lateral(send(probe, layout, data)), 0.2, atol=1e-4)
    diagnostics(probe, 'ouster', lambda lvl, msg, v: lvl == 0 and msg == '6 rows')


def test_repeated_and_backward_stamps_are_counted_and_answered(node):
    probe, _ = node
    layout, data = cloud()
    start = float(next(STAMPS))
    for seconds in (start + 10, start + 10, start + 9, start):  # repeat, then back 1 s, then 9 s
        send(probe, layout, data, seconds)
    _, _, values = diagnostics(probe, 'ouster', lambda lvl, msg, v: int(v['stamps_backwards']) >= 2)
    assert int(values['stamps_repeated']) >= 1
    assert float(values['largest_stamp_jump_back_s']) >= 9.0
    send(probe, layout, data)  # and on it goes


def settled(probe, name='ouster'):
    """Diagnostics once the node has handled everything it received."""
    return diagnostics(probe, name, lambda lvl, msg, v: int(v['messages_received']) == int(v['messages_processed'])
                       + int(v['messages_rejected']))[2]


def test_burst_faster_than_processing_drops_the_oldest_and_says_how_many(node):
    probe, _ = node
    layout, data = sensor_cloud(build('straight', 1.0, seed=3), 'ouster')  # full 6.3 MB frames
    before = settled(probe)
    burst = [float(next(STAMPS)) for _ in range(40)]
    for seconds in burst:
        probe.publish_cloud('ouster', layout, data, 'os_sensor', seconds)
    # Once a cloud sent after the burst is answered, the burst is over. It is best effort: when
    # the burst still fills the shared-memory segment, that cloud can be lost too, so send again.
    followers = 0
    for _ in range(5):
        seconds = float(next(STAMPS))
        probe.publish_cloud('ouster', layout, data, 'os_sensor', seconds)
        followers += 1
        if probe.spin_until(lambda: len(probe.answers('ouster', seconds)) > 0, 4):  # noqa: B023
            break
    else:
        pytest.fail('no cloud after the burst was answered')
    assert probe.answers('ouster', seconds)[-1].poses
    after = settled(probe)
    lost = int(after['messages_lost']) - int(before['messages_lost'])
    processed = int(after['messages_processed']) - int(before['messages_processed'])
    # every cloud sent is accounted for: processed, or counted as lost on the way
    assert processed + lost == len(burst) + followers
    assert processed >= 5  # the keep-last queue kept the newest


def test_urdf_that_changes_and_goes_missing(node, rig):
    probe, _ = node
    layout, data = cloud(0.0)
    np.testing.assert_allclose(lateral(send(probe, layout, data)), 0.0, atol=1e-4)
    original = rig.read_text()
    try:
        # the Ouster mounted 0.4 m further right: the same cloud now lies 0.4 m further right
        rig.write_text(original.replace('xyz="0.10 0.26 2.98"', 'xyz="0.50 0.26 2.98"'))
        diagnostics(probe, 'extrinsics', lambda lvl, msg, v: int(v['reloads']) >= 1)
        np.testing.assert_allclose(lateral(send(probe, layout, data)), 0.4, atol=1e-4)
        rig.unlink()
        level, message, _ = diagnostics(probe, 'extrinsics', lambda lvl, msg, v: lvl == 1)
        assert 'is missing; still using the extrinsics loaded before' in message
        np.testing.assert_allclose(lateral(send(probe, layout, data)), 0.4, atol=1e-4)
        rig.write_text('<robot name="broken"><joint')
        level, message, _ = diagnostics(probe, 'extrinsics', lambda lvl, msg, v: 'not well-formed' in msg)
        assert level == 1
    finally:
        rig.write_text(original)
    diagnostics(probe, 'extrinsics', lambda lvl, msg, v: lvl == 0)
    np.testing.assert_allclose(lateral(send(probe, layout, data)), 0.0, atol=1e-4)


def test_parameters_changed_while_clouds_stream(node):
    probe, _ = node
    layout, data = cloud(0.2)
    _, _, before = diagnostics(probe, 'ouster', lambda lvl, msg, v: True)
    results = []
    done = threading.Event()

    def change() -> None:
        from rcl_interfaces.srv import SetParameters  # noqa: PLC0415
        import rclpy  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.parameter import Parameter  # noqa: PLC0415

        helper = rclpy.create_node('faults_param_changer')
        executor = SingleThreadedExecutor()  # its own: the probe spins the global one meanwhile
        executor.add_node(helper)
        try:
            client = helper.create_client(SetParameters, '/windrow_centerline/set_parameters')
            client.wait_for_service(timeout_sec=10)
            for value in (0.2, 0.4, 0.3, 0.4) * 3:
                request = SetParameters.Request(
                    parameters=[Parameter('x_grid_resolution', value=value).to_parameter_msg()])
                future = client.call_async(request)
                executor.spin_until_future_complete(future, timeout_sec=5)
                results.append(future.done() and future.result().results[0].successful)
                time.sleep(0.05)
        finally:
            executor.shutdown()
            helper.destroy_node()
            done.set()

    thread = threading.Thread(target=change)
    thread.start()
    sent = []
    while not done.is_set():
        sent.append(send(probe, layout, data))
    thread.join()
    assert all(results) and len(results) == 12
    assert all(len(path.poses) >= 6 for path in sent)
    _, _, after = diagnostics(probe, 'ouster', lambda lvl, msg, v: True)
    assert after['messages_rejected'] == before['messages_rejected']


def test_odometry_is_taken_while_it_comes_and_said_in_diagnostics(node):
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    probe, _ = node
    publisher = probe.create_publisher(Odometry, ODOMETRY, 10)
    message = Odometry()
    message.twist.twist.linear.x, message.twist.twist.angular.z = 1.5, 0.1
    for _ in range(10):
        publisher.publish(message)
        probe.spin_for(0.05)
    _, _, values = diagnostics(probe, 'guidance', lambda lvl, msg, v: v['motion'].startswith('odometry'))
    assert values['motion'] == f'odometry {ODOMETRY}'
    # a second without it: back to the assumed speed
    diagnostics(probe, 'guidance', lambda lvl, msg, v: v['motion'] == 'assumed 2.8 m/s', timeout=4.0)
    probe.destroy_publisher(publisher)
