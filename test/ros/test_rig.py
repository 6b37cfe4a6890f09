"""Rig: where the extrinsics come from, in order, and what changes them while the steering is
engaged (a fake node: no DDS)."""

from __future__ import annotations

import os
from pathlib import Path

from fake_node import FakeNode
import pytest
from std_msgs.msg import String

from windrow_centerline import topics
from windrow_centerline.errors import StartupError, UrdfError
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.rig import PACKAGED_RIG_WARNING, Rig, WaitingForRig

URDF = Path(config_file(DEFAULT_URDF))


OUSTER_ORIGIN = 'xyz="0.10 0.26 2.98"'  # the packaged rig's base_link -> os_sensor joint


def _shift_ouster(text: str, metres: float) -> str:
    """The packaged rig with the Ouster moved forward by ``metres`` (a changed calibration)."""
    assert OUSTER_ORIGIN in text
    return text.replace(OUSTER_ORIGIN, f'xyz="0.10 {0.26 + metres:.2f} 2.98"')


@pytest.fixture
def urdf_copy(tmp_path) -> Path:
    path = tmp_path / 'rig.urdf'
    path.write_text(URDF.read_text())
    return path


def test_a_urdf_file_resolves_each_frame_once_and_names_a_missing_one(urdf_copy):
    node = FakeNode()
    rig = Rig(node, 'base_link', str(urdf_copy), '', 5.0)
    assert not node.subscriptions and not node.timers  # a file: nothing to wait for
    first = rig.transform('os_sensor')
    assert rig.transform('os_sensor') is first
    assert node.logger.said('info') == [f'sensor frame os_sensor resolved in {urdf_copy}']
    assert rig.transform('base_link').translation.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(UrdfError, match='no_such_frame'):
        rig.transform('no_such_frame')
    with pytest.raises(UrdfError, match='empty header.frame_id'):
        rig.transform('')


def test_a_target_frame_not_in_the_urdf_stops_the_start_naming_the_frames(urdf_copy):
    with pytest.raises(StartupError, match=r"target_frame 'map' is not in .*frames there: base_link, os_lidar"):
        Rig(FakeNode(), 'map', str(urdf_copy), '', 5.0)


def test_without_a_rig_it_waits_for_robot_description_then_takes_the_packaged_one():
    node = FakeNode()
    rig = Rig(node, 'base_link', '', '', 5.0)
    assert topics.ROBOT_DESCRIPTION in node.subscriptions and node.timers[0].period == 5.0
    with pytest.raises(WaitingForRig):
        rig.transform('os_sensor')
    node.timers[0].fire()
    assert rig.fallback and PACKAGED_RIG_WARNING in rig.note and node.timers[0].cancelled
    assert node.logger.said('warning') == [rig.note]
    rig.transform('os_sensor')


def test_robot_description_replaces_the_fallback_and_a_bad_one_changes_nothing():
    node = FakeNode()
    rig = Rig(node, 'base_link', '', '', 5.0)
    _, on_description, _ = node.subscriptions[topics.ROBOT_DESCRIPTION]
    on_description(String(data='<robot name="broken">'))
    assert 'still waiting' in rig.note and rig.tree is None
    on_description(String(data=URDF.read_text()))
    assert rig.tree is not None and not rig.fallback and rig.reloads == 1 and rig.source == topics.ROBOT_DESCRIPTION
    on_description(String(data=URDF.read_text()))  # robot_state_publisher restarted: the same rig
    assert rig.reloads == 1
    on_description(String(data='<robot name="broken">'))
    assert 'still using the extrinsics before' in rig.note and rig.reloads == 1
    node.timers[0].fire()  # cancelled when the description came: no fallback
    assert not rig.fallback


def test_a_changed_file_is_reloaded_a_missing_or_broken_one_keeps_the_last_good(urdf_copy):
    node = FakeNode()
    rig = Rig(node, 'base_link', str(urdf_copy), '', 5.0)
    before = rig.transform('os_sensor').translation.copy()
    urdf_copy.write_text(_shift_ouster(URDF.read_text(), 0.5))
    os.utime(urdf_copy, ns=(1, 1))  # a stamp of its own, however fast the file system
    rig.check_file()
    assert rig.reloads == 1 and not rig.problem
    assert (rig.transform('os_sensor').translation - before).tolist() != [0.0, 0.0, 0.0]
    urdf_copy.write_text('<robot')
    os.utime(urdf_copy, ns=(2, 2))
    rig.check_file()
    assert 'still using the extrinsics loaded before' in rig.problem and rig.reloads == 1
    urdf_copy.unlink()
    rig.check_file()
    assert rig.problem.startswith(f'urdf_file {urdf_copy} is missing')


def test_while_locked_a_new_rig_is_refused_and_the_file_loaded_once_unlocked(urdf_copy):
    node = FakeNode()
    rig = Rig(node, 'base_link', str(urdf_copy), '', 5.0)
    engaged = True
    rig.locked = lambda: engaged
    urdf_copy.write_text(_shift_ouster(URDF.read_text(), 0.5))
    os.utime(urdf_copy, ns=(1, 1))
    rig.check_file()
    rig.check_file()  # refused again, counted once
    assert rig.refused == 1 and rig.reloads == 0 and 'while the steering is engaged: refused' in rig.problem
    engaged = False
    rig.check_file()
    assert rig.reloads == 1 and not rig.problem
