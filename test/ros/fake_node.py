"""A stand-in for rclpy's Node in the unit tests of the ros/ modules: its publishers, subscriptions,
timers, parameters and logger record what was done with them. No rclpy.init, no DDS: each test
builds one in microseconds and reads what a module did.

Parameters behave as rclpy's do where the modules rely on it: a declared parameter takes its
override (a params file's value) or its default, typed by the descriptor; set_parameters runs the
on-set callbacks (all must accept) and then the post-set ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter


@dataclass
class FakeLogger:
    lines: list[tuple[str, str]] = field(default_factory=list)

    def debug(self, text: str) -> None:
        self.lines.append(('debug', text))

    def info(self, text: str) -> None:
        self.lines.append(('info', text))

    def warning(self, text: str) -> None:
        self.lines.append(('warning', text))

    def error(self, text: str) -> None:
        self.lines.append(('error', text))

    def said(self, level: str) -> list[str]:
        return [text for logged, text in self.lines if logged == level]


@dataclass
class FakePublisher:
    kind: type
    topic_name: str
    qos: Any
    subscribers: int = 0  # what get_subscription_count answers: set it to make a topic listened to
    sent: list[Any] = field(default_factory=list)

    def publish(self, message: Any) -> None:
        self.sent.append(message)

    def get_subscription_count(self) -> int:
        return self.subscribers


@dataclass
class FakeTimer:
    period: float
    callback: Callable[[], None]
    cancelled: bool = False

    def cancel(self) -> None:
        self.cancelled = True

    def fire(self) -> None:
        if not self.cancelled:
            self.callback()


class FakeNode:
    """What the ros/ modules call of a Node, and nothing more."""

    def __init__(self, overrides: dict[str, Any] | None = None, namespace: str = '/') -> None:
        self.overrides = dict(overrides or {})
        self.namespace = namespace
        self.parameters: dict[str, Parameter] = {}
        self.descriptors: dict[str, ParameterDescriptor] = {}
        self.publishers: dict[str, FakePublisher] = {}
        self.subscriptions: dict[str, tuple[type, Callable[[Any], None], Any]] = {}
        self.timers: list[FakeTimer] = []
        self.on_set: list[Callable[[list[Parameter]], SetParametersResult]] = []
        self.post_set: list[Callable[[list[Parameter]], None]] = []
        self.logger = FakeLogger()

    def get_logger(self) -> FakeLogger:
        return self.logger

    def get_namespace(self) -> str:
        return self.namespace

    def create_publisher(self, kind: type, topic: str, qos: Any, **_: Any) -> FakePublisher:
        self.publishers[topic] = FakePublisher(kind, topic, qos)
        return self.publishers[topic]

    def create_subscription(self, kind: type, topic: str, callback: Callable[[Any], None], qos: Any,
                            **_: Any) -> tuple[type, Callable[[Any], None], Any]:
        self.subscriptions[topic] = (kind, callback, qos)
        return self.subscriptions[topic]

    def create_timer(self, period: float, callback: Callable[[], None]) -> FakeTimer:
        self.timers.append(FakeTimer(period, callback))
        return self.timers[-1]

    def declare_parameter(self, name: str, value: Any = None, descriptor: ParameterDescriptor | None = None
                          ) -> Parameter:
        kind = Parameter.Type(descriptor.type) if descriptor is not None and descriptor.type else None
        self.parameters[name] = Parameter(name, kind, self.overrides.get(name, value))
        if descriptor is not None:
            self.descriptors[name] = descriptor
        return self.parameters[name]

    def get_parameter(self, name: str) -> Parameter:
        return self.parameters[name]

    def get_parameters_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        return {name: p for name, p in self.parameters.items() if name.startswith(prefix)}

    def add_on_set_parameters_callback(self, callback: Callable[[list[Parameter]], SetParametersResult]) -> None:
        self.on_set.append(callback)

    def add_post_set_parameters_callback(self, callback: Callable[[list[Parameter]], None]) -> None:
        self.post_set.append(callback)

    def set_parameters_atomically(self, changes: list[Parameter]) -> SetParametersResult:
        """As `ros2 param set` reaches a node: every on-set callback must accept, then all are set."""
        for callback in self.on_set:
            result = callback(changes)
            if not result.successful:
                return result
        for change in changes:
            self.parameters[change.name] = Parameter(change.name, self.parameters[change.name].type_, change.value)
        for callback in self.post_set:
            callback(changes)
        return SetParametersResult(successful=True)
