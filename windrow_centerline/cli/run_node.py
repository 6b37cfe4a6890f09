"""windrow_centerline_node: the node, spun until interrupted (ros2 run windrow_centerline windrow_centerline_node)."""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from windrow_centerline.cli_support.ros_life import run_ros_tool
from windrow_centerline.ros.node import WindrowCenterlineNode

PROG = 'windrow_centerline_node'


def spin_node() -> int:
    """The node until Ctrl-C or a shutdown (its normal end: exit code 0, as launch expects)."""
    node = WindrowCenterlineNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
    return 0


def main(args: list[str] | None = None) -> int:
    # the user's own DDS settings (the tractor's network), not the tools' loopback
    return run_ros_tool(PROG, spin_node, args, loopback=False)


if __name__ == '__main__':
    sys.exit(main())
