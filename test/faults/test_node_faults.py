# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Node faults, one table row each, on a running ftdotc_node (its own process and domain).

The node is fed by the bench's fake driver (``Bench.driver``) or by a real
``sim_node``.  Each row of ``NODE_FAULTS`` is ``(name, node parameters,
function)``; the function injects the fault through the ``Bench`` helpers and
asserts the expected outcome.  It returns what it measured (time to the safe
command, commands lost), which the test prints as ``FAULT <name>: {...}`` (run
with ``-s``; docs/reliability.md tabulates it).  A new fault is a function of a
few lines and one row.
"""

import gc
import json
import signal
import threading
import time

import pytest

from faultbench import ACTIVATE, Bench, DEACTIVATE, Driver, first_safe_after, node_proc
from spinning import Listener

pytestmark = pytest.mark.ros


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
