"""launch_testing: a urdf_file that does not exist stops the launch, with a message naming the
path and exit status 2. Run in the colcon workspace (make test-ros2; colcon test)."""

from __future__ import annotations

import os
import unittest

import pytest

pytest.importorskip(
    'launch_testing', reason='launch_testing is not installed here: make test-ros2 runs this in the colcon workspace')

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import AnyLaunchDescriptionSource
import launch_testing.actions
import launch_testing.asserts

MISSING = '/nonexistent/rig_for_the_launch_test.urdf'


@pytest.mark.launch_test
@launch_testing.parametrize('launch_file', ['windrow_centerline.launch.py', 'windrow_centerline.launch.xml'])
def generate_test_description(launch_file):
    path = os.path.join(get_package_share_directory('windrow_centerline'), 'launch', launch_file)
    return LaunchDescription([
        IncludeLaunchDescription(AnyLaunchDescriptionSource(path), launch_arguments={'urdf_file': MISSING}.items()),
        launch_testing.actions.ReadyToTest(),
    ])


class TestTheRefusal(unittest.TestCase):
    def test_the_message_names_the_path_and_the_node_stops(self, proc_output, proc_info):
        proc_output.assertWaitFor(MISSING, timeout=30)
        proc_info.assertWaitForShutdown('windrow_centerline_node', timeout=30)


@launch_testing.post_shutdown_test()
class TestShutdown(unittest.TestCase):
    def test_the_node_exits_with_status_2(self, proc_info):
        launch_testing.asserts.assertExitCodes(proc_info, allowable_exit_codes=[2])
