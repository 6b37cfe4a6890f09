"""The node started for real in its own process, fed over loopback DDS, checked by value."""

from __future__ import annotations

import contextlib
import itertools
import math
import subprocess
import sys

import numpy as np
import pytest

from windrow_centerline import params, topics
from windrow_centerline.detection.agreement import paper_score
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.mount_correction import MountCheck, MountCorrection
from windrow_centerline.io.cloud import XYZ_FIELDS, CloudField, CloudLayout, alpha_view, decode_xyz, xyz_view
from windrow_centerline.io.urdf import load_urdf, with_joint_origin
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.compat import SIMULATE_HUMBLE
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.frames import sensor_cloud, zed_model_for
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.sensors import OusterModel
from windrow_centerline.sim.synthetic import RidgeScene, into_sensor, ouster_cloud, zed_cloud

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_node')

URDF = str(config_file(DEFAULT_URDF))
TREE = load_urdf(URDF)
FRAMES = {'ouster': 'os_sensor', 'zed': 'zed_left_camera_frame'}
TOPICS = {s: topics.sensor_topic_default(s) for s in FRAMES}
ANSWER_TIMEOUT = 10.0
STAMPS = itertools.count(100)


def scene_cloud(sensor: str, scene: RidgeScene):
    points = into_sensor(scene.lattice(0.05, 0.05), TREE.transform('base_link', FRAMES[sensor]))
    return ouster_cloud(points, 128, 512) if sensor == 'ouster' else zed_cloud(points)


DEFAULTS = DetectorSettings()


def expected(sensor: str, layout, data, settings: DetectorSettings = DEFAULTS, lent_by=None):
    """The core's detection; ``lent_by``: the LiDAR detection the node lends a stereo cloud."""
    return detect(xyz_view(layout, data), TREE.transform('base_link', FRAMES[sensor]), settings.for_sensor(sensor),
                  lent_tilt=None if lent_by is None else lent_by.row_tilt, alpha=alpha_view(layout, data))


# The node's tests run twice: with this rclpy's APIs, and with those Humble's rclpy lacks taken
# away (post-set parameter callbacks, the message info of a subscription callback).
API_SETS = {'this rclpy': {}, 'as on Humble': {SIMULATE_HUMBLE: '1'}}


@pytest.fixture(scope='module', params=list(API_SETS))
def node(ros, tmp_path_factory, request):
    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    args = ['-p', f'urdf_file:={URDF}', '-p', 'diagnostics_period:=0.2']
    env = {**loopback_environment(), **API_SETS[request.param]}
    with NodeProcess(args, env=env, log_dir=tmp_path_factory.mktemp('node')) as process:
        probe = Probe(TOPICS)
        assert probe.wait_for_windrow_node(30.0, process), process.log()
        probe.humble = bool(API_SETS[request.param])
        yield probe, process
        probe.destroy_node()
    assert 'Traceback' not in process.log()
    assert ('no post-set parameter callbacks' in process.log()) == bool(API_SETS[request.param])


def send(probe, sensor, layout, data, frame_id=None, seconds=None):
    """Publish one cloud; return its stamp and the Path the node answered with."""
    seconds = float(next(STAMPS)) if seconds is None else seconds
    probe.publish_cloud(sensor, layout, data, frame_id or FRAMES[sensor], seconds)
    assert probe.spin_until(lambda: bool(probe.answers(sensor, seconds)), ANSWER_TIMEOUT), f'no answer to {sensor}'
    return seconds, probe.answers(sensor, seconds)[0]


@contextlib.contextmanager
def parameters_changed(probe, changes: dict, restore: dict):
    """The node's parameters set to ``changes`` for the block, then to ``restore``; a failed
    restore fails the test only when the block passed (it must not hide the block's failure)."""
    results = probe.set_node_parameters(changes)
    assert all(r.successful for r in results), [r.reason for r in results]
    try:
        yield
    finally:
        results = probe.set_node_parameters(restore)
    assert all(r.successful for r in results), [r.reason for r in results]


def path_xyz(path) -> np.ndarray:
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses]).reshape(-1, 3)


def test_centerline_path_by_value(node):
    probe, _ = node
    layout, data = scene_cloud('ouster', RidgeScene(offset=0.2))
    seconds, path = send(probe, 'ouster', layout, data)
    assert path.header.frame_id == 'base_link'
    assert path.header.stamp.sec == int(seconds)
    xyz = path_xyz(path)
    np.testing.assert_allclose(xyz[:, 0], 0.2, atol=1e-4)
    np.testing.assert_allclose(xyz[:, 1], np.arange(4.5, 10.0, 1.0))
    np.testing.assert_allclose(xyz, expected('ouster', layout, data).centerline.xyz(), atol=1e-9)
    # two sensors, no input_topic: the reference node's outputs are not published
    assert probe.count_publishers('/windrow_centerline') == probe.count_publishers('/ridge_points') == 0
    # Straight ahead along +y: yaw 90 degrees.
    for pose in path.poses:
        q = pose.pose.orientation
        assert (q.x, q.y) == (0.0, 0.0)
        assert math.isclose(2 * math.atan2(q.z, q.w), math.pi / 2, abs_tol=1e-6)


def test_ridge_points_and_markers(node):
    probe, _ = node
    layout, data = scene_cloud('zed', RidgeScene(offset=-0.4))
    n_markers = len(probe.markers)
    seconds, path = send(probe, 'zed', layout, data)
    assert probe.spin_until(lambda: any(abs(r.header.stamp.sec - seconds) < 1e-6 for r in probe.ridge_clouds['zed']), 5)
    ridge = next(r for r in probe.ridge_clouds['zed'] if r.header.stamp.sec == int(seconds))
    want = expected('zed', layout, data).ridge_points
    got = decode_xyz(CloudLayout.from_msg(ridge), ridge.data)
    assert got.shape == want.shape and got.shape[0] > 0
    np.testing.assert_allclose(got, want, atol=0)
    assert np.all(np.abs(got[:, 0] + 0.4) <= DetectorSettings().ridge_radius + 1e-6)
    def stamped_markers():
        return {m.ns: m for array in probe.markers[n_markers:] for m in array.markers
                if m.header.stamp.sec == int(seconds)}
    assert probe.spin_until(lambda: 'zed/centerline' in stamped_markers(), 5)
    markers = stamped_markers()
    line, dots = markers['zed/centerline'], markers['zed/points']
    np.testing.assert_allclose([[p.x, p.y, p.z] for p in line.points], path_xyz(path))
    assert len(dots.points) == len(path.poses)
    assert line.lifetime.sec == 1 and line.header.frame_id == 'base_link'
    colours = {(m.color.r, m.color.g, m.color.b) for a in probe.markers for m in a.markers
               if m.ns.endswith('centerline') and m.action == m.ADD}
    assert len(colours) == 2  # one colour per sensor (ouster markers came from the first test)


def test_agreement_is_the_paper_score_for_close_stamps(node):
    probe, _ = node
    ouster = scene_cloud('ouster', RidgeScene(offset=0.2))
    zed = scene_cloud('zed', RidgeScene(offset=0.0))
    base = float(next(STAMPS))
    count = len(probe.agreement)
    send(probe, 'ouster', *ouster, seconds=base)
    send(probe, 'zed', *zed, seconds=base + 0.05)
    assert probe.spin_until(lambda: len(probe.agreement) > count, 5)
    lidar = expected('ouster', *ouster)
    want = paper_score(lidar.centerline, expected('zed', *zed, lent_by=lidar).centerline)
    assert want == pytest.approx(0.8, abs=1e-4)  # 20 cm apart
    assert probe.agreement[-1] == pytest.approx(want, abs=1e-9)
    count = len(probe.agreement)
    send(probe, 'zed', *zed, seconds=base + 0.5)  # 0.5 s from the ouster line: not compared
    probe.spin_for(0.3)
    assert len(probe.agreement) == count


def test_bad_messages_are_counted_and_the_next_good_one_is_processed(node):
    probe, _ = node
    layout, data = scene_cloud('ouster', RidgeScene(offset=0.0))
    no_z = CloudLayout(layout.fields[:2] + layout.fields[3:], layout.point_step, layout.row_step,
                       layout.height, layout.width)
    short = CloudLayout.packed(XYZ_FIELDS, 12, 1, 1000)
    for bad, payload, frame in ((no_z, data, 'os_sensor'), (short, bytes(600), 'os_sensor'),
                                (layout, data, 'camera_nowhere')):
        probe.publish_cloud('ouster', bad, payload, frame, float(next(STAMPS)))
    # and serialized bytes cut short, as a damaged driver or bag might send
    from rclpy.serialization import serialize_message  # noqa: PLC0415
    from std_msgs.msg import Header  # noqa: PLC0415

    from windrow_centerline.ros.rclpy_messages import cloud_message  # noqa: PLC0415

    whole = serialize_message(cloud_message(layout, data, Header(frame_id='os_sensor')))
    probe.publish_message('ouster', whole[:len(whole) // 2])
    seconds, path = send(probe, 'ouster', layout, data)
    np.testing.assert_allclose(path_xyz(path)[:, 0], 0.0, atol=1e-4)

    def counted():
        status = probe.latest_diagnostics('ouster')
        return status is not None and status[2].get('rejected_format') == '3' and status[2].get('rejected_frame') == '1'
    assert probe.spin_until(counted, 5), probe.latest_diagnostics('ouster')
    level, message, values = probe.latest_diagnostics('ouster')
    assert level == 1 and '4 messages rejected' in message
    assert 'serialized PointCloud2 is truncated in data' in values['last_rejection']
    assert values['messages_rejected'] == '4'


def test_diagnostics_by_value(node):
    probe, _ = node
    layout, data = scene_cloud('zed', RidgeScene(offset=0.6))
    for _ in range(5):
        send(probe, 'zed', layout, data)
    want = expected('zed', layout, data)
    probe.diagnostics.clear()
    level, message, values = probe.diagnostics_when('zed', lambda v: v['points_in_grid'] == str(want.points_in_grid))
    assert level == 0 and message == '6 rows'
    assert values['rows_found'] == '6'
    assert values['rows_in_shadow'] == '0'
    # each row's sigma, near to far: the stereo camera's grows with the root of its range past 5 m
    sigma = want.centerline.sigma
    assert sigma[-1] > sigma[0] and values['row_sigma_m'] == ' '.join(f'{v:.4f}' for v in sigma)
    assert probe.spin_until(lambda: len(probe.row_sigmas['zed']) >= 5, 5)
    np.testing.assert_allclose(probe.row_sigmas['zed'][-1], sigma, rtol=1e-12)  # one per pose of the Path
    assert values['ground_model'] == 'lidar_rows (no LiDAR cloud within 0.15 s: grid_slope)'  # 1 s apart
    assert values['points_in_grid'] == str(want.points_in_grid)
    assert values['messages_rejected'] == '0'
    assert int(values['messages_processed']) >= 5
    assert 0 < float(values['processing_ms_mean']) <= float(values['processing_ms_max'])
    assert float(values['input_rate_hz']) > 0
    # the process's own CPU time, whose share over a replay make hil reports
    _, share, process = probe.latest_diagnostics('process')
    assert share.endswith('% of one core') and float(process['cpu_s']) > 0 and float(process['clock_s']) > 0
    # its executor thread's part of it, and the cloud callbacks' time (wall clock: make hil splits the share)
    assert 0 < float(process['executor_thread_cpu_s']) <= float(process['cpu_s'])
    assert float(process['cloud_callbacks_s']) > 0
    # the figures that need the message info: counted, or said to be missing (never just absent)
    if probe.humble:
        assert values['messages_lost'] == values['transport_ms_mean'] == values['wait_ms_mean'] == \
            'not available on this distribution'
    else:
        assert values['messages_lost'] == '0' and float(values['transport_ms_mean']) >= 0
        # from arrival to the callback: the clouds were sent one at a time, each answered before the next
        assert 0 <= float(values['wait_ms_mean']) < ANSWER_TIMEOUT * 1e3


def test_the_stereo_filter_cleans_a_raw_cloud_and_reports_each_step(node):
    # A raw ZED cloud (lens artifacts, low alpha): with the filter (on for the ZED by default) the
    # node's line is the core's with it, and the diagnostics count what each step removed; with
    # zed.filter set false live, the line the core gives unfiltered; a LiDAR's filter is off.
    probe, _ = node
    scenario = build('straight', 2.0, seed=5)
    raw = sensor_cloud(scenario, 'zed', 1.0, model=zed_model_for(60_000, raw=True))
    filtered = expected('zed', *raw)
    counts = filtered.filtered
    assert counts.alpha > 0 and counts.isolated > 0
    send(probe, 'zed', *raw)
    probe.diagnostics.clear()
    _, _, values = probe.diagnostics_when('zed', lambda v: v.get('filter_points_near_grid') == str(counts.near_grid))
    assert values['filter'] == 'on' and values['filter_points_near_grid'] == str(counts.near_grid)
    assert (values['filter_removed_alpha'], values['filter_removed_range'], values['filter_removed_isolated']) == (
        str(counts.alpha), str(counts.range), str(counts.isolated))
    assert values['filter_removed_share'] == f'{counts.removed_share:.3f}' and float(values['stage_ms_filter']) > 0
    _, path = send(probe, 'zed', *raw)
    np.testing.assert_allclose(path_xyz(path), filtered.centerline.xyz(), atol=1e-9)
    unfiltered = expected('zed', *raw, DetectorSettings.from_values({'zed.filter': False}))
    assert np.max(np.abs(unfiltered.centerline.lateral[:len(filtered.centerline)] - filtered.centerline.lateral
                         [:len(unfiltered.centerline)])) > 0.05  # the artifacts move the line
    with parameters_changed(probe, {'zed.filter': False}, {'zed.filter': True}):
        _, path = send(probe, 'zed', *raw)
        np.testing.assert_allclose(path_xyz(path), unfiltered.centerline.xyz(), atol=1e-9)
    (result,) = probe.set_node_parameters({'zed.filter_voxel': 0.0})
    assert not result.successful and 'zed.filter_voxel' in result.reason
    send(probe, 'ouster', *scene_cloud('ouster', RidgeScene()))
    probe.diagnostics.clear()
    assert probe.diagnostics_when('ouster', lambda v: v.get('filter') == 'off')[2]['filter'] == 'off'


def test_refused_parameter_changes_say_why(node):
    probe, _ = node
    (result,) = probe.set_node_parameters({'x_min': 3.0})
    assert not result.successful and 'x_min (3.0) must be less than x_max (2.0)' in result.reason
    (result,) = probe.set_node_parameters({'height_threshold_percentile': 1.5})
    assert not result.successful and 'height_threshold_percentile' in result.reason
    (result,) = probe.set_node_parameters({'forward_axis': 'z'})
    assert not result.successful and 'forward_axis must be one of y, x' in result.reason
    (result,) = probe.set_node_parameters({'target_frame': 'map'})
    assert not result.successful and 'read-only' in result.reason
    # nothing changed: the next cloud still uses the defaults
    layout, data = scene_cloud('ouster', RidgeScene(offset=0.33, width=1.6))
    _, path = send(probe, 'ouster', layout, data)
    np.testing.assert_allclose(path_xyz(path), expected('ouster', layout, data).centerline.xyz(), atol=1e-9)


def test_accepted_parameter_change_applies_to_the_next_cloud(node):
    probe, _ = node
    layout, data = scene_cloud('ouster', RidgeScene(offset=0.33, width=1.6))
    changed = DetectorSettings(x_grid_resolution=0.2, y_grid_resolution=0.5)
    assert not np.allclose(expected('ouster', layout, data).centerline.lateral[:3],
                           expected('ouster', layout, data, changed).centerline.lateral[:3])
    with parameters_changed(probe, {'x_grid_resolution': 0.2, 'y_grid_resolution': 0.5},
                            {'x_grid_resolution': 0.4, 'y_grid_resolution': 1.0}):
        _, path = send(probe, 'ouster', layout, data)
        np.testing.assert_allclose(path_xyz(path), expected('ouster', layout, data, changed).centerline.xyz(),
                                   atol=1e-9)
        assert len(path.poses) == 12


def test_stereo_cloud_is_lent_the_lidar_ground(node):
    # A field with rough ground (the simulator's): the ZED cloud stamped 50 ms after the Ouster's
    # gets the Ouster's row tilts (stereo_ground_model lidar_rows); one 1 s later does not. With
    # edge_ground_tilt off: the ground beside the windrow's edges, which both read, leaves the
    # lent tilts under 2 mm to move on this frame.
    probe, _ = node
    settings = DetectorSettings(edge_ground_tilt=False)
    scenario = build('straight', 2.0, seed=4)
    ouster = sensor_cloud(scenario, 'ouster', 1.0)
    zed = sensor_cloud(scenario, 'zed', 1.0, model=zed_model_for(100_000))
    lidar = expected('ouster', *ouster, settings)
    lent = expected('zed', *zed, settings, lent_by=lidar).centerline.xyz()
    alone = expected('zed', *zed, settings).centerline.xyz()
    assert np.max(np.abs(lent[:, 0] - alone[:, 0])) > 0.002  # the lent tilts move the rows
    with parameters_changed(probe, {'edge_ground_tilt': False}, {'edge_ground_tilt': True}):
        base = float(next(STAMPS))
        send(probe, 'ouster', *ouster, seconds=base)
        _, path = send(probe, 'zed', *zed, seconds=base + 0.05)
        np.testing.assert_allclose(path_xyz(path), lent, atol=1e-9)
        _, path = send(probe, 'zed', *zed, seconds=base + 1.0)
        np.testing.assert_allclose(path_xyz(path), alone, atol=1e-9)


def test_full_size_clouds_cross_processes(node):
    # 6.3 MB Ouster frames and 4 MB ZED frames, best effort, through the Fast DDS profile.
    probe, _ = node
    scenario = build('offset', 2.0, seed=2)
    clouds = {'ouster': sensor_cloud(scenario, 'ouster'),
              'zed': sensor_cloud(scenario, 'zed', model=zed_model_for(260_000))}
    assert len(clouds['ouster'][1]) == 128 * 1024 * 48 and len(clouds['zed'][1]) > 4_000_000
    for sensor, (layout, data) in clouds.items():
        for _ in range(3):
            _, path = send(probe, sensor, layout, data)
            np.testing.assert_allclose(path_xyz(path), expected(sensor, layout, data).centerline.xyz(), atol=1e-9)


# ----- startup errors: exit non-zero before spinning, one line naming the problem -----------

def start(*ros_args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.run_node', '--ros-args', *ros_args],
                          env=loopback_environment(), capture_output=True, text=True, timeout=timeout)


def error_line(result: subprocess.CompletedProcess) -> str:
    lines = [line for line in result.stderr.splitlines() if line.startswith('windrow_centerline_node:')]
    assert len(lines) == 1, result.stderr
    return lines[0]


@pytest.mark.parametrize(('args', 'message'), [
    (['-p', 'urdf_file:=/nonexistent/rig.urdf'], 'cannot read URDF file /nonexistent/rig.urdf'),
    (['-p', f'urdf_file:={URDF}', '-p', 'target_frame:=map'], "target_frame 'map' is not in"),
    (['-p', 'x_min:=5.0'], 'x_min (5.0) must be less than x_max (2.0)'),
    (['-p', 'forward_axis:=z'], 'forward_axis must be one of y, x'),
    (['-p', 'height_threshold_percentile:=1.5'], 'height_threshold_percentile'),
])
def test_startup_errors(args, message):
    result = start(*args)
    assert result.returncode == 2
    assert message in error_line(result)


def test_params_file_with_an_invalid_value(tmp_path):
    text = params.params_yaml({'y_grid_resolution': 0.0})
    (tmp_path / 'bad.yaml').write_text(text)
    result = start('--params-file', str(tmp_path / 'bad.yaml'))
    assert result.returncode == 2
    assert 'y_grid_resolution' in error_line(result)


def test_robot_description_and_a_custom_sensor(ros, tmp_path):
    # A REP-103 vehicle (x forward, y left), one sensor named 'front' on its own URDF text.
    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    urdf = ('<robot name="van"><link name="base_link"/><link name="front_lidar"/>'
            '<joint name="j" type="fixed"><parent link="base_link"/><child link="front_lidar"/>'
            '<origin xyz="1.0 0 2.0" rpy="0 0.5 0"/></joint></robot>')
    values = {'sensors': ['front'], 'robot_description': urdf, 'forward_axis': 'x', 'x_min': 4.0, 'x_max': 10.0,
              'y_min': -2.0, 'y_max': 2.0, 'x_grid_resolution': 1.0, 'y_grid_resolution': 0.4}
    (tmp_path / 'van.yaml').write_text(params.params_yaml(values, sensors=['front']))
    with NodeProcess(['--params-file', str(tmp_path / 'van.yaml')], env=loopback_environment(),
                     log_dir=tmp_path) as process:
        probe = Probe({'front': '/front/points'}, probe_name='van_probe')
        try:
            assert probe.wait_for_windrow_node(30.0, process), process.log()
            sensor = load_urdf_text(urdf).transform('base_link', 'front_lidar')
            scene = RidgeScene(offset=-0.6)  # 0.6 m to the right = y -0.6 on REP-103
            points = np.column_stack([scene.lattice(0.05, 0.05)[:, [1, 0, 2]]])
            layout, data = zed_cloud(into_sensor(points, sensor))
            _, path = send(probe, 'front', layout, data, frame_id='front_lidar')
            xyz = path_xyz(path)
            np.testing.assert_allclose(xyz[:, 1], -0.6, atol=1e-4)
            np.testing.assert_allclose(xyz[:, 0], np.arange(4.5, 10.0, 1.0))
            q = path.poses[0].pose.orientation
            assert math.isclose(2 * math.atan2(q.z, q.w), 0.0, abs_tol=1e-6)  # along +x
        finally:
            probe.destroy_node()


def own_node(name: str) -> tuple[list[str], dict[str, str]]:
    """Arguments and sensor topics for a node of a test's own: its own name and input topics, so
    the module's node (running meanwhile) neither takes its clouds nor mixes into its diagnostics."""
    own_topics = {sensor: f'/{name}/{sensor}/points' for sensor in FRAMES}
    args = ['-r', f'__node:={name}', *[a for s, t in own_topics.items() for a in ('-p', f'{s}.input_topic:={t}')]]
    return args, own_topics


def test_a_switch_of_windrow_asked_for_on_select(ros, tmp_path):
    # Two windrows 3.5 m apart on a grid that sees both: right (nothing there) is refused on
    # ~/select and as the follow parameter, which keeps its value; left shifts the track onto the
    # neighbour, confirmed over the next clouds before guidance resumes, the Path on it.
    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    # stale_after: the clouds come at the test's pace, which a busy machine slows; the windrow must
    # not be lost to silence between them
    own_args, own_topics = own_node('select_node')
    args = [*own_args, '-p', f'urdf_file:={URDF}', '-p', 'diagnostics_period:=0.1', '-p', 'x_min:=-6.0',
            '-p', 'x_max:=6.0', '-p', 'stale_after:=10.0']
    scenario = build('two-windrows', 3.0, seed=8)
    frames = [sensor_cloud(scenario, 'ouster', t, model=OusterModel(columns=512)) for t in np.arange(0.0, 2.0, 0.1)]
    with NodeProcess(args, env=loopback_environment(), log_dir=tmp_path) as process:
        probe = Probe({'ouster': own_topics['ouster']}, node_name='select_node', probe_name='select_probe')
        try:
            assert probe.wait_for_windrow_node(30.0, process), process.log()

            def guidance_after(check):
                probe.diagnostics.clear()
                assert probe.spin_until(lambda: probe.latest_diagnostics('guidance') is not None and check(
                    probe.latest_diagnostics('guidance')[2]), 5), probe.latest_diagnostics('guidance')
                return probe.latest_diagnostics('guidance')[2]

            for t, frame in zip(np.arange(0.0, 0.6, 0.1), frames[:6]):
                _, path = send(probe, 'ouster', *frame, seconds=200.0 + t)
            assert abs(np.median(path_xyz(path)[:, 0])) < 0.3  # on the windrow under the tractor
            values = guidance_after(lambda v: v['state'] == 'detected')
            probe.publish_select('right')
            values = guidance_after(lambda v: 'refused' in v['last_selection'])
            assert 'no windrow seen on the right' in values['last_selection'] and values['follow'] == 'nearest'
            (result,) = probe.set_node_parameters({'follow': 'right'})
            assert not result.successful and 'no windrow seen on the right' in result.reason
            probe.publish_select('left')
            values = guidance_after(lambda v: v['state'] == 'switching')
            assert values['follow'] == 'left' and values['last_selection'].startswith('left: switching by -3.')
            assert 'lateral_error_m' not in values  # no guidance while switching
            states = []
            for t, frame in zip(np.arange(0.6, 2.0, 0.1), frames[6:]):
                _, path = send(probe, 'ouster', *frame, seconds=200.0 + t)
                states.append(guidance_after(lambda v: True)['state'])
                if states[-1] == 'detected':
                    break
            assert states[0] == 'switching' and states[-1] == 'detected', states
            assert abs(np.median(path_xyz(path)[:, 0]) + 3.5) < 0.3  # the Path on the neighbour
            assert abs(float(guidance_after(lambda v: 'lateral_error_m' in v)['lateral_error_m']) + 3.5) < 0.3
        finally:
            probe.destroy_node()
    assert 'Traceback' not in process.log()


def test_a_stereo_camera_knocked_out_of_place_is_a_warning(ros, tmp_path):
    # The node's rig says the ZED is pitched 1.5 degrees and 10 cm lower than it is (the clouds are
    # rendered from where it is): the mount check compares its ground with the Ouster's of the same
    # moment and warns, with the core's figures; the same clouds through the true rig: no warning.
    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    text = config_file(DEFAULT_URDF).read_text()
    axes = (DEFAULTS.lateral_axis_index, DEFAULTS.forward_axis_index)
    knocked = MountCorrection(pitch=math.radians(1.5), height=-0.10).corrected(TREE.transform('base_link', 'zed_left_camera_frame'), axes)
    joint = TREE.parent_joint['zed_left_camera_frame']
    origin = TREE.transform('base_link', joint.parent).inverse() @ knocked
    (tmp_path / 'knocked.urdf').write_text(with_joint_origin(text, joint.name, origin))
    scenario = build('straight', 2.0, seed=2)
    ouster = sensor_cloud(scenario, 'ouster', 1.0, model=OusterModel(columns=512))
    zed = sensor_cloud(scenario, 'zed', 1.02)
    for urdf, warned in ((tmp_path / 'knocked.urdf', True), (URDF, False)):
        check = MountCheck(['zed'])  # what the node should find
        rig = load_urdf(urdf)
        lidar = None
        for sensor, frame in (('ouster', ouster), ('zed', zed)):
            mount = rig.transform('base_link', FRAMES[sensor])
            lidar = detect(xyz_view(*frame), mount, DEFAULTS.for_sensor(sensor), alpha=alpha_view(*frame),
                           lent_tilt=None if lidar is None else lidar.row_tilt)
            check.on_cloud(sensor, 100.0 + (0.02 if sensor == 'zed' else 0.0), xyz_view(*frame), mount,
                           lidar.centerline, DEFAULTS.for_sensor(sensor))
        offset, pairs = check.estimate('zed')
        assert pairs == 1
        own_args, own_topics = own_node('mount_node')
        args = [*own_args, '-p', f'urdf_file:={urdf}', '-p', 'diagnostics_period:=0.1']
        (tmp_path / str(warned)).mkdir()
        with NodeProcess(args, env=loopback_environment(), log_dir=tmp_path / str(warned)) as process:
            probe = Probe(own_topics, node_name='mount_node', probe_name='mount_probe')
            try:
                assert probe.wait_for_windrow_node(30.0, process), process.log()
                send(probe, 'ouster', *ouster, seconds=100.0)
                send(probe, 'zed', *zed, seconds=100.02)
                probe.diagnostics.clear()
                assert probe.spin_until(lambda p=probe: (p.latest_diagnostics('mount check') or (0, '', {}))[2].get(
                    'zed_pairs') == '1', 5), probe.latest_diagnostics('mount check')
                level, message, values = probe.latest_diagnostics('mount check')
            finally:
                probe.destroy_node()
        # the node's ZED line (which leaves the windrow out of the ground) had the followed line's prior
        assert float(values['zed_ground_height_m']) == pytest.approx(offset.height, abs=0.002)
        assert float(values['zed_ground_pitch_rad']) == pytest.approx(offset.pitch, abs=0.0003)
        if warned:
            assert level == 1 and 'zed ground off the ouster' in message and 'windrow_centerline_calibrate' in message
            assert abs(offset.pitch) > math.radians(1.0) and abs(offset.height) > 0.05
        else:
            assert level == 0 and 'stereo ground within 5 cm' in message, message
            assert abs(offset.pitch) < math.radians(0.2) and abs(offset.height) < 0.02


def load_urdf_text(text: str):
    from windrow_centerline.io.urdf import parse_urdf  # noqa: PLC0415

    return parse_urdf(text)


def test_unused_field_layouts_are_fine(node):
    # A plain float64 XYZ cloud (no driver layout) is converted and processed like any other.
    probe, _ = node
    points = into_sensor(RidgeScene(offset=-0.2).lattice(0.05, 0.05), TREE.transform('base_link', 'os_sensor'))
    fields = (CloudField('x', 0, 8), CloudField('y', 8, 8), CloudField('z', 16, 8))
    layout = CloudLayout.packed(fields, 24, 1, points.shape[0])
    data = points.astype('<f8').tobytes()
    _, path = send(probe, 'ouster', layout, data)
    np.testing.assert_allclose(path_xyz(path)[:, 0], -0.2, atol=1e-4)


def test_the_rig_from_the_robot_description_topic(ros, tmp_path):
    # Neither urdf_file nor robot_description: clouds wait (counted, said) for /robot_description,
    # then follow it, and a newer one replaces it (here with the sensor 10 cm further right).
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy  # noqa: PLC0415
    from std_msgs.msg import String  # noqa: PLC0415

    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    rig = config_file(DEFAULT_URDF).read_text()
    moved = rig.replace('<origin xyz="0.10 0.26 2.98"', '<origin xyz="0.20 0.26 2.98"')
    assert moved != rig
    # a node name of its own: the module's other node is running too
    args = ['-r', '__node:=rig_node', '-p', 'robot_description_timeout:=120.0', '-p', 'diagnostics_period:=0.2']
    with NodeProcess(args, env=loopback_environment(), log_dir=tmp_path) as process:
        probe = Probe(TOPICS, node_name='rig_node', probe_name='rig_probe')
        latched = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=QoSReliabilityPolicy.RELIABLE)
        describe = probe.create_publisher(String, topics.ROBOT_DESCRIPTION, latched)
        try:
            assert probe.wait_for_windrow_node(30.0, process), process.log()
            layout, data = scene_cloud('ouster', RidgeScene(offset=0.33, width=1.6))
            probe.publish_cloud('ouster', layout, data, FRAMES['ouster'], 50.0)

            def waiting() -> bool:
                latest = probe.latest_diagnostics('ouster')
                return latest is not None and latest[2].get('rejected_waiting_for_robot_description') == '1'
            assert probe.spin_until(waiting, ANSWER_TIMEOUT), process.log()
            assert 'waiting for /robot_description' in probe.latest_diagnostics('ouster')[2]['last_rejection']
            describe.publish(String(data=rig))
            assert probe.spin_until(lambda: 'rig from /robot_description' in process.log(), ANSWER_TIMEOUT)
            _, path = send(probe, 'ouster', layout, data)
            np.testing.assert_allclose(path_xyz(path), expected('ouster', layout, data).centerline.xyz(), atol=1e-9)
            describe.publish(String(data=moved))
            assert probe.spin_until(lambda: process.log().count('rig from /robot_description') == 2,
                                    ANSWER_TIMEOUT)
            _, path = send(probe, 'ouster', layout, data)
            shifted = path_xyz(path)[:, 0] - path_xyz(send(probe, 'ouster', layout, data)[1])[:, 0]
            assert np.all(shifted == 0)  # the same rig cloud after cloud
            assert np.mean(path_xyz(path)[:, 0]) == pytest.approx(
                np.mean(expected('ouster', layout, data).centerline.xyz()[:, 0]) + 0.10, abs=0.03)
            assert 'sensor frame os_sensor resolved' in process.log()
        finally:
            probe.destroy_node()


def test_without_any_rig_the_packaged_one_with_a_warning(ros, tmp_path):
    from windrow_centerline.ros_tools.node_harness import NodeProcess, Probe  # noqa: PLC0415

    args = ['-r', '__node:=packaged_node', '-p', 'robot_description_timeout:=0.5', '-p', 'diagnostics_period:=0.2']
    with NodeProcess(args, env=loopback_environment(), log_dir=tmp_path) as process:
        probe = Probe(TOPICS, node_name='packaged_node', probe_name='packaged_probe')
        try:
            assert probe.wait_for_windrow_node(30.0, process), process.log()
            layout, data = scene_cloud('ouster', RidgeScene(offset=0.33, width=1.6))
            assert probe.spin_until(lambda: 'describes one particular tractor' in process.log(), ANSWER_TIMEOUT)
            _, path = send(probe, 'ouster', layout, data)
            np.testing.assert_allclose(path_xyz(path), expected('ouster', layout, data).centerline.xyz(), atol=1e-9)
            def warned() -> bool:  # the diagnostics after the switch (the ones before still say waiting)
                statuses = [s for array in probe.diagnostics for s in array.status
                            if s.name == 'packaged_node: extrinsics']
                return bool(statuses) and 'describes one particular tractor' in statuses[-1].message
            assert probe.spin_until(warned, ANSWER_TIMEOUT)
        finally:
            probe.destroy_node()


def test_a_failing_mount_check_costs_no_cloud(ros):
    """The mount check runs after a cloud's outputs: its failure is logged, the cloud still counts."""
    from rclpy.parameter import Parameter  # noqa: PLC0415
    from rclpy.serialization import serialize_message  # noqa: PLC0415
    from std_msgs.msg import Header  # noqa: PLC0415

    from windrow_centerline.ros.node import WindrowCenterlineNode  # noqa: PLC0415
    from windrow_centerline.ros.rclpy_messages import cloud_message  # noqa: PLC0415

    node = WindrowCenterlineNode(parameter_overrides=[Parameter('urdf_file', value=URDF)])
    try:
        calls = []

        def failing(*args, **kwargs):
            calls.append(args[0])
            raise ValueError('no ground in this cloud')

        node.mount_check.on_cloud = failing
        layout, data = scene_cloud('ouster', RidgeScene(offset=0.2))
        node.on_cloud('ouster', serialize_message(cloud_message(layout, data, Header(frame_id='os_sensor'))))
        assert calls == ['ouster']
        monitor = node.monitors['ouster']
        assert monitor.processed == 1 and not monitor.rejected
        np.testing.assert_allclose(node.outputs.sensors['ouster'].latest.xyz(),
                                   expected('ouster', layout, data).centerline.xyz(), atol=1e-9)
    finally:
        node.destroy_node()
