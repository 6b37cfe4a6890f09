"""PointCloud2 decoding: every driver layout, organized clouds, padding, byte order, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.errors import CloudFormatError
from windrow_centerline.io.cloud import (
    FLOAT32,
    FLOAT64,
    OUSTER_FIELDS,
    OUSTER_POINT_STEP,
    XYZ_FIELDS,
    XYZ_POINT_STEP,
    ZED_FIELDS,
    ZED_POINT_STEP,
    CloudField,
    CloudLayout,
    decode_xyz,
    encode_points,
    record_dtype,
    valid_points,
    xyz_view,
)

RNG = np.random.default_rng(7)


def xyz_values(shape: tuple[int, ...]) -> np.ndarray:
    return RNG.uniform(-20, 20, shape + (3,)).astype(np.float32)


def packed(fields, step, xyz, **extra):
    values = {'x': xyz[..., 0], 'y': xyz[..., 1], 'z': xyz[..., 2], **extra}
    shape = xyz.shape[:-1]
    height, width = (shape if len(shape) == 2 else (1, shape[0]))
    return CloudLayout.packed(fields, step, height, width), encode_points(fields, step, values)


@pytest.mark.parametrize(('fields', 'step'), [
    (OUSTER_FIELDS, OUSTER_POINT_STEP), (ZED_FIELDS, ZED_POINT_STEP), (XYZ_FIELDS, XYZ_POINT_STEP)])
def test_driver_layouts_are_viewed_without_copy(fields, step):
    xyz = xyz_values((4, 50))
    layout, data = packed(fields, step, xyz)
    buffer = bytearray(data)
    view = xyz_view(layout, buffer)
    assert view.shape == (4, 50, 3)
    np.testing.assert_array_equal(view, xyz)
    assert np.shares_memory(view, np.frombuffer(buffer, np.uint8)), 'decoded by copying'


def test_ouster_extra_fields_do_not_leak_into_xyz():
    xyz = xyz_values((2, 8))
    layout, data = packed(OUSTER_FIELDS, OUSTER_POINT_STEP, xyz,
                          intensity=np.full((2, 8), 7.0), ring=np.ones((2, 8)), range=np.full((2, 8), 9))
    np.testing.assert_array_equal(xyz_view(layout, data), xyz)


def test_float64_fields():
    fields = (CloudField('x', 0, FLOAT64), CloudField('y', 8, FLOAT64), CloudField('z', 16, FLOAT64))
    xyz = RNG.uniform(-5, 5, (30, 3))
    layout, data = packed(fields, 24, xyz)
    np.testing.assert_allclose(decode_xyz(layout, data), xyz.astype(np.float32))


def test_big_endian_is_converted():
    xyz = xyz_values((25,))
    data = encode_points(ZED_FIELDS, ZED_POINT_STEP, {'x': xyz[:, 0], 'y': xyz[:, 1], 'z': xyz[:, 2]},
                         bigendian=True)
    layout = CloudLayout(ZED_FIELDS, ZED_POINT_STEP, ZED_POINT_STEP * 25, 1, 25, is_bigendian=True)
    assert data != encode_points(ZED_FIELDS, ZED_POINT_STEP, {'x': xyz[:, 0], 'y': xyz[:, 1], 'z': xyz[:, 2]})
    np.testing.assert_array_equal(decode_xyz(layout, data), xyz)


def test_xyz_in_other_order_and_offsets():
    fields = (CloudField('z', 0, FLOAT32), CloudField('intensity', 4, FLOAT32), CloudField('x', 8, FLOAT32), CloudField('y', 16, FLOAT32))
    xyz = xyz_values((10,))
    layout, data = packed(fields, 20, xyz)
    np.testing.assert_array_equal(decode_xyz(layout, data), xyz)


def test_row_step_padding_and_organized_shape():
    height, width, pad = 3, 5, 8
    xyz = xyz_values((height, width))
    rows = np.zeros((height, width), dtype=record_dtype(XYZ_FIELDS, XYZ_POINT_STEP))
    rows['x'], rows['y'], rows['z'] = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    data = b''.join(rows[r].tobytes() + b'\xee' * pad for r in range(height))
    layout = CloudLayout(XYZ_FIELDS, XYZ_POINT_STEP, width * XYZ_POINT_STEP + pad, height, width)
    view = xyz_view(layout, data)
    assert view.shape == (height, width, 3)
    np.testing.assert_array_equal(view, xyz)


def test_no_returns_nan_and_zero_are_dropped():
    xyz = xyz_values((4, 6))
    xyz[0, 0] = np.nan
    xyz[1, 2] = 0.0
    xyz[2, 3, 1] = np.inf
    layout, data = packed(OUSTER_FIELDS, OUSTER_POINT_STEP, xyz)
    points = decode_xyz(layout, data)
    assert points.shape == (21, 3)
    assert np.isfinite(points).all() and points.any(axis=1).all()
    kept = np.ones((4, 6), bool)
    kept[0, 0] = kept[1, 2] = kept[2, 3] = False
    np.testing.assert_array_equal(points, xyz[kept])


def test_point_with_one_zero_coordinate_is_kept():
    xyz = np.array([[0.0, 0.0, 1.5], [0.0, 0.0, 0.0]], np.float32)
    assert valid_points(xyz).tolist() == [[0.0, 0.0, 1.5]]


def test_empty_cloud():
    layout = CloudLayout.packed(XYZ_FIELDS, XYZ_POINT_STEP, 1, 0)
    assert decode_xyz(layout, b'').shape == (0, 3)


def test_rclpy_message_data_is_read_in_place():
    # the core's own environment (the oldest numpy, no ROS) has no rclpy: there this one is not for it
    Header = pytest.importorskip('std_msgs.msg', reason='ROS message packages absent (the core-only run)').Header

    from windrow_centerline.ros.rclpy_messages import cloud_message  # noqa: PLC0415

    xyz = xyz_values((2, 16))
    layout, data = packed(OUSTER_FIELDS, OUSTER_POINT_STEP, xyz)
    msg = cloud_message(layout, data, Header(frame_id='os_sensor'))
    view = xyz_view(CloudLayout.from_msg(msg), msg.data)
    np.testing.assert_array_equal(view, xyz)
    assert np.shares_memory(view, np.frombuffer(msg.data, np.uint8))


@pytest.mark.parametrize(('layout', 'size', 'message'), [
    (CloudLayout.packed(XYZ_FIELDS[:2], 12, 1, 4), 48, "no 'z' field"),
    (CloudLayout.packed(XYZ_FIELDS[1:], 12, 1, 4), 48, "no 'x' field"),
    (CloudLayout.packed(XYZ_FIELDS, 12, 1, 4), 47, 'data is 47 bytes but height 1 x row_step 48 claims 48'),
    (CloudLayout.packed(XYZ_FIELDS, 12, 1000, 1000), 48, 'claims 12000000'),
    (CloudLayout(XYZ_FIELDS, 12, 40, 2, 4), 96, 'row_step 40 is less than width 4 x point_step 12'),
    (CloudLayout.packed((*XYZ_FIELDS[:2], CloudField('z', 10, FLOAT32)), 12, 1, 4), 48,
     "field 'z' at offset 10 (4 bytes) does not fit in point_step 12"),
    (CloudLayout.packed((*XYZ_FIELDS, CloudField('x', 0, FLOAT32)), 12, 1, 4), 48, "2 fields named 'x'"),
    (CloudLayout.packed((*XYZ_FIELDS[:2], CloudField('z', 8, 9)), 12, 1, 4), 48, "unknown datatype 9"),
    (CloudLayout.packed((*XYZ_FIELDS[:2], CloudField('z', 8, FLOAT32, 0)), 12, 1, 4), 48, "count 0"),
])
def test_bad_clouds_are_rejected_with_the_reason(layout, size, message):
    with pytest.raises(CloudFormatError, match=message.replace('(', r'\(').replace(')', r'\)')):
        xyz_view(layout, bytes(size))


def test_not_a_buffer():
    with pytest.raises(CloudFormatError, match='not a byte buffer'):
        xyz_view(CloudLayout.packed(XYZ_FIELDS, 12, 1, 1), object())


def test_from_msg_rejects_non_clouds():
    with pytest.raises(CloudFormatError, match='not a PointCloud2'):
        CloudLayout.from_msg(object())
