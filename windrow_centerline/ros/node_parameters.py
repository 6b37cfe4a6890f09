"""The node's parameters: declared from the table, a candidate set validated as a whole without
side effects, and an accepted set applied as one frozen NodeSettings (the ros2/demos way).

Humble's rclpy has one callback, before a set takes effect: there the accepted changes wait
until the node calls ``apply_pending`` (on its next cloud or diagnostics tick).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable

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

from windrow_centerline import params, topics
from windrow_centerline.errors import SettingsError, StartupError
from windrow_centerline.ros import compat
from windrow_centerline.settings import DetectorSettings, GuidanceSettings

_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE,
    'integer': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL,
    'string': ParameterType.PARAMETER_STRING,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}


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
    if spec.minimum is not None and spec.maximum is not None and spec.type == 'double':
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum), to_value=float(spec.maximum))]
    if spec.minimum is not None and spec.maximum is not None and spec.type == 'integer':
        desc.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    return desc


@dataclass(frozen=True, kw_only=True)
class NodeSettings:
    """Everything the running node reads of its parameters, built and validated as a whole; a
    parameter change replaces it."""

    detector: DetectorSettings
    guidance: GuidanceSettings
    agreement_max_stamp_diff: float
    marker_lifetime: float
    publish_ridge: bool
    mount_check_period: float
    mount_check_pairs: int
    mount_warn_height: float
    mount_warn_angle: float

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> NodeSettings:
        """SettingsError names the first value or combination that is wrong."""
        return cls(detector=DetectorSettings.from_values(values), guidance=GuidanceSettings.from_values(values),
                   agreement_max_stamp_diff=values['agreement_max_stamp_diff'],
                   marker_lifetime=values['marker_lifetime'], publish_ridge=values['publish_ridge_points'],
                   mount_check_period=values['mount_check_period'], mount_check_pairs=values['mount_check_pairs'],
                   mount_warn_height=values['mount_warn_height'],
                   mount_warn_angle=values['mount_warn_angle'])


def sensor_names(listed: list[str], input_topic: str, namespace: str) -> list[str]:
    """The sensors the node listens to: ``sensors``, or with ``input_topic`` set (the reference
    node's way, one sensor per node in its namespace) the one sensor that namespace names."""
    names = listed if not input_topic or len(listed) == 1 else [topics.sensor_for_namespace(namespace, input_topic)]
    if not names or len(set(names)) != len(names):
        raise StartupError(f'sensors must be a non-empty list of distinct names, got {names}')
    return names


# What the node does with an accepted set, and what it refuses beyond the settings' own checks.
Apply = Callable[[NodeSettings, list[Parameter]], None]
Refuse = Callable[[list[Parameter]], 'str | None']


class NodeParameters:
    """Declares the node's parameters (StartupError for an invalid start), then validates each
    change and hands an accepted one to ``listen``'s ``apply``."""

    def __init__(self, node: Node) -> None:
        self.node = node
        for spec in params.PARAMETERS:
            self._declare(spec.name, spec.default, descriptor(spec))
        self.input_topic: str = self.value('input_topic')
        self.sensor_names = sensor_names(list(self.value('sensors')), self.input_topic, node.get_namespace())
        for sensor in self.sensor_names if not self.input_topic else ():
            name = params.sensor_topic_param(sensor)
            self._declare(name, topics.sensor_topic_default(sensor), ParameterDescriptor(
                name=name, type=ParameterType.PARAMETER_STRING, read_only=True,
                description=f'PointCloud2 input topic of sensor {sensor}.'))
        stereo_at_start = self.value('stereo_sensors')
        for sensor in self.sensor_names:
            for spec in params.SENSOR_PARAMETERS:
                named = replace(spec, name=f'{sensor}.{spec.name}')
                self._declare(named.name, params.sensor_default(spec, sensor in stereo_at_start), descriptor(named))
        self.values = self.current()  # as the node started
        try:
            for name, value in self.values.items():
                params.check_parameter(name, value)
            self.settings = NodeSettings.from_values(self.values)
        except SettingsError as err:
            raise StartupError(f'invalid parameter: {err}') from err
        self._apply: Apply | None = None
        self._refuse: Refuse | None = None
        self._pending: list[Parameter] = []  # validated and set, not yet applied (Humble)

    def value(self, name: str) -> Any:
        return self.node.get_parameter(name).value

    def current(self) -> dict[str, Any]:
        declared: dict[str, Any] = self.node.get_parameters_by_prefix('')  # Parameters (rclpy types them as values)
        return {name: p.value for name, p in declared.items()}

    def _declare(self, name: str, default: Any, desc: ParameterDescriptor) -> None:
        try:
            self.node.declare_parameter(name, default, desc)
        except ParameterException as err:  # a params-file value outside the descriptor's range
            raise StartupError(f'invalid parameter {name}: {err}') from err

    def listen(self, apply: Apply, refuse: Refuse) -> None:
        """From now on, each accepted change is applied: ``apply(settings, changes)``."""
        self._apply, self._refuse = apply, refuse
        if compat.has_post_set_parameters_callback():
            self.node.add_on_set_parameters_callback(self.validate)
            self.node.add_post_set_parameters_callback(self._on_set)
        else:  # Humble: applied from the next cloud or diagnostics tick, once rclpy has set them
            self.node.add_on_set_parameters_callback(self._validate_and_defer)
            self.node.get_logger().info('rclpy has no post-set parameter callbacks: changes apply from the next cloud')

    def validate(self, changes: list[Parameter]) -> SetParametersResult:
        """The whole candidate set must be valid; nothing is changed here."""
        try:
            for change in changes:
                params.check_parameter(change.name, change.value)
            NodeSettings.from_values({**self.current(), **{p.name: p.value for p in changes}})
        except SettingsError as err:
            return SetParametersResult(successful=False, reason=str(err))
        refused = self._refuse(changes) if self._refuse is not None else None
        return SetParametersResult(successful=refused is None, reason=refused or '')

    def _validate_and_defer(self, changes: list[Parameter]) -> SetParametersResult:
        result = self.validate(changes)
        if result.successful:
            self._pending.extend(changes)
        return result

    def apply_pending(self) -> None:
        """Humble: apply what was accepted since the last call (nothing elsewhere)."""
        if self._pending:
            changes, self._pending = self._pending, []
            self._on_set(changes)

    def _on_set(self, changes: list[Parameter]) -> None:
        self.values = self.current()
        self.settings = NodeSettings.from_values(self.values)
        self.node.get_logger().info('parameters changed: ' + ', '.join(f'{p.name}={p.value}' for p in changes))
        if self._apply is not None:
            self._apply(self.settings, changes)
