"""DDS settings every process of ours runs with: loopback discovery and the large-cloud profile.

Pure environment handling (no rclpy), so tests, tools and CI share one definition.
"""

from __future__ import annotations

import os
from typing import Mapping, MutableMapping

from windrow_centerline.resources import FASTDDS_PROFILE, config_file

DEFAULT_DOMAIN_ID = 73
# Distributions from before ROS_AUTOMATIC_DISCOVERY_RANGE (Iron): loopback is ROS_LOCALHOST_ONLY=1 there.
DISTROS_WITH_LOCALHOST_ONLY = ('humble',)


def loopback_environment(
    base: Mapping[str, str] | None = None, domain_id: int | None = None
) -> dict[str, str]:
    """``base`` (default: os.environ) with DDS kept on loopback and the Fast DDS profile for
    large clouds loaded. A ROS_DOMAIN_ID already set is kept unless ``domain_id`` is given;
    a profile already set is kept."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if env.get('ROS_DISTRO') in DISTROS_WITH_LOCALHOST_ONLY:  # they know no discovery range
        env['ROS_LOCALHOST_ONLY'] = '1'
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_DOMAIN_ID', str(DEFAULT_DOMAIN_ID))
    if not env.get('FASTRTPS_DEFAULT_PROFILES_FILE'):
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(config_file(FASTDDS_PROFILE))
    return env


def apply_loopback_environment(target: MutableMapping[str, str] | None = None, domain_id: int | None = None) -> None:
    """Set the loopback environment in this process (before rclpy.init)."""
    target = os.environ if target is None else target
    target.update(loopback_environment(target, domain_id))
