"""Shared fixtures. DDS stays on loopback for every test: set here, once, before rclpy loads."""

from __future__ import annotations

import os
from pathlib import Path

import numpy  # noqa: F401 - loaded first, so that its BLAS can be held to one thread below
import pytest

from windrow_centerline.ros.dds import apply_loopback_environment
from windrow_centerline.ros.process import single_threaded_blas

# A domain of this run's own, so that parallel runs on one machine do not hear each other; under
# pytest-xdist (make test -n 2) each worker one of its own too, so that their nodes never meet.
_RUN_DOMAIN = int(os.environ.get('WINDROW_TEST_DOMAIN_ID', 1 + os.getpid() % 100))
_WORKER = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw') or 0)
apply_loopback_environment(domain_id=1 + (_RUN_DOMAIN - 1 + 50 * _WORKER) % 100)
assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
# One BLAS thread in each test process, as the node runs: with a worker per core, OpenBLAS's idle
# threads spun against the other worker (test_follower on two workers: 110 s of CPU in 61 s, now 59 in 40)
single_threaded_blas()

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


@pytest.fixture(scope='module')
def dask_runner():
    """A local Dask cluster of two workers (the offline tools' --cluster local:2)."""
    pytest.importorskip('distributed', reason='Dask is not installed (requirements.txt pins it)')
    from windrow_centerline.cli_support.cluster import Runner  # noqa: PLC0415

    with Runner('local:2') as runner:
        yield runner


# Short slices, made once per test session (a few seconds each to simulate).
SLICE_SECONDS = 1.2


@pytest.fixture(scope='session')
def slices(tmp_path_factory, real_dir):
    """{'db3': straight scenario as sqlite3, 'mcap': curve as mcap, 'real': the real frames}."""
    from windrow_centerline.sim.scenarios import build  # noqa: PLC0415
    from windrow_centerline.sim.slices import SliceOptions, write_real_slice, write_scenario_slice  # noqa: PLC0415

    folder = tmp_path_factory.mktemp('slices')
    options = SliceOptions(ouster_columns=512)
    return {
        'db3': write_scenario_slice(folder / 'straight_db3', build('straight', SLICE_SECONDS, 3), 3, 'db3',
                                    options=options),
        'mcap': write_scenario_slice(folder / 'curve_mcap', build('curve', SLICE_SECONDS, 4), 4, 'mcap',
                                     options=options),
        'real': write_real_slice(folder / 'real_mcap', real_dir, 1.0, 'mcap'),
    }


# Every test of these modules starts the node in a process of its own or replays a bag to one.
SLOW_MODULES = {'test_node', 'test_faults', 'test_guidance_node', 'test_bag_replay', 'test_reference_node'}
SLOW_FIXTURES = {'slices'}  # simulated and real bag slices, written once per session


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark `slow` what starts node processes or needs the slices (render-heavy tests carry the
    mark themselves), so `pytest -m "not slow"` is the quick run."""
    for item in items:
        module = Path(str(item.fspath)).stem
        if module in SLOW_MODULES or SLOW_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.slow)
