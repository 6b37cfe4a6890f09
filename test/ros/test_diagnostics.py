"""The diagnostics builders: each status from the state it reports, its level and key figures
(a fake node for the rig; no DDS)."""

from __future__ import annotations

from fake_node import FakeNode
import numpy as np
import pytest

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.mount_correction import MountCheck
from windrow_centerline.errors import UrdfError
from windrow_centerline.guidance.contract import RigStatus, SteeringContract
from windrow_centerline.guidance.follower import Follower
from windrow_centerline.guidance.steering import Steering
from windrow_centerline.guidance.tracked_line import GridRows
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros import diagnostics
from windrow_centerline.ros.monitor import SensorMonitor
from windrow_centerline.ros.node_parameters import NodeParameters
from windrow_centerline.ros.rig import Rig

FORWARD = np.arange(4.5, 10.0, 1.0)


def straight(lateral: float = 0.1) -> Centerline:
    n = FORWARD.size
    values = np.full(n, lateral)
    return Centerline(rows=np.arange(n), forward=FORWARD, lateral=values, height=np.full(n, 0.4), lateral_raw=values,
                      forward_raw=FORWARD, point_count=np.full(n, 100.0), crest=np.full(n, 0.4))


@pytest.fixture
def settings():
    return NodeParameters(FakeNode()).settings


def values_of(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_guidance_is_ok_only_while_detected_and_gives_the_errors_then(settings):
    follower = Follower(['ouster'], GridRows.of(settings.detector), settings.guidance)
    lost = diagnostics.guidance_status('wc', State.LOST, follower, None, settings, '', 0.0)
    assert lost.level == bytes([1]) and lost.message == 'lost: no windrow seen yet'
    assert 'lateral_error_m' not in values_of(lost)
    result = None
    for k in range(settings.guidance.confirm_frames):
        result = follower.on_line('ouster', straight(), 0.1 * k, 0.1 * k)
    assert result is not None and result.state == State.DETECTED
    status = diagnostics.guidance_status('wc', result.state, follower, result, settings, '/odom', 0.3)
    values = values_of(status)
    assert status.level == bytes([0]) and values['state'] == 'detected' and values['fused_sensors'] == 'ouster'
    assert float(values['lateral_error_m']) == pytest.approx(0.1, abs=1e-3)
    assert values['motion'] == f'assumed {settings.guidance.vehicle_speed} m/s'  # no odometry came
    follower.track.on_odometry(2.0, 0.0, 0.3)
    assert values_of(diagnostics.guidance_status('wc', result.state, follower, result, settings, '/odom', 0.3)
                     )['motion'] == 'odometry /odom'


def test_steering_warns_only_while_engaged_and_holding(settings):
    contract = SteeringContract(settings.guidance)
    steering = Steering(settings.guidance, GridRows.of(settings.detector))
    rig = Rig(FakeNode(), 'base_link', config_file(DEFAULT_URDF), '', 5.0)
    status = diagnostics.steering_status('wc', contract, steering, rig, settings)
    assert status.level == bytes([0]) and status.message.startswith('disengaged')
    accepted, _ = contract.engage(True, RigStatus(known=True, fallback=False))
    assert accepted
    contract.decide(None, State.UNCERTAIN, 0.0, False, False)
    status = diagnostics.steering_status('wc', contract, steering, rig, settings)
    assert status.level == bytes([1]) and status.message.startswith('holding') and values_of(status)['engaged'] == 'true'


def test_extrinsics_report_each_frame_and_warn_of_the_fallback():
    node = FakeNode()
    rig = Rig(node, 'base_link', '', '', 5.0)
    node.timers[0].fire()  # no /robot_description came: the packaged rig
    rig.transform('os_sensor')
    with pytest.raises(UrdfError):
        rig.transform('missing_frame')
    status = diagnostics.extrinsics_status('wc', rig)
    values = values_of(status)
    assert status.level == bytes([1]) and 'packaged URDF' in status.message
    assert values['frame_os_sensor'] == 'ok' and 'missing_frame' in values['frame_missing_frame']


def test_the_mount_check_says_why_it_is_off(settings):
    off = diagnostics.mount_status('wc', MountCheck(['zed'], period=0.0), ['ouster', 'zed'], settings)
    assert off.level == bytes([0]) and off.message == 'off (mount_check_period 0)'
    alone = diagnostics.mount_status('wc', MountCheck(['zed'], period=1.0), ['ouster'], settings)
    assert alone.message == 'no stereo sensor and LiDAR to compare'
    waiting = diagnostics.mount_status('wc', MountCheck(['zed'], period=1.0), ['ouster', 'zed'], settings)
    assert waiting.level == bytes([0]) and waiting.message == 'waiting for frame pairs of zed'


def test_a_sensor_status_is_its_monitors():
    monitor = SensorMonitor()
    status = diagnostics.sensor_status('wc', 'ouster', monitor, 0.0)
    assert (status.name, status.hardware_id, status.level, status.message) == ('wc: ouster', 'ouster', bytes([3]),
                                                                               'no input yet')


def test_the_process_clock_gives_the_share_since_the_last_status():
    clock = diagnostics.ProcessClock()
    clock.last = (clock.last[0] - 0.5, 100.0)  # half a CPU second spent since a status at 100 s
    values = values_of(clock.status('wc', 101.0, callbacks_s=0.25))
    assert float(values['cpu_percent']) >= 50.0 and values['cloud_callbacks_s'] == '0.2500'
    assert values_of(clock.status('wc', 101.0, 0.25))['cpu_percent'] == 'nan'  # no time since: no share
