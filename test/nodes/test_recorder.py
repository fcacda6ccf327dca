# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
recorder_node against a real rclpy publisher: SIGINT, SIGTERM and SIGKILL.

Each test gets its own ROS_DOMAIN_ID and ends every process it starts by PID.
The publisher (bench/contract_publisher.py) sends every contract topic at 1 kHz
with deterministic values, so losses and reordering are visible exactly.

The bag writer on a full disk: a real, small tmpfs (``tmpfs()``, skipped where
mounting is not permitted), the bag read back by ``mcap`` and ``rosbags``.
The recorder process on a full disk is a row of test/faults/test_disk_full.py.
"""

import errno
import json
import os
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
from eha_control.bag.writer import BagWriteError, BagWriter, RESERVE_NAME, typestore
from recording import PUBLISHER, start_recorder, tmpfs
from rosproc import Proc

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
TOPICS = ('/eha/piston', '/eha/load_pressure', '/eha/spool', '/eha/valve_command',
          '/eha/ftdotc_node/state', '/eha/sim/truth', '/clock')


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
    # 0.2 s mid-run.  A publisher depth of 10 loses samples *in the publisher*
    # in such a freeze (its reliable history is full of unacknowledged samples;
    # no sequence gap reaches the subscriber), and so it did under a loaded
    # machine's scheduling in the SIGTERM run (9 of 1000): both publish with the
    # contract's depth, 1000 (nodes/common.py PUBLISH_QOS)
    pub = publish(ros_env, tmp_path, n / 1000, '--depth', '1000', wait=False)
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


def _policies(pid: int) -> dict:
    """Return {thread id: scheduling policy} of a process (/proc/<pid>/task/*/stat field 41)."""
    out = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            stat = (task / 'stat').read_text()
        except OSError:
            continue                       # a thread that ended meanwhile
        out[int(task.name)] = int(stat.rsplit(')', 1)[1].split()[38])
    return out


def test_recorder_started_at_sched_fifo_runs_below_the_loop(tmp_path, ros_env, procs):
    """Started under chrt -f (a launcher at SCHED_FIFO), every recorder thread is SCHED_OTHER."""
    probe = subprocess.run(['chrt', '-f', '10', 'true'], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f'SCHED_FIFO refused here ({probe.stderr.strip()}): nothing to lower')
    bag = tmp_path / 'bag'
    rec = Proc(['chrt', '-f', '10', sys.executable, '-m', 'eha_control.nodes.recorder_node',
                '--ros-args', '-p', f'bag:={bag}'], ros_env, tmp_path / 'recorder.log')
    procs.append(rec)
    rec.wait_for('recording 11 topics', 30)
    policies = _policies(rec.p.pid)
    assert len(policies) > 1                                  # the DDS threads are there
    assert set(policies.values()) == {os.SCHED_OTHER}, policies
    assert 'now SCHED_OTHER' in rec.log.read_text()
    assert rec.stop() == 0, rec.log.read_text()


# -- the writer on a full disk -----------------------------------------------------

def _piston(k: int) -> bytes:
    """Return a CDR JointState whose position is k (so every message is identifiable)."""
    ts = typestore()
    t = ts.types['builtin_interfaces/msg/Time'](k // 1000, (k % 1000) * 1_000_000)
    msg = ts.types['sensor_msgs/msg/JointState'](
        ts.types['std_msgs/msg/Header'](t, ''), ['piston'], np.array([float(k)]),
        np.array([], dtype=float), np.array([], dtype=float))
    return bytes(ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def _fill(path: Path) -> None:
    """Write a file until the file system is full (another writer of the disk)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            os.write(fd, b'x' * 4096)
    except OSError as exc:
        assert exc.errno == errno.ENOSPC, exc
    finally:
        os.close(fd)


def _write_until_full(w: BagWriter, start: int = 0, limit: int = 200_000):
    """Write piston messages until the writer refuses; return (messages accepted, error)."""
    for k in range(start, limit):
        try:
            w.write('/eha/piston', k * 1_000_000 + 1, _piston(k))
        except BagWriteError as exc:
            return k + 1, exc       # the message that failed is kept too
    raise AssertionError(f'{limit} messages fitted: the disk never filled')


def _positions_mcap(mcap: Path, seekable: bool = True):
    with open(mcap, 'rb') as f:
        reader = (make_reader(f, decoder_factories=[DecoderFactory()]) if seekable else
                  NonSeekingReader(f, decoder_factories=[DecoderFactory()]))
        out = []
        try:
            for _, _, _, msg in reader.iter_decoded_messages(log_time_order=False):
                out.append(msg.position[0])
        except EndOfFile:
            pass
    return out


@pytest.mark.parametrize('who', ['itself', 'another-writer'])
def test_writer_on_a_full_disk_closes_with_every_accepted_message(who, tmp_path):
    """ENOSPC from the kernel: one-line error, the bag complete and readable, nothing lost."""
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        bag = disk / 'bag'
        w = BagWriter(bag, metadata={'scenario': 'full'})
        w.add_topic('/eha/piston', 'sensor_msgs/msg/JointState')
        start = 0
        if who == 'another-writer':     # the disk fills under the bag: 0 bytes free
            for start in range(500):
                w.write('/eha/piston', start * 1_000_000 + 1, _piston(start))
            start += 1
            _fill(disk / 'filler')
        n, exc = _write_until_full(w, start)
        assert exc.errno == errno.ENOSPC
        assert str(exc) == f'cannot write bag {bag}: [Errno 28] No space left on device'
        with pytest.raises(BagWriteError, match='the bag failed before'):
            w.write('/eha/piston', n * 1_000_000 + 1, _piston(n))   # refused, not kept
        w.close()
        assert sorted(p.name for p in bag.iterdir()) == ['bag.mcap', 'metadata.yaml']
        assert w.counts == {'/eha/piston': n}
        # independent readers: every accepted message, in order, the summary present
        assert _positions_mcap(bag / 'bag.mcap') == [float(k) for k in range(n)]
        with AnyReader([bag], default_typestore=typestore()) as r:
            assert r.message_count == n
            assert sum(1 for _ in r.messages()) == n
        run = read_run(bag)
        assert run.info.closed and run.metadata['scenario'] == 'full'
        print(f'FULL DISK ({who}): {n} messages kept, '
              f'{(bag / "bag.mcap").stat().st_size} bytes')


@pytest.mark.parametrize('room', ['for-the-summary', 'for-nothing'])
def test_writer_without_its_reserve_loses_only_the_open_chunk(room, tmp_path, monkeypatch):
    """
    The reserve lost (disabled here): one-line error, every complete chunk readable.

    for-nothing: another writer takes at once what cutting a failed write frees.
    """
    from eha_control.bag import writer
    monkeypatch.setattr(writer.BagWriter, '_release_reserve',
                        lambda self: setattr(self, '_closing', True))
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        if room == 'for-nothing':
            cut = writer._File.cut
            fills = iter(range(1000))

            def cut_and_fill(self):
                cut(self)
                _fill(disk / f'filler{next(fills)}')
            monkeypatch.setattr(writer._File, 'cut', cut_and_fill)
        bag = disk / 'bag'
        # for-nothing: many chunks, so the summary needs more than the last page's slack
        w = BagWriter(bag, chunk_bytes=512 if room == 'for-nothing' else 64 * 1024)
        w.add_topic('/eha/piston', 'sensor_msgs/msg/JointState')
        for k in range(500):
            w.write('/eha/piston', k * 1_000_000 + 1, _piston(k))
        w.flush()                     # these 500 are a complete chunk
        _fill(disk / 'filler')
        n, _ = _write_until_full(w, 500)
        with pytest.raises(BagWriteError) as info:
            w.close()
        msg = str(info.value)
        assert '\n' not in msg and f'cannot write bag {bag}' in msg, msg
        assert 'metadata.yaml not written' in msg, msg
        assert ('last complete chunk' if room == 'for-nothing' else 'file is complete') in msg
        assert not (bag / 'metadata.yaml').exists()
        kept = _positions_mcap(bag / 'bag.mcap', seekable=room == 'for-the-summary')
        assert 500 <= len(kept) < n and kept == [float(k) for k in range(len(kept))]
        counts = recover(bag, tmp_path / 'recovered')
        assert counts == {'/eha/piston': len(kept)}
        print(f'NO RESERVE ({room}): {len(kept)} of {n} messages kept')


def test_writer_drops_an_open_chunk_bigger_than_its_reserve_and_counts_it(
        tmp_path, monkeypatch):
    """A chunk that does not fit even into the freed reserve: dropped, counted, bag closed."""
    from eha_control.bag import writer
    chunk = 400 * 1024      # a reserve for the summary only (~128 kB), not for the chunk
    monkeypatch.setattr(writer, 'RESERVE_BASE', writer.RESERVE_BASE - (2 * chunk + 16 * 1024))
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        bag = disk / 'bag'
        w = BagWriter(bag, chunk_bytes=chunk, chunk_seconds=60.0)
        w.add_topic('/eha/piston', 'sensor_msgs/msg/JointState')
        n, _ = _write_until_full(w)
        _fill(disk / 'filler')      # another writer takes what cutting the failed chunk freed
        w.close()
        kept = _positions_mcap(bag / 'bag.mcap')
        assert w.dropped > 0 and len(kept) == n - w.dropped
        assert kept == [float(k) for k in range(len(kept))]
        assert w.counts == {'/eha/piston': len(kept)}
        with AnyReader([bag], default_typestore=typestore()) as r:
            assert r.message_count == len(kept) and sum(1 for _ in r.messages()) == len(kept)


def test_writer_on_a_disk_full_at_the_start_leaves_nothing(tmp_path):
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        _fill(disk / 'filler')
        with pytest.raises(BagWriteError, match='nothing was recorded'):
            BagWriter(disk / 'bag')
        assert not (disk / 'bag').exists()


def test_writer_keeps_the_free_space_it_is_told_to(tmp_path):
    """keep_free: the writer stops as on ENOSPC while that much is still free."""
    with tmpfs(tmp_path / 'disk', '1m') as disk:
        w = BagWriter(disk / 'bag', keep_free=300 * 1024)
        w.add_topic('/eha/piston', 'sensor_msgs/msg/JointState')
        n, exc = _write_until_full(w)
        assert exc.errno == errno.ENOSPC and 'are kept free' in str(exc)
        st = os.statvfs(disk)
        assert st.f_bavail * st.f_frsize >= 300 * 1024 - 2 * 64 * 1024   # checked per chunk
        w.close()
        assert not (disk / 'bag' / RESERVE_NAME).exists()
        assert _positions_mcap(disk / 'bag' / 'bag.mcap') == [float(k) for k in range(n)]


# -- a lab's driver: best effort, and topics outside the contract --------------------

LAB_DRIVER = r'''
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Float64
n = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node('lab_driver')
piston = node.create_publisher(JointState, '/eha/piston', qos_profile_sensor_data)
oil = node.create_publisher(Temperature, '/lab/oil_temperature',
                            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
cell = node.create_publisher(Float64, '/eha/load_cell', qos_profile_sensor_data)
end = time.monotonic() + 30
while time.monotonic() < end and min(p.get_subscription_count() for p in (piston, oil, cell)) < 1:
    time.sleep(0.02)
print('matched', [p.get_subscription_count() for p in (piston, oil, cell)], flush=True)
t0 = time.monotonic()
for k in range(n):
    js = JointState(name=['piston'], position=[float(k)])
    js.header.stamp.sec, js.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
    piston.publish(js)
    cell.publish(Float64(data=float(k)))
    if k % 10 == 0:
        oil.publish(Temperature(temperature=40.0 + k / 1000, variance=0.1))
    time.sleep(max(0.0, t0 + (k + 1) * 1e-3 - time.monotonic()))
oil.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
time.sleep(0.5)
print('published', n, flush=True)
'''


def test_recorder_follows_a_best_effort_driver_and_records_extra_topics(
        tmp_path, ros_env, procs):
    """Sensor-data QoS is recorded best effort; extra topics of any type recorded raw."""
    import yaml
    n = 2000
    bag = tmp_path / 'bag'
    # 10 contract topics without /clock, 2 extra
    rec = start_recorder(bag, ros_env, tmp_path, procs, topics=12, record_clock='false',
                         extra_topics="['/lab/oil_temperature','load_cell']")
    script = tmp_path / 'lab_driver.py'
    script.write_text(LAB_DRIVER)
    drv = subprocess.run([sys.executable, str(script), str(n)], env=ros_env,
                         capture_output=True, text=True, timeout=120)
    assert drv.returncode == 0 and 'published' in drv.stdout, drv.stdout + drv.stderr
    assert 'matched [1, 1, 1]' in drv.stdout, drv.stdout
    time.sleep(0.3)
    assert rec.stop(signal.SIGINT) == 0, rec.log.read_text()
    log = rec.log.read_text()
    assert '/eha/piston: subscribed best effort, as its publishers offer' in log

    run = read_run(bag)
    stats = run.recorder
    assert stats['reliability']['/eha/piston'] == 'best_effort'
    assert stats['reliability']['/eha/load_cell'] == 'best_effort'
    assert stats['reliability']['/lab/oil_temperature'] == 'reliable'
    # offered vs recorded: every message between the first and the last received
    # is either in the bag or counted as a drop
    for topic in ('/eha/piston', '/eha/load_cell'):
        got = (run.topic(topic).joint('piston') if topic == '/eha/piston'
               else None)
        count = run.info.counts[topic]
        assert count == stats['counts'][topic] and count > n // 2, (topic, count)
        if got is not None:
            span = int(got[-1] - got[0]) + 1
            assert stats['drops'][topic] == span - count, (topic, stats)
            assert np.all(np.diff(got) > 0)
        print(f'{topic}: offered {n}, recorded {count}, drops counted {stats["drops"][topic]}')
    assert run.info.counts['/lab/oil_temperature'] == n // 10
    assert run.info.topics['/lab/oil_temperature'] == 'sensor_msgs/msg/Temperature'
    assert run.info.topics['/eha/load_cell'] == 'std_msgs/msg/Float64'
    assert '/eha/spool' not in run.info.topics        # never published: not in the bag
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy'
    offered = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
               for t in meta['topics_with_message_count']}
    assert offered['/eha/piston'][0]['reliability'] == 'best_effort'
    assert offered['/lab/oil_temperature'][0]['reliability'] == 'reliable'
    assert len(offered['/eha/piston']) == 1                         # one publisher
    # independent readers decode the extra types from the bag's own definitions
    mcounts, last = read_with_mcap(bag / 'bag.mcap')
    assert mcounts['/lab/oil_temperature'] == n // 10
    assert last['/lab/oil_temperature'].temperature == pytest.approx(40.0 + (n - 10) / 1000)
    counts, _ = read_with_rosbags(bag)
    assert counts == run.info.counts


def test_recorder_refuses_a_bad_extra_topic(tmp_path, ros_env):
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.recorder_node', '--ros-args',
                        '-p', f'bag:={tmp_path / "bag"}', '-p', "extra_topics:=['a b']"],
                       env=ros_env, capture_output=True, timeout=60, text=True)
    assert p.returncode == 2, p.stderr
    assert "extra_topics" in p.stderr + p.stdout and 'must be a topic name' in p.stderr + p.stdout
    assert not (tmp_path / 'bag').exists()
