"""The rig: where a sensor's extrinsics come from, and one way to get them (``Rig.transform``).

In order: ``urdf_file`` (watched: a changed file is reloaded, a missing or broken one keeps the
last good), else the ``robot_description`` parameter, else the ``/robot_description`` topic, and
the packaged rig when none came within ``robot_description_timeout``. While ``locked`` (the
steering engaged) the rig does not change: a new /robot_description or a changed urdf_file is
refused and reported, and a changed file is loaded once unlocked.
"""

from __future__ import annotations

import os
from typing import Callable

from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from std_msgs.msg import String

from windrow_centerline import topics
from windrow_centerline.errors import StartupError, UrdfError
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.urdf import UrdfTree, load_urdf, parse_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file

PACKAGED_RIG_WARNING = ('the packaged URDF is used: it describes one particular tractor (the Leipzig Vario 700 '
                        'rig); set urdf_file or publish /robot_description for yours')


class WaitingForRig(UrdfError):
    """No extrinsics yet: neither urdf_file nor robot_description is set, and no /robot_description came."""


def checked_rig(tree: UrdfTree, target_frame: str) -> UrdfTree:
    if not tree.has_frame(target_frame):
        msg = f"target_frame '{target_frame}' is not in {tree.source}; frames there: {', '.join(tree.frames())}"
        raise UrdfError(msg)
    return tree


def file_stamp(path: str) -> tuple[int, int] | None:
    """What tells a changed file: its modification time and size; None when it is missing."""
    try:
        status = os.stat(path)
    except OSError:
        return None
    return status.st_mtime_ns, status.st_size


class Rig:
    """The extrinsics of each sensor frame in ``target_frame``, resolved once per frame."""

    def __init__(self, node: Node, target_frame: str, urdf_file: str, robot_description: str,
                 timeout: float) -> None:
        self.node, self.target_frame, self.urdf_file = node, target_frame, urdf_file
        self.tree: UrdfTree | None = None
        self.note = ''  # what the extrinsics diagnostics warn of
        self.problem = ''  # what is wrong with urdf_file now (the last good extrinsics still hold)
        self.reloads = 0
        self.fallback = False  # the packaged rig, no other came
        self.locked: Callable[[], bool] = lambda: False  # the node's: whether the rig may change now
        self.refused = 0  # rigs refused while locked
        self.description = ''  # the /robot_description text in use
        self.extrinsics: dict[str, RigidTransform | UrdfError] = {}
        try:
            if urdf_file:
                self._use(checked_rig(load_urdf(urdf_file), target_frame), count=False)
            elif robot_description:
                self._use(checked_rig(parse_urdf(robot_description, 'robot_description'), target_frame), count=False)
        except UrdfError as err:
            raise StartupError(f'{err} (set urdf_file to the rig URDF)') from err
        self.stamp = file_stamp(urdf_file)
        if self.tree is None:
            latched = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
                                 reliability=QoSReliabilityPolicy.RELIABLE)
            node.create_subscription(String, topics.ROBOT_DESCRIPTION, self.on_robot_description, latched)
            self.note = f'waiting for {topics.ROBOT_DESCRIPTION}'
            self.timer = node.create_timer(timeout, self.on_timeout)

    @property
    def source(self) -> str:
        return self.tree.source if self.tree else topics.ROBOT_DESCRIPTION

    def transform(self, frame: str) -> RigidTransform:
        """target_frame <- ``frame``; UrdfError (WaitingForRig before any rig) naming what is missing."""
        if frame == self.target_frame:  # already in the target frame: no extrinsics needed
            return RigidTransform.identity()
        if self.tree is None:
            raise WaitingForRig(f'waiting for {topics.ROBOT_DESCRIPTION} (or set urdf_file)')
        cached = self.extrinsics.get(frame)
        if cached is None:
            try:
                if not frame:
                    raise UrdfError('cloud has an empty header.frame_id')
                cached = self.tree.transform(self.target_frame, frame)
                self.node.get_logger().info(f'sensor frame {frame} resolved in {self.tree.source}')
            except UrdfError as err:
                cached = err
            self.extrinsics[frame] = cached
        if isinstance(cached, UrdfError):
            raise cached
        return cached

    def _use(self, tree: UrdfTree, note: str = '', count: bool = True) -> None:
        """New extrinsics from the next cloud on."""
        self.tree, self.extrinsics, self.note = tree, {}, note
        self.reloads += count
        for warning in tree.warnings:
            self.node.get_logger().warning(warning)

    def on_robot_description(self, message: String) -> None:
        """The rig as robot_state_publisher publishes it; a newer one replaces the last."""
        try:
            tree = checked_rig(parse_urdf(message.data, topics.ROBOT_DESCRIPTION), self.target_frame)
        except UrdfError as err:
            self.note = f'{err}; ' + ('still using the extrinsics before' if self.tree else 'still waiting')
            self.node.get_logger().error(self.note)
            return
        if message.data == self.description:
            return  # the same rig again (robot_state_publisher restarted): nothing changes
        if self._refused_while_locked(f'a new {topics.ROBOT_DESCRIPTION}'):
            return
        self.timer.cancel()
        self.fallback, self.problem, self.description = False, '', message.data
        self._use(tree)
        self.node.get_logger().info(f'rig from {topics.ROBOT_DESCRIPTION}: {len(tree.frames())} frames')

    def on_timeout(self) -> None:
        self.timer.cancel()
        if self.tree is None:
            self._use(load_urdf(config_file(DEFAULT_URDF)), f'no {topics.ROBOT_DESCRIPTION} came: '
                      + PACKAGED_RIG_WARNING)
            self.fallback = True
            self.node.get_logger().warning(self.note)

    def check_file(self) -> None:
        """Reload urdf_file when it changed on disk; keep the last good extrinsics otherwise."""
        if not self.urdf_file:
            return
        stamp = file_stamp(self.urdf_file)
        missing = f'urdf_file {self.urdf_file} is missing'
        if stamp is None:
            self.problem = f'{missing}; still using the extrinsics loaded before (restore the file to change them)'
            return
        if stamp == self.stamp:
            if self.problem.startswith(missing):
                self.problem = ''
            return
        if self._refused_while_locked(f'urdf_file {self.urdf_file} changed', count=self.problem == ''):
            return  # the stamp is kept: the file is loaded once the steering is disengaged
        self.stamp = stamp
        try:
            tree = checked_rig(load_urdf(self.urdf_file), self.target_frame)
        except UrdfError as err:
            self.problem = f'{err}; still using the extrinsics loaded before'
            self.node.get_logger().error(self.problem)
            return
        self._use(tree)
        self.problem = ''
        self.node.get_logger().info(f'urdf_file {self.urdf_file} changed: extrinsics reloaded')

    def _refused_while_locked(self, what: str, count: bool = True) -> bool:
        """Whether ``what`` is refused because the rig is locked (the steering engaged); reported."""
        if not self.locked():
            return False
        self.problem = f'{what} while the steering is engaged: refused (disengage to change the rig)'
        if count:
            self.refused += 1
            self.node.get_logger().error(self.problem)
        return True
