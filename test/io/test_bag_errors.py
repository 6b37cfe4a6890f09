"""Damaged and foreign bags: a clear message, a non-zero exit, and the input left as it was."""

from __future__ import annotations

import hashlib
from pathlib import Path
import shutil
import subprocess
import sys

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Writer

from windrow_centerline import topics
from windrow_centerline.io.bagwrite import TYPESTORE, cloud_msg
from windrow_centerline.io.cloud import XYZ_FIELDS, XYZ_POINT_STEP, CloudLayout
from windrow_centerline.io.files import write_atomically
from windrow_centerline.ros.dds import loopback_environment


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def run(module: str, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', module, *map(str, args)], env=loopback_environment(),
                          capture_output=True, text=True, timeout=120)


def truncated_copy(source: Path, target: Path, fraction: float = 0.5) -> Path:
    shutil.copytree(source, target)
    storage = next(p for p in target.iterdir() if p.suffix in ('.db3', '.mcap'))
    storage.rename(target / (target.name + storage.suffix))
    metadata = target / 'metadata.yaml'
    metadata.write_text(metadata.read_text().replace(storage.name, target.name + storage.suffix))
    storage = target / (target.name + storage.suffix)
    with open(storage, 'r+b') as handle:
        handle.truncate(int(storage.stat().st_size * fraction))
    return target


@pytest.mark.parametrize('kind', ['db3', 'mcap'])
def test_truncated_bags(slices, tmp_path, kind):
    bag = truncated_copy(Path(slices[kind]['path']), tmp_path / f'cut_{kind}')
    before = digest(bag)
    evaluated = run('windrow_centerline.cli.evaluate', bag)
    assert evaluated.returncode == 2
    assert 'damaged or truncated' in evaluated.stderr or 'cannot read bag' in evaluated.stderr, evaluated.stderr
    assert 'Traceback' not in evaluated.stderr
    replayed = run('windrow_centerline.cli.replay', bag, '--no-progress')
    assert replayed.returncode == 2 and 'Traceback' not in replayed.stderr, replayed.stderr
    assert digest(bag) == before  # the input untouched


def test_foreign_or_missing_metadata(slices, tmp_path):
    bag = tmp_path / 'foreign'
    shutil.copytree(slices['real']['path'], bag)
    (bag / 'metadata.yaml').write_text('this: is\n  not: [a rosbag2 metadata\n')
    before = digest(bag)
    result = run('windrow_centerline.cli.evaluate', bag)
    assert result.returncode == 2 and 'cannot read bag' in result.stderr and 'Traceback' not in result.stderr
    (bag / 'metadata.yaml').unlink()
    result = run('windrow_centerline.cli.evaluate', bag)
    assert result.returncode == 2 and 'no metadata.yaml' in result.stderr
    assert {k: v for k, v in before.items() if k != 'metadata.yaml'} == digest(bag)


def thing_hash() -> str:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: PLC0415

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg('int32 value\n', 'my_msgs/msg/Thing'))
    return store.hash_rihs01('my_msgs/msg/Thing')


def small_bag(path: Path, *, compression: CompressionMode | None = None, extra_type: bool = False,
              thing_rihs01: str | None = None) -> Path:
    layout = CloudLayout.packed(XYZ_FIELDS, XYZ_POINT_STEP, 1, 2)
    writer = Writer(path, version=9)  # compression is set before open, so no context manager
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    writer.open()
    connection = writer.add_connection(topics.OUSTER_TOPIC, 'sensor_msgs/msg/PointCloud2', typestore=TYPESTORE)
    if extra_type:
        thing = writer.add_connection('/thing', 'my_msgs/msg/Thing', msgdef='int32 value\n',
                                      rihs01=thing_rihs01 or thing_hash())
        writer.write(thing, 1_000_000_000, b'\x00\x01\x00\x00\x07\x00\x00\x00')
    for k in range(3):
        writer.write(connection, (5 + k) * 1_000_000_000, TYPESTORE.serialize_cdr(
            cloud_msg(layout, bytes(24), 5.0 + k, 'os_sensor'), 'sensor_msgs/msg/PointCloud2'))
    writer.close()
    return path


@pytest.mark.parametrize('mode', [CompressionMode.FILE, CompressionMode.MESSAGE])
def test_compressed_bags_are_read(tmp_path, mode):
    from windrow_centerline.evaluation.bags import bag_lines  # noqa: PLC0415
    from windrow_centerline.settings import DetectorSettings  # noqa: PLC0415

    bag = small_bag(tmp_path / f'compressed_{mode.name}', compression=mode)
    lines = bag_lines(bag, DetectorSettings())
    assert [f.stamp for f in lines] == [5.0, 6.0, 7.0]


@pytest.mark.slow  # a slice written with foreign types
def test_unknown_message_types_are_passed_over(tmp_path):
    from windrow_centerline.evaluation.bags import bag_lines  # noqa: PLC0415
    from windrow_centerline.settings import DetectorSettings  # noqa: PLC0415

    bag = small_bag(tmp_path / 'with_thing', extra_type=True)
    assert len(bag_lines(bag, DetectorSettings())) == 3
    # a definition that does not match its hash is a foreign or damaged bag: said so
    broken = small_bag(tmp_path / 'bad_hash', extra_type=True, thing_rihs01='RIHS01_' + '0' * 64)
    result = run('windrow_centerline.cli.evaluate', broken)
    assert result.returncode == 2 and "cannot read bag" in result.stderr and 'hash mismatch' in result.stderr


def test_a_topic_of_the_wrong_type(slices):
    result = run('windrow_centerline.cli.replay', slices['real']['path'], '--topics', '/robot_description', '--no-progress')
    assert result.returncode == 2
    assert 'topic /robot_description holds std_msgs/msg/String, not sensor_msgs/msg/PointCloud2' in result.stderr


def test_outputs_appear_whole_or_not_at_all(tmp_path):
    target = tmp_path / 'report.json'
    target.write_text('old report')
    with pytest.raises(TypeError):
        write_atomically(target, None)  # fails while writing
    assert target.read_text() == 'old report' and list(tmp_path.iterdir()) == [target]
    write_atomically(target, 'new report')
    assert target.read_text() == 'new report' and list(tmp_path.iterdir()) == [target]
