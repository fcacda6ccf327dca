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


"""
recorder_node against a real rclpy publisher: SIGINT, SIGTERM and SIGKILL.

Each test gets its own ROS_DOMAIN_ID and ends every process it starts by PID.
The publisher (bench/contract_publisher.py) sends every contract topic at 1 kHz
with deterministic values, so losses and reordering are visible exactly.
"""

import json
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

from mcap.exceptions import EndOfFile
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from eha_control.bag import read_run
from eha_control.bag.recover import recover
from eha_control.bag.writer import typestore
from rosproc import Proc

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parent.parent
PUBLISHER = ROOT / 'bench' / 'contract_publisher.py'
TOPICS = ('/eha/piston', '/eha/load_pressure', '/eha/spool', '/eha/valve_command',
          '/eha/controller/state', '/eha/sim/truth', '/clock')


def start_recorder(bag, env, tmp_path, procs, **params):
    args = [sys.executable, '-m', 'eha_control.nodes.recorder_node', '--ros-args',
            '-p', f'bag:={bag}']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    rec = Proc(args, env, tmp_path / 'recorder.log')
    procs.append(rec)
    rec.wait_for('recording 8 topics', 30)
    return rec


def publish(env, tmp_path, duration, *extra, wait=True):
    args = [sys.executable, str(PUBLISHER), '--rate', '1000', '--duration', str(duration),
            '--clock', *extra]
    log = open(tmp_path / 'publisher.log', 'wb')
    p = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT)
    if wait:
        try:
            assert p.wait(60) == 0, (tmp_path / 'publisher.log').read_text()
        finally:
            log.close()
    return p


def read_with_mcap(path: Path, seekable: bool = True):
    counts = {}
    last = {}
    with open(path, 'rb') as f:
        reader = (make_reader(f, decoder_factories=[DecoderFactory()]) if seekable else
                  NonSeekingReader(f, decoder_factories=[DecoderFactory()]))
        try:
            for _, ch, _, msg in reader.iter_decoded_messages(log_time_order=False):
                counts[ch.topic] = counts.get(ch.topic, 0) + 1
                last[ch.topic] = msg
        except EndOfFile:
            pass
    return counts, last


def read_with_rosbags(bag: Path):
    counts = {}
    with AnyReader([bag], default_typestore=typestore()) as r:
        for conn, _, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts, msg


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_on_signal_and_loses_nothing(tmp_path, ros_env, procs, sig):
    bag = tmp_path / 'bag'
    meta = json.dumps({'gains': {'k1': 4.0}, 'rig': 'paper'})
    rec = start_recorder(bag, ros_env, tmp_path, procs, metadata_json=f"'{meta}'")
    n = 2000 if sig == signal.SIGINT else 1000
    # The SIGINT run freezes the whole recorder process (DDS threads too) for
    # 0.2 s mid-run.  With the contract's publisher depth of 10 such a freeze
    # loses samples *in the publisher* (its reliable history is full of
    # unacknowledged samples; no sequence gap reaches the subscriber), so the
    # frozen case publishes with depth 1000; the SIGTERM run keeps depth 10.
    depth = '1000' if sig == signal.SIGINT else '10'
    pub = publish(ros_env, tmp_path, n / 1000, '--depth', depth, wait=False)
    if sig == signal.SIGINT:
        time.sleep(2.0)
        rec.p.send_signal(signal.SIGSTOP)
        time.sleep(0.2)
        rec.p.send_signal(signal.SIGCONT)
    assert pub.wait(60) == 0, (tmp_path / 'publisher.log').read_text()
    time.sleep(0.3)
    assert rec.stop(sig) == 0, rec.log.read_text()
    assert 'closed' in rec.log.read_text()
    assert (bag / 'metadata.yaml').is_file()

    run = read_run(bag)
    assert run.info.closed and not run.info.truncated
    for t in TOPICS:
        assert run.info.counts.get(t) == n, (t, run.info.counts)
    cmd = run.topic('valve_command')
    np.testing.assert_array_equal(cmd.joint('valve', 'effort'), np.arange(n, dtype=float))
    np.testing.assert_array_equal(cmd.stamp_ns, np.arange(n) * 1_000_000)
    assert np.all(np.diff(cmd.receive_ns) >= 0)
    assert run.metadata['gains'] == {'k1': 4.0}
    assert run.metadata['package']['version']
    assert run.recorder['drops'] == {t: 0 for t in run.recorder['counts']}
    assert run.recorder['counts']['/eha/piston'] == n

    counts, _ = read_with_rosbags(bag)
    assert all(counts[t] == n for t in TOPICS)
    mcounts, last = read_with_mcap(next(bag.glob('*.mcap')))
    assert all(mcounts[t] == n for t in TOPICS)
    assert last['/eha/valve_command'].effort[0] == n - 1


def test_recorder_sigkill_leaves_flushed_chunks_readable(tmp_path, ros_env, procs):
    bag = tmp_path / 'bag'
    rec = start_recorder(bag, ros_env, tmp_path, procs)
    pub = publish(ros_env, tmp_path, 4.0, '--wall-stamps', wait=False)
    procs.append(type('P', (), {'stop': lambda self, s=None: pub.kill()})())
    # Kill once about 2 s of messages have been recorded.
    mcap = bag / 'bag.mcap'
    end = time.monotonic() + 30
    while time.monotonic() < end and (not mcap.exists() or mcap.stat().st_size < 1_500_000):
        time.sleep(0.02)
    time.sleep(random.uniform(0.0, 0.2))  # kill at a random phase of the chunk cycle
    killed_at = time.time_ns()
    rec.stop(signal.SIGKILL)
    pub.wait(30)
    assert not (bag / 'metadata.yaml').exists()

    run = read_run(bag)
    assert not run.info.closed
    assert 'NOT CLOSED' in run.info.summary()
    cmd = run.topic('valve_command')
    k = cmd.joint('valve', 'effort')
    assert len(k) > 500
    # Every message up to the last flushed chunk is there, in order, no gaps.
    np.testing.assert_array_equal(k, np.arange(len(k), dtype=float))
    # Worst-case loss: open chunk (chunk_seconds 0.1 s) + flush timer (0.05 s);
    # allow 0.35 s more for DDS delivery and scheduling on a loaded machine.
    lost = (killed_at - int(cmd.stamp_ns[-1])) * 1e-9
    print(f'SIGKILL: {len(k)} commands recorded, last {lost:.3f} s before the kill lost')
    assert lost < 0.5, f'{lost:.3f} s lost'

    mcounts, _ = read_with_mcap(mcap, seekable=False)
    assert mcounts['/eha/valve_command'] == len(k)
    assert sum(mcounts.values()) == run.info.message_count

    counts = recover(bag, tmp_path / 'recovered')
    rcounts, _ = read_with_rosbags(tmp_path / 'recovered')
    assert rcounts == counts
    assert rcounts['/eha/valve_command'] == len(k)
    assert read_run(tmp_path / 'recovered').metadata['recorder']['namespace'] == '/eha'
    mcounts2, _ = read_with_mcap(tmp_path / 'recovered' / 'recovered.mcap')
    assert mcounts2 == rcounts


def test_recorder_refuses_existing_bag(tmp_path, ros_env):
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.recorder_node', '--ros-args',
                        '-p', f'bag:={tmp_path}'], env=ros_env, capture_output=True,
                       timeout=60)
    assert p.returncode == 2
    assert b'exists already' in p.stderr + p.stdout
