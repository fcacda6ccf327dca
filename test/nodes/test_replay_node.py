# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""replay_node republishes a bag with its timing; recorder_node records it again."""

import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from eha_control.bag import read_run
from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag

from rosproc import Proc
from recording import start_recorder

pytestmark = pytest.mark.ros


def test_replay_node_timing_clock_and_payloads(tmp_path, ros_env, procs):
    src = tmp_path / 'src'
    traj = synthetic_trajectory(1.0, seed=11)
    write_trajectory_bag(traj, src)
    out = tmp_path / 'again'
    # a replay lands under /replay: record it there
    rec = start_recorder(out, ros_env, tmp_path, procs, ros_args=('-r', '__ns:=/replay'),
                         record_clock='true')
    args = [sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
            '-p', f'bag:={src}', '-p', 'speed:=2.0', '-p', 'clock:=true',
            '-p', 'wait_for_subscribers:=10.0',
            '-p', 'publish_commands:=true']     # under /replay: nothing live listens
    rep = Proc(args, ros_env, tmp_path / 'replay.log')
    procs.append(rep)
    assert rep.p.wait(60) == 0, rep.log.read_text()
    log = rep.log.read_text()
    assert 'published 6001 messages and 1000 /clock' in log, log
    assert rec.stop(signal.SIGINT) == 0

    orig, again = read_run(src), read_run(out)
    for topic in ('piston', 'valve_command', 'ftdotc_node/state', 'sim/truth'):
        a, b = orig.topic(topic), again.topic(topic)
        np.testing.assert_array_equal(b.stamp_ns, a.stamp_ns)
        for k in a.fields:
            np.testing.assert_array_equal(b.fields[k], a.fields[k])
    clock = again.topic('/clock')
    np.testing.assert_array_equal(clock.stamp_ns, np.unique(orig.topic('piston').stamp_ns))
    # Original timing at 2x, asserted where it is guaranteed, at the sender: the
    # replayer sleeps to absolute deadlines, so its publishing span is never shorter
    # than the schedule (1 s of stamps at 2x).  What the recorder receives when is
    # up to the scheduler of a loaded machine (it stamps receive time), so only the
    # order is asserted there: each topic arrives in stamp order.
    sent = re.search(r'in ([0-9.]+) s \(schedule ([0-9.]+) s\)', log)
    assert sent, log
    span, schedule = float(sent.group(1)), float(sent.group(2))
    assert 0.49 < schedule <= 0.5 and span >= schedule - 1e-3, (span, schedule)
    for topic in ('piston', 'valve_command', 'ftdotc_node/state', 'sim/truth'):
        assert np.all(np.diff(again.topic(topic).stamp_ns) > 0), topic
    # the recorded /diagnostics went to /replay/diagnostics, not to the live topic
    assert len(orig.diagnostics) == 1 and len(again.diagnostics) == 0


def _replay(src, ros_env, tmp_path, name, *ros_args):
    rep = Proc([sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
                '-p', f'bag:={src}', '-p', 'speed:=4.0', *ros_args],
               ros_env, tmp_path / f'{name}.log')
    assert rep.p.wait(60) == 0, rep.log.read_text()
    return rep.log.read_text()


def test_replay_never_commands_the_live_valve(tmp_path, ros_env, procs):
    src = tmp_path / 'src'
    write_trajectory_bag(synthetic_trajectory(0.5, seed=3), src)
    live = tmp_path / 'live'
    # a listener on the live names (/eha), as a valve driver and /diagnostics are
    rec = start_recorder(live, ros_env, tmp_path, procs)
    _replay(src, ros_env, tmp_path, 'default', '-p', 'wait_for_subscribers:=0.0')
    # into the live namespace, to drive a controller: the measurements, not the commands
    topics = ['-p', "topics:=['/eha/piston', '/eha/valve_command']",
              '-p', 'wait_for_subscribers:=20.0']
    log = _replay(src, ros_env, tmp_path, 'live', '-r', '__ns:=/eha', *topics)
    assert 'not publishing /eha/valve_command' in log
    log = _replay(src, ros_env, tmp_path, 'asked', '-r', '__ns:=/eha', *topics,
                  '-p', 'publish_commands:=true')
    assert 'not publishing' not in log and 'not every topic' not in log
    assert rec.stop(signal.SIGINT) == 0
    heard = read_run(live)
    n = len(read_run(src).topic('piston'))
    # the default replay (/replay) reached nothing live; the live one only measurements
    assert len(heard.topic('piston')) == 2 * n
    assert len(heard.topic('valve_command')) == n       # only when asked
    assert not heard.diagnostics and not heard.has('ftdotc_node/state')


def test_a_command_recorded_in_another_namespace_never_reaches_the_live_valve(
        tmp_path, ros_env, procs):
    """Red team: a bag of /rig3 replayed into /eha sent 1001 recorded commands (8.86 V)."""
    src = tmp_path / 'src'
    write_trajectory_bag(synthetic_trajectory(0.3, seed=5), src, namespace='/rig3')
    live = tmp_path / 'live'
    rec = start_recorder(live, ros_env, tmp_path, procs)
    log = _replay(src, ros_env, tmp_path, 'live', '-r', '__ns:=/eha',
                  '-p', 'wait_for_subscribers:=20.0')
    assert 'not publishing /rig3/valve_command' in log, log
    assert rec.stop(signal.SIGINT) == 0
    heard = read_run(live)
    assert len(heard.topic('piston')) == len(read_run(src).topic('piston')) > 0
    assert not heard.has('valve_command')


def test_replay_node_rejects_bad_input(tmp_path, ros_env):
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
                        '-p', f'bag:={tmp_path / "missing"}'], env=ros_env,
                       capture_output=True, timeout=60)
    assert p.returncode == 2
    assert b'no such file or directory' in p.stderr + p.stdout
