"""windrow_centerline_replay: publish a bag's clouds with their recorded timing, and time the node.

The serialized messages are forwarded as they are in the bag (no decoding). With --hil the
tool also listens to the node's centerlines and reports, per sensor, frames in / out /
dropped, output rate, end-to-end latency (publish to centerline received) and the node's
processing time, as a table and as JSON / CSV.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
from pathlib import Path
import queue
import sys
import threading
import time
from typing import TYPE_CHECKING, Any, Iterable, Iterator, Mapping, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
    qos_profile_sensor_data,
)
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from windrow_centerline import topics
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.hil import ProcessSample, SensorTimes, cpu_split, summarize
from windrow_centerline.io.bagread import (
    CLOUD_TYPE,
    BagReadError,
    connections_of,
    header_stamp,
    open_reader,
    raw_messages,
    with_header_stamp,
)
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.ros.rclpy_messages import rclpy_class
from windrow_centerline.ros_tools.node_harness import NodeProcess

if TYPE_CHECKING:  # only the bag reader's types: rosbags itself is the reader's
    from rosbags.interfaces import Connection


@dataclass(frozen=True)
class ReplayOptions:
    rate: float = 1.0  # 0: as fast as the node answers
    loop: int = 1  # passes over the bag (0: until interrupted)
    topics: tuple[str, ...] | None = None  # cloud topics; None: every PointCloud2 topic
    start: float = 0.0  # [s] from the bag's start
    duration: float | None = None
    clock: bool = False
    keep_stamps: bool = False  # on later passes, do not shift stamps forward
    answer_timeout: float = 1.0  # rate 0: give up waiting for an answer after this
    progress: bool = True
    warmup: float = 0.0  # [s] of the bag played first, stamps shifted back, not timed


# A message as rclpy hands it to a subscription callback (classes generated per package).
RosMessage = Any

# Warm-up clouds carry stamps this far in the past, so that no answer is taken for a timed one.
WARMUP_STAMP_SHIFT = -3600.0
# After the last cloud [s]: a best-effort sample has no acknowledgement, and a publisher destroyed
# right after writing one can take it along before the node has read it (the last cloud lost
# now and then); with a recorder, the answers are waited for instead, up to ANSWER_WAIT.
LINGER = 0.5
ANSWER_WAIT = 5.0


def message_class(msgtype: str) -> type | None:
    """The rclpy class of 'pkg/msg/Name', or None where this environment lacks the package."""
    try:
        return rclpy_class(msgtype)
    except (ImportError, AttributeError):
        return None


def qos_from_bag(connection: Connection, fallback: QoSProfile) -> QoSProfile:
    """The QoS the bag's recorder saw offered on ``connection`` (its first profile), else ``fallback``."""
    offered = list(getattr(connection.ext, 'offered_qos_profiles', []) or [])
    if not offered:
        return fallback
    first = offered[0]
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=max(1, int(first.depth) or 1),
        reliability=QoSReliabilityPolicy.RELIABLE if first.reliability.name == 'RELIABLE'
        else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if first.durability.name == 'TRANSIENT_LOCAL'
        else QoSDurabilityPolicy.VOLATILE,
    )


def _figure(text: str) -> float:
    """A diagnostics figure as a number; NaN where the node has none or says it is not known (Humble)."""
    try:
        return float(text)
    except ValueError:
        return float('nan')


def _stamp_of(message: RosMessage) -> float:
    return round(message.header.stamp.sec + message.header.stamp.nanosec * 1e-9, 6)


class Recorder:
    """Listens to the node's centerlines and diagnostics (in its own executor thread)."""

    def __init__(self, sensors: dict[str, str], node_name: str = topics.NODE_NAME) -> None:
        self.node = rclpy.create_node('windrow_replay_recorder')
        self.node_name = node_name
        self.sensor_of_topic = sensors
        self.times = {sensor: SensorTimes() for sensor in sensors.values()}
        self.lock = threading.Lock()
        self.answer = threading.Condition(self.lock)
        for sensor in sensors.values():
            self.node.create_subscription(PathMsg, topics.of_node(topics.centerline(sensor), node_name),
                                          functools.partial(self._on_path, sensor), 50)
        # the guidance outputs, by the stamp of the cloud that made them
        self.guidance: dict[float, tuple[float, float, float]] = {}  # stamp -> (x, y, yaw)
        self.fused: dict[float, np.ndarray] = {}
        self.states: list[str] = []
        self.node.create_subscription(PoseStamped, topics.of_node(topics.GUIDANCE, node_name), self._on_guidance, 50)
        self.node.create_subscription(PathMsg, topics.of_node(topics.FUSED, node_name), self._on_fused, 50)
        latched = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=QoSReliabilityPolicy.RELIABLE)
        self.node.create_subscription(String, topics.of_node(topics.STATE, node_name), self._on_state, latched)
        self.guidance_diagnostics: dict[str, str] = {}
        self.process_times: list[ProcessSample] = []
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown while spinning
            pass

    def _on_path(self, sensor: str, message: RosMessage) -> None:
        received = time.perf_counter()
        stamp = _stamp_of(message)
        line = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in message.poses])
        with self.answer:
            times = self.times[sensor]
            if stamp in times.sent and stamp not in times.answered:
                times.answered[stamp] = received
                times.lines[stamp] = line.reshape(-1, 3)
            self.answer.notify_all()

    def _on_guidance(self, message: RosMessage) -> None:
        p, q = message.pose.position, message.pose.orientation
        with self.lock:
            self.guidance[_stamp_of(message)] = (p.x, p.y, 2.0 * float(np.arctan2(q.z, q.w)))

    def _on_state(self, message: RosMessage) -> None:
        self.states.append(message.data)

    def _on_fused(self, message: RosMessage) -> None:
        line = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in message.poses])
        with self.lock:
            self.fused[_stamp_of(message)] = line.reshape(-1, 3)

    def _on_diagnostics(self, message: RosMessage) -> None:
        prefix = f'{self.node_name}: '
        process, clouds = None, 0
        for status in message.status:
            sensor = status.name[len(prefix):] if status.name.startswith(prefix) else None
            values = {kv.key: kv.value for kv in status.values}
            if sensor == 'process':
                process = values
            if sensor == 'guidance':
                with self.lock:
                    self.guidance_diagnostics = {'level': str(status.level[0]), 'message': status.message, **values}
            if sensor in self.times:
                processed = values.get('messages_processed', '')
                clouds += int(processed) if processed.isdigit() else 0
                with self.lock:
                    self.times[sensor].node_ms_mean = _figure(values.get('processing_ms_mean', 'nan'))
                    self.times[sensor].node_ms_max = _figure(values.get('processing_ms_max', 'nan'))
                    self.times[sensor].stage_ms = {key.removeprefix('stage_ms_'): _figure(value)
                                                   for key, value in values.items() if key.startswith('stage_ms_')}
                    self.times[sensor].transport_ms_mean = _figure(values.get('transport_ms_mean', 'nan'))
                    self.times[sensor].wait_ms_mean = _figure(values.get('wait_ms_mean', 'nan'))
                    lost = values.get('messages_lost', '')
                    self.times[sensor].node_lost = int(lost) if lost.isdigit() else None
        if process is not None and 'cpu_s' in process and 'clock_s' in process:  # a node before these figures: none
            sample = ProcessSample(time.monotonic(), _figure(process['cpu_s']), _figure(process['clock_s']),
                                   _figure(process.get('executor_thread_cpu_s', 'nan')),
                                   _figure(process.get('cloud_callbacks_s', 'nan')), clouds)
            with self.lock:
                self.process_times.append(sample)

    def sent(self, sensor: str, stamp: float, at: float) -> None:
        with self.lock:
            self.times[sensor].sent[round(stamp, 6)] = at

    def wait_answer(self, sensor: str, stamp: float, timeout: float) -> bool:
        key = round(stamp, 6)
        with self.answer:
            return self.answer.wait_for(lambda: key in self.times[sensor].answered, timeout)

    def wait_idle(self, timeout: float) -> None:
        """Until every cloud sent has been answered, or ``timeout``."""
        with self.answer:
            self.answer.wait_for(lambda: all(len(t.answered) == len(t.sent) for t in self.times.values()), timeout)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=2.0)
        self.node.destroy_node()


def _reader_thread(bag: Path, options: ReplayOptions, out: queue.Queue, stop: threading.Event) -> None:
    """Reads messages ahead of the publisher, so disk time does not delay publishing."""
    try:
        with open_reader(bag) as reader:
            clouds = connections_of(reader, options.topics, CLOUD_TYPE)
            statics = [c for c in reader.connections if c.topic in topics.STATIC_TOPICS]
            first_cloud = next(raw_messages(reader, clouds), None)
            if first_cloud is None:
                out.put(('error', f'bag {bag} has no clouds on {", ".join(c.topic for c in clouds) or "any topic"}'))
                return
            start_ns = first_cloud[1] + int(options.start * 1e9)
            stop_ns = start_ns + int(options.duration * 1e9) if options.duration is not None else reader.end_time + 1
            out.put(('connections', clouds, statics, start_ns, stop_ns))
            for topic, recorded_ns, raw in raw_messages(reader, statics):
                out.put(('static', topic, recorded_ns, raw))
            if options.warmup > 0:
                for topic, recorded_ns, raw in raw_messages(reader, clouds, start_ns, start_ns + int(options.warmup * 1e9)):
                    out.put(('warmup', topic, recorded_ns, raw))
            passes = 0
            while not stop.is_set() and (options.loop == 0 or passes < options.loop):
                for topic, recorded_ns, raw in raw_messages(reader, clouds, start_ns, stop_ns):
                    if stop.is_set():
                        break
                    out.put(('cloud', passes, topic, recorded_ns, raw))
                passes += 1
            out.put(('end',))
    except WindrowError as err:
        out.put(('error', str(err)))
    except Exception as err:  # noqa: BLE001
        out.put(('error', f'{type(err).__name__}: {err}'))


def replay(bag: Path, options: ReplayOptions, recorder: Recorder | None = None,
           stop: threading.Event | None = None, wait_for_subscribers: float = 10.0) -> dict:
    """Publish the bag; returns {'published': {topic: n}, 'seconds': wall time}."""
    stop = stop or threading.Event()  # set by the caller to interrupt
    finished = threading.Event()  # set here when this replay is over, for the reader thread
    messages: queue.Queue = queue.Queue(maxsize=16)
    reader = threading.Thread(target=_reader_thread, args=(Path(bag), options, messages, finished), daemon=True)
    reader.start()
    first = messages.get()
    if first[0] == 'error':
        raise BagReadError(first[1])
    _, clouds, statics, start_ns, stop_ns = first
    node = rclpy.create_node('windrow_replay')
    try:
        paced = _PacedPublisher(node, (*clouds, *statics), [c.topic for c in clouds], options, recorder,
                                (start_ns, stop_ns))
        paced.wait_for_matches(wait_for_subscribers)
        return paced.play(messages, stop)
    finally:
        finished.set()
        while reader.is_alive():  # let the reader see the stop instead of blocking on a full queue
            try:
                messages.get(timeout=0.05)
            except queue.Empty:
                pass
        node.destroy_node()


class _PacedPublisher:
    """One replay's publishers and pacing: each message out at its recorded time over ``rate``."""

    def __init__(self, node: Node, connections: Sequence[Connection], cloud_topics: Sequence[str],
                 options: ReplayOptions, recorder: Recorder | None, window_ns: tuple[int, int]) -> None:
        self.node, self.options, self.recorder = node, options, recorder
        self.publishers: dict[str, Publisher] = {}
        for connection in connections:
            cls = message_class(connection.msgtype)
            if cls is None:
                print(f'replay: {connection.topic} not republished ({connection.msgtype} is not installed here)',
                      file=sys.stderr)
                continue
            self.publishers[connection.topic] = node.create_publisher(
                cls, connection.topic, qos_from_bag(connection, qos_profile_sensor_data))
        self.clock = node.create_publisher(Clock, topics.CLOCK, 10) if options.clock else None
        self.cloud_topics = [topic for topic in cloud_topics if topic in self.publishers]
        self.start_ns = window_ns[0]
        self.window = (window_ns[1] - window_ns[0]) / 1e9
        self.published = {topic: 0 for topic in self.cloud_topics}
        self.wall0 = time.perf_counter()
        self.timing = False
        self.last_progress = 0.0

    def wait_for_matches(self, timeout: float) -> None:
        """Until every cloud topic has its subscriber and, with a recorder, the node's answers their
        publisher: before that, a cloud or its answer would be lost."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not all(
                self.publishers[t].get_subscription_count() for t in self.cloud_topics):
            time.sleep(0.05)
        if self.recorder is not None:
            answers = [topics.of_node(topics.centerline(sensor), self.recorder.node_name)
                       for topic, sensor in self.recorder.sensor_of_topic.items() if topic in self.cloud_topics]
            while time.monotonic() < deadline and not all(self.node.count_publishers(t) for t in answers):
                time.sleep(0.05)
        time.sleep(0.3)  # writer-side match is seen slightly before reader-side

    def play(self, messages: queue.Queue, stop: threading.Event) -> dict:
        """Every message the reader thread queues, until its end or ``stop``."""
        while not stop.is_set():
            try:
                item = messages.get(timeout=0.5)
            except queue.Empty:
                continue
            if item[0] == 'end':
                break
            if item[0] == 'error':
                raise BagReadError(item[1])
            if item[0] == 'static' and item[1] in self.publishers:
                self.publishers[item[1]].publish(item[3])
            elif item[0] == 'warmup':
                _, topic, recorded_ns, raw = item
                self._warm_up(topic, recorded_ns, raw, stop)
            elif item[0] == 'cloud':
                _, passes, topic, recorded_ns, raw = item
                self._cloud(passes, topic, recorded_ns, raw, stop)
        if self.options.progress:
            print(file=sys.stderr)
        seconds = time.perf_counter() - self.wall0
        # every cloud delivered before the publishers go: answered (HIL), else given time to be read
        if self.recorder is not None:
            self.recorder.wait_idle(ANSWER_WAIT)
        time.sleep(LINGER)
        return {'published': self.published, 'seconds': seconds}

    def _warm_up(self, topic: str, recorded_ns: int, raw: bytes, stop: threading.Event) -> None:
        # DDS maps a new writer's shared memory, and the node's first clouds are slow: warm both
        # up on the bag's first seconds before anything is timed.
        if topic in self.publishers:
            due = self.wall0 + (recorded_ns - self.start_ns) / 1e9 / max(self.options.rate, 1.0)
            stop.wait(max(0.0, due - time.perf_counter()))
            self.publishers[topic].publish(with_header_stamp(raw, header_stamp(raw) + WARMUP_STAMP_SHIFT))

    def _cloud(self, passes: int, topic: str, recorded_ns: int, raw: bytes, stop: threading.Event) -> None:
        options, recorder = self.options, self.recorder
        if not self.timing:
            self.timing = True
            if options.warmup > 0:
                stop.wait(0.5)  # let the warm-up answers drain
            self.wall0 = time.perf_counter()
        if topic not in self.publishers:
            return
        offset = passes * self.window
        if options.rate > 0:
            pause = self.wall0 + ((recorded_ns - self.start_ns) / 1e9 + offset) / options.rate - time.perf_counter()
            if pause > 0:
                stop.wait(pause)
        if passes and not options.keep_stamps:
            raw = with_header_stamp(raw, header_stamp(raw) + offset)
        if self.clock is not None:
            self.clock.publish(_clock(recorded_ns + int(offset * 1e9)))
        sensor = recorder.sensor_of_topic.get(topic) if recorder is not None else None
        stamp = header_stamp(raw)
        if recorder is not None and sensor is not None:
            recorder.sent(sensor, stamp, time.perf_counter())
        self.publishers[topic].publish(raw)
        self.published[topic] += 1
        if options.rate == 0 and recorder is not None and sensor is not None:
            recorder.wait_answer(sensor, stamp, options.answer_timeout)
        self._show_progress((recorded_ns - self.start_ns) / 1e9 + offset)

    def _show_progress(self, at: float) -> None:
        now = time.perf_counter()
        if self.options.progress and now - self.last_progress > 0.5:
            self.last_progress = now
            names = self.recorder.sensor_of_topic if self.recorder is not None else {}
            counts = '  '.join(f'{names.get(t, t)} {n}' for t, n in self.published.items())
            print(f'\rreplay {at:7.2f} s of {self.window:.2f} s  {counts}   ', end='', file=sys.stderr, flush=True)


def _clock(nanoseconds: int) -> Clock:
    return Clock(clock=Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000))


def sensor_topics(pairs: list[str]) -> dict[str, str]:
    """topic -> sensor name: the package defaults, overridden by NAME=TOPIC arguments."""
    mapping = {topic: sensor for sensor, topic in topics.DEFAULT_SENSOR_TOPICS.items()}
    for pair in pairs:
        name, sep, topic = pair.partition('=')
        if not sep or not name or not topic:
            msg = f'--sensor takes NAME=TOPIC, got {pair!r}'
            raise SystemExit(msg)
        mapping = {t: s for t, s in mapping.items() if s != name}
        mapping[topic] = name
    return mapping


def run_hil(bag: Path, options: ReplayOptions, sensors: dict[str, str], node_name: str = topics.NODE_NAME,
            stop: threading.Event | None = None) -> tuple[dict, Recorder]:
    """Replay with a recorder attached; returns (report, recorder). The caller closes the recorder."""
    recorder = Recorder(sensors, node_name)
    started = time.monotonic()
    result = replay(bag, options, recorder, stop)
    ended = time.monotonic()
    time.sleep(0.1)
    used = {s: t for s, t in recorder.times.items() if t.sent}
    # the node publishes diagnostics periodically: wait for one that covers the last clouds
    time.sleep(1.1)
    report = summarize(used, result['seconds'])
    split = cpu_split(recorder.process_times, started, ended)
    for row in report.values():
        row.update(split)
    return report, recorder


@dataclass(frozen=True)
class NodeReplay:
    """One bag replayed through the node: the HIL report, its recorder (closed), and the node after it
    (its log, in full where it stopped)."""

    bag: Path
    report: dict
    recorder: Recorder
    node_running: bool
    node_log_path: Path
    node_log: str


def replays_through_node(bags: Iterable[Path], node_args: Sequence[str], sensors: Mapping[str, str],
                         log_dir: Path, options: ReplayOptions) -> Iterator[NodeReplay]:
    """The node started in its own process on loopback DDS (``node_args``: its --ros-args), each bag
    replayed through it in turn with a recorder on ``sensors`` (topic -> sensor); rclpy initialised."""
    with NodeProcess(node_args, env=loopback_environment(), log_dir=log_dir) as node:
        for bag in bags:
            report, recorder = run_hil(bag, options, dict(sensors))
            recorder.close()
            running = node.running()
            yield NodeReplay(bag, report, recorder, running, node.log_path, '' if running else node.log())
