"""launch_testing: the installed node launch files (Python and XML) with a simulated slice replayed
into the node: every cloud gets its Path, ~/state goes to detected, and the node exits cleanly on
shutdown. Run in the colcon workspace (make test-ros2; colcon test), skipped where launch is absent."""

from __future__ import annotations

import os
from pathlib import Path
import tempfile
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
import rclpy

from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros_tools.bag_replay import ReplayOptions, run_hil, sensor_topics
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice

SLICE = Path(tempfile.mkdtemp(prefix='launch_test_')) / 'straight'


def slice_bag() -> Path:
    """A 1.2 s straight drive, both sensors (made once per test process)."""
    if not SLICE.exists():
        write_scenario_slice(SLICE, build('straight', 1.2, 3), 3, 'mcap', options=SliceOptions(ouster_columns=512))
    return SLICE


@pytest.mark.launch_test
@launch_testing.parametrize('launch_file', ['windrow_centerline.launch.py', 'windrow_centerline.launch.xml'])
def generate_test_description(launch_file):
    path = os.path.join(get_package_share_directory('windrow_centerline'), 'launch', launch_file)
    slice_bag()
    return LaunchDescription([
        IncludeLaunchDescription(AnyLaunchDescriptionSource(path),
                                 launch_arguments={'urdf_file': str(config_file(DEFAULT_URDF))}.items()),
        launch_testing.actions.ReadyToTest(),
    ])


class TestTheLaunchedNode(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rclpy.init()

    @classmethod
    def tearDownClass(cls):
        rclpy.try_shutdown()

    def test_every_cloud_of_a_slice_gets_its_path_and_the_windrow_is_detected(self, proc_output):
        proc_output.assertWaitFor('extrinsics from', timeout=30)
        report, recorder = run_hil(slice_bag(), ReplayOptions(rate=1.0, warmup=0.5, progress=False), sensor_topics([]))
        recorder.close()
        for sensor, row in report.items():
            self.assertGreater(row['frames_in'], 0, sensor)
            self.assertEqual(row['dropped'], 0, (sensor, row))
        self.assertIn('detected', recorder.states, recorder.states)


@launch_testing.post_shutdown_test()
class TestShutdown(unittest.TestCase):
    def test_the_node_exits_cleanly(self, proc_info):
        launch_testing.asserts.assertExitCodes(proc_info)
