# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
eha_control.nodes.rt: polled subscriptions and absolute-deadline loops.

Real rclpy in this process, on its own context and ROS_DOMAIN_ID: the loop
thread takes every message itself while an executor spins the same node in
another thread and never runs the polled callbacks; ``wake`` interrupts a
wait; ``LoopTimer`` skips and counts missed periods instead of bursting.
"""

import os
import random
import threading
import time

import pytest

from eha_control.nodes.rt import LoopTimer, PolledSubscriptions

pytestmark = pytest.mark.ros


@pytest.fixture
def ros():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    domain = random.Random(os.getpid() ^ time.time_ns()).randint(1, 101)
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('rt_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    running = threading.Event()
    running.set()

    def spin():
        while running.is_set():
            executor.spin_once(timeout_sec=0.02)
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    yield node
    running.clear()
    thread.join(2)
    node.destroy_node()
    context.try_shutdown()


def test_polled_subscription_gets_every_message_and_the_executor_none(ros):
    from sensor_msgs.msg import JointState

    from eha_control.nodes.common import joint_state, PUBLISH_QOS, stamp_ns
    polled = PolledSubscriptions(ros)
    index = polled.add(JointState, '/rt_test/x', PUBLISH_QOS)
    assert index == 0
    executor_calls = []
    for sub in polled.subs:          # a callback the executor must never run
        sub.callback = lambda msg: executor_calls.append(msg)
    pub = ros.create_publisher(JointState, '/rt_test/x', PUBLISH_QOS)
    end = time.monotonic() + 10
    while pub.get_subscription_count() < 1:
        assert time.monotonic() < end, 'no discovery'
        time.sleep(0.02)
    n = 300
    for k in range(n):
        pub.publish(joint_state(k * 1000, ['a'], [float(k)]))
        if k % 50 == 0:
            time.sleep(0.01)
    got = []
    end = time.monotonic() + 5
    while len(got) < n and time.monotonic() < end:
        got += polled.wait(0.1)
    stamps = [stamp_ns(m.header.stamp) for _, m, _ in got]
    assert stamps == [k * 1000 for k in range(n)], 'every message, in order'
    assert all(i == 0 for i, _, _ in got)
    assert all(abs(rx - time.time_ns()) < 10e9 for _, _, rx in got)
    time.sleep(0.2)
    assert executor_calls == []
    assert polled.wait(0.0) == []    # nothing left, a poll returns at once
    polled.destroy()
    assert list(ros.subscriptions) == []


def test_wake_interrupts_a_long_wait(ros):
    from sensor_msgs.msg import JointState

    from eha_control.nodes.common import CONTROL_SUB_QOS
    polled = PolledSubscriptions(ros)
    polled.add(JointState, '/rt_test/y', CONTROL_SUB_QOS)
    threading.Timer(0.2, polled.wake).start()
    t0 = time.monotonic()
    assert polled.wait(10.0) == []
    assert 0.15 < time.monotonic() - t0 < 2.0
    polled.destroy()


class FakeClock:
    """A steady clock the test moves: sleeping advances it exactly."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


def test_loop_timer_keeps_absolute_deadlines_and_counts_missed_periods():
    clock, period = FakeClock(), 0.002
    timer = LoopTimer(period, clock=clock, sleep=clock.sleep)
    start = timer.deadline
    for _ in range(20):
        timer.next()
        assert timer.wait() == 0.0
    assert timer.missed == 0 and clock.t == pytest.approx(start + 20 * period)
    assert timer.deadline == pytest.approx(start + 20 * period, abs=1e-12)  # no drift
    clock.t += 4.5 * period               # a stall of four and a half periods
    timer.next()
    assert timer.missed == 3
    assert -period < timer.remaining() <= 0        # at most one late tick, no burst
    assert timer.wait() == pytest.approx(0.5 * period)
    timer.next()
    assert timer.remaining() == pytest.approx(0.5 * period)   # then back on the grid


def test_loop_timer_waits_in_poll_until_the_deadline():
    clock = FakeClock()
    timer = LoopTimer(0.01, clock=clock, sleep=clock.sleep)
    timer.at(clock.t + 0.01)
    timeouts = []

    def poll(timeout):                   # a wait set: a message arrives half-way
        timeouts.append(timeout)
        clock.sleep(timeout / 2 if timeout > 0.004 else timeout)
        return 1

    assert timer.wait(poll) == 0.0
    assert timeouts == pytest.approx([0.01, 0.005, 0.0025]) and clock.t == pytest.approx(100.01)


def test_realtime_options_apply_to_the_loop_thread_only():
    """SCHED_FIFO and affinity on the calling thread; a thread it starts can go back."""
    from eha_control.nodes.rt import apply_realtime, normal_scheduling, RealtimeOptions
    seen, warnings = {}, []

    def loop():
        cpu = sorted(os.sched_getaffinity(0))[-1]
        seen['applied'] = apply_realtime(
            RealtimeOptions(cpus=(cpu,), lock_memory=False, gc='default'), warnings.append)
        seen['policy'] = os.sched_getscheduler(0)
        seen['affinity'] = os.sched_getaffinity(0)

        def child():
            normal_scheduling()
            seen['child'] = os.sched_getscheduler(0)
        t = threading.Thread(target=child)
        t.start()
        t.join()
        seen['cpu'] = cpu

    t = threading.Thread(target=loop)
    t.start()
    t.join()
    if warnings:                                   # not root: the refusal is one line
        assert 'refused' in warnings[0] and 'rtprio' in warnings[0]
        pytest.skip(warnings[0])
    assert seen['policy'] == os.SCHED_FIFO and seen['child'] == os.SCHED_OTHER
    assert seen['affinity'] == {seen['cpu']}
    assert seen['applied'][0] == 'SCHED_FIFO priority 50'
    assert os.sched_getscheduler(0) == os.SCHED_OTHER     # this thread is untouched


def test_realtime_refusals_are_one_warning_and_bad_options_name_the_rule(monkeypatch):
    from eha_control.control.params import ParameterError
    from eha_control.nodes import rt

    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(rt.os, 'sched_setscheduler', refuse)
    warnings = []
    done = rt.apply_realtime(rt.RealtimeOptions(lock_memory=False, gc='default'),
                             warnings.append)
    assert done == [] and len(warnings) == 1
    assert 'SCHED_FIFO priority 50 refused (Operation not permitted)' in warnings[0]
    for bad, text in ((dict(policy='deadline'), 'realtime.policy'),
                      (dict(priority=0), 'must be an integer 1..99'),
                      (dict(cpus=(4096,)), 'must be CPUs this process may use'),
                      (dict(gc='off'), 'realtime.gc')):
        with pytest.raises(ParameterError, match=text):
            rt.RealtimeOptions(**bad)
