"""PointCloud2 read straight from serialized CDR, against rclpy's and rosbags' serializers."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from windrow_centerline.errors import CloudFormatError
from windrow_centerline.io.bagwrite import TYPESTORE, cloud_msg
from windrow_centerline.io.cdr import parse_pointcloud2
from windrow_centerline.io.cloud import (
    OUSTER_FIELDS,
    OUSTER_POINT_STEP,
    CloudField,
    CloudLayout,
    encode_points,
    xyz_view,
)
from windrow_centerline.ros.rclpy_messages import cloud_message

RNG = np.random.default_rng(5)


def organized(height=4, width=9):
    xyz = RNG.uniform(-9, 9, (height, width, 3)).astype(np.float32)
    data = encode_points(OUSTER_FIELDS, OUSTER_POINT_STEP, {'x': xyz[..., 0], 'y': xyz[..., 1], 'z': xyz[..., 2]})
    return CloudLayout.packed(OUSTER_FIELDS, OUSTER_POINT_STEP, height, width), data, xyz


@pytest.mark.parametrize('frame_id', ['os_sensor', 'a', 'zed_left_camera_frame_with_a_long_name'])
def test_rclpy_serialized_cloud(frame_id):
    layout, data, xyz = organized()
    message = cloud_message(layout, data, Header(frame_id=frame_id))
    message.header.stamp.sec, message.header.stamp.nanosec = 1_754_042_400, 123_456_789
    raw = serialize_message(message)
    record = parse_pointcloud2(raw)
    assert (record.frame_id, record.stamp_sec, record.stamp_nanosec) == (frame_id, 1_754_042_400, 123_456_789)
    assert record.layout == layout
    view = xyz_view(record.layout, record.data)
    np.testing.assert_array_equal(view, xyz)
    assert np.shares_memory(view, np.frombuffer(raw, np.uint8))


def test_rosbags_serialized_cloud_with_padding_and_odd_fields():
    fields = (CloudField('x', 0, 7), CloudField('y', 4, 7), CloudField('z', 8, 7), CloudField('ok', 12, 2, 3))
    layout = CloudLayout(fields, 16, 16 * 5 + 4, 2, 5, is_bigendian=False)
    data = bytes(layout.row_step * 2)
    raw = TYPESTORE.serialize_cdr(cloud_msg(layout, data, 12.5, 'f'), 'sensor_msgs/msg/PointCloud2')
    record = parse_pointcloud2(raw)
    assert record.layout == layout and record.stamp == pytest.approx(12.5) and len(record.data) == len(data)


def test_big_endian_cdr():
    layout, data, _ = organized(1, 3)
    message = cloud_msg(layout, data, 3.0, 'os_sensor')
    raw = TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/PointCloud2', little_endian=False)
    assert raw[1] == 0
    record = parse_pointcloud2(raw)
    assert record.layout == layout and record.frame_id == 'os_sensor' and bytes(record.data) == data


def test_every_truncation_is_a_clear_error():
    layout, data, _ = organized(1, 2)
    raw = serialize_message(cloud_message(layout, data, Header(frame_id='os_sensor')))
    for length in range(len(raw) - 1):
        with pytest.raises(CloudFormatError):
            parse_pointcloud2(raw[:length])


@pytest.mark.parametrize(('raw', 'message'), [
    (b'\x00', 'no CDR header'),
    (b'\x00\x07\x00\x00' + bytes(40), 'not a plain CDR message'),
    (b'\x00\x01\x00\x00' + bytes(8) + (10**9).to_bytes(4, 'little') + bytes(40), 'bad string length'),
])
def test_damaged_headers(raw, message):
    with pytest.raises(CloudFormatError, match=message):
        parse_pointcloud2(raw)


@pytest.mark.parametrize('frame_id', ['', 'a', 'base_link', 'abcdefg'])
@pytest.mark.parametrize('count', [0, 1, 2, 5])
def test_path_positions_read_in_place_as_the_typestore_reads_them(frame_id, count):
    from windrow_centerline.io import bagwrite  # noqa: PLC0415
    from windrow_centerline.io import message_builders as messages  # noqa: PLC0415
    from windrow_centerline.io.cdr import path_positions  # noqa: PLC0415

    points = np.random.default_rng(count).random((count, 3))
    raw = bytes(bagwrite.TYPESTORE.serialize_cdr(
        messages.path(bagwrite.TYPES, points, messages.header_at(bagwrite.TYPES, 12.5, frame_id)), 'nav_msgs/msg/Path'))
    stamp, got = path_positions(raw)
    assert stamp == 12.5 and np.array_equal(got, points.reshape(-1, 3))
    for cut in range(len(raw)):  # damage: the deserializer's turn (None) or the part that is whole, never a crash
        path_positions(raw[:cut])


def test_a_path_whose_poses_differ_in_frame_is_left_to_the_deserializer():
    from windrow_centerline.io import bagwrite  # noqa: PLC0415
    from windrow_centerline.io import message_builders as messages  # noqa: PLC0415
    from windrow_centerline.io.cdr import path_positions  # noqa: PLC0415

    types = bagwrite.TYPES
    path = messages.path(types, np.zeros((3, 3)), messages.header_at(types, 1.0, 'base_link'))
    path.poses[2].header = messages.header_at(types, 1.0, 'odom')
    assert path_positions(bytes(bagwrite.TYPESTORE.serialize_cdr(path, 'nav_msgs/msg/Path'))) is None


@pytest.mark.parametrize('frame_id', ['', 'a', 'abc', 'base_link', 'abcdefg', 'a_frame_of_twenty_one'])
@pytest.mark.parametrize('count', [0, 1, 2, 3, 7])
def test_serialized_path_is_the_typestores_path_to_the_byte(frame_id, count):
    """The node's bytes-built Path against the message builder's, serialized by rosbags (which
    zeroes the padding, as the builder does; rclpy leaves whatever was in memory there)."""
    from windrow_centerline.io import bagwrite  # noqa: PLC0415
    from windrow_centerline.io import message_builders as messages  # noqa: PLC0415
    from windrow_centerline.io.cdr import path_positions, serialized_path  # noqa: PLC0415

    points = np.random.default_rng(count).normal(size=(count, 3))
    stamped = messages.header(bagwrite.TYPES, messages.time(bagwrite.TYPES, 1_754_042_401, 987_654_321), frame_id)
    expected = bytes(bagwrite.TYPESTORE.serialize_cdr(messages.path(bagwrite.TYPES, points, stamped, 'x'),
                                                      'nav_msgs/msg/Path'))
    raw = serialized_path(1_754_042_401, 987_654_321, frame_id, points, messages.path_orientations(points, 'x'))
    assert raw == expected
    assert np.array_equal(path_positions(raw)[1], points.reshape(-1, 3))


@pytest.mark.parametrize('frame_id', ['', 'a', 'abcd', 'base_link', 'abcdefg'])
def test_small_messages_built_as_bytes_are_the_typestores_to_the_byte(frame_id):
    """The node's guidance pose, errors and row sigma, against rosbags' serialization of the same
    messages built by the message builders."""
    from windrow_centerline.io import bagwrite  # noqa: PLC0415
    from windrow_centerline.io import message_builders as messages  # noqa: PLC0415
    from windrow_centerline.io.cdr import serialized_float64, serialized_float64_array, serialized_pose_stamped  # noqa: PLC0415

    types, store = bagwrite.TYPES, bagwrite.TYPESTORE
    stamped = messages.header(types, messages.time(types, 1_754_042_401, 987_654_321), frame_id)
    pose = messages.pose_at(types, stamped, (0.1, 7.0, 0.0), 1.9)
    q = pose.pose.orientation
    raw = serialized_pose_stamped(1_754_042_401, 987_654_321, frame_id, (0.1, 7.0, 0.0), (q.x, q.y, q.z, q.w))
    assert raw == bytes(store.serialize_cdr(pose, 'geometry_msgs/msg/PoseStamped'))
    assert serialized_float64(-0.0123) == bytes(store.serialize_cdr(types('std_msgs/msg/Float64')(data=-0.0123),
                                                                    'std_msgs/msg/Float64'))
    for count in (0, 1, 5):
        values = np.linspace(0.01, 0.05, count)
        array = types('std_msgs/msg/Float64MultiArray')(
            layout=types('std_msgs/msg/MultiArrayLayout')(dim=[], data_offset=0), data=values)
        assert serialized_float64_array(values) == bytes(store.serialize_cdr(array, 'std_msgs/msg/Float64MultiArray'))
