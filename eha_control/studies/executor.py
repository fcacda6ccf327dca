# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The one executor of every study: many independent runs on ``dask.distributed``.

``Executor()`` starts an embedded ``LocalCluster`` sized to the machine (one
single-threaded worker process per available core, no dashboard, quiet logs);
``Executor(scheduler='tcp://HOST:PORT')`` (or ``DASK_SCHEDULER_ADDRESS``) sends
the same runs to an existing cluster (docs/studies.md); ``workers=1`` runs them
in this process.  ``map`` keeps the input order, so a study whose seeds are
per variant gives the same results whatever runs it.

A worker that dies mid-study (SIGKILL, a lost PC) loses nothing: the scheduler
gives its tasks to the other workers (a task is given up only when it was
running on more than ``distributed.scheduler.allowed-failures`` workers that
died, default 3).  ``retries`` is something else: a task that *raised* is run
again that many times.  ``report()`` says how many workers were lost and how
many tasks were given to another worker.
"""

import logging
import math
import os
import time
from contextlib import contextmanager
from typing import Callable, Dict, Iterator, List, Optional, Sequence
import uuid

from eha_control.errors import UsageError

ADDRESS_ENV = 'DASK_SCHEDULER_ADDRESS'
CONNECT_TIMEOUT = 30.0           # s, to reach a scheduler
WORKER_TIMEOUT = 120.0           # s, for a cluster's first worker
START_TIMEOUT = 120.0            # s, for the embedded cluster (a loaded machine)
BLAS_ENV = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}


class ExecutorError(UsageError):
    """A cluster that cannot be reached or used: one line naming its address."""


def machine_workers() -> int:
    """Return the cores this process may run on (the embedded cluster's workers)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:       # not on Linux
        return max(1, os.cpu_count() or 1)


def apply_chunk(func: Callable, chunk: Sequence) -> List:
    """Return ``[func(item) for item in chunk]``: one task of ``Executor.map``."""
    return [func(item) for item in chunk]


def _reassigned(dask_scheduler, keys) -> int:
    """Count the tasks of ``keys`` given to a worker again (their first worker was lost)."""
    started: Dict[str, int] = {}
    for entry in dask_scheduler.story(*keys):
        if len(entry) > 2 and entry[2] == 'processing':
            started[entry[0]] = started.get(entry[0], 0) + 1
    return sum(n - 1 for n in started.values() if n > 1)


class Executor:
    """
    Runs ``func(item)`` for many items: in this process, on a LocalCluster, or a cluster.

    Use as a context manager (or call ``close``).  ``workers`` is the embedded
    cluster's size (default: the machine's cores; 1: this process); with a
    ``scheduler`` the cluster's own workers run everything.
    """

    def __init__(self, scheduler: Optional[str] = None, workers: Optional[int] = None):
        self.address = scheduler or os.environ.get(ADDRESS_ENV) or None
        if workers is not None and workers < 1:
            raise ExecutorError(f'workers must be >= 1, got {workers}')
        self.client = None
        self.cluster = None
        self.lost_workers = 0
        self.reassigned = 0
        self.tasks = 0
        self._seen: set = set()
        started = time.perf_counter()
        if self.address:
            self._connect(self.address)
        elif (workers or machine_workers()) > 1:
            self._start_local(workers or machine_workers())
        self.kind = 'scheduler' if self.address else ('local' if self.client else 'serial')
        self.workers = self._slots()
        self.start_seconds = time.perf_counter() - started    # to start or reach the cluster

    # -- clusters ----------------------------------------------------------
    def _connect(self, address: str) -> None:
        from distributed import Client

        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ExecutorError(f'cannot reach the dask scheduler at {address}: '
                                f'{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}'
                                ) from None
        try:
            self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        except (OSError, TimeoutError):
            self.close()
            raise ExecutorError(f'the dask scheduler at {address} has no worker after '
                                f'{WORKER_TIMEOUT:g} s (start one: dask worker {address})'
                                ) from None

    def _start_local(self, workers: int) -> None:
        import dask
        from distributed import Client, LocalCluster

        # no statistical profiler in the workers: it samples the running task's
        # stack every 10 ms (measured: 20-30 % more CPU per bag analysed); the
        # event-loop tick (20 ms), system monitor and memory monitor at slower
        # rates: an idle 2-worker cluster took 9 % of a core, now 2 % (their
        # CPU grows with a study's wall time, on a loaded machine most)
        with dask.config.set({'distributed.scheduler.allowed-failures': 3,
                              'distributed.worker.daemon': True,
                              'distributed.worker.profile.enabled': False,
                              'distributed.admin.tick.interval': '1s',
                              'distributed.admin.system-monitor.interval': '5s',
                              'distributed.worker.memory.monitor-interval': '1s'}):
            self.cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR, env=dict(BLAS_ENV),
                host='127.0.0.1', timeout=START_TIMEOUT,
                # no dashboard; its small HTTP server (health, metrics) on any free port,
                # not 8787 (taken by another cluster: a warning)
                scheduler_kwargs={'dashboard_address': ':0'})
            self.client = Client(self.cluster, set_as_default=False, timeout=START_TIMEOUT)
        self.client.wait_for_workers(workers, timeout=START_TIMEOUT)

    def _workers(self) -> Dict[str, dict]:
        return dict(self.client.scheduler_info()['workers']) if self.client else {}

    def _slots(self) -> int:
        """Return how many runs go at once: the cluster's worker threads (1 in-process)."""
        if self.client is None:
            return 1
        return max(1, sum(int(w.get('nthreads', 1)) for w in self._workers().values()))

    # -- running -----------------------------------------------------------
    def map(self, func: Callable, items: Sequence,
            progress: Optional[Callable[[int], None]] = None,
            on_result: Optional[Callable[[object], None]] = None,
            batch: int = 1, name: str = 'eha') -> List:
        """
        Return ``[func(item) for item in items]``, computed by the workers.

        ``func`` must be importable by the workers (a module-level function of
        this package).  ``batch`` items go in one task (a small run's overhead);
        ``progress(done)`` counts items, ``on_result(result)`` sees each result
        as it arrives (in completion order).  A task that raised raises here.
        """
        items = list(items)
        results: List = [None] * len(items)
        if progress:
            progress(0)
        if self.client is None:
            for i, item in enumerate(items):
                results[i] = func(item)
                if on_result:
                    on_result(results[i])
                if progress:
                    progress(i + 1)
            self.tasks += len(items)
            return results
        from distributed import as_completed

        batch = max(1, int(batch))
        starts = list(range(0, len(items), batch))
        tag = f'{name}-{uuid.uuid4().hex[:8]}'
        futures = [self.client.submit(apply_chunk, func, items[s:s + batch], pure=False,
                                      key=f'{tag}-{s}') for s in starts]
        where = {f.key: s for f, s in zip(futures, starts)}
        self._seen |= set(self._workers())
        looked = time.monotonic()
        done = 0
        try:
            for fut in as_completed(futures, loop=self.client.loop):
                chunk = fut.result()
                s = where[fut.key]
                results[s:s + len(chunk)] = chunk
                done += len(chunk)
                if time.monotonic() - looked > 1.0:       # the workers of the moment
                    self._seen |= set(self._workers())
                    looked = time.monotonic()
                if on_result:
                    for r in chunk:
                        on_result(r)
                if progress:
                    progress(done)
        except BaseException:
            self.client.cancel(futures)
            raise
        self.tasks += len(futures)
        self.workers = self._slots()
        self.lost_workers = len(self._seen - set(self._workers()))
        try:
            self.reassigned += self.client.run_on_scheduler(_reassigned, keys=list(where))
        except Exception:        # an older scheduler without story(): not counted
            pass
        return results

    def batch_for(self, items: int, per_worker: int = 4) -> int:
        """Return a batch size giving about ``per_worker`` tasks per worker."""
        return max(1, math.ceil(items / (per_worker * self.workers)))

    def report(self) -> dict:
        """Return what ran the study, for its JSON: executor, workers, lost, reassigned."""
        return {'executor': self.kind, 'address': self.address, 'workers': self.workers,
                'start_seconds': self.start_seconds, 'tasks': self.tasks,
                'lost_workers': self.lost_workers, 'reassigned_tasks': self.reassigned}

    def describe(self) -> str:
        """One line: where the study ran, and what a lost worker cost."""
        where = {'serial': '(this process)', 'local': 'of an embedded dask LocalCluster',
                 'scheduler': f'of the dask cluster at {self.address}'}[self.kind]
        text = f'{self.workers} worker(s) {where}'
        if self.lost_workers or self.reassigned:
            text += (f'; {self.lost_workers} worker(s) lost mid-study, {self.reassigned} task(s) '
                     'given to another worker: every result is there')
        return text

    def close(self) -> None:
        """Disconnect; stop the embedded cluster."""
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def __enter__(self) -> 'Executor':
        """Return the executor itself."""
        return self

    def __exit__(self, *exc) -> None:
        """Close it."""
        self.close()


@contextmanager
def borrowed(executor: Optional[Executor], scheduler: Optional[str] = None,
             workers: Optional[int] = None) -> Iterator[Executor]:
    """Yield ``executor``, or one made for this study and closed after it when none is given."""
    if executor is not None:
        yield executor
        return
    with Executor(scheduler, workers) as own:
        yield own


def jsonable(x):
    """Return ``x`` with non-finite floats as None, for the studies' JSON files."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    return x


def add_arguments(parser) -> None:
    """Add ``--workers`` and ``--scheduler`` to a study command."""
    parser.add_argument('--workers', type=int, metavar='W',
                        help='worker processes of the embedded dask cluster (default: the '
                             'machine\'s cores; 1: run in this process)')
    parser.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                        help=f'run on this dask cluster instead (default: ${ADDRESS_ENV} if '
                             'set); docs/studies.md')


def check_args(args) -> None:
    """Refuse a bad ``--workers`` or ``--scheduler`` before anything starts."""
    if args.workers is not None and args.workers < 1:
        raise UsageError(f'--workers must be >= 1, got {args.workers}')
    if args.scheduler is not None and '://' not in args.scheduler:
        raise UsageError(f'--scheduler {args.scheduler}: expected tcp://HOST:PORT')


def from_args(args) -> Executor:
    """Return the executor of ``--workers`` and ``--scheduler`` (checked)."""
    check_args(args)
    return Executor(args.scheduler, args.workers)
