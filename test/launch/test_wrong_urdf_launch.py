"""A urdf_file that does not exist stops `ros2 launch` of either launch file, with the node's
message naming the path and its exit status 2. Run in the colcon workspace (make test-ros2; colcon
test); skipped where the ros2 command is absent.

`ros2 launch` as a user types it, not launch_testing: a launch that ends by itself races
launch_testing's active tests ("Launch stopped before the active tests finished", now and then)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

if shutil.which('ros2') is None:
    pytest.skip('the ros2 command is not on PATH: make test-ros2 runs this in the colcon workspace',
                allow_module_level=True)

from windrow_centerline.ros.dds import loopback_environment

MISSING = '/nonexistent/rig_for_the_launch_test.urdf'


@pytest.mark.parametrize('launch_file', ['windrow_centerline.launch.py', 'windrow_centerline.launch.xml'])
def test_a_missing_urdf_file_stops_the_launch_naming_the_path(launch_file):
    # the timeout is the failure: a launch left running after its node died
    result = subprocess.run(['ros2', 'launch', 'windrow_centerline', launch_file, f'urdf_file:={MISSING}'],
                            env=loopback_environment(), capture_output=True, text=True, timeout=120)
    output = result.stdout + result.stderr
    assert f'cannot read URDF file {MISSING}' in output, output
    assert 'process has died' in output and 'exit code 2' in output, output
