"""The windrow_centerline node: one subscription per sensor, the numpy core per cloud.

Parameters come from windrow_centerline.params (one table). Detector parameters
can be changed live: the on-set callback validates the whole new set without side
effects, the post-set callback swaps in one new frozen DetectorSettings, which the
next cloud uses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import os
import time
import traceback
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, Float64MultiArray, Header, String
from visualization_msgs.msg import MarkerArray

from windrow_centerline import params, topics
from windrow_centerline.detection.agreement import paper_score
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.lending import LEND_MAX_AGE
from windrow_centerline.detection.mount_correction import MountCheck
from windrow_centerline.errors import CloudFormatError, SettingsError, UrdfError, WindrowError
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.follower import DETECTED, NO_GUIDANCE, FollowResult
from windrow_centerline.guidance.pipeline import CloudPipeline
from windrow_centerline.io.cdr import parse_pointcloud2
from windrow_centerline.io.messages import REFERENCE_MARKER_NAMESPACES
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.io.urdf import UrdfTree, load_urdf, parse_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros import compat, messages
from windrow_centerline.ros.monitor import SensorMonitor

_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}
_LOG_THROTTLE_S = 2.0


def descriptor(spec: params.ParamSpec) -> ParameterDescriptor:
    """A ROS descriptor from the table: ranges are enforced by rclpy itself."""
    text = spec.description
    if spec.choices:
        text += f" One of: {', '.join(spec.choices)}."
    desc = ParameterDescriptor(
        name=spec.name, type=_ROS_TYPES[spec.type], description=text, read_only=spec.read_only
    )
    if spec.choices:
        desc.additional_constraints = f"one of {', '.join(spec.choices)}"
    if spec.minimum is not None and spec.type == 'double':
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum), to_value=float(spec.maximum))]
    if spec.minimum is not None and spec.type == 'integer':
        desc.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    return desc


@dataclass
class SensorState:
    name: str
    colour: int
    monitor: SensorMonitor
    centerline_pub: Any
    ridge_pub: Any
    row_sigma_pub: Any
    latest: Centerline | None = None
    latest_stamp: float | None = None


@dataclass
class ReferenceOutputs:
    """The reference node's three outputs (its topic parameters, QoS and frames), in its one-sensor mode."""

    poses: Any
    ridge_points: Any
    markers: Any


# Parameters of the reference node that mean nothing here either (it declares them and never reads them).
REFERENCE_UNUSED = ('grid_resolution',)


class StartupError(WindrowError):
    """Configuration that keeps the node from starting; the message says what to fix."""


class WaitingForRig(UrdfError):
    """No extrinsics yet: neither urdf_file nor robot_description is set, and no /robot_description came."""


PACKAGED_RIG_WARNING = ('the packaged URDF is used: it describes one particular tractor (the Leipzig Vario 700 '
                        'rig); set urdf_file or publish /robot_description for yours')


def checked_rig(tree: UrdfTree, target_frame: str) -> UrdfTree:
    if not tree.has_frame(target_frame):
        msg = f"target_frame '{target_frame}' is not in {tree.source}; frames there: {', '.join(tree.frames())}"
        raise UrdfError(msg)
    return tree


class WindrowCenterlineNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(topics.NODE_NAME, **node_kwargs)
        for spec in params.PARAMETERS:
            self._declare(spec.name, spec.default, descriptor(spec))
        listed: list[str] = list(self.get_parameter('sensors').value)
        # input_topic set: the reference node's way, one sensor per node in its namespace
        self.input_topic: str = self.get_parameter('input_topic').value
        if self.input_topic:
            self.sensor_names = listed if len(listed) == 1 else [
                topics.sensor_for_namespace(self.get_namespace(), self.input_topic)]
        else:
            self.sensor_names = listed
        if not self.sensor_names or len(set(self.sensor_names)) != len(self.sensor_names):
            raise StartupError(f'sensors must be a non-empty list of distinct names, got {self.sensor_names}')
        for sensor in self.sensor_names if not self.input_topic else ():
            name = params.sensor_topic_param(sensor)
            self._declare(name, topics.sensor_topic_default(sensor), ParameterDescriptor(
                name=name, type=ParameterType.PARAMETER_STRING, read_only=True,
                description=f'PointCloud2 input topic of sensor {sensor}.'))
        stereo_at_start = self.get_parameter('stereo_sensors').value
        for sensor in self.sensor_names:
            for spec in params.SENSOR_PARAMETERS:
                named = replace(spec, name=f'{sensor}.{spec.name}')
                self._declare(named.name, params.sensor_default(spec, sensor in stereo_at_start), descriptor(named))
        # diagnostics name the node with its namespace: one node per sensor publishes there too
        self.status_prefix = self.get_fully_qualified_name().lstrip('/')
        values = self._current_values()
        for name, value in values.items():
            try:
                params.check_parameter(name, value)
            except SettingsError as err:
                raise StartupError(f'invalid parameter: {err}') from err
        try:
            self.settings = params.DetectorSettings.from_values(values)
        except SettingsError as err:
            raise StartupError(f'invalid parameters: {err}') from err
        self.target_frame: str = values['target_frame']
        # the rig: urdf_file, else the robot_description parameter, else the /robot_description topic
        # (the packaged rig after robot_description_timeout without one)
        self.urdf: UrdfTree | None = None
        self.rig_note = ''  # what the extrinsics diagnostics warn of
        try:
            if values['urdf_file']:
                self.urdf = checked_rig(load_urdf(values['urdf_file']), self.target_frame)
            elif values['robot_description']:
                self.urdf = checked_rig(parse_urdf(values['robot_description'], 'robot_description'), self.target_frame)
        except UrdfError as err:
            raise StartupError(f'{err} (set urdf_file to the rig URDF)') from err
        for warning in self.urdf.warnings if self.urdf else ():
            self.get_logger().warning(warning)
        self._extrinsics: dict[str, RigidTransform | UrdfError] = {}
        if self.urdf is None:
            latched_in = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                                    reliability=QoSReliabilityPolicy.RELIABLE)
            self.create_subscription(String, topics.ROBOT_DESCRIPTION, self.on_robot_description, latched_in)
            self.rig_note = f'waiting for {topics.ROBOT_DESCRIPTION}'
            self.rig_timer = self.create_timer(values['robot_description_timeout'], self.on_robot_description_timeout)
        # urdf_file is watched: a changed file is reloaded, a missing or broken one keeps the last good
        self.urdf_file: str = values['urdf_file']
        self.urdf_stamp = self._file_stamp(self.urdf_file)
        self.urdf_problem = ''
        self.urdf_reloads = 0
        self._last_process_time = (time.process_time(), time.monotonic())  # (CPU, clock) at the last diagnostics
        self.agreement_max_stamp_diff: float = values['agreement_max_stamp_diff']
        self.marker_lifetime: float = values['marker_lifetime']
        self.publish_ridge: bool = values['publish_ridge_points']
        self.mount_check = MountCheck(self.settings.stereo_sensors, values['mount_check_period'],
                                      values['mount_check_pairs'])
        self.mount_warn: tuple[float, float] = (values['mount_warn_height'], values['mount_warn_angle'])

        qos = QoSProfile(
            history=QoSHistoryPolicy.KEEP_LAST,
            depth=values['qos_depth'],
            reliability=(QoSReliabilityPolicy.BEST_EFFORT if values['qos_reliability'] == 'best_effort'
                         else QoSReliabilityPolicy.RELIABLE),
            durability=QoSDurabilityPolicy.VOLATILE,
        )
        self.guidance_settings = params.GuidanceSettings.from_values(values)
        self.pipeline = CloudPipeline(self.sensor_names, self.settings, self.guidance_settings)
        self.last_result: FollowResult | None = None
        self.sensors: dict[str, SensorState] = {}
        for index, sensor in enumerate(self.sensor_names):
            state = SensorState(
                sensor, index, SensorMonitor(),
                self.create_publisher(Path, topics.centerline(sensor), 10),
                self.create_publisher(PointCloud2, topics.ridge_points(sensor), 5),
                self.create_publisher(Float64MultiArray, topics.row_sigma(sensor), 10),
            )
            self.sensors[sensor] = state
            topic = self.input_topic or values[params.sensor_topic_param(sensor)]
            # raw: the serialized bytes, parsed in place (see cdr.py) instead of converted to Python
            if compat.has_message_info():
                callback = lambda raw, info, s=state: self.on_cloud(s, raw, info)  # noqa: E731
            else:  # Humble: the message only; its sequence numbers and transport time are not known
                callback = lambda raw, s=state: self.on_cloud(s, raw)  # noqa: E731
                state.monitor.message_info = False
            self.create_subscription(PointCloud2, topic, callback, qos, raw=True)
            kind = 'stereo' if sensor in self.settings.stereo_sensors else 'LiDAR'
            self.get_logger().info(f'{sensor}: listening on {topic} ({kind}: ground_model '
                                   f'{self.settings.for_sensor(sensor).ground_model})')
        lidars = set(self.sensor_names) - set(self.settings.stereo_sensors)
        if self.settings.stereo_ground_model == 'lidar_rows' and not lidars:
            self.get_logger().info('no LiDAR among the sensors: lidar_rows works as grid_slope')
        self.reference = self._reference_outputs(values) if self.input_topic else None
        unused = [spec.name for spec in params.PARAMETERS if spec.group == params.REFERENCE_GROUP
                  and spec.name != 'input_topic' and values[spec.name] != spec.default]
        if self.reference is None and unused:
            self.get_logger().info(f"{', '.join(unused)}: used only in the reference node's mode (input_topic set)")
        self.markers_pub = self.create_publisher(MarkerArray, topics.MARKERS, 10)
        self.fused_pub = self.create_publisher(Path, topics.FUSED, 10)
        self.tracked_pub = self.create_publisher(Path, topics.TRACKED, 10)
        self.guidance_pub = self.create_publisher(PoseStamped, topics.GUIDANCE, 10)
        self.lateral_error_pub = self.create_publisher(Float64, topics.LATERAL_ERROR, 10)
        self.heading_error_pub = self.create_publisher(Float64, topics.HEADING_ERROR, 10)
        self.curvature_pub = self.create_publisher(Float64, topics.CURVATURE, 10)
        # latched: a controller that starts later still learns the state at once
        latched = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=QoSReliabilityPolicy.RELIABLE)
        self.state_pub = self.create_publisher(String, topics.STATE, latched)
        self.published_state = ''
        self.publish_state(self.pipeline.follower.windrow.state)
        self.odometry_topic: str = values['odometry_topic']
        if self.odometry_topic:
            self.create_subscription(Odometry, self.odometry_topic, self.on_odometry, 10)
            self.get_logger().info(f'odometry from {self.odometry_topic}')
        # a switch of windrow asked for on a topic is the follow parameter set: one way through
        self.create_subscription(String, topics.SELECT, self.on_select, 10)
        self.agreement_pub = self.create_publisher(Float64, topics.AGREEMENT, 10)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.create_timer(values['diagnostics_period'], self.publish_diagnostics)
        self._warm_up()
        self._pending_changes: list[Parameter] = []  # validated and set, not yet applied (Humble)
        if compat.has_post_set_parameters_callback():
            self.add_on_set_parameters_callback(self.validate_parameters)
            self.add_post_set_parameters_callback(self.apply_parameters)
        else:  # Humble: applied from the next cloud or diagnostics tick, once rclpy has set them
            self.add_on_set_parameters_callback(self.validate_and_defer)
            self.get_logger().info('rclpy has no post-set parameter callbacks: changes apply from the next cloud')
        rig = self.urdf.source if self.urdf else f'the {topics.ROBOT_DESCRIPTION} topic, when it comes'
        self.get_logger().info(
            f'extrinsics from {rig}, '
            f'target_frame {self.target_frame}, grid '
            f'x [{self.settings.x_min}, {self.settings.x_max}] y [{self.settings.y_min}, '
            f'{self.settings.y_max}], forward axis {self.settings.forward_axis}')

    def _reference_outputs(self, values: dict[str, Any]) -> ReferenceOutputs:
        """The reference's publishers, on its topic parameters with its QoS, and what the log says of them."""
        outputs = ReferenceOutputs(
            self.create_publisher(PoseArray, values['output_centerline_topic'], 10),
            self.create_publisher(PointCloud2, values['output_ridge_points_topic'], qos_profile_sensor_data),
            self.create_publisher(MarkerArray, values['output_markers_topic'], 10))
        names = [getattr(p, 'topic_name', '') for p in (outputs.poses, outputs.ridge_points, outputs.markers)]
        self.get_logger().info(
            f'reference node interface, one sensor ({self.sensor_names[0]}) on {self.input_topic}: PoseArray on '
            f'{names[0]}, ridge points on {names[1]}, markers on {names[2]}')
        self.get_logger().info('accepted as the reference accepts them, and meaning nothing here either: '
                               + ', '.join(f'{name}={values[name]}' for name in REFERENCE_UNUSED)
                               + ' (the grid is x_grid_resolution by y_grid_resolution)')
        return outputs

    def _warm_up(self) -> None:
        """Run the core and the message builders once, so the first real cloud is not the slow one."""
        from windrow_centerline.sim.synthetic import RidgeScene  # noqa: PLC0415

        points = RidgeScene().lattice(0.1, 0.1).astype('float32')
        detection = detect(points, RigidTransform.identity(), self.settings)
        header = messages.output_header(self.get_clock().now().to_msg(), self.target_frame)
        messages.serialized_centerline_path(detection.centerline, header)
        messages.centerline_pose_array(detection.centerline, header)
        messages.xyz_cloud(detection.ridge_points, header)
        messages.centerline_markers('warmup', 0, detection.centerline, header, 1.0)

    def _declare(self, name: str, default: Any, desc: ParameterDescriptor) -> None:
        try:
            self.declare_parameter(name, default, desc)
        except ParameterException as err:  # a params-file value outside the descriptor's range
            raise StartupError(f'invalid parameter {name}: {err}') from err

    # ----- parameters --------------------------------------------------------------------

    def _current_values(self) -> dict[str, Any]:
        return {name: p.value for name, p in self.get_parameters_by_prefix('').items()}

    def _values_with(self, changes: list[Parameter]) -> dict[str, Any]:
        values = self._current_values()
        values.update({p.name: p.value for p in changes})
        return values

    def validate_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        """The whole candidate set must be valid; nothing is changed here."""
        try:
            for change in changes:
                params.check_parameter(change.name, change.value)
            candidate = self._values_with(changes)
            params.DetectorSettings.from_values(candidate)
            params.GuidanceSettings.from_values(candidate)
        except SettingsError as err:
            return SetParametersResult(successful=False, reason=str(err))
        # a switch with no windrow on that side is refused here, so follow keeps its value
        for change in changes:
            refused = self.pipeline.follower.refusal(change.value) if change.name == 'follow' else None
            if refused is not None:
                return SetParametersResult(successful=False, reason=f'follow {refused}')
        return SetParametersResult(successful=True)

    def validate_and_defer(self, changes: list[Parameter]) -> SetParametersResult:
        """Humble's one callback: validate as validate_parameters; a valid change is applied by
        apply_pending once rclpy has set it."""
        result = self.validate_parameters(changes)
        if result.successful:
            self._pending_changes.extend(changes)
        return result

    def apply_pending(self) -> None:
        if self._pending_changes:
            changes, self._pending_changes = self._pending_changes, []
            self.apply_parameters(changes)

    def apply_parameters(self, changes: list[Parameter]) -> None:
        values = self._values_with([])
        self.settings = params.DetectorSettings.from_values(values)
        self.guidance_settings = params.GuidanceSettings.from_values(values)
        self.pipeline.configure(self.settings, self.guidance_settings)
        self.agreement_max_stamp_diff = values['agreement_max_stamp_diff']
        self.marker_lifetime = values['marker_lifetime']
        self.publish_ridge = values['publish_ridge_points']
        self.mount_check.configure(self.settings.stereo_sensors, values['mount_check_period'], values['mount_check_pairs'])
        self.mount_warn = (values['mount_warn_height'], values['mount_warn_angle'])
        self.get_logger().info('parameters changed: ' + ', '.join(f'{p.name}={p.value}' for p in changes))
        for change in changes:
            if change.name == 'follow':  # set again to the same side: one more windrow that way
                accepted, text = self.pipeline.follower.select(change.value)
                (self.get_logger().info if accepted else self.get_logger().warning)(f'follow {text}')
                self.publish_state(self.pipeline.follower.windrow.state)

    def on_select(self, message: String) -> None:
        """A request on ~/select: the follow parameter set to it (validated there)."""
        results = self.set_parameters([Parameter('follow', Parameter.Type.STRING, message.data)])
        if not results[0].successful:
            self.pipeline.follower.stats.selection = f'{topics.SELECT} {message.data!r}: {results[0].reason}'
            self.get_logger().warning(self.pipeline.follower.stats.selection)

    # ----- clouds ------------------------------------------------------------------------

    def extrinsics(self, frame: str) -> RigidTransform:
        if frame == self.target_frame:  # already in the target frame: no extrinsics needed
            return RigidTransform.identity()
        if self.urdf is None:
            raise WaitingForRig(f'waiting for {topics.ROBOT_DESCRIPTION} (or set urdf_file)')
        cached = self._extrinsics.get(frame)
        if cached is None:
            try:
                if not frame:
                    raise UrdfError('cloud has an empty header.frame_id')
                cached = self.urdf.transform(self.target_frame, frame)
                self.get_logger().info(f'sensor frame {frame} resolved in {self.urdf.source}')
            except UrdfError as err:
                cached = err
            self._extrinsics[frame] = cached
        if isinstance(cached, UrdfError):
            raise cached
        return cached

    def use_rig(self, tree: UrdfTree, note: str = '') -> None:
        """New extrinsics from the next cloud on."""
        self.urdf, self._extrinsics, self.rig_note = tree, {}, note
        self.urdf_reloads += 1
        for warning in tree.warnings:
            self.get_logger().warning(warning)

    def on_robot_description(self, message: String) -> None:
        """The rig as robot_state_publisher publishes it; a newer one replaces the last."""
        try:
            tree = checked_rig(parse_urdf(message.data, topics.ROBOT_DESCRIPTION), self.target_frame)
        except UrdfError as err:
            self.rig_note = f'{err}; ' + ('still using the extrinsics before' if self.urdf else 'still waiting')
            self.get_logger().error(self.rig_note)
            return
        self.rig_timer.cancel()
        self.use_rig(tree)
        self.get_logger().info(f'rig from {topics.ROBOT_DESCRIPTION}: {len(tree.frames())} frames')

    def on_robot_description_timeout(self) -> None:
        self.rig_timer.cancel()
        if self.urdf is None:
            self.use_rig(load_urdf(config_file(DEFAULT_URDF)), f'no {topics.ROBOT_DESCRIPTION} came: '
                         + PACKAGED_RIG_WARNING)
            self.get_logger().warning(self.rig_note)

    def on_cloud(self, sensor: SensorState, raw: bytes, info: dict | None = None) -> None:
        """One serialized PointCloud2 of ``sensor`` (``info``: rclpy's message info)."""
        started = time.perf_counter()
        called_ns = time.time_ns()  # the clock of the message info's timestamps
        self.apply_pending()
        sensor.monitor.on_input(time.monotonic())
        if info:
            sensor.monitor.on_sequence(info.get('publication_sequence_number'))
            if info.get('source_timestamp') and info.get('received_timestamp'):
                sensor.monitor.on_transport((info['received_timestamp'] - info['source_timestamp']) * 1e-6)
                sensor.monitor.on_wait((called_ns - info['received_timestamp']) * 1e-6)
        settings = self.settings.for_sensor(sensor.name)  # one frozen snapshot for the whole cloud
        stages: dict[str, float] = {}
        try:
            cloud = parse_pointcloud2(raw)
            sensor.monitor.on_stamp(cloud.stamp)
            transform = self.extrinsics(cloud.frame_id)
            points = xyz_view(cloud.layout, cloud.data)
            alpha = alpha_view(cloud.layout, cloud.data) if settings.cloud_filter is not None else None
            stages['decode'] = (time.perf_counter() - started) * 1e3
            # Ridge points and markers cost a few ms a cloud: only made when someone listens.
            reference = self.reference
            want_ridge = self.publish_ridge and (sensor.ridge_pub.get_subscription_count() > 0 or (
                reference is not None and reference.ridge_points.get_subscription_count() > 0))
            processed = self.pipeline.process(sensor.name, points, transform, cloud.stamp, time.monotonic(),
                                              timings=stages, with_ridge=want_ridge, alpha=alpha)
            if settings.ground_model == 'lidar_rows':
                sensor.monitor.ground = 'lidar_rows (lent by a LiDAR)' if self.pipeline.lender.lent_last else \
                    f'lidar_rows (no LiDAR cloud within {LEND_MAX_AGE:g} s: grid_slope)'
            else:
                sensor.monitor.ground = settings.ground_model
        except WindrowError as err:
            reason = ('waiting_for_robot_description' if isinstance(err, WaitingForRig) else 'frame'
                      if isinstance(err, UrdfError) else 'format' if isinstance(err, CloudFormatError) else 'other')
            self._reject(sensor, reason, str(err))
            return
        except Exception as err:  # noqa: BLE001 - the node must outlive any one bad message
            self._reject(sensor, 'internal', f'{type(err).__name__}: {err}')
            self.get_logger().error(traceback.format_exc(), throttle_duration_sec=_LOG_THROTTLE_S)
            return
        core_done = time.perf_counter()
        header = messages.output_header(Time(sec=cloud.stamp_sec, nanosec=cloud.stamp_nanosec), self.target_frame)
        detection = processed.detection
        centerline = detection.centerline
        sensor.centerline_pub.publish(messages.serialized_centerline_path(centerline, header))
        # a Path has no covariance: how far each of its poses may be off, in the same order
        row_sigma = [] if centerline.sigma is None else centerline.sigma.tolist()
        sensor.row_sigma_pub.publish(Float64MultiArray(data=row_sigma))
        ridge = messages.xyz_cloud(detection.ridge_points, header) if want_ridge else None
        if ridge is not None:
            sensor.ridge_pub.publish(ridge)
        if self.markers_pub.get_subscription_count() > 0:
            self.markers_pub.publish(MarkerArray(markers=messages.centerline_markers(
                sensor.name, sensor.colour, centerline, header, self.marker_lifetime)))
        if reference is not None:
            self.publish_reference(reference, centerline, ridge, header)
        sensor.latest = centerline
        sensor.latest_stamp = cloud.stamp
        self.publish_agreement()
        self.publish_guidance(processed.follow, header)
        stages['publish'] = (time.perf_counter() - core_done) * 1e3
        # once a period a ground fit of this cloud for the mount check (a few ms): after the
        # outputs, so the line never waits for it
        try:
            self.mount_check.on_cloud(sensor.name, cloud.stamp, points, transform, centerline, settings)
        except Exception as err:  # noqa: BLE001 - a diagnostic's failure must not cost a cloud already answered
            self.get_logger().error(f'{sensor.name}: mount check skipped: {type(err).__name__}: {err}',
                                    throttle_duration_sec=_LOG_THROTTLE_S)
        finished = time.perf_counter()
        shadowed = 0 if centerline.shadowed is None else int(np.count_nonzero(centerline.shadowed))
        sensor.monitor.on_processed((finished - started) * 1e3, detection.points_in_grid, len(centerline), stages,
                                    shadowed, row_sigma, detection.filtered)

    def publish_reference(self, reference: ReferenceOutputs, centerline: Centerline, ridge: PointCloud2 | None,
                          header: Header) -> None:
        """The reference node's outputs of one cloud: its PoseArray always, ridge points when there
        are any, markers (its ns names, cyan) when someone listens."""
        reference.poses.publish(messages.centerline_pose_array(centerline, header))
        if ridge is not None and ridge.width > 0:
            reference.ridge_points.publish(ridge)
        if reference.markers.get_subscription_count() > 0:
            reference.markers.publish(MarkerArray(markers=messages.centerline_markers(
                self.sensor_names[0], 0, centerline, header, self.marker_lifetime, REFERENCE_MARKER_NAMESPACES)))

    def _reject(self, sensor: SensorState, reason: str, text: str) -> None:
        sensor.monitor.on_rejected(reason, text)
        self.get_logger().warning(f'{sensor.name}: message skipped: {text}', throttle_duration_sec=_LOG_THROTTLE_S)

    def on_odometry(self, message: Odometry) -> None:
        self.pipeline.follower.on_odometry(message.twist.twist.linear.x, message.twist.twist.angular.z, time.monotonic())

    def publish_state(self, state: str) -> None:
        if state != self.published_state:
            self.state_pub.publish(String(data=state))
            self.published_state = state

    def publish_guidance(self, result: FollowResult, header: Header) -> None:
        """Fused and tracked lines, the look-ahead target and errors (not while lost), the state."""
        self.last_result = result
        axis = self.settings.forward_axis
        self.fused_pub.publish(messages.serialized_centerline_path(result.fused.as_centerline(axis), header))
        tracked = self.pipeline.follower.tracked_centerline()
        if result.guidance is not None:
            g = result.guidance
            self.guidance_pub.publish(messages.guidance_pose(g, header, axis))
            self.lateral_error_pub.publish(Float64(data=g.lateral))
            self.heading_error_pub.publish(Float64(data=g.heading))
            self.curvature_pub.publish(Float64(data=g.curvature))
        self.tracked_pub.publish(messages.serialized_centerline_path(tracked, header))
        self.publish_state(result.state)

    def publish_agreement(self) -> None:
        """The paper's score between the first two sensors, when their latest lines are close in time."""
        if len(self.sensor_names) < 2:
            return
        first, second = (self.sensors[name] for name in self.sensor_names[:2])
        if first.latest is None or second.latest is None:
            return
        if abs(first.latest_stamp - second.latest_stamp) > self.agreement_max_stamp_diff:
            return
        score = paper_score(first.latest, second.latest)
        if score is not None:
            self.agreement_pub.publish(Float64(data=score))

    @staticmethod
    def _file_stamp(path: str) -> tuple[int, int] | None:
        try:
            status = os.stat(path)
        except OSError:
            return None
        return status.st_mtime_ns, status.st_size

    def check_urdf(self) -> None:
        """Reload urdf_file when it changed on disk; keep the last good extrinsics otherwise."""
        if not self.urdf_file:
            return
        stamp = self._file_stamp(self.urdf_file)
        if stamp is None:
            self.urdf_problem = (f'urdf_file {self.urdf_file} is missing; still using the extrinsics '
                                 f'loaded before (restore the file to change them)')
            return
        if stamp == self.urdf_stamp:
            if self.urdf_problem.startswith(f'urdf_file {self.urdf_file} is missing'):
                self.urdf_problem = ''
            return
        self.urdf_stamp = stamp
        try:
            tree = load_urdf(self.urdf_file)
            if not tree.has_frame(self.target_frame):
                raise UrdfError(f"target_frame '{self.target_frame}' is not in {self.urdf_file}")
        except UrdfError as err:
            self.urdf_problem = f'{err}; still using the extrinsics loaded before'
            self.get_logger().error(self.urdf_problem)
            return
        self.urdf, self._extrinsics = tree, {}
        self.urdf_problem = ''
        self.urdf_reloads += 1
        self.get_logger().info(f'urdf_file {self.urdf_file} changed: extrinsics reloaded')

    def guidance_status(self, now: float) -> DiagnosticStatus:
        state = self.pipeline.follower.check_inputs(now)
        self.publish_state(state)
        windrow, stats, result = self.pipeline.follower.windrow, self.pipeline.follower.stats, self.last_result
        level = 0 if state == DETECTED else 1
        values = {
            'state': state, 'reason': windrow.reason, 'state_changes': str(windrow.changes),
            'fused_sensors': ', '.join(result.fused_sensors) if result else '',
            **{f'stale_{name}': why for name, why in stats.stale.items()},
            'frames': str(stats.frames), 'rows_used': str(stats.rows_used), 'rows_rejected_outliers': str(stats.rows_rejected),
            'rows_in_shadow': str(stats.rows_in_shadow),
            'neighbour_rows': str(stats.neighbour_rows),
            'neighbour_lateral_m': 'none' if np.isnan(stats.neighbour_lateral) else f'{stats.neighbour_lateral:.3f}',
            'follow': self.guidance_settings.follow, 'last_selection': stats.selection or 'none',
            'motion': (f'odometry {self.odometry_topic}' if self.pipeline.follower.odometry_fresh(now)
                       else f'assumed {self.guidance_settings.vehicle_speed} m/s'),
        }
        if result is not None and result.guidance is not None and state not in NO_GUIDANCE:
            g = result.guidance
            values.update(lateral_error_m=f'{g.lateral:.4f}', heading_error_rad=f'{g.heading:.4f}',
                          curvature_per_m=f'{g.curvature:.5f}', lateral_sigma_m=f'{g.lateral_sigma:.4f}')
        return messages.diagnostic_status(f'{self.status_prefix}: guidance', 'guidance', level,
                                          f'{state}: {windrow.reason}', values)

    def mount_status(self) -> DiagnosticStatus:
        """Each stereo sensor's ground against the LiDAR's (MountCheck): WARN when a median offset
        passes mount_warn_height or mount_warn_angle, as a camera knocked out of place does."""
        check, (warn_height, warn_angle) = self.mount_check, self.mount_warn
        name = f'{self.status_prefix}: mount check'
        stereo = [s for s in self.sensor_names if s in self.settings.stereo_sensors]
        lidars = [s for s in self.sensor_names if s not in self.settings.stereo_sensors]
        if check.period <= 0 or not stereo or not lidars:
            why = 'off (mount_check_period 0)' if check.period <= 0 else 'no stereo sensor and LiDAR to compare'
            return messages.diagnostic_status(name, 'mount check', 0, why, {})
        values, problems, waiting = {'reference': check.reference[0] if check.reference else lidars[0]}, [], []
        for sensor in stereo:
            offset, pairs = check.estimate(sensor)
            values[f'{sensor}_pairs'] = str(pairs)
            values[f'{sensor}_pairs_without_ground'] = str(check.without_ground.get(sensor, 0))
            if offset is None:
                waiting.append(sensor)
                continue
            values.update({f'{sensor}_ground_height_m': f'{offset.height:.3f}',
                           f'{sensor}_ground_pitch_rad': f'{offset.pitch:.4f}',
                           f'{sensor}_ground_roll_rad': f'{offset.roll:.4f}'})
            off = [f'height {offset.height * 100:+.1f} cm'] if abs(offset.height) > warn_height else []
            off += [f'{label} {math.degrees(angle):+.2f} deg' for label, angle in (('pitch', offset.pitch),
                                                                                 ('roll', offset.roll))
                    if abs(angle) > warn_angle]
            if off:
                problems.append(f"{sensor} ground off the {values['reference']}'s: {', '.join(off)}")
        if problems:
            text = '; '.join(problems) + ' (has the camera moved? windrow_centerline_calibrate corrects its mount)'
            return messages.diagnostic_status(name, 'mount check', 1, text, values)
        text = (f"waiting for frame pairs of {', '.join(waiting)}" if waiting
                else f"stereo ground within {warn_height * 100:g} cm and {math.degrees(warn_angle):.2f} deg of the "
                     f"{values['reference']}'s")
        return messages.diagnostic_status(name, 'mount check', 0, text, values)

    def process_status(self, now: float) -> DiagnosticStatus:
        """The node process's CPU time: its share of one core since the last diagnostics, and the
        running totals, so a tool can take the share over any stretch (make hil)."""
        cpu = time.process_time()
        last_cpu, last_now = self._last_process_time
        share = 100.0 * (cpu - last_cpu) / (now - last_now) if now > last_now else float('nan')
        self._last_process_time = (cpu, now)
        return messages.diagnostic_status(
            f'{self.status_prefix}: process', 'process', 0, f'{share:.1f} % of one core',
            {'cpu_percent': f'{share:.1f}', 'cpu_s': f'{cpu:.4f}', 'clock_s': f'{now:.4f}'})

    def publish_diagnostics(self) -> None:
        self.apply_pending()
        self.check_urdf()
        now = time.monotonic()
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        source = self.urdf.source if self.urdf else topics.ROBOT_DESCRIPTION
        problem = self.urdf_problem or self.rig_note
        array.status.append(messages.diagnostic_status(
            f'{self.status_prefix}: extrinsics', source, 1 if problem else 0,
            problem or f'{len(self._extrinsics)} sensor frames resolved',
            {'source': source, 'target_frame': self.target_frame, 'reloads': str(self.urdf_reloads),
             **{f'frame_{frame}': ('ok' if isinstance(t, RigidTransform) else str(t))
                for frame, t in self._extrinsics.items()}}))
        array.status.append(self.guidance_status(now))
        array.status.append(self.process_status(now))
        array.status.append(self.mount_status())
        for sensor in self.sensors.values():
            level, text, values = sensor.monitor.status(now)
            array.status.append(messages.diagnostic_status(
                f'{self.status_prefix}: {sensor.name}', sensor.name, level, text, values))
        self.diagnostics_pub.publish(array)
