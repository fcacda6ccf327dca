# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The fault suite: bad input and node faults, one table row each, real processes.

``NODE_FAULTS``: a running ``ftdotc_node`` (its own process, its own
ROS_DOMAIN_ID) fed by an in-process fake driver (``Bench.driver``), or by a
real ``sim_node``; each row is ``(name, node parameters, function)`` where the
function injects the fault through the ``Bench`` helpers and asserts the
expected outcome.  It returns what it measured (time to the safe command,
commands lost), which the test prints as ``FAULT <name>: {...}`` (run with
``-s`` to see it; docs/reliability.md tabulates it).

``DISK_FULL``: the recorder (alone, or under ``eha demo``) writing into a
small tmpfs until it is full; each row is ``(name, tmpfs size, function)``,
the function gets the mount point and asserts the outcome (exit code, one
line, the bag read back by ``mcap`` and ``rosbags`` up to the fault).

``BAD_INPUT``: command lines a careless user types, each with the exit code
and the one line it must print (never a traceback).

A new fault is a function of a few lines and one row in a table.
"""

import gc
import json
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from rosproc import node_args, Proc
from test_demo import _processes_of_domain
from test_nodes import Listener
from test_recorder import PUBLISHER, tmpfs

pytestmark = pytest.mark.ros

ACTIVATE, DEACTIVATE = 3, 4          # lifecycle_msgs/msg/Transition ids


# -- the bench ---------------------------------------------------------------

class Driver:
    """A fake valve driver: publishes measurement sets from a thread at about 1 kHz."""

    def __init__(self, listener, stamp=None, rate=1000.0):
        from sensor_msgs.msg import FluidPressure, JointState

        from eha_control.nodes.common import PUBLISH_QOS
        import rclpy
        self.node = rclpy.create_node('fake_driver', context=listener.context)
        self.pubs = (self.node.create_publisher(JointState, '/eha/piston', PUBLISH_QOS),
                     self.node.create_publisher(FluidPressure, '/eha/load_pressure',
                                                PUBLISH_QOS),
                     self.node.create_publisher(JointState, '/eha/spool', PUBLISH_QOS))
        self.period = 1.0 / rate
        self.stamp = stamp or (lambda k: time.time_ns())   # k -> stamp in ns
        self.k = 0
        self.sent = []                  # (monotonic, stamp ns)
        self.running = threading.Event()
        self.alive = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        from eha_control.nodes.common import fluid_pressure, joint_state
        while self.alive:
            if not self.running.wait(0.05):
                continue
            t_ns = self.stamp(self.k)
            self.k += 1
            self.pubs[0].publish(joint_state(t_ns, ['piston'], [0.0]))
            self.pubs[1].publish(fluid_pressure(t_ns, 1.0e5))
            self.pubs[2].publish(joint_state(t_ns, ['spool'], [0.0]))
            self.sent.append((time.monotonic(), t_ns))
            time.sleep(self.period)

    def matched(self, timeout=20.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(p.get_subscription_count() >= 1 for p in self.pubs):
                return True
            time.sleep(0.05)
        return False

    def close(self):
        self.alive = False
        self.thread.join(5)
        self.node.destroy_node()


class Bench:
    """A running ftdotc_node, a listener (commands, diagnostics) and service clients."""

    def __init__(self, tmp_path, env, procs, params=()):
        self.tmp_path, self.env, self.procs = tmp_path, env, procs
        self.listener = Listener(env)
        self.node = self.listener.node
        self.ctl = node_proc('ftdotc_node', env, tmp_path / 'ctl.log', *params)
        procs.append(self.ctl)
        self.ctl.wait_for('active', 30)
        self.driver = None

    def start_driver(self, stamp=None):
        self.driver = Driver(self.listener, stamp)
        assert self.driver.matched(), self.log()
        self.driver.running.set()
        return self.driver

    def log(self) -> str:
        return self.ctl.log.read_text(errors='replace')

    def call(self, srv_type, name, request, timeout=10.0):
        """Call a service of ftdotc_node; return the response (None on timeout)."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return None
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                time.sleep(0.01)
            return future.result() if future.done() else None
        finally:
            self.node.destroy_client(client)

    def transition(self, transition_id):
        """Raw ChangeState request (no client-side check, as ros2 service call sends it)."""
        from lifecycle_msgs.srv import ChangeState
        req = ChangeState.Request()
        req.transition.id = transition_id
        resp = self.call(ChangeState, '/eha/ftdotc_node/change_state', req)
        return None if resp is None else resp.success

    def state(self):
        from lifecycle_msgs.srv import GetState
        resp = self.call(GetState, '/eha/ftdotc_node/get_state', GetState.Request())
        return None if resp is None else resp.current_state.label

    def parameter(self, name):
        from rcl_interfaces.srv import GetParameters
        resp = self.call(GetParameters, '/eha/ftdotc_node/get_parameters',
                         GetParameters.Request(names=[name]))
        return None if resp is None else resp.values[0]

    def commands_since(self, t):
        return [(tc, u) for tc, u in list(self.listener.commands) if tc > t]

    def wait(self, predicate, timeout=10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.02)
        return False

    def wait_nonzero(self, n=200, since=0.0, timeout=20.0):
        ok = self.wait(lambda: sum(1 for _, u in self.commands_since(since) if u != 0.0) >= n,
                       timeout)
        assert ok, ('the loop never commanded', self.log()[-1500:])

    def error_seen(self, text, since_index=0) -> bool:
        return any(level == 2 and text in msg
                   for level, msg in list(self.listener.diagnostics)[since_index:])

    def close(self):
        if self.driver is not None:
            self.driver.running.clear()
            self.driver.close()
        self.listener.close()


def node_proc(module, env, log, *params):
    return Proc(node_args(module, *params), env, log)


def first_safe_after(bench, t):
    """Seconds from t to the first 0 V command after it (None if none)."""
    safe = [tc for tc, u in bench.commands_since(t) if u == 0.0]
    return None if not safe else safe[0] - t


# -- node faults -------------------------------------------------------------

def invalid_lifecycle_requests(b):
    """Activate while active, deactivate twice: refused, and the node keeps serving."""
    b.start_driver()
    b.wait_nonzero()
    assert b.transition(ACTIVATE) is False, b.log()[-1500:]
    assert b.transition(ACTIVATE) is False, b.log()[-1500:]
    assert b.state() == 'active', b.log()[-1500:]
    assert b.parameter('u_max') is not None, 'parameter service dead'
    t0 = time.monotonic()
    assert b.transition(DEACTIVATE) is True, b.log()[-1500:]
    assert b.transition(DEACTIVATE) is False
    assert b.transition(DEACTIVATE) is False
    assert b.state() == 'inactive'
    assert b.parameter('u_max').double_value > 0.0
    time.sleep(0.3)
    after = b.commands_since(t0)
    safe = [i for i, (_, u) in enumerate(after) if u == 0.0]
    assert safe and all(u == 0.0 for _, u in after[safe[0]:]), after[-5:]   # and stays
    assert 'refused' in b.log()
    # and it can be activated again
    t1 = time.monotonic()
    assert b.transition(ACTIVATE) is True
    b.wait_nonzero(n=50, since=t1)
    return {'time_to_safe_s': first_safe_after(b, t0),
            'nonzero_after_safe': sum(1 for _, u in after[safe[0]:] if u != 0.0)}


def non_finite_controller_output(b):
    """Overflow the law with a finite but absurd supply pressure (1e300): a named fault, 0 V."""
    d = b.start_driver()
    assert b.wait(lambda: b.error_seen('non-finite controller output'), 20), b.log()[-1500:]
    t_first = d.sent[0][0]
    time.sleep(0.3)
    u = [c for _, c in b.commands_since(t_first)]
    assert len(u) > 20 and all(c == 0.0 for c in u)
    assert 'non-finite controller output: ' in b.log()
    return {'commands': len(u), 'nonzero': sum(1 for c in u if c != 0.0)}


def stamp_glitch(offset_s, first, last, every=1, zero_during=True, text='stamp glitch'):
    """
    Stamps of sets k in [first, last] (every ``every``-th) are offset by offset_s.

    A single bad set may be overtaken by the next one before the loop takes it
    (then it never reaches the observer either), so a glitch lasts a few sets.
    """

    def stamp(k):
        glitch = first <= k <= last and (k - first) % every == 0
        return time.time_ns() + (int(offset_s * 1e9) if glitch else 0)

    def fault(b):
        d = b.start_driver(stamp)
        b.wait_nonzero(n=200)
        assert b.wait(lambda: len(d.sent) > last + 200, 30)
        t_glitch = d.sent[first][0]
        t_end = d.sent[last][0]
        time.sleep(0.2)
        assert b.error_seen(text), (b.listener.diagnostics[-5:], b.log()[-1500:])
        # the glitched sets never reach the observer: it resumes over the gap
        # (or restarts, if a loaded machine made the gap longer than reset_after)
        assert 'measurements sound again' in b.log().split(text)[-1], b.log()[-1500:]
        to_safe = first_safe_after(b, t_glitch)
        during = [u for t, u in b.commands_since(t_glitch + to_safe) if t < t_end]
        assert b.wait(lambda: sum(1 for _, u in b.commands_since(t_end + 0.05) if u) >= 50,
                      10), ('no recovery', b.log()[-1500:])
        after = [u for t, u in b.commands_since(t_end + 0.05)]
        assert max((abs(u) for u in after), default=0.0) <= 10.0
        if zero_during:           # stamps ahead of the clock: no control while they last
            assert during and all(u == 0.0 for u in during), during[:20]
        return {'time_to_safe_s': to_safe,
                'nonzero_during': sum(1 for u in during if u != 0.0),
                'commands_during': len(during)}
    return fault


def rig_killed(mode, stale=0.05):
    """SIGKILL a running sim_node: 0 V and ERROR stale within stale_timeout, also in lockstep."""
    def fault(b):
        sim = node_proc('sim_node', b.env, b.tmp_path / 'sim.log', f'loop:={mode}',
                        'wait_for_subscribers:=2')          # the controller and the listener
        b.procs.append(sim)
        b.wait_nonzero(n=300, timeout=60)
        t_kill = time.monotonic()
        sim.p.send_signal(signal.SIGKILL)
        sim.p.wait(5)
        assert b.wait(lambda: first_safe_after(b, t_kill) is not None
                      and b.error_seen('stale'), 5), (b.commands_since(t_kill)[-5:],
                                                      b.log()[-1500:])
        to_safe = first_safe_after(b, t_kill)
        time.sleep(0.3)
        # from the first 0 V on, nothing else (lockstep sends it once: the rig waits)
        held = [u for t, u in b.commands_since(t_kill) if t >= t_kill + to_safe]
        assert held and all(u == 0.0 for u in held), held[:10]
        # stale after stale_timeout (steady clock), 0 V at the next check; the rest is
        # scheduling of three processes on a loaded machine and this listener's queue
        # (measured 151 ms once under gdb with one core busy); a send blocked on the
        # dead peer, the defect this guards against, took about 1 s (reliability.md)
        assert to_safe <= stale + 0.3, to_safe
        return {'time_to_safe_s': to_safe, 'stale_timeout_s': stale,
                'nonzero_after_safe': sum(1 for u in held if u != 0.0)}
    return fault


class NanBurstDriver(Driver):
    """A driver whose piston value is NaN for the sets ``nan(k)`` says (else 0.0)."""

    def __init__(self, listener, nan):
        self.nan = nan
        super().__init__(listener)

    def _run(self):
        from eha_control.nodes.common import fluid_pressure, joint_state
        while self.alive:
            if not self.running.wait(0.05):
                continue
            t_ns = time.time_ns()
            y = float('nan') if self.nan(self.k) else 0.0
            self.k += 1
            self.pubs[0].publish(joint_state(t_ns, ['piston'], [y]))
            self.pubs[1].publish(fluid_pressure(t_ns, 1.0e5))
            self.pubs[2].publish(joint_state(t_ns, ['spool'], [0.0]))
            self.sent.append((time.monotonic(), t_ns))
            time.sleep(self.period)


def watchdog_latches(bursts=8, cycle=150, burst=20):
    """
    Alternate NaN bursts and sound sets: the watchdog latches after latch_faults.

    Each burst of ``burst`` NaN sets is followed by ``cycle - burst`` sound ones;
    the first burst is a single short fault (control resumes); the fifth entry
    within watchdog.latch_window latches: 0 V and ERROR "latched" while sound
    sets keep coming, until deactivate + activate.  The bursts start only once
    the loop commands (on a loaded machine it may take a while to get there).
    """
    armed = {}

    def nan(k):
        start = armed.get('start')
        return start is not None and start <= k < start + bursts * cycle \
            and (k - start) % cycle < burst

    def fault(b):
        d = b.driver = NanBurstDriver(b.listener, nan)
        assert d.matched(), b.log()
        d.running.set()
        b.wait_nonzero(n=200)
        start = armed['start'] = len(d.sent) + 10
        end = start + bursts * cycle
        assert b.wait(lambda: len(d.sent) > end + 300, 60)
        t_first = d.sent[start][0]
        t_second = d.sent[start + cycle][0]
        t_end = d.sent[end][0]
        latched = b.wait(lambda: b.error_seen('latched'), 5)
        assert latched, (b.listener.diagnostics[-5:], b.log()[-1500:])
        # a single short fault resumes: control between the first and second burst
        between = [u for t, u in b.commands_since(t_first + 0.05) if t < t_second]
        assert any(u != 0.0 for u in between), b.log()[-1500:]
        time.sleep(0.3)
        after = [u for _, u in b.commands_since(t_end + 0.05)]
        assert len(after) > 50 and all(u == 0.0 for u in after), after[:20]
        assert 'latched after 5 faults' in b.log()
        # the explicit reset: deactivate + activate resumes control on sound sets
        assert b.transition(DEACTIVATE) is True, b.log()[-1500:]
        t_reset = time.monotonic()
        assert b.transition(ACTIVATE) is True, b.log()[-1500:]
        b.wait_nonzero(n=50, since=t_reset)
        assert 'latch reset by activate' in b.log()
        return {'zero_commands_while_latched': len(after),
                'nonzero_while_latched': sum(1 for u in after if u != 0.0)}
    return fault


def second_commander(b):
    """Another node publishes the command topic: the controller latches at 0 V and names it."""
    import rclpy
    from sensor_msgs.msg import JointState

    from eha_control.nodes.common import joint_state, PUBLISH_QOS
    b.start_driver()
    b.wait_nonzero()
    rogue = rclpy.create_node('rogue_commander', context=b.listener.context)
    pub = rogue.create_publisher(JointState, '/eha/valve_command', PUBLISH_QOS)
    t0 = time.monotonic()
    try:
        ok = b.wait(lambda: b.error_seen('second commander'), 20)
        assert ok, (b.listener.diagnostics[-3:], b.log()[-1500:])
        t_seen = time.monotonic()
        for _ in range(20):
            pub.publish(joint_state(time.time_ns(), ['valve'], effort=[7.77]))
            time.sleep(0.01)
        time.sleep(0.2)
        ours = [u for _, u in b.commands_since(t_seen) if u != 7.77]
        assert len(ours) > 50 and all(u == 0.0 for u in ours), ours[:10]
        assert 'second commander: 1 other publisher(s) on the command topic: /rogue_commander' \
            in b.log()
    finally:
        rogue.destroy_node()
    return {'time_to_detect_s': t_seen - t0, 'nonzero_after': sum(1 for u in ours if u)}


def twin_controller(b):
    """Start a second ftdotc_node of the same name (red team: never detected): both latch."""
    b.start_driver()
    b.wait_nonzero()
    twin = node_proc('ftdotc_node', b.env, b.tmp_path / 'twin.log', 'u_max:=10.0', NO_LATCH)
    b.procs.append(twin)
    t0 = time.monotonic()
    try:
        ok = b.wait(lambda: 'second commander: 1 other publisher(s)' in b.log(), 30)
        assert ok, b.log()[-1500:]
        t_seen = time.monotonic()
        # named as this node's twin, or unnamed while discovery has not yet told the
        # twin's name (a loaded machine): latched either way
        assert ('/eha/ftdotc_node (another node of this name)' in b.log()
                or '_NODE_NAME_UNKNOWN_' in b.log()), b.log()[-1500:]
    finally:
        twin.stop()
    return {'time_to_detect_s': t_seen - t0}


# The fake driver publishes from the test process: on a loaded machine it can
# stall past stale_timeout, and five such stale entries in 10 s latch.  Rows whose
# subject is neither staleness nor latching turn the latch off (NO_LATCH); the
# rows that test those keep it.
NO_LATCH = 'watchdog.latch_faults:=0'
NODE_FAULTS = [
    # (name, extra ftdotc_node parameters, inject-and-check function)
    ('rig-killed-lockstep', ('loop:=lockstep',), rig_killed('lockstep')),
    ('rig-killed-realtime', (), rig_killed('realtime')),
    ('invalid-lifecycle-requests', ('u_max:=10.0', NO_LATCH), invalid_lifecycle_requests),
    ('non-finite-controller-output', ('model.P_s:=1.0e300', NO_LATCH),
     non_finite_controller_output),
    ('stamps-ahead-0.1s-for-20-sets', ('u_max:=10.0', NO_LATCH), stamp_glitch(0.1, 300, 319)),
    ('stamps-back-20ms-for-20-sets', ('u_max:=10.0', NO_LATCH),
     stamp_glitch(-0.02, 300, 319, zero_during=False)),
    # every other set +1 h: a loop that falls behind takes only the newest set and
    # may see several sound sets in a row and resume between glitches; what it
    # guarantees is the named fault, the restart and bounded commands; the latch
    # is off here (it is what the next row tests: five such resumes would latch)
    ('stamps-interleaved-plus-1h', ('u_max:=10.0', NO_LATCH),
     stamp_glitch(3600.0, 300, 500, 2, zero_during=False)),
    ('watchdog-latches-after-5-nan-bursts', ('u_max:=10.0',), watchdog_latches()),
    ('second-commander-latches', ('u_max:=10.0', NO_LATCH), second_commander),  # at once
    ('twin-controller-latches', ('u_max:=10.0', NO_LATCH), twin_controller),
]


@pytest.mark.parametrize('name,params,fault', NODE_FAULTS, ids=[f[0] for f in NODE_FAULTS])
def test_node_fault(name, params, fault, tmp_path, ros_env, procs):
    bench = Bench(tmp_path, ros_env, procs, params)
    try:
        measured = fault(bench)
    finally:
        bench.close()
    assert bench.ctl.p.poll() is None or bench.ctl.p.returncode == 0, bench.log()[-2000:]
    print(f'FAULT {name}: {json.dumps(measured)}')


def test_a_failing_service_thread_commands_the_safe_value_and_stops(ros_env):
    """Exceptions out of the executor are logged; if they persist, 0 V and the loop stops."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from eha_control.nodes import ftdotc_node
    listener = Listener(ros_env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    driver = node = executor = None
    try:
        # in this process: no realtime options (they would schedule, lock and
        # freeze the collector of the whole pytest process)
        from rclpy.parameter import Parameter
        node = ftdotc_node.FtdotcNode(context=context, parameter_overrides=[
            Parameter('realtime.policy', value='other'),
            Parameter('realtime.lock_memory', value=False),
            Parameter('realtime.gc', value='default')])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        assert node.change(1).name == 'SUCCESS'          # configure
        assert node.change(ACTIVATE).name == 'SUCCESS'
        driver = Driver(listener)
        assert driver.matched()
        driver.running.set()
        stop = threading.Event()
        loop = threading.Thread(target=node.spin, args=(executor, stop), daemon=True)
        loop.start()
        end = time.monotonic() + 20
        while time.monotonic() < end and sum(1 for _, u in listener.commands if u) < 100:
            time.sleep(0.02)
        assert sum(1 for _, u in listener.commands if u) >= 100

        def broken():
            raise RuntimeError('injected executor fault')
        t0 = time.monotonic()
        node.create_timer(0.01, broken)
        loop.join(5)
        assert not loop.is_alive() and stop.is_set() and node.interface_lost
        time.sleep(0.2)
        after = [(t, u) for t, u in listener.commands if t > t0]
        assert after and after[-1][1] == 0.0, after[-3:]
        print('FAULT executor-thread-exceptions: '
              + json.dumps({'time_to_safe_s': [t for t, u in after if u == 0.0][0] - t0}))
    finally:
        if driver is not None:
            driver.close()
        listener.close()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        # collect the rclpy objects here: a later fork (flake8's process pool) that
        # garbage-collects them segfaults
        node = executor = None
        gc.collect()


# -- a full disk ---------------------------------------------------------------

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
    assert [p for p in _processes_of_domain(env['ROS_DOMAIN_ID']) if str(out) in p[1]] == []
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


# -- bad input ---------------------------------------------------------------

BAD_NODE_PARAMS = [
    # (node module, parameters, the line it must log)
    ('ftdotc_node', ('gains.a3:=.inf',), 'gains.a3 = inf violates the rule: must be finite'),
    ('ftdotc_node', ('observer.beta2:=.nan',), 'observer.beta2 = nan violates the rule'),
    ('ftdotc_node', ('reference.amplitude:=.nan',),
     'reference.amplitude = nan violates the rule: must be finite'),
    ('ftdotc_node', ('watchdog.max_stamp_jump:=0.5',), 'watchdog.max_stamp_jump = 0.5'),
    # used before configure (tracebacks from rclpy's timer and topic-name checks)
    ('ftdotc_node', ('diagnostics_rate:=-1',),
     'parameter diagnostics_rate = -1 violates the rule: must be a finite number > 0'),
    ('ftdotc_node', ('watchdog.latch_faults:=-1',),
     'parameter watchdog.latch_faults = -1 violates the rule: must be an integer >= 0'),
    ('ftdotc_node', ('watchdog.latch_window:=0.0',),
     'parameter watchdog.latch_window = 0.0 violates the rule: must be a finite number > 0'),
    # red team: no watchdog, an absurd command range, the command on a measurement topic
    ('ftdotc_node', ('watchdog.stale_timeout:=1e9',),
     'watchdog.stale_timeout = 1000000000.0 violates the rule: must be in (0, 10] s'),
    ('ftdotc_node', ('u_max:=1e300',), 'u_max = 1e+300 violates the rule: must be in (0, 1000]'),
    ('ftdotc_node', ('io.command.topic:=/eha/piston',),
     "io.command.topic = '/eha/piston' violates the rule: must not be a measurement topic"),
    ('sim_node', ('command_timeout:=.nan',), 'command_timeout = nan violates the rule'),
    ('sim_node', ('command_timeout:=-1.0',),
     'command_timeout = -1.0 violates the rule: must be a finite number > 0'),
    ('sim_node', ('rate_hz:=.inf',), 'rate_hz = inf violates the rule: must be finite'),
    ('sim_node', ('resend_period:=.nan',), 'resend_period = nan violates the rule'),
    ('sim_node', ('duration:=-5.0',), 'duration = -5.0 violates the rule: must be >= 0'),
    ('sim_node', ('rig_overrides:=[1]',), 'rig_overrides = [1] violates the rule'),
]


# (file content, the line ftdotc_node must log): a file that sets nothing for
# the node would start it on the default gains without a word
BAD_PARAMS_FILES = [
    (b'', 'no section for /eha/ftdotc_node'),
    (b'5\n', 'a parameter file is a mapping of node names'),
    (bytes(range(128, 256)), 'not a YAML parameter file'),
    (b'/eha/ftdotc_nod:\n  ros__parameters:\n    u_max: 5.0\n', 'no section for /eha/ftdotc_node'),
    (None, 'cannot be read (No such file or directory)'),
]


@pytest.mark.parametrize('content,text', BAD_PARAMS_FILES,
                         ids=['empty', 'scalar', 'binary', 'misnamed', 'missing'])
def test_a_params_file_that_sets_nothing_for_the_node_refuses_to_start(
        content, text, tmp_path, ros_env):
    path = tmp_path / 'params.yaml'
    if content is not None:
        path.write_bytes(content)
    out = subprocess.run([*node_args('ftdotc_node'), '--params-file', str(path)], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    log = out.stdout + out.stderr
    assert out.returncode == 2 and text in log and str(path) in log, log[-2000:]
    assert 'Traceback' not in log and len(log.strip().splitlines()) == 1, log


@pytest.mark.parametrize('module,params,text', BAD_NODE_PARAMS,
                         ids=[' '.join(c[1]) for c in BAD_NODE_PARAMS])
def test_bad_node_parameters_refuse_to_start(module, params, text, ros_env):
    out = subprocess.run(node_args(module, *params), env=ros_env, capture_output=True,
                         text=True, timeout=60)
    log = out.stdout + out.stderr
    assert out.returncode == 2, log[-2000:]
    assert text in log and 'Traceback' not in log, log[-2000:]


# recorder_node parameters (bag:= is added, in the test's directory): the line it must log
BAD_RECORDER_PARAMS = [
    (('queue_depth:=-5',),
     'parameter queue_depth = -5 violates the rule: must be an integer >= 1'),
    (('chunk_bytes:=0',), 'parameter chunk_bytes = 0 violates the rule'),
    (('flush_period:=-1.0',), 'parameter flush_period = -1.0 violates the rule'),
]


@pytest.mark.parametrize('params,text', BAD_RECORDER_PARAMS,
                         ids=[' '.join(c[0]) for c in BAD_RECORDER_PARAMS])
def test_bad_recorder_parameters_refuse_to_start_and_leave_no_bag(
        params, text, ros_env, tmp_path):
    bag = tmp_path / 'bag'
    out = subprocess.run(node_args('recorder_node', f'bag:={bag}', *params), env=ros_env,
                         capture_output=True, text=True, timeout=60)
    log = out.stdout + out.stderr
    assert out.returncode == 2, log[-2000:]
    assert text in log and 'Traceback' not in log, log[-2000:]
    assert len([ln for ln in log.splitlines() if ln.strip()]) == 1, log
    assert not bag.exists(), list(bag.iterdir())


# (file name, YAML text, text of the one-line error): a scenario file a user wrote
BAD_SCENARIO_FILES = [
    ('syntax', 'duration: [1\nrig: paper\n', 'syntax.yaml: not valid YAML'),
    ('alist', '- duration: 1\n', 'alist.yaml: must be a mapping of scenario keys, not a list'),
    ('ctrl5', 'controller: 5\n', 'ctrl5.yaml: controller must be a mapping'),
    ('norig', 'rig: nosuch\n', "norig.yaml: rig 'nosuch' not found"),
    ('badol', 'open_loop: {type: sine}\n', 'badol.yaml: open_loop lacks the key'),
    ('typo', 'duraton: 1\n', "typo.yaml: unknown scenario key 'duraton'"),
    ('rigtypo', 'rig_overrides: {friction: {columb: 1}}\n',
     "rigtypo.yaml: unknown rig key 'rig.friction.columb'"),
    ('dur0', 'duration: 0\n', 'dur0.yaml: duration = 0 must be finite'),
    # red team: a scenario at 1e9 Hz ran for minutes; YAML 1.1 reads 1.0e9 as a string
    ('rate1e9', 'control_rate: 1.0e9\n',
     "rate1e9.yaml: control_rate = 1e+09 must be a number in (0, 10000] Hz (the rig's"),
]


BAD_INPUT = [
    # (eha arguments, exit code, text of the one-line error on stderr)
    (('simulate', '--set', 'controller.gains.a3=.inf', '--set', 'duration=0.1'), 2,
     'gains.a3 = inf violates the rule: must be finite'),
    (('simulate', '--set', 'controller.gains.a1=.nan', '--set', 'duration=0.1'), 2,
     'gains.a1 = nan violates the rule'),
    # --set keys that match nothing (they used to run the default scenario, exit 0)
    (('simulate', '--set', 'durration=0.5'), 2, "unknown scenario key 'durration'"),
    (('simulate', '--set', 'controler.gains.a1=1e6'), 2, "unknown scenario key 'controler'"),
    (('simulate', '--set', 'rig.friction.columb=800'), 2,
     "unknown rig key 'rig.friction.columb'"),
    (('simulate', '--set', 'foo=1'), 2, "unknown scenario key 'foo'"),
    (('simulate', '--set', 'open_loop.omeg=1'), 2, "unknown scenario key 'open_loop.omeg'"),
    # values outside their rule (ZeroDivisionError, MemoryError, OverflowError, ...)
    *[(('simulate', '--set', f'duration={v}'), 2, f'duration = {shown} must be finite')
      for v, shown in (('0', '0'), ('0.0005', '0.0005'), ('1e9', '1e+09'), ('.inf', 'inf'),
                       ('-1', '-1'), ('.nan', 'nan'))],
    (('simulate', '--set', 'control_rate=0'), 2, 'control_rate = 0 must be a number in (0, '),
    (('simulate', '--set', 'noise="false"'), 2, "noise = 'false' must be a boolean"),
    (('simulate', '--set', 'seed=x'), 2, "seed = 'x' must be an integer"),
    (('simulate', '--set', 'rig.noise.power.y=-1', '--set', 'noise=true'), 2,
     'rig.noise.power.y = -1'),
    # found by fuzzing --set (test_fuzz.py): YAML errors, non-names and rig values of the
    # wrong type were tracebacks; a rig that diverges was a RigDiverged traceback
    (('simulate', '--set', 'duration=[1'), 2,
     "--set 'duration=[1': the value is not valid YAML (expected ',' or ']'"),
    (('simulate', '--set', 'x=!!python/object 1'), 2, 'the value is not valid YAML'),
    (('simulate', '--set', '=5'), 2, "--set '=5': the key '' must be a dotted name"),
    (('simulate', '--set', 'rig.friction=5'), 2,
     "rig key 'rig.friction' is a section (breakaway, coulomb, v_smooth, v_stribeck), "
     'not a value: 5'),
    (('simulate', '--set', 'rig.plant.m=null'), 2, 'rig.plant.m = None must be a finite number'),
    (('simulate', '--set', 'rig.friction.coulomb=1e400'), 2,
     'rig.friction.coulomb = inf must be a finite number'),
    (('simulate', '--set', 'controller.observer.kappa2=-2'), 2,
     'parameter observer.kappa2 = -2 violates the rule: alpha_2(r) must be class K'),
    (('simulate', '--set', 'rig.plant.m=0.001', '--set', 'duration=0.05'), 1,
     'eha simulate: error: rig state became non-finite at t = '),
    (('check-driver', '--rate', '0'), 2, '--rate 0 must be finite and > 0'),
    (('demo', '--duration', '0'), 2, 'duration = 0 must be finite'),
    (('demo', '--duration', '-1'), 2, 'duration = -1 must be finite'),
    (('demo', '--duration', '1e9'), 2, 'duration = 1e+09 must be finite'),
    # a bad choice, a value of the wrong type, an unknown argument: argparse's own
    # errors, one line naming the argument, the value and the choices or the type
    *[(argv, 2, f"eha {argv[0]}: error: argument {argv[-2]}: invalid choice: 'nosuch' "
                "(choose from 'ftdotc', 'lemma1', 'ofcdr', 'eso', 'pid'" + more)
      for argv, more in ((('simulate', '--controller', 'nosuch'), ", 'identification')"),
                         (('demo', '--controller', 'nosuch'), ", 'identification')"),
                         (('tune', '--controller', 'nosuch'), ')'),       # trackers only
                         (('compare-controllers', '--controllers', 'nosuch'), ')'))],
    (('demo', '--loop', 'nosuch'), 2,
     "eha demo: error: argument --loop: invalid choice: 'nosuch' (choose from 'lockstep', "
     "'realtime')"),
    (('robustness', '--controllers', 'ftdotc,nosuch'), 2,
     "eha robustness: error: unknown controller 'nosuch'; allowed: ftdotc, lemma1, ofcdr"),
    (('robustness', '--rig', 'nosuch'), 2, "--rig nosuch: not a rig of the box, nor a rig"),
    (('check-driver', '--rate', 'fast'), 2,
     "eha check-driver: error: argument --rate: invalid float value: 'fast'"),
    (('simulate', '--durration', '3'), 2,
     'eha simulate: error: unrecognized arguments: --durration 3'),
    (('simulate', '--set'), 2, 'eha simulate: error: argument --set: expected one argument'),
    (('tune',), 2, 'eha tune: error: the following arguments are required: --controller'),
    (('nosuch',), 2, "eha: error: argument COMMAND: invalid choice: 'nosuch' (choose from"),
    # --out that cannot be written: one line (simulate prints its result first)
    (('simulate', '--set', 'duration=0.05', '--out', 'afile'), 2, 'afile'),
    (('simulate', '--set', 'duration=0.05', '--out', '/proc/eha_out'), 2, '/proc/eha_out'),
    (('demo', '--duration', '0.05', '--out', 'afile'), 2, 'afile'),
    # bad scenario files (written by the test from BAD_SCENARIO_FILES)
    *[(('simulate', '--scenario', f'{name}.yaml'), 2, text)
      for name, _, text in BAD_SCENARIO_FILES],
    # the error blames where the key came from: the file, not an unrelated --set
    (('simulate', '--scenario', 'rigtypo.yaml', '--set', 'rig.friction.coulomb=1'), 2,
     "rigtypo.yaml: unknown rig key 'rig.friction.columb'"),
    (('simulate', '--scenario', 'dur0.yaml', '--set', 'duration=0.001'), 2,
     '--set: duration = 0.001 must be finite'),
    # red team: the option named; no absurd "did you mean" for a key of another kind
    (('robustness', '--seed', '-5'), 2, "argument --seed: '-5' must be an integer >= 0"),
    # red team: a parameter file with ros__parameters: 5 was a traceback
    (('simulate', '--params', 'params5.yaml'), 2,
     "ros__parameters must be a mapping of names to values, not 5"),
    (('identify', '--plan', 'params5.yaml'), 2, '--plan params5.yaml exists'),
]


@pytest.mark.parametrize('argv,rc,text', BAD_INPUT, ids=[' '.join(c[0]) for c in BAD_INPUT])
def test_bad_input_is_one_line(argv, rc, text, ros_env, tmp_path):
    (tmp_path / 'afile').write_text('a file where a directory is expected\n')
    for name, content, _ in BAD_SCENARIO_FILES:
        (tmp_path / f'{name}.yaml').write_text(content)
    (tmp_path / 'params5.yaml').write_text('/**/ftdotc_node:\n  ros__parameters: 5\n')
    out = subprocess.run([sys.executable, '-m', 'eha_control', *argv], env=ros_env,
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == rc, (out.stdout[-1000:], out.stderr[-2000:])
    assert text in out.stderr and 'Traceback' not in out.stderr, out.stderr[-2000:]
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr


# -- recorded runs -------------------------------------------------------------

def test_lockstep_bag_replays_exactly(tmp_path, ros_env):
    """Safe commands on exit carry rig time; the replay ignores commands outside it."""
    import numpy as np

    from eha_control import contract
    from eha_control.analysis.replay import replay, replay_params
    from eha_control.bag import read_run
    out = subprocess.run([sys.executable, '-m', 'eha_control', 'demo', '--duration', '0.5',
                          '--json', '--out', str(tmp_path / 'run')], env=ros_env,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-3000:]
    bag = json.loads(out.stdout)['bag']
    run_ = read_run(bag)
    meas, cmd = run_.topic(contract.PISTON), run_.topic(contract.VALVE_COMMAND)
    lo, hi = meas.stamp_ns.min(), meas.stamp_ns.max()
    assert np.all((cmd.stamp_ns >= lo) & (cmd.stamp_ns <= hi + 1)), 'command off rig time'
    res = replay(run_, replay_params(run_))
    assert res['notes'] == []
    for name in ('v_hat', 'd2_hat', 'd3_hat'):
        row = res['summary'][name]
        assert row['max_abs_diff_vs_recorded'] <= 1e-9 * max(1.0, row['rms_recorded']), name
    # a bag recorded before the fix: a 0 V command stamped with the wall clock
    cmd.stamp_ns = np.append(cmd.stamp_ns, time.time_ns())
    cmd.receive_ns = np.append(cmd.receive_ns, cmd.receive_ns[-1])
    for k in cmd.fields:
        cmd.fields[k] = np.append(cmd.fields[k], 0.0)
    res = replay(run_, replay_params(run_))
    assert res['notes'] and 'ignored 1 valve command' in res['notes'][0]
    assert res['summary']['v_hat']['max_abs_diff_vs_recorded'] <= 1e-9 * max(
        1.0, res['summary']['v_hat']['rms_recorded'])
    # the README's form of --set is accepted, as is the short one
    for key in ('controller.observer.lambda2', 'observer.lambda2'):
        done = subprocess.run([sys.executable, '-m', 'eha_control', 'replay-observer', bag,
                               '--set', f'{key}=600', '--json'], env=ros_env,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        assert json.loads(done.stdout)['overrides'] == {'observer.lambda2': 600}


# -- bags a user hands to the analysis -------------------------------------------

def _short_cut_bag(tmp_path, duration=0.3, frac=0.5):
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration, seed=8), bag)
    data = next(bag.glob('*.mcap')).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * frac)])
    return cut


def test_analyze_of_a_short_truncated_bag_reports_without_plots(
        tmp_path, capsys, monkeypatch):
    """A plot numpy cannot draw ("Too many bins" once) must not lose the whole analysis."""
    from eha_control import cli
    from eha_control.analysis import plots

    def undrawable(*_args, **_kwargs):
        raise ValueError('Too many bins for data range. Cannot create 3 finite-sized bins.')

    monkeypatch.setattr(plots, 'plot_run', undrawable)
    cut = _short_cut_bag(tmp_path)
    assert cli.main(['analyze', str(cut), '--out', str(tmp_path / 'o'), '--json']) == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)
    assert 'plots skipped (Too many bins' in captured.err
    assert res['bag']['truncated'] and 'J' in res and res['plots'] == []
    assert (tmp_path / 'o' / 'report.md').is_file()


def test_compare_warns_about_runs_it_cannot_rank(tmp_path, capsys):
    """Different scenarios or durations, and truncated bags, are named, one line per run."""
    from eha_control import cli
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    for name, scenario, duration in (('a', 'paper_tracking', 1.0), ('b', 'paper_noise', 1.0),
                                     ('c', 'paper_tracking', 0.6), ('e', 'paper_tracking', 1.0)):
        write_trajectory_bag(synthetic_trajectory(duration, seed=3), tmp_path / name,
                             metadata={'scenario': scenario})
    data = next((tmp_path / 'a').glob('*.mcap')).read_bytes()
    (tmp_path / 'd.mcap').write_bytes(data[:int(len(data) * 0.6)])
    bags = [str(tmp_path / n) for n in ('a', 'b', 'c', 'd.mcap', 'e')]
    assert cli.main(['compare', *bags, '--out', str(tmp_path / 'cmp'), '--no-plots']) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if 'warning' in line]
    assert len(err) == 3, err
    assert any(' b: scenario paper_noise (the first run: paper_tracking)' in e for e in err)
    assert any(' c: duration 0.599 s (the first run: 0.999 s)' in e for e in err)
    assert any(' d.mcap: ' in e and 'incomplete bag: ' in e for e in err)
    assert 'warning: b: scenario paper_noise' in (tmp_path / 'cmp' / 'compare.md').read_text()


# -- security hygiene: a bag is data from elsewhere ------------------------------

@pytest.mark.parametrize('entry', ['ABS', '../outside/outside.mcap', 'sub/../../outside/o.mcap'])
def test_bag_metadata_paths_outside_the_bag_are_refused(entry, tmp_path, capsys):
    """metadata.yaml used to make ``eha analyze`` read an MCAP file anywhere."""
    import yaml

    from eha_control import cli
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    write_trajectory_bag(synthetic_trajectory(0.3, seed=2), tmp_path / 'bag')
    write_trajectory_bag(synthetic_trajectory(0.3, seed=2), tmp_path / 'outside')
    outside = next((tmp_path / 'outside').glob('*.mcap'))
    (tmp_path / 'outside' / 'o.mcap').write_bytes(outside.read_bytes())
    outside.rename(tmp_path / 'outside' / 'outside.mcap')
    for f in (tmp_path / 'bag').glob('*.mcap'):
        f.unlink()                      # nothing but the listed file could be read
    meta_path = tmp_path / 'bag' / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    listed = str(tmp_path / 'outside' / 'outside.mcap') if entry == 'ABS' else entry
    meta['rosbag2_bagfile_information']['relative_file_paths'] = [listed]
    meta_path.write_text(yaml.safe_dump(meta))
    assert cli.main(['analyze', str(tmp_path / 'bag'), '--out', str(tmp_path / 'o'),
                     '--no-plots']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and repr(listed) in err[0], err
    assert ('is absolute' if entry == 'ABS' else 'points outside the bag directory') in err[0]


def test_recorder_node_imports_a_graph_type_only_from_the_allow_list(tmp_path, ros_env, procs):
    """Red team: extra_topics imported <pkg>.msg for any type name read off the graph."""
    from lifecycle_msgs.msg import State
    from test_recorder import start_recorder
    rec = start_recorder(tmp_path / 'bag', ros_env, tmp_path, procs, topics=12,
                         extra_topics="['/eha/other']")
    listener = Listener(ros_env)
    try:
        pub = listener.node.create_publisher(State, '/eha/other', 10)
        pub.publish(State(id=1, label='unconfigured'))
        rec.wait_for("/eha/other: not recorded: message type 'lifecycle_msgs/msg/State' "
                     "(topic /eha/other) refused: package 'lifecycle_msgs' is not one of the "
                     'allowed', 30)
    finally:
        listener.close()
    assert rec.stop(signal.SIGINT) == 0


def test_replay_node_imports_message_modules_only_from_the_allow_list(tmp_path, ros_env):
    from eha_control.bag.writer import BagWriter
    from eha_control.nodes.common import allowed_msg_class
    from sensor_msgs.msg import JointState
    assert allowed_msg_class('sensor_msgs/msg/JointState') is JointState
    for bad, rule in (('os/msg/Path', "package 'os' is not one of the allowed"),
                      ('lifecycle_msgs/msg/State', "package 'lifecycle_msgs' is not one"),
                      ('sensor_msgs/msg/__loader__', 'not of the form pkg/msg/Name'),
                      ('../x/msg/Y', 'not of the form'), ('sensor_msgs/msg/Nope', 'has no Nope')):
        with pytest.raises(ValueError, match=re.escape(rule)):
            allowed_msg_class(bad)
    with BagWriter(tmp_path / 'bag') as w:      # a bag whose schema names another package
        w.add_topic('/eha/other', 'lifecycle_msgs/msg/State')
        w.write('/eha/other', 1000, bytes([0, 1, 0, 0, 3, 0, 0, 0, 2, 0, 0, 0, 97, 0]))
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
                        '-p', f'bag:={tmp_path / "bag"}'], env=ros_env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2, p.stderr[-2000:]
    assert "'lifecycle_msgs/msg/State' (topic /eha/other) refused" in p.stderr + p.stdout
    assert 'Traceback' not in p.stderr


def test_a_live_set_of_an_unknown_name_names_it_and_the_nearest():
    """The nodes name the typo (rclpy's own refusal reads "undeclared parameter(s): []")."""
    import rclpy
    from rclpy.parameter import Parameter

    from eha_control.nodes.sim_node import SimNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.Random(time.time_ns()).randint(20, 39))
    try:
        node = rclpy.create_node('sim_node', namespace='/unknown', context=context,
                                 automatically_declare_parameters_from_overrides=True,
                                 allow_undeclared_parameters=True)
        SimNode(node)
        typo, = node.set_parameters([Parameter('command_timeot', value=0.1)])
        assert not typo.successful
        assert typo.reason == ('command_timeot: not a parameter of sim_node '
                               '(did you mean command_timeout?)')
        assert not node.has_parameter('command_timeot')
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('command', ['replay-observer', 'identify'])
def test_a_truncated_bag_is_named_by_every_command_that_reads_one(tmp_path, capsys, command):
    """replay-observer and identify said nothing about the messages a cut bag lost."""
    from eha_control import cli
    cut = _short_cut_bag(tmp_path, duration=2.0, frac=0.6)
    args = ['--out', str(tmp_path / 'model.yaml')] if command == 'identify' else ['--json']
    cli.main([command, str(cut), *args])          # identify may then refuse the fit itself
    err = capsys.readouterr().err
    assert f'eha {command}: warning: {cut}: ' in err and 'TRUNCATED' in err, err


def test_recorder_node_names_an_unknown_name_of_a_live_set_too(tmp_path):
    """recorder_node calls refuse_unknown after its last declaration (extra_topics)."""
    import rclpy
    from rclpy.parameter import Parameter

    from eha_control.nodes.recorder_node import Recorder

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=random.Random(time.time_ns()).randint(20, 39))
    try:
        node = rclpy.create_node('recorder_node', namespace='/unknown', context=context,
                                 parameter_overrides=[Parameter('bag',
                                                                value=str(tmp_path / 'bag'))],
                                 automatically_declare_parameters_from_overrides=True,
                                 allow_undeclared_parameters=True)
        rec = Recorder(node)
        typo, = node.set_parameters([Parameter('extra_topic', value=['/x'])])
        assert not typo.successful
        assert typo.reason == ('extra_topic: not a parameter of recorder_node '
                               '(did you mean extra_topics?)')
        assert not node.has_parameter('extra_topic')
        rec.close()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
