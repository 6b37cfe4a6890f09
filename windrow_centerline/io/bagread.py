"""Reading bags (db3 or mcap, rosbag2 metadata of Humble to Jazzy) with rosbags, no DDS."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
import struct
from typing import Any, Iterable, Iterator, Sequence

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError
from rosbags.typesys import Stores, get_typestore

from windrow_centerline import topics
from windrow_centerline.errors import WindrowError
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cdr import parse_pointcloud2, path_positions
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.io.urdf import UrdfTree, load_urdf, parse_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file

CLOUD_TYPE = 'sensor_msgs/msg/PointCloud2'
PATH_TYPE = 'nav_msgs/msg/Path'
_TRUTH_KEPT_NS = 2_000_000_000  # a truth Path recorded this long before the clouds being read is let go


class BagReadError(WindrowError):
    """A bag that cannot be read: missing, truncated, foreign or of the wrong types."""


@contextmanager
def open_reader(path: str | Path) -> Iterator[AnyReader]:
    """An open AnyReader on a rosbag2 folder, with errors that say what is wrong."""
    path = Path(path)
    if not path.exists():
        msg = f'bag {path} does not exist'
        raise BagReadError(msg)
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        msg = f'{path} is not a rosbag2 bag: it has no metadata.yaml'
        raise BagReadError(msg)
    if path.is_file():
        msg = f'{path} is a file; give the bag folder (the one with metadata.yaml)'
        raise BagReadError(msg)
    reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    try:
        reader.open()
    except (AnyReaderError, ReaderError, OSError, ValueError, KeyError) as err:
        msg = f'cannot read bag {path}: {err}'
        raise BagReadError(msg) from err
    try:
        yield reader
    finally:
        reader.close()


def connections_of(reader: AnyReader, topics: Iterable[str] | None, msgtype: str) -> list:
    """The reader's connections on ``topics`` (all of ``msgtype`` if None); a listed topic that is
    missing or of another type is an error."""
    wanted = None if topics is None else list(topics)
    found = [c for c in reader.connections if (wanted is None and c.msgtype == msgtype)
             or (wanted is not None and c.topic in wanted)]
    for connection in found:
        if connection.msgtype != msgtype:
            msg = f'topic {connection.topic} holds {connection.msgtype}, not {msgtype}'
            raise BagReadError(msg)
    if wanted is not None:
        missing = sorted(set(wanted) - {c.topic for c in found})
        if missing:
            have = ', '.join(sorted({c.topic for c in reader.connections}))
            msg = f"bag has no topic {', '.join(missing)} (topics: {have})"
            raise BagReadError(msg)
    return found


def raw_messages(reader: AnyReader, connections: list, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, int, bytes]]:
    """(topic, recording time ns, serialized bytes) in recording order; none for no connections
    (rosbags reads every connection when given none)."""
    if not connections:
        return
    try:
        for connection, recorded_ns, raw in reader.messages(connections=connections, start=start_ns, stop=stop_ns):
            yield connection.topic, recorded_ns, bytes(raw)
    except (ReaderError, OSError, ValueError, KeyError, EOFError) as err:
        msg = f'bag is damaged or truncated: {err}'
        raise BagReadError(msg) from err
    except Exception as err:
        msg = f'bag is damaged or truncated: {type(err).__name__}: {err}'
        raise BagReadError(msg) from err


def header_stamp(raw: bytes) -> float:
    """header.stamp of a serialized message that starts with a std_msgs/Header (CDR), without
    decoding the rest: encapsulation (4 bytes), then int32 sec and uint32 nanosec."""
    if len(raw) < 12:
        msg = f'serialized message of {len(raw)} bytes is too short for a header'
        raise BagReadError(msg)
    little = raw[1] in (1, 3)
    sec, nanosec = struct.unpack_from('<iI' if little else '>iI', raw, 4)
    return sec + nanosec * 1e-9


def with_header_stamp(raw: bytes, seconds: float) -> bytes:
    """A copy of ``raw`` whose header.stamp is ``seconds`` (the rest untouched)."""
    little = raw[1] in (1, 3)
    sec = int(np.floor(seconds))
    out = bytearray(raw)
    struct.pack_into('<iI' if little else '>iI', out, 4, sec, int(round((seconds - sec) * 1e9)) % 1_000_000_000)
    return bytes(out)


def path_of(reader: AnyReader, raw: bytes) -> tuple[float, np.ndarray]:
    """(header.stamp [s], (K, 3) positions) of a serialized nav_msgs/Path: read in place where its
    poses are laid out alike (the simulator's truth), else deserialized."""
    fast = path_positions(raw)
    if fast is not None:
        return fast
    message: Any = reader.deserialize(raw, PATH_TYPE)  # rosbags types it as object
    stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
    return stamp, np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                            for p in message.poses]).reshape(-1, 3)


def read_paths(reader: AnyReader, topic: str, start_ns: int | None = None,
               stop_ns: int | None = None) -> dict[float, np.ndarray]:
    """Every Path on ``topic`` (recorded from ``start_ns`` to before ``stop_ns``): header stamp (s)
    -> (K, 3) positions."""
    connections = [c for c in reader.connections if c.topic == topic]
    out: dict[float, np.ndarray] = {}
    for _, _, raw in raw_messages(reader, connections, start_ns, stop_ns):
        stamp, points = path_of(reader, raw)
        out[round(stamp, 6)] = points
    return out


def pair_by_time(times_a: Sequence[float] | np.ndarray, times_b: Sequence[float] | np.ndarray, max_diff: float) -> list[tuple[int, int]]:
    """Each a with its nearest b in time when at most ``max_diff`` apart (recording times)."""
    times_a, times_b = np.asarray(times_a, dtype=np.float64), np.asarray(times_b, dtype=np.float64)
    if times_a.size == 0 or times_b.size == 0:
        return []
    order = np.argsort(times_b)
    sorted_b = times_b[order]
    right = np.clip(np.searchsorted(sorted_b, times_a), 1, sorted_b.size - 1) if sorted_b.size > 1 else np.zeros(times_a.size, int)
    left = np.maximum(right - 1, 0)
    nearest = np.where(np.abs(sorted_b[left] - times_a) <= np.abs(sorted_b[right] - times_a), left, right)
    diff = np.abs(sorted_b[nearest] - times_a)
    return [(int(i), int(order[nearest[i]])) for i in np.flatnonzero(diff <= max_diff)]


def rig_for(reader: AnyReader, urdf_path: Path | None) -> tuple[UrdfTree, str]:
    """The extrinsics and the URDF text: the given URDF, else the bag's /robot_description, else
    the packaged rig."""
    if urdf_path is not None:
        return load_urdf(urdf_path), Path(urdf_path).read_text()
    described = [c for c in reader.connections if c.topic == topics.ROBOT_DESCRIPTION]
    for _, _, raw in raw_messages(reader, described):
        string: Any = reader.deserialize(raw, 'std_msgs/msg/String')  # rosbags types it as object
        text = string.data
        return parse_urdf(text, f"the bag's {topics.ROBOT_DESCRIPTION}"), text
    return load_urdf(config_file(DEFAULT_URDF)), config_file(DEFAULT_URDF).read_text()


@dataclass(frozen=True)
class BagExtent:
    """When a bag's messages were recorded, and how many of them are clouds."""

    start_ns: int
    end_ns: int  # just after the last message's recording time
    clouds: int


def bag_extent(bag: str | Path) -> BagExtent:
    """From the bag's index and metadata, without reading its messages."""
    with open_reader(bag) as reader:
        clouds = sum(c.msgcount for c in reader.connections if c.msgtype == CLOUD_TYPE)
        return BagExtent(int(reader.start_time), int(reader.end_time), clouds)


@dataclass(frozen=True, kw_only=True)
class BagCloud:
    """One cloud of a bag, decoded (the points a view of ``raw``), with its sensor's mount."""

    topic: str
    sensor: str  # as the node names the sensor of that topic
    stamp: float  # header.stamp [s]
    recorded_ns: int  # recording time
    points: np.ndarray  # (..., 3) float32 in the cloud's frame
    mount: RigidTransform  # target frame <- the cloud's frame
    truth: np.ndarray | None  # (K, 3) the simulator's truth centre stamped like the cloud, if the bag has it
    raw: bytes  # the serialized PointCloud2
    alpha: np.ndarray | None = None  # the colour alpha per point (a view of ``raw``), if the cloud has colour
    frame_id: str = ''  # header.frame_id: the frame ``mount`` is of


class BagClouds:
    """The PointCloud2 messages of a bag in recording order (recorded from ``start_ns`` to before
    ``stop_ns``, if given), each decoded once. ``tree`` and ``urdf_text`` (the rig: urdf_path,
    else the bag's /robot_description, else the packaged one) are set when iteration starts."""

    def __init__(self, bag: str | Path, urdf_path: str | Path | None = None, target_frame: str = 'base_link',
                 start_ns: int | None = None, stop_ns: int | None = None) -> None:
        self.bag = Path(bag)
        self.urdf_path = None if urdf_path is None else Path(urdf_path)
        self.target_frame = target_frame
        self.start_ns, self.stop_ns = start_ns, stop_ns
        self.tree: UrdfTree | None = None
        self.urdf_text = ''

    def __iter__(self) -> Iterator[BagCloud]:
        with open_reader(self.bag) as reader:
            tree, self.urdf_text = rig_for(reader, self.urdf_path)
            self.tree = tree
            mounts: dict[str, RigidTransform] = {}
            clouds = connections_of(reader, None, CLOUD_TYPE)
            truth = [c for c in reader.connections if c.topic == topics.TRUTH and c.msgtype == PATH_TYPE]
            cloud_topics = {c.topic for c in clouds}
            # one pass: a cloud waits until the recording time moves on, for its truth recorded with it
            truths: dict[float, tuple[int, np.ndarray]] = {}
            waiting: list[tuple[str, int, bytes]] = []
            for topic, recorded_ns, raw in raw_messages(reader, clouds + truth, self.start_ns, self.stop_ns):
                if waiting and recorded_ns > waiting[-1][1]:
                    yield from self._decoded(tree, waiting, truths, mounts)
                    waiting = []
                if topic in cloud_topics:
                    waiting.append((topic, recorded_ns, raw))
                else:
                    stamp, points = path_of(reader, raw)
                    truths[round(stamp, 6)] = recorded_ns, points
            yield from self._decoded(tree, waiting, truths, mounts)

    def _decoded(self, tree: UrdfTree, waiting: list[tuple[str, int, bytes]], truths: dict[float, tuple[int, np.ndarray]],
                 mounts: dict[str, RigidTransform]) -> Iterator[BagCloud]:
        for topic, recorded_ns, raw in waiting:
            cloud = parse_pointcloud2(raw)
            if cloud.frame_id not in mounts:
                mounts[cloud.frame_id] = tree.transform(self.target_frame, cloud.frame_id)
            known = truths.get(round(cloud.stamp, 6))
            yield BagCloud(topic=topic, sensor=topics.sensor_for_topic(topic), stamp=cloud.stamp, recorded_ns=recorded_ns,
                           points=xyz_view(cloud.layout, cloud.data), mount=mounts[cloud.frame_id],
                           truth=None if known is None else known[1], raw=raw, alpha=alpha_view(cloud.layout, cloud.data),
                           frame_id=cloud.frame_id)
        if waiting:  # the truth of clouds read long ago is not needed again: memory stays flat
            old = waiting[-1][1] - _TRUTH_KEPT_NS
            for stamp in [k for k, (at, _) in truths.items() if at < old]:
                del truths[stamp]
