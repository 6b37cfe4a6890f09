"""python -m windrow_centerline.cli.listen_floor: the floor under the node's CPU share. A node that
only takes the clouds (raw, with their message info, as the node subscribes) and does nothing with
them; prints its CPU per cloud and its share of one core while a replay plays (make hil).
"""

from __future__ import annotations

import argparse
import functools
import sys
import time

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2

from windrow_centerline import topics
from windrow_centerline.cli_support.ros_life import run_ros_tool
from windrow_centerline.ros import compat

PROG = 'windrow_centerline.cli.listen_floor'
# No cloud for this long after the first: the replay is over.
QUIET_S = 1.5


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--timeout', type=float, default=60.0, help='give up after this many seconds without a cloud')
    args = parser.parse_args(argv)
    return run_ros_tool(PROG, functools.partial(listen, args.timeout))


def listen(timeout: float) -> int:
    """Take the clouds until the replay is quiet; print the CPU they cost."""
    node = Node('windrow_listen_floor')
    taken: list[float] = []  # the monotonic time of each cloud taken

    def take(_raw: bytes, _info: object = None) -> None:
        taken.append(time.monotonic())

    for topic in topics.DEFAULT_SENSOR_TOPICS.values():
        callback = take if compat.has_message_info() else (lambda raw: take(raw))
        node.create_subscription(PointCloud2, topic, callback, qos_profile_sensor_data, raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print(f'listening on {len(topics.DEFAULT_SENSOR_TOPICS)} cloud topics', flush=True)
    started = time.monotonic()
    first: tuple[float, float, float, int] | None = None  # (clock, process CPU, thread CPU, clouds)
    try:
        while True:
            executor.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if first is None and taken:
                first = (now, time.process_time(), time.thread_time(), len(taken))
            if first is None and now - started > timeout:
                print('listen_floor: no cloud came', file=sys.stderr)
                return 1
            if first is not None and now - taken[-1] > QUIET_S:
                break
    finally:
        last = (taken[-1] if taken else time.monotonic(), time.process_time(), time.thread_time(), len(taken))
        node.destroy_node()
    clouds = 0 if first is None else last[3] - first[3]
    span = 0.0 if first is None else last[0] - first[0]
    if first is None or clouds <= 0 or span <= 0:
        print('listen_floor: too few clouds to measure', file=sys.stderr)
        return 1
    executor_ms, other_ms = (last[2] - first[2]) * 1e3 / clouds, ((last[1] - first[1]) - (last[2] - first[2])) * 1e3 / clouds
    print(f'a node that only takes the clouds: {clouds} clouds, {executor_ms:.2f} ms a cloud on its executor thread '
          f'and {other_ms:.2f} ms on the DDS threads; {100.0 * (last[1] - first[1]) / span:.1f} % of one core')
    return 0


if __name__ == '__main__':
    sys.exit(main())
