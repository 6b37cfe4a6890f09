"""sensor_msgs/PointCloud2 straight from its serialized CDR bytes, without a message object.

A subscription that takes the serialized message (rclpy ``raw=True``) or a bag's raw record
skips the per-message conversion of the multi-megabyte ``data`` field into Python: the
layout is read here with struct, and ``data`` stays a view into the bytes. Every length
is checked against the buffer; damage raises CloudFormatError.
"""

from __future__ import annotations

from dataclasses import dataclass
import struct

import numpy as np

from windrow_centerline.errors import CloudFormatError
from windrow_centerline.io.cloud import CloudField, CloudLayout

# Field names and lengths are short in every real driver; longer is damage, not data.
_MAX_NAME = 256
_MAX_FIELDS = 256


@dataclass(frozen=True)
class CloudRecord:
    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    layout: CloudLayout
    data: memoryview

    @property
    def stamp(self) -> float:
        return self.stamp_sec + self.stamp_nanosec * 1e-9


class _Cursor:
    """Reads CDR primitives; alignment is relative to the payload after the 4-byte header."""

    def __init__(self, buffer: memoryview, little: bool) -> None:
        self.buffer = buffer
        self.position = 4
        self.order = '<' if little else '>'

    def _take(self, size: int, what: str) -> int:
        start = self.position
        if start + size > len(self.buffer):
            msg = f'serialized PointCloud2 is truncated in {what} (needs {start + size} bytes, has {len(self.buffer)})'
            raise CloudFormatError(msg)
        self.position = start + size
        return start

    def align(self, size: int) -> None:
        self.position += (-(self.position - 4)) % size

    def number(self, code: str, what: str) -> int:
        size = struct.calcsize(code)
        self.align(size)
        return struct.unpack_from(self.order + code, self.buffer, self._take(size, what))[0]

    def string(self, what: str) -> str:
        length = self.number('I', what)
        if length == 0 or length > _MAX_NAME:
            msg = f'serialized PointCloud2 has a bad string length {length} in {what}'
            raise CloudFormatError(msg)
        start = self._take(length, what)
        return bytes(self.buffer[start:start + length - 1]).decode('utf-8', errors='replace')

    def octets(self, what: str) -> memoryview:
        length = self.number('I', what)
        start = self._take(length, what)
        return self.buffer[start:start + length]


def _cursor(raw: bytes | bytearray | memoryview) -> _Cursor:
    """A cursor after the encapsulation header of a plain CDR message."""
    buffer = memoryview(raw).cast('B') if not isinstance(raw, memoryview) else raw.cast('B')
    if len(buffer) < 4:
        msg = f'serialized PointCloud2 of {len(buffer)} bytes has no CDR header'
        raise CloudFormatError(msg)
    kind = buffer[1]
    if buffer[0] != 0 or kind not in (0, 1):
        msg = f'not a plain CDR message (encapsulation {bytes(buffer[:2]).hex()})'
        raise CloudFormatError(msg)
    return _Cursor(buffer, little=kind == 1)


def parse_pointcloud2(raw: bytes | bytearray | memoryview) -> CloudRecord:
    """Header, layout and a view of ``data`` from a CDR-serialized sensor_msgs/PointCloud2."""
    cursor = _cursor(raw)
    sec = cursor.number('i', 'header.stamp')
    nanosec = cursor.number('I', 'header.stamp')
    frame_id = cursor.string('header.frame_id')
    height = cursor.number('I', 'height')
    width = cursor.number('I', 'width')
    count = cursor.number('I', 'fields')
    if count > _MAX_FIELDS:
        msg = f'serialized PointCloud2 claims {count} fields'
        raise CloudFormatError(msg)
    fields = []
    for index in range(count):
        name = cursor.string(f'fields[{index}].name')
        offset = cursor.number('I', f'fields[{index}].offset')
        datatype = cursor.number('B', f'fields[{index}].datatype')
        field_count = cursor.number('I', f'fields[{index}].count')
        fields.append(CloudField(name, offset, datatype, field_count))
    is_bigendian = bool(cursor.number('B', 'is_bigendian'))
    point_step = cursor.number('I', 'point_step')
    row_step = cursor.number('I', 'row_step')
    data = cursor.octets('data')
    layout = CloudLayout(tuple(fields), point_step, row_step, height, width, is_bigendian)
    return CloudRecord(sec, nanosec, frame_id, layout, data)


def path_positions(raw: bytes | memoryview) -> tuple[float, np.ndarray] | None:
    """(header.stamp [s], (K, 3) pose positions) of a CDR-serialized nav_msgs/Path whose poses'
    frame ids are all as long as the first's (then every pose is laid out alike and read as one
    table); None otherwise or on any damage, for a full deserializer to take."""
    try:
        cursor = _cursor(raw)
        sec = cursor.number('i', 'header.stamp')
        nanosec = cursor.number('I', 'header.stamp')
        cursor.string('header.frame_id')
        count = cursor.number('I', 'poses')
        start = cursor.position
        (first_length,) = struct.unpack_from(cursor.order + 'I', cursor.buffer, start + 8) if count else (0,)
    except (CloudFormatError, struct.error):
        return None
    buffer, stamp = cursor.buffer, sec + nanosec * 1e-9
    if count == 0:
        return stamp, np.empty((0, 3))

    def point_offset(pose: int) -> int:  # a PoseStamped at ``pose`` (4-aligned): where its 7 doubles start
        end = pose + 12 + first_length
        return end + (-(end - 4)) % 8

    first = point_offset(start)
    second = first + 56  # from the second pose on, every one starts 8-aligned: one stride
    stride = point_offset(second) - second + 56
    if second + (count - 1) * stride > len(buffer):
        return None
    doubles = np.dtype(cursor.order + 'f8')
    points = np.empty((count, 3))
    points[0] = np.frombuffer(buffer, doubles, 3, first)
    table = np.frombuffer(buffer, np.uint8, (count - 1) * stride, second).reshape(count - 1, stride)
    if np.any(table[:, 8:12].copy().view(cursor.order + 'u4')[:, 0] != first_length):
        return None
    at = point_offset(second) - second
    points[1:] = table[:, at:at + 24].copy().view(doubles)
    return stamp, points


# A little-endian plain CDR message's encapsulation header (what rclpy publishes serialized).
_LITTLE_ENDIAN_CDR = b'\x00\x01\x00\x00'
_POSE_BYTES = 56  # geometry_msgs/Pose: 7 float64


def _aligned(position: int, size: int) -> int:
    """``position`` (in the payload, after the encapsulation header) moved up to a multiple of ``size``."""
    return position + (-position) % size


def serialized_path(sec: int, nanosec: int, frame_id: str, positions: np.ndarray, quaternions: np.ndarray) -> bytes:
    """A CDR-serialized nav_msgs/Path: (K, 3) positions, (K, 4) orientations (x, y, z, w), every
    pose stamped with the Path's own header, as the node's builder (io.message_builders.path) makes it.

    Built as one byte table (the poses after the first are laid out alike: see path_positions),
    not through K message objects, which rclpy would walk field by field to serialize."""
    name = frame_id.encode('utf-8') + b'\x00'
    stamped = np.frombuffer(struct.pack('<iII', sec, nanosec, len(name)) + name, np.uint8)  # std_msgs/Header
    count = int(positions.shape[0])
    first = _aligned(len(stamped), 4) + 4  # the first pose, after the poses' count
    size = first if count == 0 else _aligned(first + len(stamped), 8) + _POSE_BYTES
    stride = _aligned(len(stamped), 8) + _POSE_BYTES  # each later pose starts 8-aligned
    payload = np.zeros(size + max(count - 1, 0) * stride, dtype=np.uint8)
    payload[:len(stamped)] = stamped
    payload[first - 4:first] = np.frombuffer(struct.pack('<I', count), np.uint8)
    if count:
        poses = np.empty((count, 7), dtype='<f8')
        poses[:, :3], poses[:, 3:] = positions, quaternions
        pose_bytes = poses.view(np.uint8).reshape(count, _POSE_BYTES)
        payload[first:first + len(stamped)] = stamped
        payload[size - _POSE_BYTES:size] = pose_bytes[0]
        table = payload[size:].reshape(count - 1, stride)
        table[:, :len(stamped)] = stamped
        table[:, stride - _POSE_BYTES:] = pose_bytes[1:]
    return _LITTLE_ENDIAN_CDR + payload.tobytes()


def serialized_float64(value: float) -> bytes:
    """A CDR-serialized std_msgs/Float64."""
    return _LITTLE_ENDIAN_CDR + struct.pack('<d', value)


def serialized_float64_array(values: np.ndarray) -> bytes:
    """A CDR-serialized std_msgs/Float64MultiArray of ``values`` with an empty layout (no
    dimensions, data_offset 0), as the node's row sigma."""
    data = np.ascontiguousarray(values, dtype='<f8')
    # layout.dim count, layout.data_offset, the data's count; the doubles (if any) start 8-aligned at 16
    counts = struct.pack('<III', 0, 0, data.size)
    return _LITTLE_ENDIAN_CDR + counts + (bytes(4) + data.tobytes() if data.size else b'')


def serialized_pose_stamped(sec: int, nanosec: int, frame_id: str, position: tuple[float, float, float],
                            quaternion: tuple[float, float, float, float]) -> bytes:
    """A CDR-serialized geometry_msgs/PoseStamped (orientation x, y, z, w)."""
    name = frame_id.encode('utf-8') + b'\x00'
    stamped = struct.pack('<iII', sec, nanosec, len(name)) + name  # std_msgs/Header
    padding = bytes(_aligned(len(stamped), 8) - len(stamped))
    return _LITTLE_ENDIAN_CDR + stamped + padding + struct.pack('<7d', *position, *quaternion)


def serialized_twist_stamped(sec: int, nanosec: int, frame_id: str, linear: tuple[float, float, float],
                             angular: tuple[float, float, float]) -> bytes:
    """A CDR-serialized geometry_msgs/TwistStamped."""
    name = frame_id.encode('utf-8') + b'\x00'
    stamped = struct.pack('<iII', sec, nanosec, len(name)) + name  # std_msgs/Header
    padding = bytes(_aligned(len(stamped), 8) - len(stamped))
    return _LITTLE_ENDIAN_CDR + stamped + padding + struct.pack('<6d', *linear, *angular)
