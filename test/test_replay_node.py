# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""replay_node republishes a bag with its timing; recorder_node records it again."""

import signal
import subprocess
import sys

import numpy as np
import pytest

from eha_control.bag import read_run
from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag

from rosproc import Proc
from test_recorder import start_recorder

pytestmark = pytest.mark.ros


def test_replay_node_timing_clock_and_payloads(tmp_path, ros_env, procs):
    src = tmp_path / 'src'
    traj = synthetic_trajectory(1.0, seed=11)
    write_trajectory_bag(traj, src)
    out = tmp_path / 'again'
    rec = start_recorder(out, ros_env, tmp_path, procs, record_clock='true')
    args = [sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
            '-p', f'bag:={src}', '-p', 'rate:=2.0', '-p', 'clock:=true',
            '-p', 'wait_for_subscribers:=10.0']
    rep = Proc(args, ros_env, tmp_path / 'replay.log')
    procs.append(rep)
    assert rep.p.wait(60) == 0, rep.log.read_text()
    log = rep.log.read_text()
    assert 'published 6001 messages and 1000 /clock' in log, log
    assert rec.stop(signal.SIGINT) == 0

    orig, again = read_run(src), read_run(out)
    for topic in ('piston', 'valve_command', 'controller/state', 'sim/truth'):
        a, b = orig.topic(topic), again.topic(topic)
        np.testing.assert_array_equal(b.stamp_ns, a.stamp_ns)
        for k in a.fields:
            np.testing.assert_array_equal(b.fields[k], a.fields[k])
    clock = again.topic('/clock')
    np.testing.assert_array_equal(clock.stamp_ns, np.unique(orig.topic('piston').stamp_ns))
    # Original timing at 2x: 1 s of stamps replays in no less than 0.5 s (the pacing);
    # the upper bound is loose because a loaded 2-core machine publishes late
    # (replay speed is a benchmark, not a unit-test assertion).
    span = (again.topic('piston').receive_ns[-1] - again.topic('piston').receive_ns[0]) * 1e-9
    assert 0.45 < span < 2.0, span
    assert len(again.diagnostics) == len(orig.diagnostics) == 1


def test_replay_node_rejects_bad_input(tmp_path, ros_env):
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
                        '-p', f'bag:={tmp_path / "missing"}'], env=ros_env,
                       capture_output=True, timeout=60)
    assert p.returncode == 2
    assert b'no such file or directory' in p.stderr + p.stdout
