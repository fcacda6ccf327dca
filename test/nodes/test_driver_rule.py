# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The driver rule (docs/topic-contract.md): when a driver nulls the spool.

A driver nulls the valve when the newest command arrived more than
``command_timeout`` ago, or answers a set more than ``command_timeout`` older
than the newest it sent.  sim_node follows it; here the controller is frozen
(SIGSTOP), resumed (SIGCONT) and killed (SIGKILL) under a realtime sim_node,
and the time from the signal to the driver's "valve nulled" is measured on
the wall clock (rcutils stamps its log lines with it).  The bound asserted is
loose (the defect class: a valve held until some long timeout); the figure
itself goes to docs/reliability.md.
"""

import os
import re
import signal
import time

import pytest

from eha_control.nodes.sim_node import driver_rule
from rosproc import node_args, Proc

LOG_STAMP = re.compile(r'\[(\d+\.\d+)\] \[[^\]]*sim_node\]: valve (nulled|commanded): (.*)')


def test_the_rule_nulls_on_silence_and_on_an_answer_to_an_old_set():
    timeout = 0.03
    assert driver_rule(10.0, None, 0, 0, timeout) == 'no command yet'
    assert driver_rule(10.0, 9.99, 5_000_000, 6_000_000, timeout) == ''
    assert 'no command for 31.0 ms' in driver_rule(10.031, 10.0, 0, 0, timeout)
    # resumed after a freeze: the first answer is to a set 505 ms old
    reason = driver_rule(10.0, 10.0, 0, 505_000_000, timeout)
    assert 'answers a set 505.0 ms old' in reason


def _events(log):
    out = []
    for line in log.read_text(errors='replace').splitlines():
        m = LOG_STAMP.search(line)
        if m:
            out.append((float(m.group(1)), m.group(2), m.group(3)))
    return out


def _first_after(log, kind, t, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for stamp, what, reason in _events(log):
            if what == kind and stamp > t:
                return stamp, reason
        time.sleep(0.02)
    raise AssertionError(f'no "valve {kind}" after {t}; log:\n{log.read_text()[-3000:]}')


@pytest.mark.ros
def test_a_frozen_or_killed_controller_gets_its_spool_nulled(tmp_path, ros_env, procs):
    sim = Proc(node_args('sim_node', 'loop:=realtime', 'rig:=realistic', 'noise:=false'),
               ros_env, tmp_path / 'sim.log')
    procs.append(sim)
    ctl = Proc(node_args('ftdotc_node', 'watchdog.latch_faults:=0'), ros_env,
               tmp_path / 'ctl.log')
    procs.append(ctl)
    _first_after(sim.log, 'commanded', 0.0, timeout=60.0)
    time.sleep(1.0)
    measured = {}
    t_stop = time.time()
    os.kill(ctl.p.pid, signal.SIGSTOP)
    stamp, reason = _first_after(sim.log, 'nulled', t_stop)
    measured['sigstop_to_null_ms'] = 1e3 * (stamp - t_stop)
    # silence and the stamp of the last answer reach the timeout together: either
    assert 'no command for' in reason or 'answers a set' in reason, reason
    time.sleep(0.5)
    t_cont = time.time()
    os.kill(ctl.p.pid, signal.SIGCONT)
    stamp, _ = _first_after(sim.log, 'commanded', t_cont)
    measured['sigcont_to_commanded_ms'] = 1e3 * (stamp - t_cont)
    time.sleep(1.0)
    t_kill = time.time()
    ctl.p.kill()
    stamp, reason = _first_after(sim.log, 'nulled', t_kill)
    measured['sigkill_to_null_ms'] = 1e3 * (stamp - t_kill)
    assert 'no command for' in reason or 'answers a set' in reason, reason
    print(f'DRIVER RULE {measured}')
    # the defect class: a valve held at its last command for a long timeout
    assert measured['sigstop_to_null_ms'] < 500 and measured['sigkill_to_null_ms'] < 500
