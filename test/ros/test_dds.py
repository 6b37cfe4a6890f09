"""The loopback DDS environment every process of ours runs with, on each distribution."""

from __future__ import annotations

from windrow_centerline.ros.dds import loopback_environment


def test_loopback_on_jazzy_and_newer():
    env = loopback_environment({'ROS_DISTRO': 'jazzy', 'ROS_DOMAIN_ID': '5'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and env['ROS_DOMAIN_ID'] == '5'
    assert 'ROS_LOCALHOST_ONLY' not in env  # deprecated there: it would warn at every start
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'].endswith('fastdds_large_clouds.xml')


def test_loopback_on_humble_which_knows_no_discovery_range():
    env = loopback_environment({'ROS_DISTRO': 'humble'}, domain_id=7)
    assert env['ROS_LOCALHOST_ONLY'] == '1' and env['ROS_DOMAIN_ID'] == '7'


def test_a_profile_already_given_is_kept():
    assert loopback_environment({'FASTRTPS_DEFAULT_PROFILES_FILE': '/x.xml'})['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/x.xml'
