"""Fuzzing (hypothesis, fixed budget): every input ends in a result or the package's own error."""

from __future__ import annotations

import contextlib
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np

from windrow_centerline.errors import CloudFormatError, UrdfError
from windrow_centerline.io.cdr import parse_pointcloud2
from windrow_centerline.io.cloud import CloudField, CloudLayout, xyz_view
from windrow_centerline.io.urdf import parse_urdf

BUDGET = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NAMES = st.sampled_from(['x', 'y', 'z', 'rgb', 'intensity', 'X', ''])
FIELDS = st.lists(st.builds(CloudField, NAMES, st.integers(-4, 80), st.integers(-1, 10), st.integers(-1, 3)), max_size=6)
HUGE = st.one_of(st.integers(0, 70), st.sampled_from([2**31 - 1, 2**32 - 1, 10**9]))


@BUDGET
@given(fields=FIELDS, point_step=st.integers(0, 64), row_step=HUGE, height=HUGE, width=HUGE,
       bigendian=st.booleans(), size=st.integers(0, 3000), fill=st.sampled_from([0.0, np.nan, np.inf, 1.5]))
def test_decoder_never_crashes_nor_trusts_the_header(fields, point_step, row_step, height, width, bigendian, size, fill):
    layout = CloudLayout(tuple(fields), point_step, row_step, height, width, bigendian)
    data = np.full(size // 4, fill, dtype=np.float32).tobytes()
    try:
        points = xyz_view(layout, data)
    except CloudFormatError:
        return
    assert points.shape == (height, width, 3) and points.dtype == np.float32
    assert points.size <= 3 * max(1, len(data))  # nothing sized from an unchecked claim


def valid_cdr() -> bytes:
    from rclpy.serialization import serialize_message  # noqa: PLC0415
    from std_msgs.msg import Header  # noqa: PLC0415

    from windrow_centerline.io.cloud import XYZ_FIELDS  # noqa: PLC0415
    from windrow_centerline.ros.rclpy_messages import cloud_message  # noqa: PLC0415

    layout = CloudLayout.packed(XYZ_FIELDS, 12, 2, 3)
    return serialize_message(cloud_message(layout, bytes(72), Header(frame_id='os_sensor')))


VALID = valid_cdr()


@BUDGET
@given(position=st.integers(0, len(VALID) - 1), value=st.integers(0, 255), cut=st.integers(0, len(VALID)),
       word=st.integers(0, 2**32 - 1))
def test_cdr_parser_on_damaged_messages(position, value, cut, word):
    damaged = bytearray(VALID)
    damaged[position] = value
    if position + 4 <= len(damaged):
        struct.pack_into('<I', damaged, position - position % 4, word)
    for raw in (bytes(damaged), bytes(damaged[:cut])):
        try:
            record = parse_pointcloud2(raw)
            xyz_view(record.layout, record.data)
        except CloudFormatError:
            pass


@BUDGET
@given(raw=st.binary(max_size=200))
def test_cdr_parser_on_random_bytes(raw):
    with contextlib.suppress(CloudFormatError):  # any other exception fails the test
        parse_pointcloud2(raw)


LINKS = st.sampled_from(['base_link', 'os_sensor', 'zed', 'a', 'b', ''])
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.sampled_from(['1', '0', 'x', '', '1 2']))


@st.composite
def joints(draw):
    parts = ['<joint']
    if draw(st.booleans()):
        parts.append(f' name="{draw(st.sampled_from(["j1", "j2", "j3", ""]))}"')
    parts.append(f' type="{draw(st.sampled_from(["fixed", "revolute", "weird"]))}">')
    for tag in ('parent', 'child'):
        if draw(st.integers(0, 5)):
            parts.append(f'<{tag} link="{draw(LINKS)}"/>')
    if draw(st.booleans()):
        xyz = ' '.join(draw(NUMBER) for _ in range(draw(st.integers(0, 4))))
        rpy = ' '.join(draw(NUMBER) for _ in range(draw(st.integers(0, 4))))
        parts.append(f'<origin xyz="{xyz}" rpy="{rpy}"/>')
    parts.append('</joint>')
    return ''.join(parts)


@BUDGET
@given(body=st.lists(joints(), max_size=6), tail=st.sampled_from(['</robot>', '', '</robot><robot>', '<link name="a"/></robot>']),
       source=LINKS, target=LINKS)
def test_urdf_reader_on_malformed_robots(body, tail, source, target):
    text = '<robot name="r"><link name="base_link"/>' + ''.join(body) + tail
    try:
        tree = parse_urdf(text, 'fuzz.urdf')
        transform = tree.transform(target, source)
    except UrdfError:
        return
    assert np.all(np.isfinite(transform.matrix()))
    np.testing.assert_allclose(transform.rotation @ transform.rotation.T, np.eye(3), atol=1e-9)


@BUDGET
@given(text=st.text(max_size=300))
def test_urdf_reader_on_any_text(text):
    with contextlib.suppress(UrdfError):  # any other exception fails the test
        parse_urdf(text)
