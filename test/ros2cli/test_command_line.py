"""The command line as a ROS user types it: ros2 run, ros2 param set / describe, ros2 topic echo
--once, ros2 topic hz and ros2 service call, against the node built with colcon. Run in the colcon workspace
(make test-ros2; colcon test); skipped where the ros2 command is absent."""

from __future__ import annotations

import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import time

import pytest

if shutil.which('ros2') is None:
    pytest.skip('the ros2 command is not on PATH: make test-ros2 runs this in the colcon workspace',
                allow_module_level=True)

from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import loopback_environment

URDF = str(config_file(DEFAULT_URDF))
NODE = '/windrow_centerline'


def ros2(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """``ros2 ARGS`` as a user runs it (with the ros2 daemon, on loopback in the tests' domain)."""
    return subprocess.run(['ros2', *args], env=loopback_environment(), capture_output=True, text=True, timeout=timeout)


def interrupt(process: subprocess.Popen, timeout: float = 20.0) -> None:
    """Ctrl-C, as a terminal sends it: to the process group (ros2 run's child too)."""
    os.killpg(process.pid, signal.SIGINT)
    process.wait(timeout=timeout)


@pytest.fixture(scope='module')
def node(tmp_path_factory):
    """ros2 run windrow_centerline windrow_centerline_node --ros-args -p urdf_file:=..."""
    log = (tmp_path_factory.mktemp('ros2_run') / 'node.log').open('w')
    process = subprocess.Popen(['ros2', 'run', 'windrow_centerline', 'windrow_centerline_node', '--ros-args',
                                '-p', f'urdf_file:={URDF}'], env=loopback_environment(), stdout=log,
                               stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + 60  # until the node answers on its parameter services, through the daemon
    while time.monotonic() < deadline and ros2('param', 'get', NODE, 'target_frame').returncode != 0:
        time.sleep(0.5)
    yield process
    interrupt(process)
    ros2('daemon', 'stop')
    log.close()
    assert process.returncode == 0, Path(log.name).read_text()


def test_ros2_param_set_takes_a_valid_value_and_refuses_an_invalid_one_with_the_reason(node):
    result = ros2('param', 'set', NODE, 'min_ridge_height', '0.2')
    assert 'Set parameter successful' in result.stdout, result
    assert ros2('param', 'get', NODE, 'min_ridge_height').stdout.strip() == 'Double value is: 0.2'
    refused = ros2('param', 'set', NODE, 'x_min', '5.0')
    assert 'Setting parameter failed: x_min (5.0) must be less than x_max (2.0)' in refused.stderr, refused
    assert ros2('param', 'set', NODE, 'min_ridge_height', '0.15').returncode == 0


def test_ros2_param_describe_gives_the_tables_description(node):
    result = ros2('param', 'describe', NODE, 'height_threshold_percentile')
    assert 'Type: double' in result.stdout and 'percentile of the row cell heights' in result.stdout, result


def test_ros2_topic_echo_once_of_the_state_says_lost(node):
    result = ros2('topic', 'echo', '--once', f'{NODE}/state', timeout=30)
    assert result.stdout.startswith('data: lost'), result


def test_ros2_service_call_engages_and_disengages_the_steering(node):
    engaged = ros2('service', 'call', f'{NODE}/engage', 'std_srvs/srv/SetBool', '{data: true}')
    assert 'success=True' in engaged.stdout and 'engaged: commanding from the next detected cloud' in engaged.stdout, engaged
    state = ros2('topic', 'echo', '--once', f'{NODE}/steering_state', timeout=30)
    assert 'holding: ' in state.stdout, state  # engaged, but no cloud yet to steer by (echo quotes the text)
    disengaged = ros2('service', 'call', f'{NODE}/engage', 'std_srvs/srv/SetBool', '{data: false}')
    assert 'success=True' in disengaged.stdout and "message='disengaged'" in disengaged.stdout, disengaged


def replay_command(bag: Path) -> list[str]:
    return ['ros2', 'run', 'windrow_centerline', 'windrow_centerline_replay', str(bag), '--rate', '1', '--no-progress']


@pytest.fixture(scope='module')
def curve(tmp_path_factory):
    from windrow_centerline.sim.scenarios import build  # noqa: PLC0415
    from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice  # noqa: PLC0415

    bag = tmp_path_factory.mktemp('ros2_cli') / 'curve'
    write_scenario_slice(bag, build('curve', 4.0, 7), 7, 'mcap', options=SliceOptions(ouster_columns=512))
    return bag


def test_ros2_topic_echo_once_of_the_lateral_error_and_hz_of_a_centerline_during_a_replay(node, curve):
    hz = subprocess.Popen(['ros2', 'topic', 'hz', f'{NODE}/ouster/centerline'], env=loopback_environment(),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    replay = subprocess.Popen(replay_command(curve), env=loopback_environment(), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    try:
        echo = ros2('topic', 'echo', '--once', f'{NODE}/lateral_error', timeout=60)
        replayed = replay.communicate(timeout=120)[0]
    finally:
        os.killpg(hz.pid, signal.SIGINT)
        hz_out = hz.communicate(timeout=20)[0]
    assert replay.returncode == 0, replayed
    # a busy machine may drop a best-effort message first: echo then says so on a line of its own
    assert re.search(r'^data: -?\d+\.\d+', echo.stdout, re.MULTILINE), echo
    rates = [float(r) for r in re.findall(r'average rate: ([\d.]+)', hz_out)]
    # the Ouster's 18.3 Hz as replayed; a busy machine's scheduling moves it, not by half
    assert rates and 9.0 < rates[-1] < 30.0, hz_out


def test_the_readme_gives_these_commands():
    readme = (Path(__file__).resolve().parents[2] / 'README.md').read_text()
    for command in ('ros2 run windrow_centerline windrow_centerline_node --ros-args',
                    'ros2 param set /windrow_centerline min_ridge_height 0.2',
                    'ros2 param describe /windrow_centerline height_threshold_percentile',
                    'ros2 topic echo --once /windrow_centerline/state',
                    'ros2 topic echo --once /windrow_centerline/lateral_error',
                    'ros2 topic hz /windrow_centerline/ouster/centerline',
                    'ros2 service call /windrow_centerline/engage std_srvs/srv/SetBool "{data: true}"',
                    'ros2 launch windrow_centerline windrow_centerline.launch.py urdf_file:='):
        assert command in readme, command

