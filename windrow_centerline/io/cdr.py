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
from windrow_centerline.io.cloud import CloudLayout, Field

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


def parse_pointcloud2(raw: bytes | bytearray | memoryview) -> CloudRecord:
    """Header, layout and a view of ``data`` from a CDR-serialized sensor_msgs/PointCloud2."""
    buffer = memoryview(raw).cast('B') if not isinstance(raw, memoryview) else raw.cast('B')
    if len(buffer) < 4:
        msg = f'serialized PointCloud2 of {len(buffer)} bytes has no CDR header'
        raise CloudFormatError(msg)
    kind = buffer[1]
    if buffer[0] != 0 or kind not in (0, 1):
        msg = f'not a plain CDR message (encapsulation {bytes(buffer[:2]).hex()})'
        raise CloudFormatError(msg)
    cursor = _Cursor(buffer, little=kind == 1)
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
        fields.append(Field(name, offset, datatype, field_count))
    is_bigendian = bool(cursor.number('B', 'is_bigendian'))
    point_step = cursor.number('I', 'point_step')
    row_step = cursor.number('I', 'row_step')
    data = cursor.octets('data')
    layout = CloudLayout(tuple(fields), point_step, row_step, height, width, is_bigendian)
    return CloudRecord(sec, nanosec, frame_id, layout, data)


def path_positions(raw: bytes | memoryview) -> tuple[float, np.ndarray] | None:
    """(header.stamp [s], (K, 3) pose positions) of a CDR-serialized nav_msgs/Path whose poses'
    frame ids are all as long as the first's (then every pose is laid out alike, read with
    one strided view); None otherwise or on any damage, for a full deserializer to take."""
    buffer = memoryview(raw).cast('B')
    if len(buffer) < 16 or buffer[0] != 0 or buffer[1] not in (0, 1):
        return None
    little = buffer[1] == 1
    order = '<' if little else '>'
    try:
        sec, nanosec, length = struct.unpack_from(order + 'iII', buffer, 4)
        position = 4 + 12 + length
        position += (-(position - 4)) % 4
        (count,) = struct.unpack_from(order + 'I', buffer, position)
        position += 4
        if count == 0:
            return sec + nanosec * 1e-9, np.empty((0, 3))
        (first_length,) = struct.unpack_from(order + 'I', buffer, position + 8)
    except struct.error:
        return None

    def point_offset(start: int) -> int:  # a PoseStamped at ``start`` (4-aligned): its position's doubles
        end = start + 12 + first_length
        return end + (-(end - 4)) % 8

    first = point_offset(position)
    second = first + 56  # a Pose is 7 doubles; the next PoseStamped starts 8-aligned from here on
    stride = point_offset(second) - second + 56
    needed = first + 56 + (count - 1) * stride
    if needed > len(buffer) or count > len(buffer) // 64:
        return None
    dtype = np.dtype(order + 'f8')
    points = np.empty((count, 3))
    points[0] = np.frombuffer(buffer, dtype, 3, first)
    if count > 1:
        rest = np.lib.stride_tricks.as_strided(
            np.frombuffer(buffer, dtype, offset=point_offset(second) - 0), shape=(count - 1, 3),
            strides=(stride, 8), writeable=False)
        lengths = np.lib.stride_tricks.as_strided(
            np.frombuffer(buffer, np.dtype(order + 'u4'), offset=second + 8), shape=(count - 1,),
            strides=(stride,), writeable=False)
        if np.any(lengths != first_length):
            return None
        points[1:] = rest
    return sec + nanosec * 1e-9, points
