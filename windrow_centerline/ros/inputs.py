"""The node's inputs: a raw subscription per sensor with the clouds' QoS, and the warm-up that runs
the core once before the first real cloud."""

from __future__ import annotations

from typing import Any, Callable, Mapping

from builtin_interfaces.msg import Time
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from windrow_centerline.choices import GroundModel, QosReliability
from windrow_centerline.detection.detector import detect
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.ros import compat
from windrow_centerline.ros import rclpy_messages as messages
from windrow_centerline.ros.monitor import SensorMonitor
from windrow_centerline.settings import DetectorSettings

# on_cloud(sensor, serialized cloud, rclpy's message info or None)
OnCloud = Callable[[str, bytes, 'dict | None'], None]


def cloud_qos(values: Mapping[str, Any]) -> QoSProfile:
    """The clouds' subscription QoS from the parameters (drivers publish best effort)."""
    reliable = values['qos_reliability'] != QosReliability.BEST_EFFORT
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=values['qos_depth'],
                      reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT,
                      durability=QoSDurabilityPolicy.VOLATILE)


def subscribe_clouds(node: Node, topics_of: Mapping[str, str], qos: QoSProfile, detector: DetectorSettings,
                     monitors: Mapping[str, SensorMonitor], on_cloud: OnCloud) -> None:
    """A subscription to each sensor's topic (``topics_of``: sensor -> topic) taking the serialized
    bytes, parsed in place (see io/cdr.py) instead of converted to Python."""
    for sensor, topic in topics_of.items():
        callback: Any  # rclpy types it as taking the message alone
        if compat.has_message_info():
            callback = lambda raw, info, s=sensor: on_cloud(s, raw, info)  # noqa: E731
        else:  # Humble: the message only; its sequence numbers and transport time are not known
            callback = lambda raw, s=sensor: on_cloud(s, raw, None)  # noqa: E731
            monitors[sensor].message_info = False
        node.create_subscription(PointCloud2, topic, callback, qos, raw=True)
        kind = 'stereo' if sensor in detector.stereo_sensors else 'LiDAR'
        node.get_logger().info(f'{sensor}: listening on {topic} ({kind}: ground_model '
                               f'{detector.for_sensor(sensor).ground_model})')
    if detector.stereo_ground_model == GroundModel.LIDAR_ROWS and not set(topics_of) - set(detector.stereo_sensors):
        node.get_logger().info('no LiDAR among the sensors: lidar_rows works as grid_slope')


def warm_up_cloud(settings: DetectorSettings) -> np.ndarray:
    """A ridge 1.6 m wide and 0.3 m high along the grid's middle, a point every 10 cm (float32)."""
    lateral, forward = np.meshgrid(np.arange(settings.lateral_min, settings.lateral_max, 0.1),
                                   np.arange(settings.forward_min, settings.forward_max, 0.1))
    points = np.zeros((lateral.size, 3), dtype=np.float32)
    points[:, settings.lateral_axis_index] = lateral.ravel()
    points[:, settings.forward_axis_index] = forward.ravel()
    points[:, 2] = 0.3 * np.clip(1.0 - (lateral.ravel() / 0.8) ** 2, 0.0, None)
    return points


def warm_up(settings: DetectorSettings, stamp: Time, target_frame: str) -> None:
    """Run the core and the message builders once, so the first real cloud is not the slow one;
    nothing of it is published or kept."""
    detection = detect(warm_up_cloud(settings), RigidTransform.identity(), settings)
    header = messages.output_header(stamp, target_frame)
    messages.serialized_centerline_path(detection.centerline, header.stamp, header.frame_id)
    messages.centerline_pose_array(detection.centerline, header)
    messages.xyz_cloud(detection.ridge_points, header)
    messages.centerline_markers('warmup', 0, detection.centerline, header, 1.0)
