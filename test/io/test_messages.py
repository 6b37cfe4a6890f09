"""The one set of message builders, for rclpy's classes (the node) and a rosbags typestore's
(the bags): the same message either way, to the serialized byte."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.io import bagwrite
from windrow_centerline.io import message_builders as messages
from windrow_centerline.io.cloud import OUSTER_FIELDS, OUSTER_POINT_STEP, CloudLayout
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file

LINE = np.array([[0.1, 4.5, 0.4], [0.15, 5.5, 0.42], [0.25, 6.5, 0.4]])


def both(build, msgtype: str) -> tuple[bytes, bytes]:
    """``build(types)`` serialized with rclpy and with the typestore; rclpy's bytes read back and
    written again by the typestore, as CDR leaves the padding between fields unspecified."""
    from rclpy.serialization import serialize_message  # noqa: PLC0415

    from windrow_centerline.ros.rclpy_messages import RCLPY  # noqa: PLC0415

    store = bagwrite.TYPESTORE
    from_rclpy = store.serialize_cdr(store.deserialize_cdr(bytes(serialize_message(build(RCLPY))), msgtype), msgtype)
    return bytes(from_rclpy), bytes(store.serialize_cdr(build(bagwrite.TYPES), msgtype))


def stamped(types):
    return messages.header(types, messages.time(types, 1_754_042_400, 123_456_789), 'base_link')


@pytest.mark.parametrize(('name', 'msgtype', 'build'), [
    ('path', 'nav_msgs/msg/Path', lambda t: messages.path(t, LINE, stamped(t))),
    ('one-point path', 'nav_msgs/msg/Path', lambda t: messages.path(t, LINE[:1], stamped(t))),
    ('ridge points', 'sensor_msgs/msg/PointCloud2', lambda t: messages.xyz_cloud(t, LINE.astype(np.float32), stamped(t))),
    ('driver cloud', 'sensor_msgs/msg/PointCloud2', lambda t: messages.point_cloud(
        t, CloudLayout(OUSTER_FIELDS, OUSTER_POINT_STEP, OUSTER_POINT_STEP * 2, height=1, width=2), bytes(96), stamped(t))),
    ('markers', 'visualization_msgs/msg/MarkerArray', lambda t: messages.marker_array(
        t, messages.centerline_markers(t, 'ouster', 0, LINE, stamped(t), 0.5))),
    ('markers of no line', 'visualization_msgs/msg/MarkerArray', lambda t: messages.marker_array(
        t, messages.centerline_markers(t, 'zed', 1, LINE[:0], stamped(t), 1.0))),
    ('reference markers', 'visualization_msgs/msg/MarkerArray', lambda t: messages.marker_array(
        t, messages.centerline_markers(t, 'ouster', 0, LINE, stamped(t), 1.0, messages.REFERENCE_MARKER_NAMESPACES))),
    ('pose array', 'geometry_msgs/msg/PoseArray', lambda t: messages.pose_array(t, LINE, stamped(t))),
    ('empty pose array', 'geometry_msgs/msg/PoseArray', lambda t: messages.pose_array(t, LINE[:0], stamped(t))),
    ('guidance', 'geometry_msgs/msg/PoseStamped', lambda t: messages.pose_at(t, stamped(t), (0.2, 6.0, 0.0), 1.6)),
    ('score', 'std_msgs/msg/Float64', lambda t: messages.float64(t, 0.978)),
])
def test_the_same_message_for_the_node_and_the_bags(name, msgtype, build):
    from_rclpy, from_bags = both(build, msgtype)
    assert from_rclpy == from_bags


def test_a_path_is_oriented_along_the_line():
    path = messages.path(bagwrite.TYPES, LINE, stamped(bagwrite.TYPES))
    assert [p.pose.position.y for p in path.poses] == [4.5, 5.5, 6.5]
    yaw = [2 * np.arctan2(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses]
    np.testing.assert_allclose(yaw, np.arctan2(1.0, [0.05, 0.075, 0.1]))  # forward along +y, drifting right
    single = messages.path(bagwrite.TYPES, LINE[:1], stamped(bagwrite.TYPES)).poses[0].pose.orientation
    assert 2 * np.arctan2(single.z, single.w) == pytest.approx(np.pi / 2)  # alone: facing forward


def test_the_reference_centerline_is_a_pose_array_of_unturned_poses():
    poses = messages.pose_array(bagwrite.TYPES, LINE, stamped(bagwrite.TYPES)).poses
    assert [(p.position.x, p.position.y, p.position.z) for p in poses] == [tuple(point) for point in LINE.tolist()]
    assert {(p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) for p in poses} == {(0, 0, 0, 1)}


def test_markers_are_deleted_where_there_is_no_line():
    types = bagwrite.TYPES
    line, spheres = messages.centerline_markers(types, 'zed', 1, LINE[:1], stamped(types), 1.0)
    assert (line.ns, line.action, len(line.points)) == ('zed/centerline', 2, 0)  # a strip needs two points
    assert (spheres.ns, spheres.action, len(spheres.points)) == ('zed/points', 0, 1)
    assert (spheres.color.r, spheres.color.g, spheres.color.b) == messages.SENSOR_COLOURS[1]


def test_the_rig_as_tf_static_has_every_joint():
    # only bags carry /tf_static (the node reads its URDF): built with the typestore's classes
    tree = load_urdf(config_file(DEFAULT_URDF))
    message = messages.tf_static(bagwrite.TYPES, tree, 10.5)
    assert {(t.header.frame_id, t.child_frame_id) for t in message.transforms} == \
        {(j.parent, j.child) for j in tree.parent_joint.values()}
    for transform in message.transforms:
        joint = tree.parent_joint[transform.child_frame_id]
        q = transform.transform.rotation
        np.testing.assert_allclose(np.linalg.norm([q.x, q.y, q.z, q.w]), 1.0)
        assert transform.transform.translation.x == joint.origin.translation[0]
    bagwrite.TYPESTORE.serialize_cdr(message, 'tf2_msgs/msg/TFMessage')  # a message the bags take


@pytest.mark.parametrize('n', [2, 3, 5, 14])
def test_path_headings_are_np_gradients_numbers(n):
    """A pose faces along the line as np.gradient of its points gives it, to the bit."""
    rng = np.random.default_rng(n)
    for _ in range(50):
        points = rng.normal(size=(n, 3)) * rng.uniform(0.01, 100.0)
        want = np.arctan2(np.gradient(points[:, 1]), np.gradient(points[:, 0]))
        assert np.array_equal(messages.line_yaw(points), want)
    assert messages.line_yaw(np.zeros((1, 3))).tolist() == [np.pi / 2]  # a single point faces forward
