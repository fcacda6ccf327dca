# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A full disk: the recorder, alone or under ``eha demo``, writing into a small tmpfs.

Each row of ``DISK_FULL`` is ``(name, tmpfs size, function)``; the function
gets the mount point and asserts the outcome (exit code, one line, the bag read
back by ``mcap`` and ``rosbags`` up to the fault).
"""

import json
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from recording import PUBLISHER, tmpfs
from rosproc import node_args, processes_of_domain, Proc
from spinning import Listener

pytestmark = pytest.mark.ros


def _read_back(bag: Path):
    """Read a closed bag with mcap (summary) and rosbags: per-topic messages, decoded."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from eha_control.bag.writer import typestore
    topics = {}
    with open(bag / 'bag.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None, 'no summary: the bag was not closed'
        for _, ch, _, msg in reader.iter_decoded_messages(log_time_order=False):
            topics.setdefault(ch.topic, []).append(msg)
    with AnyReader([bag], default_typestore=typestore()) as r:
        by_rosbags = {c.topic: c.msgcount for c in r.connections if c.msgcount}
        assert sum(1 for _ in r.messages()) == r.message_count
    assert by_rosbags == {t: len(m) for t, m in topics.items()}, (by_rosbags, topics.keys())
    return topics


def _error_lines(log: str):
    return [ln for ln in log.splitlines() if '[ERROR]' in ln or 'error:' in ln]


def listener_wait(listener, predicate, timeout=5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def recorder_disk_full(keep_free):
    """
    recorder_node fed by the contract publisher (1 kHz) into a 1 MiB tmpfs.

    keep_free 0: the kernel's ENOSPC; else the recorder's own threshold.  The
    recorder exits 1 with one ERROR line (also on /diagnostics), and the bag
    is closed: every topic's messages 0, 1, 2, ... up to the fault, no gap.
    """
    def fault(disk, env, tmp_path, procs):
        bag = disk / 'bag'
        listener = Listener(env)
        try:
            rec = Proc(node_args('recorder_node', f'bag:={bag}',
                                 f'keep_free_bytes:={keep_free}'), env, tmp_path / 'rec.log')
            procs.append(rec)
            rec.wait_for('recording 11 topics', 30)
            pub = Proc([sys.executable, str(PUBLISHER), '--rate', '1000', '--duration', '30',
                        '--depth', '1000'], env, tmp_path / 'pub.log')
            procs.append(pub)
            rc = rec.p.wait(120)
            seen = listener_wait(listener, lambda: any(
                level == 2 and 'cannot write bag' in m for level, m in listener.diagnostics))
        finally:
            listener.close()
        pub.stop()
        log = rec.log.read_text(errors='replace')
        assert rc == 1, log[-2000:]
        assert 'Traceback' not in log, log[-3000:]
        errors = _error_lines(log)
        assert len(errors) == 1, errors
        assert f'cannot write bag {bag}: [Errno 28] No space left on device' in errors[0]
        assert 'recording stopped, the bag is closed with the' in errors[0]
        assert seen, ('no ERROR on /diagnostics', listener.diagnostics[-3:])
        kept = int(errors[0].split('closed with the ')[1].split()[0])
        assert sorted(p.name for p in bag.iterdir()) == ['bag.mcap', 'metadata.yaml']
        topics = _read_back(bag)
        assert sum(len(m) for m in topics.values()) == kept
        # every message up to the fault, none missing: the publisher's values are k
        cmd = [m.effort[0] for m in topics['/eha/valve_command']]
        assert len(cmd) > 100 and cmd == [float(k) for k in range(len(cmd))], cmd[:5]
        piston = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                  for m in topics['/eha/piston']]
        assert piston == [k * 1_000_000 for k in range(len(piston))]
        from eha_control.bag import read_run
        run_ = read_run(bag)
        assert 'No space left on device' in run_.recorder['error']
        return {'exit_code': rc, 'messages_kept': kept, 'recorded_s': len(cmd) / 1000.0,
                'bag_bytes': (bag / 'bag.mcap').stat().st_size}
    return fault


def demo_disk_full(disk, env, tmp_path, procs):
    """
    ``eha demo --out`` on a 2 MiB tmpfs (bag and logs): the recorder dies of it.

    The demo stops the run early (the rig long before its 30 s), the controller
    commands 0 V on the way down, one ``eha demo: error:`` line names the
    recorder and its error, exit 1, no process left; the bag is closed and
    holds the loop's sets without a gap up to the fault.
    """
    out = disk / 'run'
    listener = Listener(env)
    offset = time.time() - time.monotonic()
    try:
        t0 = time.monotonic()
        done = subprocess.run([sys.executable, '-m', 'eha_control', 'demo', '--duration', '30',
                               '--out', str(out)], env=env, capture_output=True, text=True,
                              timeout=300)
        wall = time.monotonic() - t0
        time.sleep(0.3)
    finally:
        listener.close()
    err = done.stderr
    assert done.returncode == 1, err[-3000:]
    assert 'Traceback' not in err, err[-3000:]
    errors = _error_lines(err)
    assert len(errors) == 1 and errors[0] == err.strip().splitlines()[-1], err[-3000:]
    assert errors[0].startswith('eha demo: error: recorder exited with 1: cannot write bag '
                                f'{out / "bag"}: [Errno 28] No space left on device'), errors
    assert 'the run was stopped at ' in errors[0]
    # this run's nodes (their parameter files are in out): another session's tests on
    # this machine may have drawn the same ROS_DOMAIN_ID
    assert [p for p in processes_of_domain(env['ROS_DOMAIN_ID']) if str(out) in p[1]] == []
    rec_log = (out / 'recorder.log').read_text(errors='replace')
    assert len(_error_lines(rec_log)) == 1 and 'Traceback' not in rec_log, rec_log[-2000:]
    sim_log = (out / 'sim_node.log').read_text(errors='replace')
    stopped_at = float(sim_log.split('stopped at t = ')[1].split()[0])
    assert stopped_at < 30.0, sim_log[-1000:]          # stopped early, not at the end
    # the bag: closed, the rig's sets 1 ms apart up to the fault (lockstep: rig time;
    # a set the rig re-sent because no command came appears twice)
    topics = _read_back(out / 'bag')
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for m in topics['/eha/piston']]
    assert len(stamps) > 100
    assert all(b - a in (0, 1_000_000) for a, b in zip(stamps, stamps[1:])), 'a gap'
    # the controller's last command is 0 V, and nothing but 0 V after its first one
    # following the fault (the recorder's ERROR line, in wall time)
    wall_fault = float(rec_log.split('[ERROR] [')[1].split(']')[0])
    t_fault = wall_fault - offset
    after = [(t, u) for t, u in listener.commands if t > t_fault]
    # the run ends safe: 0 V after the last command that was not (a loaded machine
    # may give a stale 0 V and a resume before the demo stops the rig)
    last_active = max((i for i, (_, u) in enumerate(after) if u != 0.0), default=-1)
    safe = [i for i, (_, u) in enumerate(after) if u == 0.0 and i > last_active]
    assert safe and listener.commands[-1][1] == 0.0, after[-5:]
    # (the bag may start late here: this test's listener is one of the two piston
    # subscribers sim_node waits for, so the rig can start before the recorder hears it)
    return {'exit_code': done.returncode, 'wall_s': round(wall, 2),
            'rig_stopped_at_s': stopped_at, 'recorded_rig_s': [round(stamps[0] * 1e-9, 3),
                                                               round(stamps[-1] * 1e-9, 3)],
            'unrecorded_after_fault_rig_s': round(stopped_at - stamps[-1] * 1e-9, 3),
            'time_to_safe_s': round(after[safe[0]][0] - t_fault, 3),
            'fault_to_demo_exit_s': round(t0 + wall - t_fault, 3)}


DISK_FULL = [
    # (name, tmpfs size, function(mount point, env, tmp_path, procs) -> measured)
    ('recorder-enospc', '1m', recorder_disk_full(keep_free=0)),
    ('recorder-below-keep-free', '1m', recorder_disk_full(keep_free=256 * 1024)),
    ('demo-disk-full', '2m', demo_disk_full),
]


@pytest.mark.parametrize('name,size,fault', DISK_FULL, ids=[f[0] for f in DISK_FULL])
def test_disk_full(name, size, fault, tmp_path, ros_env, procs):
    with tmpfs(tmp_path / 'disk', size) as disk:
        try:
            measured = fault(disk, ros_env, tmp_path, procs)
        finally:
            for p in procs:          # nothing may hold the mount when it is unmounted
                p.stop(signal.SIGKILL)
    print(f'FAULT {name}: {json.dumps(measured)}')
