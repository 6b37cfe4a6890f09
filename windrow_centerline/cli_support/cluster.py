"""Where the offline tools run their jobs (--cluster): a Dask LocalCluster started in this process
(``local`` or ``local:N`` workers, the default), a running Dask scheduler (``tcp://HOST:PORT``,
its workers started with ``dask worker``), or this process alone (``none``).

Dask is imported here only: the node never needs it. The jobs' bags must be readable at the
same path on every worker; a job that cannot read its bag says which worker it ran on.
"""

from __future__ import annotations

from concurrent.futures import Future
import logging
import os
import sys
import time
from typing import Any, Callable, Iterable, Iterator, Sequence, TextIO

from windrow_centerline.errors import WindrowError
from windrow_centerline.io.bagread import BagReadError

DEFAULT_CLUSTER = 'local'
INSTALL_HINT = "pip install 'dask[distributed]' (the offline tools' requirements.txt pins it)"
CLUSTER_HELP = ("where jobs run: local[:N] (a Dask LocalCluster of N worker processes, default the number of "
                "cores), tcp://HOST:PORT (a running `dask scheduler`; bags at the same path on its workers) or "
                "none (this process, no Dask)")

# What a local worker starts with: one BLAS thread each (Dask's default), but not Dask's
# MALLOC_TRIM_THRESHOLD_: setting it turns off glibc's adaptive mmap threshold, so every large
# array is mapped afresh and faulted in; measured here, a drive took 27 s on a worker against 8.8 s
# in this process.
WORKER_ENVIRONMENT = {'OMP_NUM_THREADS': 1, 'MKL_NUM_THREADS': 1, 'OPENBLAS_NUM_THREADS': 1}


class ClusterError(WindrowError):
    """A --cluster that cannot be used: a bad spec, Dask missing, a scheduler not answering."""


def worker_name() -> str:
    """The Dask worker this runs on (its address), else this machine's process."""
    try:
        from distributed import get_worker  # noqa: PLC0415 - Dask: optional, only with --cluster

        return get_worker().address
    except (ImportError, ValueError):
        return f'process {os.getpid()}'


def on_worker(function: Callable[..., Any], *args: Any) -> Any:
    """``function(*args)``, a bag it cannot read named with the worker it ran on."""
    try:
        return function(*args)
    except BagReadError as err:
        msg = f'{err} (on worker {worker_name()}: bags must be readable at the same path on every worker)'
        raise BagReadError(msg) from err


class _LaterJob:
    """A job of --cluster none: run in this process when its result is first asked for."""

    def __init__(self, function: Callable[..., Any], args: Sequence[Any]) -> None:
        self._call: tuple[Callable[..., Any], Sequence[Any]] | None = (function, args)
        self._future: Future = Future()

    def result(self) -> Any:
        if self._call is not None:
            function, args = self._call
            self._call = None
            try:
                self._future.set_result(function(*args))
            except Exception as err:  # noqa: BLE001 - handed to the caller as the job's failure
                self._future.set_exception(err)
        return self._future.result()


class Runner:
    """Jobs submitted to the cluster (or run here), their futures collected as they finish."""

    def __init__(self, spec: str | None = None) -> None:
        """``spec``: as --cluster takes it; None: the default, which without Dask installed is this
        process (an explicit local or tcp:// then says how to install it)."""
        self.spec = spec or DEFAULT_CLUSTER
        self.client: Any = None
        self._cluster: Any = None
        self.workers = 1  # how many jobs run at once
        if self.spec == 'none':
            self.description = 'this process (no Dask)'
            return
        if not (self.spec == 'local' or self.spec.startswith(('local:', 'tcp://', 'tls://'))):
            msg = f"--cluster takes local, local:N, tcp://HOST:PORT or none, got {self.spec!r}"
            raise ClusterError(msg)
        try:
            import dask  # noqa: PLC0415 - Dask: optional, only with --cluster
            from distributed import Client, LocalCluster  # noqa: PLC0415 - the same
        except ImportError as err:
            if spec is None:
                self.spec, self.description = 'none', f'this process (Dask is not installed: {INSTALL_HINT})'
                return
            msg = f'--cluster {self.spec} needs Dask: {INSTALL_HINT} (or --cluster none)'
            raise ClusterError(msg) from err
        if self.spec.startswith('local'):
            workers = self._local_workers()
            # loopback only, one thread per worker (the core is single-threaded numpy); a job's failure
            # is reported by the tool, naming the bag, not logged again with Dask's traceback
            with dask.config.set({'distributed.nanny.pre-spawn-environ': WORKER_ENVIRONMENT}):
                self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                             host='127.0.0.1', dashboard_address='127.0.0.1:0',
                                             silence_logs=logging.CRITICAL)
            self.client = Client(self._cluster)
            self.workers = workers
            self.description = f'a local Dask cluster of {workers} workers'
        else:
            try:
                self.client = Client(self.spec, timeout='10s')
            except (OSError, TimeoutError) as err:
                msg = f'no Dask scheduler answers at {self.spec}: {err}'
                raise ClusterError(msg) from err
            self.workers = max(1, len(self.client.scheduler_info()['workers']))
            self.description = f'the Dask scheduler at {self.spec} ({self.workers} workers)'

    def _local_workers(self) -> int:
        _, _, count = self.spec.partition(':')
        if not count:
            return max(1, os.cpu_count() or 1)
        if not count.isdigit() or int(count) < 1:
            msg = f'--cluster local:N takes a number of workers of 1 or more, got {count!r}'
            raise ClusterError(msg)
        return int(count)

    @property
    def dashboard(self) -> str | None:
        return None if self.client is None else self.client.dashboard_link

    def announce(self, stream: TextIO | None = None) -> None:
        """Where the jobs run, and the dashboard to watch them on (on stderr unless ``stream``)."""
        where = f'running on {self.description}'
        if self.dashboard:
            where += f'; dashboard {self.dashboard}'
        print(where, file=stream or sys.stderr, flush=True)

    def submit(self, function: Callable[..., Any], *args: Any) -> Any:
        """One job; failures to read a bag name the worker."""
        if self.client is None:
            return _LaterJob(on_worker, (function, *args))
        return self.client.submit(on_worker, function, *args, pure=False)

    def as_completed(self, futures: Iterable[Any]) -> Iterator[Any]:
        futures = list(futures)
        if self.client is None:
            return iter(futures)
        from distributed import as_completed  # noqa: PLC0415 - the same

        return iter(as_completed(futures))

    def map(self, function: Callable[..., Any], jobs: Sequence[tuple], label: str = 'jobs') -> list[Any]:
        """``function(*job)`` for each job, results in the jobs' order; the first failure raises."""
        futures = [self.submit(function, *job) for job in jobs]
        progress = Progress(len(futures), label)
        for future in self.as_completed(futures):
            future.result()  # raises the job's error
            progress.advance(1)
        progress.finish()
        return [future.result() for future in futures]

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Progress:
    """One terminal line: done of total, rate, time left (on stderr unless ``stream``: the one of
    the moment, not of the import)."""

    def __init__(self, total: int, unit: str, stream: TextIO | None = None) -> None:
        self.total, self.unit, self.stream = total, unit, stream or sys.stderr
        self.done = 0
        self.started = time.monotonic()

    def advance(self, count: int) -> None:
        self.done += count
        elapsed = max(time.monotonic() - self.started, 1e-9)
        rate = self.done / elapsed
        left = (self.total - self.done) / rate if rate > 0 else float('inf')
        line = f'\r  {self.unit} {self.done} of {self.total}, {rate:.1f}/s, {_duration(max(left, 0.0))} left'
        print(f'{line:60s}', end='', file=self.stream, flush=True)

    def finish(self) -> None:
        elapsed = time.monotonic() - self.started
        print(f'\r  {self.unit} {self.done} of {self.total} in {_duration(elapsed)}{"":30s}', file=self.stream, flush=True)


def _duration(seconds: float) -> str:
    if seconds == float('inf'):
        return '?'
    minutes, rest = divmod(int(round(seconds)), 60)
    return f'{minutes} min {rest:02d} s' if minutes else f'{rest} s'
