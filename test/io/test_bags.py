"""Bag slices: what is written, read back from both formats and from Humble-era metadata."""

from __future__ import annotations

from pathlib import Path
import shutil

from conftest import SLICE_SECONDS
import numpy as np
import pytest
from rosbags.interfaces import QosReliability

from windrow_centerline import topics
from windrow_centerline.io import bagwrite
from windrow_centerline.io.bagread import (
    CLOUD_TYPE,
    BagReadError,
    connections_of,
    header_stamp,
    open_reader,
    pair_by_time,
    raw_messages,
    read_paths,
    with_header_stamp,
)
from windrow_centerline.io.bagwrite import TYPESTORE, BagWriteError, cloud_msg, open_bag
from windrow_centerline.io.cloud import CloudLayout, xyz_view
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.slices import EPOCH, LATENCY, SliceOptions, write_scenario_slice


def cloud_records(bag: Path):
    with open_reader(bag) as reader:
        connections = connections_of(reader, None, CLOUD_TYPE)
        return [(topic, recorded * 1e-9, header_stamp(raw)) for topic, recorded, raw in raw_messages(reader, connections)]


@pytest.mark.parametrize('kind', ['db3', 'mcap'])
def test_slice_has_the_datasets_topics_rates_and_truth(slices, kind):
    bag = Path(slices[kind]['path'])
    assert (bag / f'{bag.name}.{kind}').is_file()
    records = cloud_records(bag)
    by_topic = {t: [r for r in records if r[0] == t] for t in (topics.OUSTER_TOPIC, topics.ZED_TOPIC)}
    assert len(by_topic[topics.OUSTER_TOPIC]) == int(SLICE_SECONDS * 18.3) + 1
    assert len(by_topic[topics.ZED_TOPIC]) == int((SLICE_SECONDS - 0.013) * 23.5) + 1
    for topic, sensor in ((topics.OUSTER_TOPIC, 'ouster'), (topics.ZED_TOPIC, 'zed')):
        stamps = np.array([r[2] for r in by_topic[topic]])
        rate = 1 / np.median(np.diff(stamps))
        assert rate == pytest.approx(18.3 if sensor == 'ouster' else 23.5, rel=1e-3)
        delay = np.array([r[1] - r[2] for r in by_topic[topic]])
        mean, spread = LATENCY[sensor]
        assert np.all(np.abs(delay - mean) <= spread + 1e-6)  # recorded a little after the stamp
        assert stamps[0] == pytest.approx(EPOCH + (0.0 if sensor == 'ouster' else 0.013), abs=1e-6)
    with open_reader(bag) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert {'/robot_description', '/tf_static', topics.TRUTH} <= set(connections)
        ouster_qos = connections[topics.OUSTER_TOPIC].ext.offered_qos_profiles[0]
        assert ouster_qos.reliability == QosReliability.BEST_EFFORT
        assert connections['/robot_description'].ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
        truth = read_paths(reader, topics.TRUTH)
        # one truth per cloud, with the cloud's stamp, the windrow ahead of the tractor
        assert set(truth) == {round(r[2], 6) for r in records}
        some = next(iter(truth.values()))
        assert some[:, 1].min() < 0 < 10 < some[:, 1].max()
        assert np.all(np.abs(some[some[:, 1] < 10, 0]) < 1.5)  # within the grid where it is read
        description = next(reader.deserialize(raw, 'std_msgs/msg/String')
                           for _, _, raw in raw_messages(reader, [connections['/robot_description']]))
        assert '<robot' in description.data and 'os_sensor' in description.data


def test_organized_ouster_clouds_survive_the_bag(slices):
    with open_reader(slices['db3']['path']) as reader:
        connection = connections_of(reader, [topics.OUSTER_TOPIC], CLOUD_TYPE)[0]
        _, _, raw = next(raw_messages(reader, [connection]))
        message = reader.deserialize(raw, CLOUD_TYPE)
    layout = CloudLayout.from_msg(message)
    assert (layout.height, layout.width, layout.point_step) == (128, 512, 48)
    points = xyz_view(layout, message.data)
    assert 10_000 < np.count_nonzero(points.any(axis=-1)) < 128 * 512


def test_humble_metadata_is_read(slices, tmp_path):
    # Humble writes rosbag2 metadata version 5: no custom_data, ros_distro or type hashes.
    bag = tmp_path / 'humble'
    shutil.copytree(slices['db3']['path'], bag)
    (bag / 'straight_db3.db3').rename(bag / 'humble.db3')
    import yaml  # noqa: PLC0415

    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = metadata['rosbag2_bagfile_information']
    assert info['version'] == 8
    info['version'] = 5
    for key in ('custom_data', 'ros_distro'):
        info.pop(key, None)
    info['relative_file_paths'] = ['humble.db3']
    for entry in info['files']:
        entry['path'] = 'humble.db3'
    for topic in info['topics_with_message_count']:
        topic['topic_metadata'].pop('type_description_hash', None)
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(metadata))
    assert len(cloud_records(bag)) == len(cloud_records(Path(slices['db3']['path'])))


@pytest.mark.slow  # simulates and writes slices
def test_pairing_uses_recording_time_when_the_ouster_stamps_from_its_own_clock(tmp_path):
    bag = tmp_path / 'sensor_clock'
    write_scenario_slice(bag, build('straight', 0.5, 1), 1, 'mcap',
                         options=SliceOptions(ouster_columns=512, sensor_clock_offset=1_754_000_000.0))
    records = cloud_records(bag)
    ouster = [r for r in records if r[0] == topics.OUSTER_TOPIC]
    zed = [r for r in records if r[0] == topics.ZED_TOPIC]
    assert ouster[0][2] < 100_000  # seconds since the sensor booted, not ROS time
    by_stamp = pair_by_time([r[2] for r in ouster], [r[2] for r in zed], 0.05)
    by_recording = pair_by_time([r[1] for r in ouster], [r[1] for r in zed], 0.05)
    assert by_stamp == [] and len(by_recording) == len(ouster)


def test_pair_by_time_picks_the_nearest_within_the_limit():
    assert pair_by_time([1.0, 2.0, 3.0, 4.0], [0.99, 2.04, 2.97, 5.0], 0.05) == [(0, 0), (1, 1), (2, 2)]
    assert pair_by_time([], [1.0], 0.05) == []


def test_stamp_rewrite_touches_only_the_stamp(slices):
    with open_reader(slices['mcap']['path']) as reader:
        _, _, raw = next(raw_messages(reader, connections_of(reader, [topics.ZED_TOPIC], CLOUD_TYPE)))
    moved = with_header_stamp(raw, header_stamp(raw) + 12.5)
    assert header_stamp(moved) == pytest.approx(header_stamp(raw) + 12.5, abs=1e-6)
    assert moved[12:] == raw[12:] and len(moved) == len(raw)


def test_real_frames_slice(slices, real_dir):
    records = cloud_records(Path(slices['real']['path']))
    assert slices['real']['frames'] == {'ouster': 19, 'zed': 24}
    assert len(records) == 43
    with open_reader(slices['real']['path']) as reader:
        _, _, raw = next(raw_messages(reader, connections_of(reader, [topics.OUSTER_TOPIC], CLOUD_TYPE)))
        message = reader.deserialize(raw, CLOUD_TYPE)
    assert message.header.frame_id == 'os_sensor' and message.width == 34_603


def test_writer_never_overwrites_and_leaves_nothing_on_failure(tmp_path):
    existing = tmp_path / 'exists'
    existing.mkdir()
    with pytest.raises(BagWriteError, match='exists already'):
        with open_bag(existing, 'mcap'):
            pass
    target = tmp_path / 'broken'
    with pytest.raises(RuntimeError):
        with open_bag(target, 'db3') as bag:
            bag.add('/x', 'std_msgs/msg/String', bagwrite.LATCHED)
            raise RuntimeError('interrupted')
    assert list(tmp_path.iterdir()) == [existing]


def test_unreadable_bags_say_why(tmp_path):
    with pytest.raises(BagReadError, match='does not exist'):
        with open_reader(tmp_path / 'nothing'):
            pass
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagReadError, match='no metadata.yaml'):
        with open_reader(tmp_path / 'empty'):
            pass


def test_jazzy_version_9_bags_are_read(tmp_path):
    from rosbags.rosbag2 import Writer  # noqa: PLC0415

    from windrow_centerline.io.cloud import XYZ_FIELDS, XYZ_POINT_STEP  # noqa: PLC0415

    layout = CloudLayout.packed(XYZ_FIELDS, XYZ_POINT_STEP, 1, 2)
    with Writer(tmp_path / 'jazzy', version=9) as writer:
        connection = writer.add_connection(topics.OUSTER_TOPIC, 'sensor_msgs/msg/PointCloud2', typestore=TYPESTORE)
        writer.write(connection, 5_000_000_000, TYPESTORE.serialize_cdr(
            cloud_msg(layout, bytes(24), 4.99, 'os_sensor'), 'sensor_msgs/msg/PointCloud2'))
    assert cloud_records(tmp_path / 'jazzy') == [(topics.OUSTER_TOPIC, 5.0, pytest.approx(4.99))]




@pytest.mark.parametrize('fmt', ['mcap', 'db3'])
def test_a_bag_written_twice_is_the_same_bytes_and_names_its_file_as_it_is(tmp_path, fmt):
    # written in a hidden folder and moved into place: nothing of the writing process (its pid)
    # is left in the bag, so outputs compare bit for bit between runs
    written = []
    for run in ('first', 'second'):
        target = tmp_path / run / 'drive'
        with open_bag(target, fmt) as bag:
            bag.add('/path', 'nav_msgs/msg/Path', bagwrite.LATCHED)
            bag.write('/path', 1_000, bagwrite.path_msg(np.zeros((3, 3)), 1.0, 'base_link'))
        written.append({p.name: p.read_bytes() for p in sorted(target.iterdir())})
        assert sorted(p.name for p in (tmp_path / run).iterdir()) == ['drive']  # no staging folder left
    assert written[0].keys() == {'metadata.yaml', f'drive.{fmt}'}
    if fmt == 'mcap':  # (sqlite3 pages need not repeat byte for byte; their rows do)
        assert written[0] == written[1]
    assert b'partial' not in b''.join(written[0].values())
