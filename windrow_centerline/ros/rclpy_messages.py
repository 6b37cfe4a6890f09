"""The node's messages: rclpy's message classes given to the one set of builders (io/message_builders.py),
and the conversions from core results (no node state here)."""

from __future__ import annotations

import importlib
from typing import Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
import numpy as np
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from visualization_msgs.msg import Marker

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.geometry import yaw_quaternion
from windrow_centerline.guidance.tracked_line import Guidance
from windrow_centerline.io import message_builders as build
from windrow_centerline.io.cdr import serialized_path, serialized_pose_stamped
from windrow_centerline.io.cloud import CloudLayout


def rclpy_class(msgtype: str) -> type:
    """The generated rclpy class of a ROS type name ('nav_msgs/msg/Path'); ImportError or
    AttributeError where it is not installed."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


# rclpy takes a uint8[] field's bytes as they are (its fast path)
RCLPY = build.MessageTypes(rclpy_class, bytes)


def output_header(stamp: Time, frame_id: str) -> Header:
    return build.header(RCLPY, stamp, frame_id)


def serialized_centerline_path(centerline: Centerline, stamp: Time, frame_id: str) -> bytes:
    """nav_msgs/Path, one pose per centerline point, oriented along the line, serialized for a
    publisher to send as it is (io.message_builders.path's message): made as bytes, it costs about a
    tenth of building a PoseStamped per point and having rclpy serialize them."""
    points = centerline.xyz()
    return serialized_path(stamp.sec, stamp.nanosec, frame_id, points,
                           build.path_orientations(points, centerline.forward_axis))


def centerline_pose_array(centerline: Centerline, header: Header) -> PoseArray:
    """The reference node's centerline: geometry_msgs/PoseArray, identity orientations."""
    return build.pose_array(RCLPY, centerline.xyz(), header)


def serialized_guidance_pose(guidance: Guidance, stamp: Time, frame_id: str, forward_axis: str) -> bytes:
    """The look-ahead target, oriented along the windrow there: geometry_msgs/PoseStamped, made as
    bytes for the publisher to send as they are."""
    xyz, yaw = _guidance_place(guidance, forward_axis)
    quaternion = yaw_quaternion(np.array([yaw]))[0].tolist()
    return serialized_pose_stamped(stamp.sec, stamp.nanosec, frame_id, xyz, tuple(quaternion))


def _guidance_place(guidance: Guidance, forward_axis: str) -> tuple[tuple[float, float, float], float]:
    """The look-ahead target's position and yaw in the target frame."""
    if forward_axis == ForwardAxis.Y:
        return (guidance.lateral, guidance.forward, 0.0), np.pi / 2 + guidance.heading
    return (guidance.forward, guidance.lateral, 0.0), guidance.heading


def xyz_cloud(points: np.ndarray, header: Header) -> PointCloud2:
    """Unorganized x y z float32 PointCloud2; ``data`` is set from bytes (fast in rclpy)."""
    return build.xyz_cloud(RCLPY, points, header)


def centerline_markers(sensor: str, colour_index: int, centerline: Centerline, header: Header,
                       lifetime: float, namespaces: tuple[str, str] | None = None) -> list[Marker]:
    """A line strip and a sphere list for one sensor; DELETE markers when it has no line."""
    return build.centerline_markers(RCLPY, sensor, colour_index, centerline.xyz(), header, lifetime, namespaces)


def cloud_message(layout: CloudLayout, data: bytes, header: Header) -> PointCloud2:
    """A PointCloud2 from a core layout and its data bytes (for publishers and tests)."""
    return build.point_cloud(RCLPY, layout, data, header)


def diagnostic_status(name: str, hardware_id: str, level: int, message: str,
                      values: Mapping[str, str]) -> DiagnosticStatus:
    return DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])
