"""Shared fixtures. DDS stays on loopback for every test: set here, once, before rclpy loads."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from windrow_centerline.dds import apply_loopback_environment

# A domain of this run's own, so that parallel runs on one machine do not hear each other.
apply_loopback_environment(domain_id=int(os.environ.get('WINDROW_TEST_DOMAIN_ID', 1 + os.getpid() % 100)))
assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'

REPO = Path(__file__).resolve().parent.parent
REAL_DIR = Path(os.environ.get('WINDROW_REAL_DATA', REPO.parent / 'shared' / 'real'))


@pytest.fixture(scope='session')
def real_dir() -> Path:
    """The real Vario 700 frames and URDFs (../shared/real); CI has them."""
    if not (REAL_DIR / 'ouster_frame_000.pcd').is_file():
        pytest.skip(f'real data folder {REAL_DIR} is absent (set WINDROW_REAL_DATA to its path)')
    return REAL_DIR


@pytest.fixture(scope='session')
def repo() -> Path:
    return REPO


@pytest.fixture(scope='session')
def ros():
    """rclpy initialised once for the test session (in this process, on loopback)."""
    import rclpy  # noqa: PLC0415

    rclpy.init()
    yield rclpy
    rclpy.try_shutdown()
