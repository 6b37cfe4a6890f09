"""PointCloud2 layout handling: decode x/y/z from a raw buffer, and encode points back.

Works on plain values (fields, point_step, row_step, height, width, is_bigendian,
data), so rclpy messages, rosbags messages and test fixtures all go through the
same code. Decoding views the buffer without copying whenever x, y and z are
native-endian float32 stored back to back; it honours ``row_step`` padding and
keeps organized clouds as (height, width). Nothing here trusts the header: every
size is checked against the buffer before anything is viewed or allocated.
"""

from __future__ import annotations

from dataclasses import dataclass
import sys
from typing import Any, Mapping, Sequence

import numpy as np

from windrow_centerline.errors import CloudFormatError

# sensor_msgs/PointField datatype constants -> numpy scalar type.
POINT_FIELD_TYPES: Mapping[int, np.dtype] = {
    1: np.dtype(np.int8),
    2: np.dtype(np.uint8),
    3: np.dtype(np.int16),
    4: np.dtype(np.uint16),
    5: np.dtype(np.int32),
    6: np.dtype(np.uint32),
    7: np.dtype(np.float32),
    8: np.dtype(np.float64),
}
FLOAT32 = 7
FLOAT64 = 8
UINT16 = 4
UINT32 = 6

XYZ = ('x', 'y', 'z')
_NATIVE_BIG_ENDIAN = sys.byteorder == 'big'


@dataclass(frozen=True)
class CloudField:
    """One sensor_msgs/PointField: ``count`` values of ``datatype`` at ``offset`` in a point."""

    name: str
    offset: int
    datatype: int
    count: int = 1


@dataclass(frozen=True)
class CloudLayout:
    """The header half of a PointCloud2: how points are laid out in ``data``."""

    fields: tuple[CloudField, ...]
    point_step: int
    row_step: int
    height: int
    width: int
    is_bigendian: bool = False

    @classmethod
    def from_msg(cls, msg: Any) -> CloudLayout:
        """Read the layout of any PointCloud2-shaped object (rclpy or rosbags message)."""
        try:
            fields = tuple(
                CloudField(str(f.name), int(f.offset), int(f.datatype), int(f.count)) for f in msg.fields
            )
            return cls(
                fields,
                int(msg.point_step),
                int(msg.row_step),
                int(msg.height),
                int(msg.width),
                bool(msg.is_bigendian),
            )
        except (AttributeError, TypeError, ValueError) as err:
            msg_text = f'not a PointCloud2: {err}'
            raise CloudFormatError(msg_text) from err

    @classmethod
    def packed(cls, fields: Sequence[CloudField], point_step: int, height: int, width: int) -> CloudLayout:
        """A little-endian layout with rows packed back to back (no row padding)."""
        return cls(tuple(fields), point_step, point_step * width, height, width, False)

    @property
    def n_points(self) -> int:
        return self.height * self.width

    def field(self, name: str) -> CloudField:
        """The field called ``name``; a missing or repeated name is an error."""
        found = [f for f in self.fields if f.name == name]
        if not found:
            names = ', '.join(f.name for f in self.fields) or 'none'
            msg = f"cloud has no '{name}' field (fields: {names})"
            raise CloudFormatError(msg)
        if len(found) > 1:
            msg = f"cloud has {len(found)} fields named '{name}'"
            raise CloudFormatError(msg)
        return found[0]


def field_dtype(field: CloudField, *, bigendian: bool = False) -> np.dtype:
    """The numpy scalar type of one value of ``field``, in the cloud's byte order."""
    base = POINT_FIELD_TYPES.get(field.datatype)
    if base is None:
        msg = f"field '{field.name}' has unknown datatype {field.datatype} (PointField allows 1-8)"
        raise CloudFormatError(msg)
    return base.newbyteorder('>' if bigendian else '<')


def check_layout(layout: CloudLayout, data_len: int, names: Sequence[str] = XYZ) -> None:
    """Raise CloudFormatError unless ``names`` can be read from ``data_len`` bytes as claimed."""
    if layout.height < 0 or layout.width < 0:
        msg = f'negative size {layout.height} x {layout.width}'
        raise CloudFormatError(msg)
    for name in names:
        field = layout.field(name)
        size = field_dtype(field).itemsize
        if field.count < 1:
            msg = f"field '{name}' has count {field.count}"
            raise CloudFormatError(msg)
        if field.offset < 0 or field.offset + size > layout.point_step:
            msg = (
                f"field '{name}' at offset {field.offset} ({size} bytes) does not fit in "
                f'point_step {layout.point_step}'
            )
            raise CloudFormatError(msg)
    if layout.n_points == 0:
        return
    if layout.row_step < layout.width * layout.point_step:
        msg = (
            f'row_step {layout.row_step} is less than width {layout.width} x '
            f'point_step {layout.point_step}'
        )
        raise CloudFormatError(msg)
    needed = layout.height * layout.row_step
    if data_len < needed:
        msg = (
            f'data is {data_len} bytes but height {layout.height} x row_step '
            f'{layout.row_step} claims {needed}'
        )
        raise CloudFormatError(msg)


def as_byte_buffer(data: Any) -> np.ndarray:
    """A read-only uint8 view of ``data`` (bytes, array.array, memoryview or ndarray)."""
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError) as err:
        if isinstance(data, (list, tuple)):
            # Some message libraries hand uint8[] over as a list: one copy, not per point.
            return np.asarray(data, dtype=np.uint8)
        msg = f'cloud data is not a byte buffer ({type(data).__name__})'
        raise CloudFormatError(msg) from err


def field_view(layout: CloudLayout, buffer: np.ndarray, name: str) -> np.ndarray:
    """The first value of field ``name`` for every point, as a (height, width) view of ``buffer``."""
    field = layout.field(name)
    return np.ndarray(
        shape=(layout.height, layout.width),
        dtype=field_dtype(field, bigendian=layout.is_bigendian),
        buffer=buffer,
        offset=field.offset,
        strides=(layout.row_step, layout.point_step),
    )


def xyz_view(layout: CloudLayout, data: Any) -> np.ndarray:
    """x, y, z of every point as a (height, width, 3) float32 array; no-return points kept.

    A view of ``data`` when x, y, z are native float32 at consecutive offsets (the
    Ouster, ZED and plain XYZ layouts); otherwise (float64, other types, big-endian)
    one converted copy.
    """
    buffer = as_byte_buffer(data)
    check_layout(layout, buffer.nbytes)
    if layout.n_points == 0:
        return np.empty((layout.height, layout.width, 3), dtype=np.float32)
    x, y, z = (layout.field(name) for name in XYZ)
    native = layout.is_bigendian == _NATIVE_BIG_ENDIAN
    if (
        native
        and x.datatype == y.datatype == z.datatype == FLOAT32
        and y.offset == x.offset + 4
        and z.offset == x.offset + 8
        and x.offset + 12 <= layout.point_step
    ):
        return np.ndarray(
            shape=(layout.height, layout.width, 3),
            dtype=np.float32,
            buffer=buffer,
            offset=x.offset,
            strides=(layout.row_step, layout.point_step, 4),
        )
    points = np.empty((layout.height, layout.width, 3), dtype=np.float32)
    for axis, name in enumerate(XYZ):
        points[..., axis] = field_view(layout, buffer, name)
    return points


# Fields that pack 0xAARRGGBB into 4 bytes (the ZED wrapper's 'rgb'); A is the colour's alpha.
PACKED_COLOUR_FIELDS = ('rgb', 'rgba')


def alpha_view(layout: CloudLayout, data: Any) -> np.ndarray | None:
    """The colour alpha of every point as a (height, width) uint8 view of ``data`` (the ZED
    wrapper's confidence: 255 full), or None when the cloud has no packed colour field."""
    names = [f.name for f in layout.fields]
    name = next((n for n in PACKED_COLOUR_FIELDS if names.count(n) == 1), None)
    if name is None or layout.field(name).datatype not in (FLOAT32, UINT32):
        return None
    buffer = as_byte_buffer(data)
    check_layout(layout, buffer.nbytes, (name,))
    if layout.n_points == 0:
        return np.empty((layout.height, layout.width), dtype=np.uint8)
    # the alpha byte is the packed value's most significant one
    offset = layout.field(name).offset + (0 if layout.is_bigendian else 3)
    return np.ndarray(shape=(layout.height, layout.width), dtype=np.uint8, buffer=buffer, offset=offset,
                      strides=(layout.row_step, layout.point_step))


def valid_points(points: np.ndarray) -> np.ndarray:
    """Compact (N, 3) float32 copy of the finite points, without no-returns (NaN or all zero)."""
    flat = points.reshape(-1, 3)
    keep = np.isfinite(flat).all(axis=1) & flat.any(axis=1)
    return np.ascontiguousarray(flat[keep], dtype=np.float32)


def decode_xyz(layout: CloudLayout, data: Any) -> np.ndarray:
    """The cloud's valid points as an (N, 3) float32 array."""
    return valid_points(xyz_view(layout, data))


# Layouts the sensors' ROS drivers publish; used to build test clouds and bag slices.
OUSTER_FIELDS: tuple[CloudField, ...] = (
    CloudField('x', 0, FLOAT32),
    CloudField('y', 4, FLOAT32),
    CloudField('z', 8, FLOAT32),
    CloudField('intensity', 16, FLOAT32),
    CloudField('t', 20, UINT32),
    CloudField('reflectivity', 24, UINT16),
    CloudField('ring', 26, UINT16),
    CloudField('ambient', 28, UINT16),
    CloudField('range', 32, UINT32),
)
OUSTER_POINT_STEP = 48
ZED_FIELDS: tuple[CloudField, ...] = (
    CloudField('x', 0, FLOAT32),
    CloudField('y', 4, FLOAT32),
    CloudField('z', 8, FLOAT32),
    CloudField('rgb', 12, FLOAT32),
)
ZED_POINT_STEP = 16
XYZ_FIELDS: tuple[CloudField, ...] = (CloudField('x', 0, FLOAT32), CloudField('y', 4, FLOAT32), CloudField('z', 8, FLOAT32))
XYZ_POINT_STEP = 12


def record_dtype(fields: Sequence[CloudField], point_step: int, *, bigendian: bool = False) -> np.dtype:
    """A structured dtype of one point with every field at its offset, itemsize point_step."""
    return np.dtype(
        {
            'names': [f.name for f in fields],
            'formats': [
                field_dtype(f, bigendian=bigendian)
                if f.count == 1
                else (field_dtype(f, bigendian=bigendian), (f.count,))
                for f in fields
            ],
            'offsets': [f.offset for f in fields],
            'itemsize': point_step,
        }
    )


def encode_points(
    fields: Sequence[CloudField],
    point_step: int,
    values: Mapping[str, np.ndarray],
    *,
    bigendian: bool = False,
) -> bytes:
    """Pack per-field arrays (all of one shape) into PointCloud2 ``data`` bytes, rows unpadded.

    Fields missing from ``values`` are zero; the shape of the arrays is the cloud's
    (height, width) or (n,).
    """
    shape = np.shape(next(iter(values.values())))
    records = np.zeros(shape, dtype=record_dtype(fields, point_step, bigendian=bigendian))
    for name, array in values.items():
        records[name] = array
    return records.tobytes()


def encode_xyz(points: np.ndarray) -> bytes:
    """Plain x y z float32 data (point_step 12) for an (N, 3) array."""
    return np.ascontiguousarray(points, dtype='<f4').tobytes()
