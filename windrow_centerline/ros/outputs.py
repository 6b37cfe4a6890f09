"""The node's publishers, and the two calls that publish a cloud's result: its own line first
(``Outputs.publish_line``, the cloud's answer), then the guidance after it (``publish_guidance``).
Only what someone subscribes to is built; the small messages and the Paths are built as bytes.

Per sensor: its centerline Path, the rows' sigma, its ridge points. Of the guidance: the fused
and tracked Paths, the look-ahead pose and errors (not while lost), the state (latched). The
steering command (only what the contract lets through) and the steering's status (latched). The
paper's agreement score between the first two sensors. In the reference node's mode (input_topic
set) also its PoseArray, ridge points and markers, on its topic parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped, TwistStamped
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, Float64MultiArray, Header, String
from visualization_msgs.msg import MarkerArray

from windrow_centerline import topics
from windrow_centerline.detection.agreement import paper_score
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.detector import Detection
from windrow_centerline.guidance.follower import FollowResult
from windrow_centerline.guidance.steering import SteeringCommand
from windrow_centerline.io.cdr import serialized_float64, serialized_float64_array, serialized_twist_stamped
from windrow_centerline.io.message_builders import REFERENCE_MARKER_NAMESPACES
from windrow_centerline.ros import compat
from windrow_centerline.ros import rclpy_messages as messages
from windrow_centerline.ros.node_parameters import NodeSettings

# Parameters of the reference node that mean nothing here either (it declares them and never reads them).
REFERENCE_UNUSED = ('grid_resolution',)


@dataclass
class SensorOutputs:
    """One sensor's publishers, and its latest line (for the agreement score)."""

    name: str
    colour: int
    centerline: Any
    ridge: Any
    row_sigma: Any
    latest: Centerline | None = None
    latest_stamp: float = 0.0


@dataclass
class ReferenceOutputs:
    """The reference node's three outputs (its topic parameters, QoS and frames), in its one-sensor mode."""

    poses: Any
    ridge_points: Any
    markers: Any


def _listened(publisher: Any) -> bool:
    """Whether anyone subscribes: nothing is built for a topic nobody listens to."""
    return publisher.get_subscription_count() > 0


class Outputs:
    """Every publisher of the node; what is costly to build is built only when someone listens."""

    def __init__(self, node: Node, sensor_names: list[str], settings: NodeSettings, target_frame: str,
                 reference_topics: dict[str, str] | None) -> None:
        self.node, self.sensor_names, self.target_frame = node, sensor_names, target_frame
        self.settings = settings
        events = compat.quiet_publisher_events()
        self._publisher = lambda kind, topic, qos: node.create_publisher(kind, topic, qos, event_callbacks=events)
        self.sensors = {sensor: SensorOutputs(
            sensor, index,
            self._publisher(Path, topics.centerline(sensor), 10),
            self._publisher(PointCloud2, topics.ridge_points(sensor), 5),
            self._publisher(Float64MultiArray, topics.row_sigma(sensor), 10),
        ) for index, sensor in enumerate(sensor_names)}
        self.reference = self._reference_outputs(reference_topics) if reference_topics is not None else None
        self.markers = self._publisher(MarkerArray, topics.MARKERS, 10)
        self.fused = self._publisher(Path, topics.FUSED, 10)
        self.tracked = self._publisher(Path, topics.TRACKED, 10)
        self.guidance = self._publisher(PoseStamped, topics.GUIDANCE, 10)
        self.lateral_error = self._publisher(Float64, topics.LATERAL_ERROR, 10)
        self.heading_error = self._publisher(Float64, topics.HEADING_ERROR, 10)
        self.curvature = self._publisher(Float64, topics.CURVATURE, 10)
        # latched: a controller that starts later still learns the state at once
        latched = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=QoSReliabilityPolicy.RELIABLE)
        self.state = self._publisher(String, topics.STATE, latched)
        self.published_state = ''
        # always built: a controller's command must not wait for discovery to see a subscriber
        self.command = self._publisher(TwistStamped, topics.CMD_VEL, 10)
        self.steering_state = self._publisher(String, topics.STEERING_STATE, latched)
        self.published_steering_state = ''
        self.agreement = self._publisher(Float64, topics.AGREEMENT, 10)
        self.diagnostics = self._publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)

    def _reference_outputs(self, names: dict[str, str]) -> ReferenceOutputs:
        """The reference's publishers, on its topic parameters with its QoS, and what the log says of them."""
        outputs = ReferenceOutputs(
            self._publisher(PoseArray, names['output_centerline_topic'], 10),
            self._publisher(PointCloud2, names['output_ridge_points_topic'], qos_profile_sensor_data),
            self._publisher(MarkerArray, names['output_markers_topic'], 10))
        made = [getattr(p, 'topic_name', '') for p in (outputs.poses, outputs.ridge_points, outputs.markers)]
        self.node.get_logger().info(
            f"reference node interface, one sensor ({self.sensor_names[0]}) on {names['input_topic']}: PoseArray on "
            f'{made[0]}, ridge points on {made[1]}, markers on {made[2]}')
        self.node.get_logger().info('accepted as the reference accepts them, and meaning nothing here either: '
                                    + ', '.join(f'{name}={names[name]}' for name in REFERENCE_UNUSED)
                                    + ' (the grid is x_grid_resolution by y_grid_resolution)')
        return outputs

    def wants_ridge(self, sensor: str) -> bool:
        """Ridge points cost a few ms a cloud: only made when someone listens."""
        reference = self.reference
        return self.settings.publish_ridge and (_listened(self.sensors[sensor].ridge) or (
            reference is not None and _listened(reference.ridge_points)))

    def publish_line(self, sensor: str, stamp: Time, stamp_seconds: float, detection: Detection,
                     with_ridge: bool) -> list[float]:
        """What one cloud of ``sensor`` stamped ``stamp`` gives of itself, to the topics someone
        listens to: its line first (the cloud's answer), its rows' sigma, ridge points, markers,
        the agreement score; returns its rows' sigma."""
        outputs = self.sensors[sensor]
        centerline = detection.centerline
        if _listened(outputs.centerline):
            outputs.centerline.publish(messages.serialized_centerline_path(centerline, stamp, self.target_frame))
        # a Path has no covariance: how far each of its poses may be off, in the same order
        sigma = np.empty(0) if centerline.sigma is None else centerline.sigma
        if _listened(outputs.row_sigma):
            outputs.row_sigma.publish(serialized_float64_array(sigma))
        if with_ridge or _listened(self.markers) or self.reference is not None:
            header = messages.output_header(stamp, self.target_frame)
            ridge = messages.xyz_cloud(detection.ridge_points, header) if with_ridge else None
            if ridge is not None:
                outputs.ridge.publish(ridge)
            if _listened(self.markers):
                self.markers.publish(MarkerArray(markers=messages.centerline_markers(
                    sensor, outputs.colour, centerline, header, self.settings.marker_lifetime)))
            if self.reference is not None:
                self._publish_reference(self.reference, centerline, ridge, header)
        outputs.latest, outputs.latest_stamp = centerline, stamp_seconds
        if _listened(self.agreement):
            self._publish_agreement()
        return sigma.tolist()

    def _publish_reference(self, reference: ReferenceOutputs, centerline: Centerline, ridge: PointCloud2 | None,
                           header: Header) -> None:
        """The reference node's outputs of one cloud, each while someone listens: its PoseArray, ridge
        points when there are any, markers (its ns names, cyan)."""
        if _listened(reference.poses):
            reference.poses.publish(messages.centerline_pose_array(centerline, header))
        if ridge is not None and ridge.width > 0:
            reference.ridge_points.publish(ridge)
        if reference.markers.get_subscription_count() > 0:
            reference.markers.publish(MarkerArray(markers=messages.centerline_markers(
                self.sensor_names[0], 0, centerline, header, self.settings.marker_lifetime,
                REFERENCE_MARKER_NAMESPACES)))

    def publish_guidance(self, result: FollowResult, tracked: Callable[[], Centerline], stamp: Time) -> None:
        """After a cloud's line, to the topics someone listens to: the fused and tracked lines
        (``tracked``: made only if asked for), the look-ahead target and errors (not while lost); the state."""
        axis, frame = self.settings.detector.forward_axis, self.target_frame
        if _listened(self.fused):
            self.fused.publish(messages.serialized_centerline_path(result.fused.as_centerline(axis), stamp, frame))
        if result.guidance is not None:
            g = result.guidance
            if _listened(self.guidance):
                self.guidance.publish(messages.serialized_guidance_pose(g, stamp, frame, axis))
            for publisher, value in ((self.lateral_error, g.lateral), (self.heading_error, g.heading),
                                     (self.curvature, g.curvature)):
                if _listened(publisher):
                    publisher.publish(serialized_float64(value))
        if _listened(self.tracked):
            self.tracked.publish(messages.serialized_centerline_path(tracked(), stamp, frame))
        self.publish_state(result.state)

    def _publish_agreement(self) -> None:
        """The paper's score between the first two sensors, when their latest lines are close in time."""
        if len(self.sensor_names) < 2:
            return
        first, second = (self.sensors[name] for name in self.sensor_names[:2])
        if first.latest is None or second.latest is None:
            return
        if abs(first.latest_stamp - second.latest_stamp) > self.settings.agreement_max_stamp_diff:
            return
        score = paper_score(first.latest, second.latest)
        if score is not None:
            self.agreement.publish(Float64(data=score))

    def publish_command(self, command: SteeringCommand, stamp: Time) -> None:
        """The steering command, stamped with its cloud's stamp in the target frame: linear.x the
        forward speed, angular.z the speed times the curvature (a bicycle's yaw rate)."""
        self.command.publish(serialized_twist_stamped(stamp.sec, stamp.nanosec, self.target_frame,
                                                      (command.speed, 0.0, 0.0),
                                                      (0.0, 0.0, command.speed * command.curvature)))

    def publish_steering_state(self, status: str, reason: str) -> None:
        """The steering's status and why ('holding: windrow uncertain'), when it changed (latched)."""
        text = f'{status}: {reason}'
        if text != self.published_steering_state:
            self.steering_state.publish(String(data=text))
            self.published_steering_state = text

    def publish_state(self, state: str) -> None:
        """The windrow state, when it changed (latched: late subscribers get the last)."""
        if state != self.published_state:
            self.state.publish(String(data=str(state)))
            self.published_state = state
