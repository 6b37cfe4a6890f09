"""Read PCD point cloud files (ASCII or binary, v0.7) into the PointCloud2 decoder's terms."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from windrow_centerline.errors import CloudFormatError
from windrow_centerline.io.cloud import CloudField, CloudLayout, decode_xyz, encode_points

_PCD_TYPES = {('F', 4): 7, ('F', 8): 8, ('I', 1): 1, ('U', 1): 2, ('I', 2): 3, ('U', 2): 4,
              ('I', 4): 5, ('U', 4): 6}
_MAX_HEADER_LINES = 64


@dataclass(frozen=True)
class PcdCloud:
    layout: CloudLayout
    data: bytes

    def xyz(self) -> np.ndarray:
        """Valid points as (N, 3) float32."""
        return decode_xyz(self.layout, self.data)


def read_pcd(path: str | Path) -> PcdCloud:
    """Parse a PCD file; the layout is that of an unpadded little-endian PointCloud2."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        msg = f'cannot read PCD file {path}: {err.strerror or err}'
        raise CloudFormatError(msg) from err
    header, position = _header(raw, path)
    fields, point_step, height, width, data_kind = _layout_fields(header, path)
    layout = CloudLayout.packed(fields, point_step, height, width)
    body = raw[position:]
    if data_kind == 'binary':
        return PcdCloud(layout, body[: layout.height * layout.row_step])
    if data_kind == 'ascii':
        table = np.loadtxt(body.decode('ascii').splitlines(), dtype=np.float64, ndmin=2)
        if table.shape != (layout.n_points, sum(field.count for field in fields)):
            msg = f'{path}: ASCII data has shape {table.shape}, header claims {layout.n_points} points'
            raise CloudFormatError(msg)
        columns, start = {}, 0
        for field in fields:
            columns[field.name] = table[:, start] if field.count == 1 else table[:, start:start + field.count]
            start += field.count
        return PcdCloud(layout, encode_points(fields, point_step, columns))
    msg = f"{path}: DATA {data_kind} is not supported (use 'binary' or 'ascii')"
    raise CloudFormatError(msg)


def _header(raw: bytes, path: Path) -> tuple[dict[str, list[str]], int]:
    """The header's lines up to DATA (KEY -> values) and where the data starts."""
    header: dict[str, list[str]] = {}
    position = 0
    for _ in range(_MAX_HEADER_LINES):
        end = raw.find(b'\n', position)
        if end < 0:  # the file ends in the header: what is missing is named from what came
            return header, position
        line = raw[position:end].decode('ascii', errors='replace').strip()
        position = end + 1
        if not line or line.startswith('#'):
            continue
        key, *values = line.split()
        header[key.upper()] = values
        if key.upper() == 'DATA':
            return header, position
    msg = f'{path}: no DATA line in the first {_MAX_HEADER_LINES} header lines'
    raise CloudFormatError(msg)


def _layout_fields(header: dict[str, list[str]], path: Path) -> tuple[list[CloudField], int, int, int, str]:
    """(fields, point step, height, width, data kind) the header declares, each checked."""
    try:
        names = header['FIELDS']
        sizes = [int(v) for v in header['SIZE']]
        types = header['TYPE']
        counts = [int(v) for v in header.get('COUNT', ['1'] * len(names))]
        width = int(header['WIDTH'][0])
        height = int(header.get('HEIGHT', ['1'])[0])
        data_kind = header['DATA'][0].lower()
    except (KeyError, IndexError, ValueError) as err:
        msg = f'{path}: incomplete or invalid PCD header ({err})'
        raise CloudFormatError(msg) from err
    if not len(names) == len(sizes) == len(types) == len(counts):
        msg = f'{path}: FIELDS, SIZE, TYPE and COUNT have different lengths'
        raise CloudFormatError(msg)
    fields, offset = [], 0
    for name, size, kind, count in zip(names, sizes, types, counts):
        datatype = _PCD_TYPES.get((kind.upper(), size))
        if datatype is None:
            msg = f"{path}: field '{name}' has unsupported TYPE {kind} SIZE {size}"
            raise CloudFormatError(msg)
        fields.append(CloudField(name, offset, datatype, count))
        offset += size * count
    return fields, offset, height, width, data_kind
