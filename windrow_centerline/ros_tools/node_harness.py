"""Drive a running windrow_centerline node from another process: start it, feed it, listen.

Used by the demo, the benchmark's end-to-end figures and the node tests, so all of
them exercise the node exactly as a user runs it: its own process, loopback DDS.
"""

from __future__ import annotations

from collections import defaultdict
import functools
import os
from pathlib import Path as FilePath
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Mapping, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64, Float64MultiArray, Header, String
from visualization_msgs.msg import MarkerArray

from windrow_centerline import topics
from windrow_centerline.io.cloud import XYZ_FIELDS, XYZ_POINT_STEP, CloudLayout
from windrow_centerline.ros.rclpy_messages import cloud_message


class NodeProcess:
    """The node in its own process (``python -m windrow_centerline.cli.run_node``), output to a log."""

    LOG_NAME = 'node.log'  # in ``log_dir``

    def __init__(self, ros_args: Sequence[str] = (), env: Mapping[str, str] | None = None,
                 log_dir: str | os.PathLike[str] | None = None) -> None:
        self.command = [sys.executable, '-m', 'windrow_centerline.cli.run_node', '--ros-args', *ros_args]
        self.env = dict(env if env is not None else os.environ)
        folder = FilePath(log_dir) if log_dir is not None else FilePath(tempfile.mkdtemp(prefix='windrow_node_'))
        self.log_path = folder / self.LOG_NAME
        self.process: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> NodeProcess:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.log_file = open(self.log_path, 'wb')
        self.process = subprocess.Popen(self.command, env=self.env, stdout=self.log_file,
                                        stderr=subprocess.STDOUT)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.process is None:
            return None
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.log_file.close()
        return self.process.returncode

    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    @property
    def pid(self) -> int:
        """The node process's id (0 before it is started)."""
        return self.process.pid if self.process is not None else 0

    def log(self) -> str:
        if not self.log_file.closed:
            self.log_file.flush()
        return self.log_path.read_text(errors='replace')


# The priming cloud is empty, stamped 0 and in the target frame (needs no extrinsics).
PRIME_STAMP = 0.0


def stamp(seconds: float) -> Time:
    whole = int(seconds)
    return Time(sec=whole, nanosec=int(round((seconds - whole) * 1e9)))


def stamp_seconds(value: Time) -> float:
    return value.sec + value.nanosec * 1e-9


class Probe(Node):
    """Publishes sensor clouds to the node and records everything it publishes."""

    def __init__(self, sensor_topics: Mapping[str, str], node_name: str = topics.NODE_NAME,
                 probe_name: str = 'windrow_probe', target_frame: str = 'base_link') -> None:
        super().__init__(probe_name)
        self.target_frame = target_frame
        self.node_name = node_name
        self.cloud_pubs = {
            sensor: self.create_publisher(PointCloud2, topic, qos_profile_sensor_data)
            for sensor, topic in sensor_topics.items()
        }
        self.paths: dict[str, list[tuple[float, Path]]] = defaultdict(list)
        self.ridge_clouds: dict[str, list[PointCloud2]] = defaultdict(list)
        self.row_sigmas: dict[str, list[list[float]]] = defaultdict(list)
        self.markers: list[MarkerArray] = []
        self.agreement: list[float] = []
        self.diagnostics: list[DiagnosticArray] = []
        def of_node(topic: str) -> str:
            return topics.of_node(topic, node_name)

        for sensor in sensor_topics:
            self.create_subscription(Path, of_node(topics.centerline(sensor)), functools.partial(self._on_path, sensor), 10)
            self.create_subscription(PointCloud2, of_node(topics.ridge_points(sensor)),
                                     functools.partial(self._on_ridge, sensor), 10)
            self.create_subscription(Float64MultiArray, of_node(topics.row_sigma(sensor)),
                                     functools.partial(self._on_row_sigma, sensor), 10)
        self.create_subscription(MarkerArray, of_node(topics.MARKERS), self.markers.append, 10)
        self.create_subscription(Float64, of_node(topics.AGREEMENT), self._on_agreement, 10)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics.append, 10)
        self.parameter_client = self.create_client(SetParameters, f'/{node_name}/set_parameters')
        self.select_pub = self.create_publisher(String, of_node(topics.SELECT), 10)

    def _on_path(self, sensor: str, message: Path) -> None:
        self.paths[sensor].append((time.perf_counter(), message))

    def _on_ridge(self, sensor: str, message: PointCloud2) -> None:
        self.ridge_clouds[sensor].append(message)

    def _on_row_sigma(self, sensor: str, message: Float64MultiArray) -> None:
        self.row_sigmas[sensor].append(list(message.data))

    def _on_agreement(self, message: Float64) -> None:
        self.agreement.append(message.data)

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if done():
                return True
            rclpy.spin_once(self, timeout_sec=0.02)
        return done()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def wait_for_windrow_node(self, timeout: float = 30.0, process: NodeProcess | None = None) -> bool:
        """Until the node subscribes to every sensor topic and publishes every centerline."""
        def connected() -> bool:
            if process is not None and not process.running():
                return True
            subscribed = all(pub.get_subscription_count() > 0 for pub in self.cloud_pubs.values())
            publishing = all(self.count_publishers(topics.of_node(topics.centerline(s), self.node_name)) > 0
                             for s in self.cloud_pubs)
            return subscribed and publishing
        deadline = time.monotonic() + timeout
        if not self.spin_until(connected, timeout) or (process is not None and not process.running()):
            return False
        # Matched is not yet connected both ways: send an empty cloud until the node answers it,
        # so that no best-effort cloud of the caller is lost to discovery.
        empty = CloudLayout.packed(XYZ_FIELDS, XYZ_POINT_STEP, 1, 0)
        for sensor in self.cloud_pubs:
            answered = False
            while not answered and time.monotonic() < deadline:
                self.publish_cloud(sensor, empty, b'', self.target_frame, PRIME_STAMP)
                answered = self.spin_until(functools.partial(self.answered, sensor, PRIME_STAMP), 0.2)
            if not answered:
                return False
        for sensor in self.cloud_pubs:
            self.paths[sensor].clear()
        self.markers.clear()
        return True

    def publish_cloud(self, sensor: str, layout: CloudLayout, data: bytes, frame_id: str,
                      seconds: float) -> None:
        self.publish_message(sensor, cloud_message(layout, data, Header(stamp=stamp(seconds), frame_id=frame_id)))

    def publish_message(self, sensor: str, message: PointCloud2) -> None:
        self.cloud_pubs[sensor].publish(message)

    def publish_select(self, side: str) -> None:
        """Ask the node for a switch of windrow (its ~/select)."""
        self.select_pub.publish(String(data=side))

    def answered(self, sensor: str, seconds: float) -> bool:
        return bool(self.answers(sensor, seconds))

    def answers(self, sensor: str, seconds: float) -> list[Path]:
        """Centerlines received for the cloud stamped ``seconds``."""
        return [m for _, m in self.paths[sensor] if abs(stamp_seconds(m.header.stamp) - seconds) < 1e-6]

    def set_node_parameters(self, values: Mapping[str, Any], timeout: float = 10.0) -> list[SetParametersResult]:
        if not self.parameter_client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError('set_parameters service of the node did not appear')
        request = SetParameters.Request()
        request.parameters = [Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]
        future = self.parameter_client.call_async(request)
        self.spin_until(future.done, timeout)
        if not future.done():
            raise TimeoutError('set_parameters did not answer')
        return list(future.result().results)

    def latest_diagnostics(self, sensor: str) -> tuple[int, str, dict[str, str]] | None:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == f'{self.node_name}: {sensor}':
                    return status.level[0], status.message, {kv.key: kv.value for kv in status.values}
        return None

    def diagnostics_when(self, sensor: str, ready: Callable[[dict[str, str]], bool], timeout: float = 5.0
                         ) -> tuple[int, str, dict[str, str]] | None:
        """The sensor's latest status once ``ready(values)`` holds for it, else as it stands after
        ``timeout``: a status sent before the node took the last cloud can still arrive after that
        cloud's answer, so a test waits for the state it expects and asserts on what came."""
        def holds() -> bool:
            latest = self.latest_diagnostics(sensor)
            return latest is not None and ready(latest[2])

        self.spin_until(holds, timeout)
        return self.latest_diagnostics(sensor)


__all__ = ['NodeProcess', 'Probe', 'stamp', 'stamp_seconds']
