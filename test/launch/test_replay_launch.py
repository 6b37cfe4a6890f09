"""launch_testing: windrow_centerline_replay.launch.py bag:=... starts the node, replays the bag
into it and writes its HIL report. Run in the colcon workspace (make test-ros2; colcon test)."""

from __future__ import annotations

import json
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
from launch.launch_description_sources import PythonLaunchDescriptionSource
import launch_testing.actions
import launch_testing.asserts

from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice

FOLDER = Path(tempfile.mkdtemp(prefix='replay_launch_test_'))
BAG, REPORT = FOLDER / 'curve', FOLDER / 'hil.json'


@pytest.mark.launch_test
def generate_test_description():
    write_scenario_slice(BAG, build('curve', 1.2, 4), 4, 'mcap', options=SliceOptions(ouster_columns=512))
    path = os.path.join(get_package_share_directory('windrow_centerline'), 'launch', 'windrow_centerline_replay.launch.py')
    return LaunchDescription([
        IncludeLaunchDescription(PythonLaunchDescriptionSource(path), launch_arguments={
            'bag': str(BAG), 'urdf_file': str(config_file(DEFAULT_URDF)), 'report': str(REPORT)}.items()),
        launch_testing.actions.ReadyToTest(),
    ])


class TestTheReplay(unittest.TestCase):
    def test_the_hil_report_is_written(self, proc_info):
        # the replay starts 3 s after the node, runs 1.2 s of bag and ends once its report is written:
        # waited for, so that the launch's shutdown never interrupts it between the two
        proc_info.assertWaitForShutdown(process='ros2', cmd_args=['windrow_centerline_replay'], timeout=120)
        report = json.loads(REPORT.read_text())
        for sensor in ('ouster', 'zed'):
            row = report['sensors'][sensor]
            self.assertGreater(row['frames_in'], 0, sensor)
            self.assertEqual(row['dropped'], 0, (sensor, row))


@launch_testing.post_shutdown_test()
class TestShutdown(unittest.TestCase):
    def test_every_process_exits_cleanly(self, proc_info):
        launch_testing.asserts.assertExitCodes(proc_info)
