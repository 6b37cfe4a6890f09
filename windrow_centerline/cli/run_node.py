"""windrow_centerline_node: the node, spun until interrupted (ros2 run windrow_centerline windrow_centerline_node)."""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.ros.node import WindrowCenterlineNode
from windrow_centerline.ros.process import tune_process


def main(args: list[str] | None = None) -> int:
    tune_process()  # before the first cloud is taken: see process.py
    rclpy.init(args=args)
    try:
        node = WindrowCenterlineNode()
    except WindrowError as err:
        rclpy.try_shutdown()
        return refuse('windrow_centerline_node', err)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
