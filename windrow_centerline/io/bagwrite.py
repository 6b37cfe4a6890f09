"""Writing ROS 2 bags like the windrow dataset's, with rosbags (no ROS installation needed).

A bag is written under a temporary name beside its destination and moved into place only
when complete, so an interrupted run never leaves a half bag under the final name.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
import os
from pathlib import Path
import shutil
from typing import Any, Final, Iterator

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from windrow_centerline import topics
from windrow_centerline.errors import WindrowError
from windrow_centerline.io import message_builders as messages
from windrow_centerline.io.cloud import CloudLayout
from windrow_centerline.io.urdf import UrdfTree

# The dataset was recorded with ROS 2 Humble: its message definitions go into the bag.
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
# A message of TYPESTORE: its classes are made at run time from the definitions.
Message = Any
# The typestore's classes for the one set of builders (io/message_builders.py); uint8[] fields are arrays.
TYPES = messages.MessageTypes(TYPESTORE.types.__getitem__, lambda data: np.frombuffer(data, dtype=np.uint8))
FORMATS = {'db3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
BAG_VERSION: Final = 8  # the oldest rosbag2 metadata version rosbags writes (Humble itself writes 5)


_FOREVER = QosTime(2147483647, 4294967295)


class BagWriteError(WindrowError):
    """A bag that cannot be written (destination exists, bad format, disk)."""


def qos(reliable: bool, depth: int, transient_local: bool = False) -> Qos:
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               _FOREVER, _FOREVER, QosLiveliness.AUTOMATIC, _FOREVER, False)


# What the drivers offer: the Ouster driver best effort, the ZED wrapper reliable; latched statics.
SENSOR_QOS = {topics.OUSTER_TOPIC: qos(False, 10), topics.ZED_TOPIC: qos(True, 1)}
LATCHED = qos(True, 1, transient_local=True)


def cloud_msg(layout: CloudLayout, data: bytes, seconds: float, frame_id: str) -> Message:
    """A PointCloud2 stamped ``seconds``, as a driver would have published it."""
    return messages.point_cloud(TYPES, layout, data, messages.header_at(TYPES, seconds, frame_id))


def path_msg(points: np.ndarray, seconds: float, frame_id: str) -> Message:
    """A Path through ``points`` (K, 3), as the node publishes one."""
    return messages.path(TYPES, points, messages.header_at(TYPES, seconds, frame_id))


@dataclass
class BagOutput:
    """An open bag: connections by topic and a write that serializes with the typestore."""

    writer: Writer
    connections: dict

    def add(self, topic: str, msgtype: str, offered: Qos) -> None:
        self.connections[topic] = self.writer.add_connection(
            topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=[offered])

    def write(self, topic: str, recorded_ns: int, message: Message) -> None:
        connection = self.connections[topic]
        self.writer.write(connection, recorded_ns, TYPESTORE.serialize_cdr(message, connection.msgtype))

    def add_rig(self, tree: UrdfTree, urdf_text: str, seconds: float) -> None:
        """/robot_description and /tf_static, latched, recorded at ``seconds``: Foxglove and RViz
        place each cloud's frame with them."""
        recorded = int(seconds * 1e9)
        for topic, msgtype, message in ((topics.ROBOT_DESCRIPTION, 'std_msgs/msg/String', messages.string(TYPES, urdf_text)),
                                        (topics.TF_STATIC, 'tf2_msgs/msg/TFMessage', messages.tf_static(TYPES, tree, seconds))):
            self.add(topic, msgtype, LATCHED)
            self.write(topic, recorded, message)

    def write_raw(self, topic: str, recorded_ns: int, raw: bytes) -> None:
        """An already serialized message, as it came from another bag."""
        self.writer.write(self.connections[topic], recorded_ns, raw)


@contextmanager
def open_bag(destination: Path, fmt: str) -> Iterator[BagOutput]:
    """Write a bag to ``destination`` (a folder); it appears there only if the block succeeds."""
    destination = Path(destination)
    if fmt not in FORMATS:
        msg = f"unknown bag format '{fmt}' (use {' or '.join(FORMATS)})"
        raise BagWriteError(msg)
    if destination.exists():
        msg = f'{destination} exists already; not writing over it (remove it or choose another name)'
        raise BagWriteError(msg)
    destination.parent.mkdir(parents=True, exist_ok=True)
    # written under its own name inside a hidden folder, so that the storage file and the metadata
    # (also the copy mcap embeds) name it as it will be, and moved into place when complete
    staging = destination.with_name(f'.{destination.name}.partial-{os.getpid()}')
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    partial = staging / destination.name
    writer = Writer(partial, version=BAG_VERSION, storage_plugin=FORMATS[fmt])
    try:
        writer.open()
        yield BagOutput(writer, {})
        writer.close()
        partial.rename(destination)
    except BaseException:
        if writer.storage is not None:
            writer.abort()
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
