# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The studies' executor: one small robustness study, the same variant by variant everywhere.

In this process (the reference), on the embedded LocalCluster, and on a real
``dask scheduler`` with two ``dask worker`` processes this test starts on
loopback; then one of those workers is SIGKILLed mid-study and every result is
still there, equal to the serial one.
"""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from eha_control.studies import executor as executor_module
from eha_control.studies.executor import Executor, ExecutorError
from eha_control.studies.robustness import (check_variants, expand, load_box, robustness,
                                            run_variant, select_axes)

STARTUP = 180.0        # s: a loaded 2-core machine starts processes slowly
SMALL = dict(rigs=['paper'], controllers=['ftdotc'], samples=3, seed=5, duration=1.5)


def _box():
    return select_axes(load_box(None), ['friction'])      # 15 runs: 4 nominal, 8 corners, 3 MC


def _cases():
    box = _box()
    variants = expand(box, 'paper', SMALL['samples'], SMALL['seed'], SMALL['duration'])
    check_variants(variants)
    return [dict(v, controller='ftdotc', variant=v['name']) for v in variants]


def _same(records):
    """Drop what differs from run to run (the time a run took)."""
    return [{k: v for k, v in r.items() if k != 'wall_time'} for r in records]


@pytest.fixture(scope='module')
def serial():
    doc = robustness(_box(), progress=False, workers=1, **SMALL)
    assert doc['executor']['executor'] == 'serial' and doc['workers'] == 1
    return _same(doc['records'])


@pytest.fixture(scope='module')
def loopback(tmp_path_factory):
    """Yield the address of a ``dask scheduler`` + two ``dask worker`` on 127.0.0.1."""
    tmp = tmp_path_factory.mktemp('dask')
    file = tmp / 'scheduler.json'
    env = dict(os.environ)
    env.pop(executor_module.ADDRESS_ENV, None)
    log = open(tmp / 'cluster.log', 'w')
    procs = [subprocess.Popen(
        [sys.executable, '-m', 'dask', 'scheduler', '--host', '127.0.0.1', '--port', '0',
         '--no-dashboard', '--scheduler-file', str(file)],
        stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)]
    try:
        deadline = time.monotonic() + STARTUP
        while not file.is_file() or not file.read_text().strip():
            assert procs[0].poll() is None, (tmp / 'cluster.log').read_text()
            assert time.monotonic() < deadline, 'dask scheduler did not start'
            time.sleep(0.2)
        address = json.loads(file.read_text())['address']
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, '-m', 'dask', 'worker', address, '--host', '127.0.0.1',
                 '--nthreads', '1', '--nworkers', '1', '--no-dashboard',
                 '--death-timeout', '60'],
                stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True))
        yield address
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()


def _two_workers(address):
    ex = Executor(address)
    ex.client.wait_for_workers(2, timeout=STARTUP)
    return ex


def test_the_embedded_cluster_gives_the_serial_results(serial):
    doc = robustness(_box(), progress=False, workers=2, **SMALL)
    assert doc['executor']['executor'] == 'local'
    assert doc['workers'] == 2
    assert doc['wall_time'] > 0
    assert _same(doc['records']) == serial


def test_a_two_worker_loopback_cluster_gives_the_serial_results(serial, loopback):
    with _two_workers(loopback) as ex:
        doc = robustness(_box(), progress=False, executor=ex, **SMALL)
    assert doc['executor']['executor'] == 'scheduler'
    assert doc['executor']['address'] == loopback and doc['workers'] == 2
    assert _same(doc['records']) == serial


def test_a_worker_killed_mid_study_loses_no_variant(serial, loopback):
    cases = _cases()
    with _two_workers(loopback) as ex:
        pids = ex.client.run(os.getpid)             # worker address -> its process
        victim = sorted(pids.values())[0]
        killed = []

        def kill_one(done):
            if done >= 2 and not killed:
                os.kill(victim, signal.SIGKILL)
                killed.append(done)

        records = ex.map(run_variant, cases, progress=kill_one)
        report, text = ex.report(), ex.describe()
    assert killed, 'the study ended before the kill'
    assert len(records) == len(cases)
    assert _same(records) == serial
    assert report['lost_workers'] == 1, report
    assert 'every result is there' in text


def test_an_unreachable_scheduler_is_one_line_naming_it(monkeypatch):
    monkeypatch.setattr(executor_module, 'CONNECT_TIMEOUT', 2.0)
    with pytest.raises(ExecutorError, match=r'cannot reach the dask scheduler at '
                                            r'tcp://127\.0\.0\.1:9\b'):
        Executor('tcp://127.0.0.1:9')


def test_the_address_comes_from_the_environment(monkeypatch):
    monkeypatch.setattr(executor_module, 'CONNECT_TIMEOUT', 2.0)
    monkeypatch.setenv(executor_module.ADDRESS_ENV, 'tcp://127.0.0.1:9')
    with pytest.raises(ExecutorError, match='tcp://127.0.0.1:9'):
        Executor()


def test_in_process_batches_keep_the_input_order():
    seen = []
    with Executor(workers=1) as ex:
        out = ex.map(abs, list(range(-7, 0)), on_result=seen.append, batch=3)
        assert ex.report()['executor'] == 'serial'
    assert out == list(range(7, 0, -1)) and seen == out


def test_the_cli_refuses_a_bad_scheduler_address_in_one_line():
    proc = subprocess.run([sys.executable, '-m', 'eha_control', 'robustness', '--rig', 'paper',
                           '--scheduler', 'localhost:8786', '--out', os.devnull],
                          capture_output=True, text=True, timeout=120,
                          cwd=Path(__file__).parent)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].endswith(
        '--scheduler localhost:8786: expected tcp://HOST:PORT'), proc.stderr
