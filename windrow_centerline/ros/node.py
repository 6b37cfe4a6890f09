"""The windrow_centerline node: wiring. A subscription per sensor; each cloud is decoded, run
through the one per-cloud pipeline and its result published.

Its parts: parameters (node_parameters.py: declared from the table, validated as a whole, applied
as one frozen NodeSettings), the rig (rig.py: one way to a sensor's extrinsics), the outputs
(outputs.py: every publisher, one call per cloud) and the diagnostics (diagnostics.py). The
steering command goes out only as the contract (guidance/contract.py) lets it: engaged through
``~/engage``, and never from stale, uncertain or switching guidance. Every time the node checks
(staleness, odometry, the clock jumping back) is its ROS clock's, so sim time works.
"""

from __future__ import annotations

import time
import traceback
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String
from std_srvs.srv import SetBool

from windrow_centerline import params, topics
from windrow_centerline.detection.mount_correction import MountCheck
from windrow_centerline.errors import CloudFormatError, UrdfError, WindrowError
from windrow_centerline.guidance.contract import RigStatus, SteeringContract
from windrow_centerline.guidance.follower import FollowResult
from windrow_centerline.guidance.pipeline import CloudPipeline
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.io.cdr import parse_pointcloud2
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.ros import diagnostics, inputs
from windrow_centerline.ros.monitor import SensorMonitor
from windrow_centerline.ros.node_parameters import NodeParameters, NodeSettings
from windrow_centerline.ros.outputs import Outputs
from windrow_centerline.ros.rig import Rig, WaitingForRig

_LOG_THROTTLE_S = 2.0


class WindrowCenterlineNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(topics.NODE_NAME, **node_kwargs)
        self.parameters = NodeParameters(self)
        values, settings = self.parameters.values, self.parameters.settings
        self.sensor_names = self.parameters.sensor_names
        self.status_prefix = self.get_fully_qualified_name().lstrip('/')  # one node per sensor names its namespace
        self.target_frame: str = values['target_frame']
        self.rig = Rig(self, self.target_frame, values['urdf_file'], values['robot_description'],
                       values['robot_description_timeout'])
        self.pipeline = CloudPipeline(self.sensor_names, settings.detector, settings.guidance)
        self.contract = SteeringContract(settings.guidance)
        self.rig.locked = lambda: self.contract.engaged
        self.mount_check = MountCheck(settings.detector.stereo_sensors, settings.mount_check_period,
                                      settings.mount_check_pairs)
        reference = self.parameters.input_topic != ''
        self.outputs = Outputs(self, self.sensor_names, settings, self.target_frame,
                               {name: values[name] for name in (
                                   'input_topic', 'output_centerline_topic', 'output_ridge_points_topic',
                                   'output_markers_topic', 'grid_resolution')} if reference else None)
        self.monitors = {sensor: SensorMonitor() for sensor in self.sensor_names}
        self.last_result: FollowResult | None = None
        self.process_clock = diagnostics.ProcessClock()
        topics_of = {sensor: self.parameters.input_topic or values[params.sensor_topic_param(sensor)]
                     for sensor in self.sensor_names}
        inputs.subscribe_clouds(self, topics_of, inputs.cloud_qos(values), settings.detector, self.monitors,
                                self.on_cloud)
        unused = [spec.name for spec in params.PARAMETERS if spec.group == params.REFERENCE_GROUP
                  and spec.name != 'input_topic' and values[spec.name] != spec.default]
        if not reference and unused:
            self.get_logger().info(f"{', '.join(unused)}: used only in the reference node's mode (input_topic set)")
        self.outputs.publish_state(self.pipeline.follower.windrow.state)
        self.outputs.publish_steering_state(self.contract.status, self.contract.reason)
        self.create_service(SetBool, topics.ENGAGE, self.on_engage)
        self.odometry_topic: str = values['odometry_topic']
        if self.odometry_topic:
            self.create_subscription(Odometry, self.odometry_topic, self.on_odometry, 10)
            self.get_logger().info(f'odometry from {self.odometry_topic}')
        # a switch of windrow asked for on a topic is the follow parameter set: one way through
        self.create_subscription(String, topics.SELECT, self.on_select, 10)
        self.create_timer(values['diagnostics_period'], self.publish_diagnostics)
        inputs.warm_up(settings.detector, self.get_clock().now().to_msg(), self.target_frame)
        self.parameters.listen(self.apply_settings, self.refusal)
        d = settings.detector
        rig = self.rig.tree.source if self.rig.tree else f'the {topics.ROBOT_DESCRIPTION} topic, when it comes'
        self.get_logger().info(f'extrinsics from {rig}, target_frame {self.target_frame}, grid x [{d.x_min}, '
                               f'{d.x_max}] y [{d.y_min}, {d.y_max}], forward axis {d.forward_axis}')

    @property
    def settings(self) -> NodeSettings:
        return self.parameters.settings

    def now(self) -> float:
        """The node's clock [s] (sim time under use_sim_time): the one every time check reads."""
        return self.get_clock().now().nanoseconds * 1e-9

    def watch_clock(self) -> None:
        """A clock stepped back (a bag looping, a sim reset): the tracker reset and disengaged."""
        jumped = self.contract.on_clock(self.now())
        if jumped is not None:
            self.pipeline.restart(jumped)
            for monitor in self.monitors.values():
                monitor.arrivals.clear()  # rates from before the jump would span it
            self.get_logger().warning(jumped)
            self._publish_status()

    def _publish_status(self) -> None:
        self.outputs.publish_state(self.pipeline.follower.windrow.state)
        self.outputs.publish_steering_state(self.contract.status, self.contract.reason)

    def on_engage(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        """~/engage: true engages the steering command (refused on the packaged rig), false disengages."""
        was = self.contract.engaged
        response.success, response.message = self.contract.engage(
            request.data, RigStatus(self.rig.tree is not None, self.rig.fallback))
        if self.contract.engaged and not was:
            self.pipeline.steering.reset()  # its limits start from straight ahead, its trail anew
        said = f'{topics.ENGAGE} {request.data}: {response.message}'
        if response.success:  # rclpy refuses two severities from one call site
            self.get_logger().info(said)
        else:
            self.get_logger().warning(said)
        self.outputs.publish_steering_state(self.contract.status, self.contract.reason)
        return response

    # ----- parameters --------------------------------------------------------------------

    def refusal(self, changes: list[Parameter]) -> str | None:
        """A switch with no windrow on that side is refused, so follow keeps its value."""
        for change in changes:
            refused = self.pipeline.follower.refusal(change.value) if change.name == 'follow' else None
            if refused is not None:
                return f'follow {refused}'
        return None

    def apply_settings(self, settings: NodeSettings, changes: list[Parameter]) -> None:
        """A validated set of parameters, from the next cloud on."""
        self.pipeline.configure(settings.detector, settings.guidance)
        self.contract.configure(settings.guidance)
        self.outputs.settings = settings
        self.mount_check.configure(settings.detector.stereo_sensors, settings.mount_check_period,
                                   settings.mount_check_pairs)
        for change in changes:
            if change.name == 'follow':  # set again to the same side: one more windrow that way
                accepted, text = self.pipeline.follower.select(change.value)
                (self.get_logger().info if accepted else self.get_logger().warning)(f'follow {text}')
                self.outputs.publish_state(self.pipeline.follower.windrow.state)

    def on_select(self, message: String) -> None:
        """A request on ~/select: the follow parameter set to it (validated there)."""
        results = self.set_parameters([Parameter('follow', Parameter.Type.STRING, message.data)])
        if not results[0].successful:
            self.pipeline.follower.stats.selection = f'{topics.SELECT} {message.data!r}: {results[0].reason}'
            self.get_logger().warning(self.pipeline.follower.stats.selection)

    def on_odometry(self, message: Odometry) -> None:
        self.pipeline.follower.track.on_odometry(message.twist.twist.linear.x, message.twist.twist.angular.z, self.now())

    # ----- clouds ------------------------------------------------------------------------

    def on_cloud(self, sensor: str, raw: bytes, info: dict | None = None) -> None:
        """One serialized PointCloud2 of ``sensor`` (``info``: rclpy's message info): decode ->
        detect -> publish its line (the answer) -> the follower's update and guidance -> the mount check."""
        started = time.perf_counter()
        called_ns = time.time_ns()  # the clock of the message info's timestamps
        self.parameters.apply_pending()
        self.watch_clock()
        monitor = self.monitors[sensor]
        monitor.on_arrival(self.now(), info, called_ns)
        settings = self.pipeline.detector_settings.for_sensor(sensor)  # one frozen snapshot for the whole cloud
        stages: dict[str, float] = {}
        try:
            cloud = parse_pointcloud2(raw)
            monitor.on_stamp(cloud.stamp)
            transform = self.rig.transform(cloud.frame_id)
            points = xyz_view(cloud.layout, cloud.data)
            alpha = alpha_view(cloud.layout, cloud.data) if settings.cloud_filter is not None else None
            stages['decode'] = (time.perf_counter() - started) * 1e3
            with_ridge = self.outputs.wants_ridge(sensor)
            received = self.now()
            detection = self.pipeline.detect(sensor, points, transform, cloud.stamp, received, timings=stages,
                                             with_ridge=with_ridge, alpha=alpha)
            monitor.ground = self.pipeline.lender.ground_note(settings)
            lap = time.perf_counter()
            stamp = Time(sec=cloud.stamp_sec, nanosec=cloud.stamp_nanosec)
            row_sigma = self.outputs.publish_line(sensor, stamp, cloud.stamp, detection, with_ridge)
            stages['publish_line'] = (time.perf_counter() - lap) * 1e3
            follow = self.pipeline.follow(sensor, detection, cloud.stamp, received, timings=stages)
        except WindrowError as err:
            reason = ('waiting_for_robot_description' if isinstance(err, WaitingForRig) else 'frame'
                      if isinstance(err, UrdfError) else 'format' if isinstance(err, CloudFormatError) else 'other')
            self._reject(sensor, reason, str(err))
            return
        except Exception as err:  # noqa: BLE001 - the node must outlive any one bad message
            self._reject(sensor, 'internal', f'{type(err).__name__}: {err}')
            self.get_logger().error(traceback.format_exc(), throttle_duration_sec=_LOG_THROTTLE_S)
            return
        lap = time.perf_counter()
        self.last_result = follow
        self._steer(follow, stamp, received)
        self.outputs.publish_guidance(follow, self.pipeline.follower.tracked_centerline, stamp)
        stages['publish_guidance'] = (time.perf_counter() - lap) * 1e3
        centerline = detection.centerline
        # once a period a ground fit of this cloud for the mount check (a few ms): after the
        # outputs, so neither the line nor the guidance waits for it
        try:
            self.mount_check.on_cloud(sensor, cloud.stamp, points, transform, centerline, settings)
        except Exception as err:  # noqa: BLE001 - a diagnostic's failure must not cost a cloud already answered
            self.get_logger().error(f'{sensor}: mount check skipped: {type(err).__name__}: {err}',
                                    throttle_duration_sec=_LOG_THROTTLE_S)
        shadowed = 0 if centerline.shadowed is None else int(np.count_nonzero(centerline.shadowed))
        monitor.on_processed((time.perf_counter() - started) * 1e3, detection.points_in_grid, len(centerline),
                             stages, shadowed, row_sigma, detection.filtered)

    def _steer(self, follow: FollowResult, stamp: Time, received: float) -> None:
        """The cloud's steering command, sent if the contract lets it through; the steering's status."""
        follower = self.pipeline.follower
        command = self.contract.decide(follow.steering, follow.state, follower.track.stamp or 0.0,
                                       bool(self.odometry_topic), follower.track.odometry_fresh(received))
        if command is not None:
            self.outputs.publish_command(command, stamp)
            self.pipeline.steering.commanded(command)
        self.outputs.publish_steering_state(self.contract.status, self.contract.reason)

    def _reject(self, sensor: str, reason: str, text: str) -> None:
        self.monitors[sensor].on_rejected(reason, text)
        self.get_logger().warning(f'{sensor}: message skipped: {text}', throttle_duration_sec=_LOG_THROTTLE_S)

    # ----- diagnostics -------------------------------------------------------------------

    def publish_diagnostics(self) -> None:
        self.parameters.apply_pending()
        self.rig.check_file()
        self.watch_clock()
        now = self.now()
        state = self.pipeline.follower.check_inputs(now)
        follower = self.pipeline.follower
        if not follower.fresh_sensors(now):
            stale = '; '.join(f'{k}: {v}' for k, v in follower.stats.stale.items()) or 'no cloud yet'
            self.contract.hold(f'every sensor stale ({stale})', lost=state == State.LOST)
        self._publish_status()
        prefix, wall = self.status_prefix, time.monotonic()  # the CPU share: of wall time, as the CPU runs
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [
            diagnostics.extrinsics_status(prefix, self.rig),
            diagnostics.guidance_status(prefix, state, self.pipeline.follower, self.last_result, self.settings,
                                        self.odometry_topic, now),
            diagnostics.steering_status(prefix, self.contract, self.pipeline.steering, self.rig, self.settings),
            self.process_clock.status(prefix, wall, sum(m.processing_total_ms for m in self.monitors.values()) * 1e-3),
            diagnostics.mount_status(prefix, self.mount_check, self.sensor_names, self.settings),
            *(diagnostics.sensor_status(prefix, sensor, monitor, now) for sensor, monitor in self.monitors.items()),
        ]
        self.outputs.diagnostics.publish(array)
