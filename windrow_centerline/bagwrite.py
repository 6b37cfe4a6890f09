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
from typing import Any, Iterator

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from windrow_centerline.cloud import CloudLayout
from windrow_centerline.errors import WindrowError
from windrow_centerline.geometry import rpy_from_rotation
from windrow_centerline.urdf import UrdfTree

# The dataset was recorded with ROS 2 Humble: its message definitions go into the bag.
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
# A message of TYPESTORE: its classes are made at run time from the definitions.
Message = Any
FORMATS = {'db3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
BAG_VERSION = 8  # the oldest rosbag2 metadata version rosbags writes (Humble itself writes 5)

OUSTER_TOPIC = '/ouster/points'
ZED_TOPIC = '/zed/zed_node/point_cloud/cloud_registered'
TRUTH_TOPIC = '/ground_truth/centerline'
TRUTH_EDGE_TOPICS = ('/ground_truth/left_edge', '/ground_truth/right_edge')

_FOREVER = QosTime(2147483647, 4294967295)


class BagWriteError(WindrowError):
    """A bag that cannot be written (destination exists, bad format, disk)."""


def qos(reliable: bool, depth: int, transient_local: bool = False) -> Qos:
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               _FOREVER, _FOREVER, QosLiveliness.AUTOMATIC, _FOREVER, False)


# What the drivers offer: the Ouster driver best effort, the ZED wrapper reliable; latched statics.
SENSOR_QOS = {OUSTER_TOPIC: qos(False, 10), ZED_TOPIC: qos(True, 1)}
LATCHED = qos(True, 1, transient_local=True)


def ros_time(seconds: float) -> Message:
    sec = int(np.floor(seconds))
    return TYPESTORE.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def header(seconds: float, frame_id: str) -> Message:
    return TYPESTORE.types['std_msgs/msg/Header'](stamp=ros_time(seconds), frame_id=frame_id)


def cloud_msg(layout: CloudLayout, data: bytes, seconds: float, frame_id: str) -> Message:
    types = TYPESTORE.types
    fields = [types['sensor_msgs/msg/PointField'](name=f.name, offset=f.offset, datatype=f.datatype, count=f.count)
              for f in layout.fields]
    return types['sensor_msgs/msg/PointCloud2'](
        header=header(seconds, frame_id), height=layout.height, width=layout.width, fields=fields,
        is_bigendian=layout.is_bigendian, point_step=layout.point_step, row_step=layout.row_step,
        data=np.frombuffer(data, dtype=np.uint8), is_dense=False)


def path_msg(points: np.ndarray, seconds: float, frame_id: str) -> Message:
    types = TYPESTORE.types
    poses = []
    for x, y, z in np.asarray(points, dtype=np.float64).tolist():
        pose = types['geometry_msgs/msg/Pose'](
            position=types['geometry_msgs/msg/Point'](x=x, y=y, z=z),
            orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0))
        poses.append(types['geometry_msgs/msg/PoseStamped'](header=header(seconds, frame_id), pose=pose))
    return types['nav_msgs/msg/Path'](header=header(seconds, frame_id), poses=poses)


def tf_static_msg(tree: UrdfTree, seconds: float) -> Message:
    """Every joint of the URDF as a static transform (parent -> child), as robot_state_publisher."""
    types = TYPESTORE.types
    transforms = []
    for joint in tree.parent_joint.values():
        rotation = joint.origin.rotation
        quaternion = _quaternion(rotation)
        x, y, z = joint.origin.translation.tolist()
        transforms.append(types['geometry_msgs/msg/TransformStamped'](
            header=header(seconds, joint.parent), child_frame_id=joint.child,
            transform=types['geometry_msgs/msg/Transform'](
                translation=types['geometry_msgs/msg/Vector3'](x=x, y=y, z=z),
                rotation=types['geometry_msgs/msg/Quaternion'](*quaternion))))
    return types['tf2_msgs/msg/TFMessage'](transforms=transforms)


def _quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix, via its rpy (URDF convention)."""
    roll, pitch, yaw = rpy_from_rotation(rotation)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return (float(sr * cp * cy - cr * sp * sy), float(cr * sp * cy + sr * cp * sy),
            float(cr * cp * sy - sr * sp * cy), float(cr * cp * cy + sr * sp * sy))


def float64_msg(value: float) -> Message:
    return TYPESTORE.types['std_msgs/msg/Float64'](data=float(value))


def line_marker_msg(points: np.ndarray, seconds: float, frame_id: str, ns: str, rgb: tuple[float, float, float],
                    lifetime: float = 0.5) -> Message:
    """A visualization_msgs/Marker line strip (Humble's definition, every field set)."""
    types = TYPESTORE.types
    marker = types['visualization_msgs/msg/Marker']
    vector = types['geometry_msgs/msg/Vector3']
    whole = int(lifetime)
    return marker(
        header=header(seconds, frame_id), ns=ns, id=0,
        type=marker.LINE_STRIP if len(points) >= 2 else marker.SPHERE_LIST,
        action=marker.ADD if len(points) else marker.DELETE,
        pose=types['geometry_msgs/msg/Pose'](position=types['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0),
                                             orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
        scale=vector(x=0.1, y=0.1, z=0.1), color=types['std_msgs/msg/ColorRGBA'](r=rgb[0], g=rgb[1], b=rgb[2], a=0.9),
        lifetime=types['builtin_interfaces/msg/Duration'](sec=whole, nanosec=int((lifetime - whole) * 1e9)),
        frame_locked=False,
        points=[types['geometry_msgs/msg/Point'](x=x, y=y, z=z) for x, y, z in np.asarray(points, float).tolist()],
        colors=[], texture_resource='',
        texture=types['sensor_msgs/msg/CompressedImage'](header=header(seconds, frame_id), format='',
                                                         data=np.empty(0, dtype=np.uint8)),
        uv_coordinates=[], text='', mesh_resource='',
        mesh_file=types['visualization_msgs/msg/MeshFile'](filename='', data=np.empty(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False)


def string_msg(text: str) -> Message:
    return TYPESTORE.types['std_msgs/msg/String'](data=text)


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
    partial = destination.with_name(f'.{destination.name}.partial-{os.getpid()}')
    shutil.rmtree(partial, ignore_errors=True)
    writer = Writer(partial, version=BAG_VERSION, storage_plugin=FORMATS[fmt])
    try:
        writer.open()
        yield BagOutput(writer, {})
        writer.close()
        _rename_storage(partial, destination)
    except BaseException:
        if writer.storage is not None:
            writer.abort()
        shutil.rmtree(partial, ignore_errors=True)
        raise


def _rename_storage(partial: Path, destination: Path) -> None:
    """Move the finished bag into place; its storage file is named after the folder."""
    metadata = partial / 'metadata.yaml'
    text = metadata.read_text()
    for item in sorted(partial.iterdir()):
        if item.name.startswith(partial.name):
            renamed = item.with_name(destination.name + item.name[len(partial.name):])
            item.rename(renamed)
            text = text.replace(item.name, renamed.name)
    metadata.write_text(text)
    partial.rename(destination)
