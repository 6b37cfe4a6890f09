"""Builders of the node's output messages from core results (no node state here)."""

from __future__ import annotations

from typing import Mapping

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseStamped
from nav_msgs.msg import Path
import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker

from windrow_centerline.centerline import Centerline
from windrow_centerline.cloud import XYZ_FIELDS, XYZ_POINT_STEP, CloudLayout, encode_xyz
from windrow_centerline.geometry import yaw_quaternion
from windrow_centerline.guidance import Guidance

# One colour per sensor, in the order of the `sensors` parameter.
SENSOR_COLOURS = ((0.0, 1.0, 1.0), (1.0, 0.55, 0.0), (0.6, 1.0, 0.2), (1.0, 0.2, 0.8))


def output_header(stamp: Time, frame_id: str) -> Header:
    return Header(stamp=stamp, frame_id=frame_id)


def centerline_yaw(points: np.ndarray, forward_axis: str) -> np.ndarray:
    """Heading of the line at each point in the ground plane (from neighbours)."""
    forward_yaw = np.pi / 2 if forward_axis == 'y' else 0.0
    if points.shape[0] < 2:
        return np.full(points.shape[0], forward_yaw)
    d_x = np.gradient(points[:, 0])
    d_y = np.gradient(points[:, 1])
    return np.arctan2(d_y, d_x)


def centerline_path(centerline: Centerline, header: Header) -> Path:
    """nav_msgs/Path, one pose per centerline point, oriented along the line."""
    points = centerline.xyz()
    quaternions = yaw_quaternion(centerline_yaw(points, centerline.forward_axis))
    path = Path(header=header)
    poses = []
    for (x, y, z), (qx, qy, qz, qw) in zip(points.tolist(), quaternions.tolist()):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = x, y, z
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = qx, qy, qz, qw
        poses.append(PoseStamped(header=header, pose=pose))
    path.poses = poses
    return path


def guidance_pose(guidance: Guidance, header: Header, forward_axis: str) -> PoseStamped:
    """The look-ahead target, oriented along the windrow there."""
    pose = Pose()
    if forward_axis == 'y':
        pose.position.x, pose.position.y = guidance.lateral, guidance.forward
        yaw = np.pi / 2 + guidance.heading
    else:
        pose.position.x, pose.position.y = guidance.forward, guidance.lateral
        yaw = guidance.heading
    qx, qy, qz, qw = yaw_quaternion(np.array([yaw]))[0].tolist()
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = qx, qy, qz, qw
    return PoseStamped(header=header, pose=pose)


XYZ_POINT_FIELDS = [
    PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count) for f in XYZ_FIELDS
]


def xyz_cloud(points: np.ndarray, header: Header) -> PointCloud2:
    """Unorganized x y z float32 PointCloud2; ``data`` is set from bytes (fast in rclpy)."""
    count = int(points.shape[0])
    return PointCloud2(
        header=header,
        height=1,
        width=count,
        fields=XYZ_POINT_FIELDS,
        is_bigendian=False,
        point_step=XYZ_POINT_STEP,
        row_step=XYZ_POINT_STEP * count,
        data=encode_xyz(points),
        is_dense=True,
    )


def _lifetime(seconds: float) -> Duration:
    whole = int(seconds)
    return Duration(sec=whole, nanosec=int(round((seconds - whole) * 1e9)))


def centerline_markers(
    sensor: str, colour_index: int, centerline: Centerline, header: Header, lifetime: float
) -> list[Marker]:
    """A line strip and a sphere list for one sensor; DELETE markers when it has no line."""
    red, green, blue = SENSOR_COLOURS[colour_index % len(SENSOR_COLOURS)]
    points = [Point(x=x, y=y, z=z) for x, y, z in centerline.xyz().tolist()]
    markers = []
    for marker_id, (kind, suffix, width) in enumerate(
        ((Marker.LINE_STRIP, 'centerline', 0.1), (Marker.SPHERE_LIST, 'points', 0.2))
    ):
        marker = Marker(header=header, ns=f'{sensor}/{suffix}', id=marker_id, type=kind)
        if not points or (kind == Marker.LINE_STRIP and len(points) < 2):
            marker.action = Marker.DELETE
        else:
            marker.action = Marker.ADD
            marker.points = points
            marker.scale.x = width
            marker.scale.y = width if kind == Marker.SPHERE_LIST else 0.0
            marker.scale.z = width if kind == Marker.SPHERE_LIST else 0.0
            marker.color = ColorRGBA(r=red, g=green, b=blue, a=0.9)
            marker.pose.orientation.w = 1.0
            marker.lifetime = _lifetime(lifetime)
        markers.append(marker)
    return markers


def diagnostic_status(
    name: str, hardware_id: str, level: int, message: str, values: Mapping[str, str]
) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in values.items()],
    )


def cloud_message(layout: CloudLayout, data: bytes, header: Header) -> PointCloud2:
    """A PointCloud2 from a core layout and its data bytes (for publishers and tests)."""
    return PointCloud2(
        header=header,
        height=layout.height,
        width=layout.width,
        fields=[PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count)
                for f in layout.fields],
        is_bigendian=layout.is_bigendian,
        point_step=layout.point_step,
        row_step=layout.row_step,
        data=data,
        is_dense=False,
    )
