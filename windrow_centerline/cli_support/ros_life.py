"""A ROS tool's life: the process tuned as the node's, DDS on loopback, rclpy initialised for the
work and shut down however it ends; Ctrl-C and the package's own errors as exit codes."""

from __future__ import annotations

from contextlib import contextmanager
import sys
from typing import Callable, Iterator, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException

from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.ros.dds import apply_loopback_environment
from windrow_centerline.ros.process import tune_process

INTERRUPTED = 130  # a shell's code for a command ended by Ctrl-C


@contextmanager
def ros_session(args: Sequence[str] | None = None, loopback: bool = True, tuned: bool = True) -> Iterator[None]:
    """rclpy initialised (with ``args``, a --ros-args command line) for the block, then shut down;
    ``loopback``: DDS kept on this machine (every tool; the node takes the user's own DDS settings);
    ``tuned``: the node's allocator and BLAS settings (not where the process goes on to simulate)."""
    if tuned:
        tune_process()
    if loopback:
        apply_loopback_environment()
    rclpy.init(args=list(args) if args is not None else None)
    try:
        yield
    finally:
        rclpy.try_shutdown()


def run_ros_tool(prog: str, work: Callable[[], int], args: Sequence[str] | None = None,
                 loopback: bool = True) -> int:
    """``work``'s exit code in a :func:`ros_session`; 130 on Ctrl-C, 2 with the reason on the
    package's own error."""
    try:
        with ros_session(args, loopback):
            return work()
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f'\n{prog}: interrupted', file=sys.stderr)
        return INTERRUPTED
    except WindrowError as err:
        return refuse(prog, err)
