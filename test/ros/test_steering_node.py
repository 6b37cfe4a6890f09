"""The steering command of the node, in this process on its own ROS clock (sim time, set by the
test): ~/engage, the TwistStamped by value, and the contract's rows as the node meets them (the
rows themselves: test/guidance/test_contract.py)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.sim.synthetic import RidgeScene, into_sensor, ouster_cloud

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_steering_node')

URDF = str(config_file(DEFAULT_URDF))
FRAME = 'os_sensor'
PERIOD = 0.05  # [s] between the test's clouds (the Ouster's 20 Hz)


@pytest.fixture(scope='module')
def clouds():
    """An Ouster cloud of a straight windrow 0.2 m off, and one of bare ground."""
    mount = load_urdf(URDF).transform('base_link', FRAME)
    ridge, flat = RidgeScene(offset=0.2), RidgeScene(height=0.0)
    return {name: ouster_cloud(into_sensor(scene.lattice(0.05, 0.05), mount), 128, 512)
            for name, scene in (('ridge', ridge), ('flat', flat))}


class Steered:
    """A node of this process on sim time, its clouds fed to its callback, its commands kept."""

    def __init__(self, *parameters: tuple[str, object]) -> None:
        from geometry_msgs.msg import TwistStamped  # noqa: PLC0415
        from rclpy.parameter import Parameter  # noqa: PLC0415
        from rclpy.serialization import deserialize_message  # noqa: PLC0415

        from windrow_centerline.ros.node import WindrowCenterlineNode  # noqa: PLC0415

        overrides = [Parameter('use_sim_time', value=True), *(Parameter(name, value=value) for name, value in parameters)]
        self.node = WindrowCenterlineNode(parameter_overrides=overrides)
        self.clock = self.node.get_clock()
        self.clock._set_ros_time_is_active(True)
        self.set_clock(1000.0)
        self.commands: list = []
        self.states: list[str] = []
        publish_command = self.node.outputs.command.publish
        publish_state = self.node.outputs.steering_state.publish

        def kept(message):
            self.commands.append(deserialize_message(message, TwistStamped))
            publish_command(message)

        def kept_state(message):
            self.states.append(message.data)
            publish_state(message)
        self.node.outputs.command.publish = kept
        self.node.outputs.steering_state.publish = kept_state

    def set_clock(self, seconds: float) -> None:
        from rclpy.time import Time  # noqa: PLC0415

        self.now = seconds
        self.clock.set_ros_time_override(Time(nanoseconds=int(round(seconds * 1e9)), clock_type=self.clock.clock_type))

    def cloud(self, layout_data, stamp: float | None = None, advance: float = PERIOD) -> float:
        """One cloud stamped ``stamp`` (else the clock's), the clock moved on by ``advance`` first."""
        from rclpy.serialization import serialize_message  # noqa: PLC0415
        from std_msgs.msg import Header  # noqa: PLC0415

        from windrow_centerline.ros.rclpy_messages import cloud_message  # noqa: PLC0415

        self.set_clock(self.now + advance)
        stamp = self.now if stamp is None else stamp
        sec = math.floor(stamp)
        header = Header(frame_id=FRAME)
        header.stamp.sec, header.stamp.nanosec = sec, int(round((stamp - sec) * 1e9))
        self.node.on_cloud('ouster', serialize_message(cloud_message(*layout_data, header)))
        return stamp

    def engage(self, on: bool = True):
        from std_srvs.srv import SetBool  # noqa: PLC0415

        return self.node.on_engage(SetBool.Request(data=on), SetBool.Response())

    def clouds(self, layout_data, count: int = 8) -> int:
        """``count`` clouds in turn (the windrow confirmed and followed); the commands sent so far."""
        for _ in range(count):
            self.cloud(layout_data)
        return len(self.commands)

    @property
    def state(self) -> str:
        return self.node.outputs.published_steering_state

    def close(self) -> None:
        self.node.destroy_node()


@pytest.fixture
def steered(ros):
    made: list[Steered] = []

    def make(*parameters):
        made.append(Steered(('urdf_file', URDF), *parameters))
        return made[-1]
    yield make
    for one in made:
        one.close()


def test_disengaged_at_start_everything_but_the_command(steered, clouds):
    tractor = steered()
    assert tractor.state.startswith('disengaged')
    for _ in range(10):
        tractor.cloud(clouds['ridge'])
    assert tractor.node.last_result.state == 'detected' and tractor.node.last_result.guidance is not None
    assert tractor.node.last_result.steering is not None  # the law ran
    assert tractor.commands == []


def test_engaged_a_command_per_cloud_by_value(steered, clouds):
    tractor = steered()
    response = tractor.engage()
    assert response.success and 'engaged' in response.message
    stamps = [tractor.cloud(clouds['ridge']) for _ in range(12)]
    assert tractor.state == 'commanding: engaged, windrow detected'
    sent = {c.header.stamp.sec * 10**9 + c.header.stamp.nanosec for c in tractor.commands}
    confirmed = [s for s in stamps if int(round(s * 1e9)) in sent]
    assert len(confirmed) == len(tractor.commands) >= 8  # after confirm_frames: every cloud's
    assert confirmed == stamps[-len(confirmed):]
    speed = tractor.node.settings.guidance.vehicle_speed  # no odometry: the assumed speed
    for command in tractor.commands:
        assert command.header.frame_id == 'base_link'
        assert command.twist.linear.x == pytest.approx(speed)
        curvature = command.twist.angular.z / speed
        assert abs(curvature) <= tractor.node.settings.guidance.max_curvature
    # the windrow 0.2 m right of the tractor: it turns right (clockwise, negative yaw rate)
    assert tractor.commands[-1].twist.angular.z < 0
    # the curvature changes within max_curvature_rate per second of stamps
    curvatures = np.array([c.twist.angular.z / speed for c in tractor.commands])
    assert np.all(np.abs(np.diff(curvatures)) <= tractor.node.settings.guidance.max_curvature_rate * PERIOD + 1e-12)


def test_no_command_twice_nor_from_an_older_cloud(steered, clouds):
    tractor = steered()
    tractor.engage()
    for _ in range(8):
        last = tractor.cloud(clouds['ridge'])
    count = len(tractor.commands)
    assert count
    tractor.cloud(clouds['ridge'], stamp=last)  # the same cloud again
    tractor.cloud(clouds['ridge'], stamp=last - 0.02)  # one stamped behind the newest
    assert len(tractor.commands) == count
    assert tractor.node.last_result.state == 'detected'
    tractor.cloud(clouds['ridge'])
    assert len(tractor.commands) == count + 1


def test_disengaged_on_request_and_uncertain_holds(steered, clouds):
    tractor = steered()
    tractor.engage()
    count = tractor.clouds(clouds['ridge'])
    tractor.cloud(clouds['flat'])  # the windrow not seen: uncertain
    assert tractor.node.last_result.state == 'uncertain'
    assert tractor.state == 'holding: windrow uncertain' and len(tractor.commands) == count
    for _ in range(3):
        tractor.cloud(clouds['ridge'])
    assert len(tractor.commands) > count
    assert tractor.engage(False).success
    count = len(tractor.commands)
    for _ in range(5):
        tractor.cloud(clouds['ridge'])
    assert len(tractor.commands) == count and tractor.state.startswith('disengaged')


def test_the_windrow_lost_ends_the_engagement(steered, clouds):
    tractor = steered()
    tractor.engage()
    count = tractor.clouds(clouds['ridge'])
    for _ in range(40):  # bare ground: uncertain, then lost after lost_distance of travel
        tractor.cloud(clouds['flat'])
        if tractor.node.last_result.state == 'lost':
            break
    assert tractor.node.last_result.state == 'lost'
    assert tractor.state == 'disengaged: windrow lost: engage again on the next windrow'
    for _ in range(8):  # the next windrow: found, not steered onto until engaged again
        tractor.cloud(clouds['ridge'])
    assert tractor.node.last_result.state == 'detected' and len(tractor.commands) == count


def test_every_sensor_stale_ends_the_engagement(steered, clouds):
    tractor = steered()
    tractor.engage()
    tractor.node.publish_diagnostics()  # engaged before any cloud: waiting for the windrow
    assert tractor.state.startswith('holding: every sensor stale (no cloud yet)'), tractor.state
    for _ in range(8):
        tractor.cloud(clouds['ridge'])
    count = len(tractor.commands)
    assert count
    tractor.set_clock(tractor.now + 2 * tractor.node.settings.guidance.stale_after)
    tractor.node.publish_diagnostics()
    assert tractor.node.pipeline.follower.windrow.state == 'lost'
    assert tractor.state.startswith('disengaged: every sensor stale (ouster: last cloud'), tractor.state
    for _ in range(8):  # the clouds come back: nothing is steered until engaged again
        tractor.cloud(clouds['ridge'])
    assert len(tractor.commands) == count
    tractor.engage()
    tractor.cloud(clouds['ridge'])
    assert len(tractor.commands) == count + 1


def test_odometry_configured_and_stale_holds(steered, clouds):
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    tractor = steered(('odometry_topic', '/odom'))
    tractor.engage()
    odometry = Odometry()
    odometry.twist.twist.linear.x = 2.5
    for _ in range(8):
        tractor.node.on_odometry(odometry)
        tractor.cloud(clouds['ridge'])
    assert tractor.commands and tractor.commands[-1].twist.linear.x == pytest.approx(2.5)  # odometry's speed
    count = len(tractor.commands)
    tractor.cloud(clouds['ridge'], advance=2 * tractor.node.settings.guidance.odometry_timeout)
    assert len(tractor.commands) == count and 'odometry stale' in tractor.state


def _paced_drive(tractor: Steered, clouds, pace: float) -> tuple[list, list[str], dict[str, str]]:
    """12 clouds and odometry at 20 Hz of the node's ROS clock, ``pace`` wall seconds to each of
    its seconds: the commands (stamp, speed, yaw rate), the steering states, the Ouster's diagnostics."""
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    diagnostics: list = []
    tractor.node.outputs.diagnostics.publish = diagnostics.append
    tractor.engage()
    odometry = Odometry()
    odometry.twist.twist.linear.x = 2.5
    for _ in range(12):
        started = time.monotonic()
        tractor.node.on_odometry(odometry)
        tractor.cloud(clouds['ridge'])
        time.sleep(max(0.0, pace * PERIOD - (time.monotonic() - started)))
    tractor.node.publish_diagnostics()
    ouster = next(s for s in diagnostics[-1].status if s.name.endswith(': ouster'))
    commands = [(c.header.stamp.sec, c.header.stamp.nanosec, c.twist.linear.x, c.twist.angular.z)
                for c in tractor.commands]
    return commands, tractor.states, {v.key: v.value for v in ouster.values}


@pytest.mark.slow  # the node on a slowed sim clock, 10 s of its time
def test_at_a_tenth_of_real_time_the_node_does_what_it_does_at_real_time(steered, clouds):
    """A simulation slower than real time (sim time at 0.1 x): every age, rate and timeout reads
    the ROS clock, so the node commands the same, and its diagnostics show the simulated rates."""
    as_fast_as_it_goes = _paced_drive(steered(('odometry_topic', '/odom')), clouds, 0.0)
    tenth = _paced_drive(steered(('odometry_topic', '/odom')), clouds, 10.0)  # 0.5 s of wall per cloud
    assert tenth[0] == as_fast_as_it_goes[0] and len(tenth[0]) >= 8  # every command, by value
    assert tenth[1] == as_fast_as_it_goes[1]
    for _, _, speed, _ in tenth[0]:
        assert speed == pytest.approx(2.5)  # odometry fresh on the ROS clock (0.5 s of wall apart)
    assert float(tenth[2]['input_rate_hz']) == pytest.approx(1.0 / PERIOD)  # not the wall's 2 Hz


def test_the_clock_jumping_back_resets_and_disengages(steered, clouds):
    tractor = steered()
    tractor.engage()
    count = tractor.clouds(clouds['ridge'])
    tractor.set_clock(tractor.now - 30.0)  # a bag looping under use_sim_time
    for _ in range(8):
        tractor.cloud(clouds['ridge'])
    assert len(tractor.commands) == count
    assert 'jumped back' in tractor.state and tractor.state.startswith('disengaged')
    assert any('jumped back' in s for s in tractor.states)
    assert not tractor.node.contract.engaged


def test_the_stamps_going_back_disengages(steered, clouds):
    """A bag looping without sim time: the clock runs on, the stamps start again."""
    tractor = steered()
    tractor.engage()
    count = tractor.clouds(clouds['ridge'])
    for index in range(8):
        tractor.cloud(clouds['ridge'], stamp=10.0 + index * PERIOD)
    assert len(tractor.commands) == count and not tractor.node.contract.engaged


def test_the_packaged_rig_never_engages(ros, clouds):
    tractor = Steered(('robot_description_timeout', 0.1))
    try:
        tractor.node.rig.on_timeout()  # no /robot_description came: the packaged rig
        assert tractor.node.rig.fallback
        response = tractor.engage()
        assert not response.success and 'packaged fallback' in response.message
        for _ in range(8):
            tractor.cloud(clouds['ridge'])
        assert tractor.node.last_result.state == 'detected' and tractor.commands == []
    finally:
        tractor.close()


def test_the_rig_cannot_change_while_engaged(ros, clouds):
    from std_msgs.msg import String  # noqa: PLC0415

    rig = config_file(DEFAULT_URDF).read_text()
    moved = rig.replace('<origin xyz="0.10 0.26 2.98"', '<origin xyz="0.20 0.26 2.98"')
    assert moved != rig
    tractor = Steered(('robot_description_timeout', 120.0))
    try:
        assert not tractor.engage().success  # no rig yet
        tractor.node.rig.on_robot_description(String(data=rig))
        assert tractor.engage().success
        before = tractor.node.rig.tree
        tractor.node.rig.on_robot_description(String(data=rig))  # the same again (its publisher restarted)
        assert tractor.node.rig.refused == 0 and tractor.node.rig.problem == ''
        tractor.node.rig.on_robot_description(String(data=moved))
        assert tractor.node.rig.tree is before and tractor.node.rig.refused == 1
        assert 'while the steering is engaged: refused' in tractor.node.rig.problem
        tractor.engage(False)
        tractor.node.rig.on_robot_description(String(data=moved))
        assert tractor.node.rig.tree is not before and tractor.node.rig.problem == ''
    finally:
        tractor.close()
