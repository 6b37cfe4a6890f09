"""Outputs: the node's publishers, and what a cloud's result publishes (only to topics someone
listens to, the latched ones only on a change); a fake node, no DDS."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from fake_node import FakeNode
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.qos import QoSDurabilityPolicy
from rclpy.serialization import deserialize_message

from windrow_centerline import topics
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.detector import Detection
from windrow_centerline.guidance.follower import FollowResult
from windrow_centerline.guidance.fusion import fuse
from windrow_centerline.guidance.steering import SteeringCommand
from windrow_centerline.guidance.tracked_line import Guidance
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.ros.node_parameters import NodeParameters
from windrow_centerline.ros.outputs import Outputs

FORWARD = np.arange(4.5, 10.0, 1.0)
STAMP = Time(sec=12, nanosec=500_000_000)


def detection(lateral: float = 0.1) -> Detection:
    n = FORWARD.size
    values = np.full(n, lateral)
    line = Centerline(rows=np.arange(n), forward=FORWARD, lateral=values, height=np.full(n, 0.4), lateral_raw=values,
                      forward_raw=FORWARD, sigma=np.full(n, 0.02))
    return Detection(line, np.zeros((4, 3), dtype=np.float32), 1000)


@pytest.fixture
def made():
    """(node, outputs) for the Ouster and the ZED, nobody listening yet."""
    node = FakeNode()
    settings = NodeParameters(node).settings
    return node, Outputs(node, ['ouster', 'zed'], settings, 'base_link', None)


def listen(node: FakeNode, *names: str) -> None:
    for name in names:
        node.publishers[name].subscribers = 1


def test_every_topic_has_a_publisher_and_the_states_are_latched(made):
    node, _ = made
    for sensor in ('ouster', 'zed'):
        assert {topics.centerline(sensor), topics.row_sigma(sensor), topics.ridge_points(sensor)} <= set(node.publishers)
    assert {topics.FUSED, topics.TRACKED, topics.GUIDANCE, topics.STATE, topics.CMD_VEL, topics.STEERING_STATE,
            topics.AGREEMENT, topics.DIAGNOSTICS, topics.MARKERS} <= set(node.publishers)
    for latched in (topics.STATE, topics.STEERING_STATE):
        assert node.publishers[latched].qos.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL


def test_a_line_is_built_only_for_who_listens(made):
    node, outputs = made
    assert outputs.publish_line('ouster', STAMP, 12.5, detection(), with_ridge=False) == [0.02] * FORWARD.size
    assert not any(p.sent for p in node.publishers.values())
    assert not outputs.wants_ridge('ouster')
    listen(node, topics.centerline('ouster'), topics.ridge_points('ouster'))
    assert outputs.wants_ridge('ouster')
    outputs.publish_line('ouster', STAMP, 12.5, detection(), with_ridge=outputs.wants_ridge('ouster'))
    (path_bytes,) = node.publishers[topics.centerline('ouster')].sent
    path = deserialize_message(path_bytes, Path)
    assert (path.header.stamp.sec, path.header.frame_id, len(path.poses)) == (12, 'base_link', FORWARD.size)
    assert path.poses[0].pose.position.x == pytest.approx(0.1)  # Vario base_link: x lateral
    (ridge,) = node.publishers[topics.ridge_points('ouster')].sent
    assert ridge.width == 4


def test_the_agreement_needs_both_lines_close_in_time(made):
    node, outputs = made
    listen(node, topics.AGREEMENT)
    outputs.publish_line('ouster', STAMP, 12.5, detection(0.1), with_ridge=False)
    assert not node.publishers[topics.AGREEMENT].sent  # the ZED has no line yet
    outputs.publish_line('zed', STAMP, 12.5 + 10.0, detection(0.1), with_ridge=False)
    assert not node.publishers[topics.AGREEMENT].sent  # ten seconds apart
    outputs.publish_line('zed', STAMP, 12.52, detection(0.12), with_ridge=False)
    (score,) = node.publishers[topics.AGREEMENT].sent
    assert 0.0 < score.data <= 1.0


def test_guidance_publishes_its_errors_only_with_a_target_and_the_state_on_a_change(made):
    node, outputs = made
    listen(node, topics.LATERAL_ERROR, topics.FUSED)
    fused = fuse([(detection().centerline, np.full(FORWARD.size, 0.02))])
    lost = FollowResult(fused, ('ouster',), State.LOST, None)
    outputs.publish_guidance(lost, lambda: pytest.fail('the tracked line is made only for a listener'), STAMP)
    outputs.publish_guidance(lost, lambda: Centerline.empty(), STAMP)
    assert [m.data for m in node.publishers[topics.STATE].sent] == ['lost']  # once: latched, sent on a change
    assert type(node.publishers[topics.STATE].sent[0].data) is str
    assert not node.publishers[topics.LATERAL_ERROR].sent and len(node.publishers[topics.FUSED].sent) == 2
    target = Guidance(12.5, 0.1, 6.0, 0.0, -0.005, 0.01)
    outputs.publish_guidance(FollowResult(fused, ('ouster',), State.DETECTED, target), Centerline.empty, STAMP)
    assert len(node.publishers[topics.LATERAL_ERROR].sent) == 1
    assert [m.data for m in node.publishers[topics.STATE].sent] == ['lost', 'detected']


def test_the_command_is_speed_and_yaw_rate_stamped_with_its_cloud(made):
    node, outputs = made
    outputs.publish_command(SteeringCommand(12.5, curvature=0.02, speed=2.5, source='trail'), STAMP)
    (sent,) = node.publishers[topics.CMD_VEL].sent
    twist = deserialize_message(sent, TwistStamped)
    assert (twist.header.stamp.sec, twist.header.stamp.nanosec, twist.header.frame_id) == (12, 500_000_000, 'base_link')
    assert (twist.twist.linear.x, twist.twist.angular.z) == (2.5, pytest.approx(0.05))
    outputs.publish_steering_state('holding', 'windrow uncertain')
    outputs.publish_steering_state('holding', 'windrow uncertain')
    assert [m.data for m in node.publishers[topics.STEERING_STATE].sent] == ['holding: windrow uncertain']


def test_the_reference_mode_publishes_on_its_topic_parameters():
    node = FakeNode()
    settings = NodeParameters(node).settings
    names = {'input_topic': '/ouster/points', 'output_centerline_topic': 'centerline_poses',
             'output_ridge_points_topic': 'ridge', 'output_markers_topic': 'markers_ref', 'grid_resolution': '0.1'}
    outputs = Outputs(node, ['ouster'], settings, 'base_link', names)
    assert {'centerline_poses', 'ridge', 'markers_ref'} <= set(node.publishers)
    assert 'grid_resolution=0.1' in node.logger.said('info')[1]
    listen(node, 'centerline_poses')
    outputs.publish_line('ouster', STAMP, 12.5, detection(), with_ridge=False)
    (poses,) = node.publishers['centerline_poses'].sent
    assert len(poses.poses) == FORWARD.size
