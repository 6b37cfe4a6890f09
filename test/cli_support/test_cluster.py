"""--cluster (cli/cluster.py): what a local worker starts with."""

from __future__ import annotations

import os

import pytest

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_cluster')


def _environment(names):
    return {name: os.environ.get(name) for name in names}


@pytest.mark.slow  # a Dask LocalCluster of two workers
def test_local_workers_keep_one_blas_thread_and_glibcs_adaptive_mmap_threshold(dask_runner):
    # Dask's default MALLOC_TRIM_THRESHOLD_ turns the adaptive threshold off: a drive ran 3x slower
    names = ('MALLOC_TRIM_THRESHOLD_', 'OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS')
    seen = dask_runner.map(_environment, [(names,), (names,)])
    assert seen == [{'MALLOC_TRIM_THRESHOLD_': None, 'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1'}] * 2
