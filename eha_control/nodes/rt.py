# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Hot-path I/O for 1 kHz loops in rclpy: ROS only for I/O, as ros2_control does.

rclpy's executors cost a few hundred microseconds of Python per callback
(wait-set rebuild, task wrapping), and ``rclpy.experimental.EventsExecutor``
spun in a background thread starves the other Python threads here (measured
in Jazzy 7.1.6: the main thread never ran again).  A loop thread that owns its
measurement subscriptions instead waits on one reused rcl wait set and takes
the messages itself:

* ``PolledSubscriptions``: subscriptions created through the public
  ``Node.create_subscription`` (so remapping, QoS events and the graph work as
  usual) in a callback group the executor never executes, so the executor
  neither waits on them nor takes their messages; ``wait(timeout)`` returns
  every message that arrived, with its receive time; ``wake()`` interrupts a
  wait from another thread (shutdown, lifecycle transitions).
* ``LoopTimer``: absolute deadlines on the steady clock, periodic
  (``t0 + k * period``; a late tick does not burst, missed periods are
  skipped and counted) or set; every loop of the package waits with it.

The executor keeps serving parameters, lifecycle services and timers in its
own thread; publishing from the loop thread is allowed.  Only
``_rclpy.WaitSet`` (the binding every rclpy executor uses) is not public API.
"""

import ctypes
from dataclasses import dataclass
import gc
import os
import sys
import threading
import time
import traceback
from typing import Callable, List, Optional, Sequence, Tuple

from rclpy.callback_groups import CallbackGroup
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from eha_control.control.params import ParameterError


class _NeverExecuted(CallbackGroup):
    """A callback group whose entities no executor runs: the loop thread takes them."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        return None


def _ignore(*_args) -> None:
    return None


class PolledSubscriptions:
    """Subscriptions whose messages one loop thread takes from a reused wait set."""

    def __init__(self, node):
        self.node = node
        self.group = _NeverExecuted()
        self.subs = []
        self.guard = node.create_guard_condition(_ignore, callback_group=self.group)
        self._wait_set = None
        self._pointers = []

    def add(self, msg_type, topic: str, qos, raw: bool = False) -> int:
        """Subscribe; return the index that ``wait`` reports for its messages."""
        sub = self.node.create_subscription(msg_type, topic, _ignore, qos,
                                            callback_group=self.group, raw=raw)
        self.subs.append(sub)
        self._wait_set = None
        return len(self.subs) - 1

    def replace(self, index: int, msg_type, topic: str, qos, raw: bool = False) -> None:
        """Subscribe anew at ``index`` (other QoS); the old subscription's queue is dropped."""
        self.node.destroy_subscription(self.subs[index])
        self.subs[index] = self.node.create_subscription(msg_type, topic, _ignore, qos,
                                                         callback_group=self.group, raw=raw)
        self._wait_set = None

    def _build(self) -> None:
        self._wait_set = _rclpy.WaitSet(len(self.subs), 1, 0, 0, 0, 0,
                                        self.node.context.handle)
        self._pointers = [s.handle.pointer for s in self.subs]

    def wait(self, timeout: float, info: bool = False) -> List[Tuple[int, object, int]]:
        """
        Wait up to ``timeout`` s (0: poll) for messages.

        Return ``[(index, message, receive time ns)]`` in arrival order per
        subscription (with ``info``: the middleware's message-info dict in place
        of the receive time); empty on timeout or ``wake``.
        """
        if self._wait_set is None:
            self._build()
        ws = self._wait_set
        ws.clear_entities()
        for s in self.subs:
            ws.add_subscription(s.handle)
        ws.add_guard_condition(self.guard.handle)
        ws.wait(max(0, int(timeout * 1e9)))
        ready = ws.get_ready_entities('subscription')
        out = []
        if not ready:
            return out
        now = time.time_ns()
        for i, s in enumerate(self.subs):
            if self._pointers[i] not in ready:
                continue
            while True:
                taken = s.handle.take_message(s.msg_type, s.raw)
                if taken is None:
                    break
                out.append((i, taken[0], taken[1] if info else now))
        return out

    def wake(self) -> None:
        """Interrupt a ``wait`` in the loop thread (thread-safe)."""
        self.guard.trigger()

    def destroy(self) -> None:
        """Destroy the subscriptions and the guard condition."""
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.node.destroy_guard_condition(self.guard)
        self.subs = []
        self._wait_set = None


class LoopTimer:
    """
    Absolute deadlines on the steady clock: the one deadline helper of every loop.

    Periodic: ``next()`` advances by one period (t0 + k T, no drift); deadlines
    already more than a period past are skipped and counted in ``missed`` (a
    late loop does not burst).  Or set: ``at(deadline)``, a deadline computed
    elsewhere (1.5 periods after a fresh step, a bag message's time).
    ``wait(poll)`` blocks until the deadline, inside ``poll(timeout)`` when
    given (a wait set taking messages meanwhile), and returns how late it
    returned.  The clock and sleep are
    arguments so that the rules are tested without depending on the machine.
    """

    def __init__(self, period: float = 0.0, start: Optional[float] = None,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        self.period = float(period)
        self.clock, self.sleep = clock, sleep
        self.deadline = clock() if start is None else start
        self.ticks = 0
        self.missed = 0

    def next(self) -> float:
        """Advance to the next deadline; skip (and count) the ones already past."""
        self.deadline += self.period
        self.ticks += 1
        late = self.clock() - self.deadline
        if late > self.period > 0:
            skipped = int(late // self.period)
            self.missed += skipped
            self.deadline += skipped * self.period
        return self.deadline

    def at(self, deadline: float) -> float:
        """Set the deadline."""
        self.deadline = deadline
        return deadline

    def remaining(self) -> float:
        """Seconds to the deadline (negative when late)."""
        return self.deadline - self.clock()

    def wait(self, poll: Optional[Callable[[float], object]] = None) -> float:
        """Block until the deadline (in ``poll`` if given); return how late (s, >= 0)."""
        while True:
            remaining = self.remaining()
            if remaining <= 0:
                return -remaining
            (poll or self.sleep)(remaining)


def serve(executor, stop, context, logger, on_lost: Callable[[], None],
          failures_allowed: int = 5,
          loop: Optional['RealtimeOptions'] = None) -> threading.Thread:
    """
    Spin ``executor`` in a thread just below the loop (``below_loop``) until ``stop`` is set.

    Never dies silently: an exception out of a service or timer callback is
    logged and serving goes on; ``failures_allowed`` in a row mean the node's
    services are lost: ``on_lost()`` (command the safe value, stop the loop).
    """
    def run():
        below_loop(loop)                 # it only serves requests
        failures = 0
        while not stop.is_set():
            try:
                executor.spin_once(timeout_sec=0.05)
                failures = 0
            except Exception as exc:  # noqa: BLE001
                if stop.is_set() or not context.ok():
                    return
                failures += 1
                logger.error(f'service thread: {exc!r} caught ({failures} in a row)\n'
                             + traceback.format_exc())
                if failures >= failures_allowed:
                    logger.error('service thread: lifecycle and parameter services lost; '
                                 'commanding 0 V and stopping')
                    on_lost()
                    return
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


# -- realtime options of a loop thread ---------------------------------------

POLICIES = {'fifo': 'SCHED_FIFO', 'rr': 'SCHED_RR', 'other': 'SCHED_OTHER'}
GC_MODES = ('freeze', 'default')
RT_FIX = ('allow realtime priorities for this user (/etc/security/limits.conf: '
          '"@realtime - rtprio 98" and "@realtime - memlock unlimited", then log in '
          'again) or give the process CAP_SYS_NICE and CAP_IPC_LOCK')


@dataclass(frozen=True)
class RealtimeOptions:
    """How a loop thread runs (``realtime.*`` parameters; ros2_control's defaults)."""

    policy: str = 'fifo'            # fifo, rr or other (normal scheduling)
    priority: int = 50              # 1..99, ros2_control's control_node default
    cpus: Tuple[int, ...] = ()      # CPU affinity of the loop thread; () = any
    lock_memory: bool = True        # mlockall: no page faults in the loop
    gc: str = 'freeze'              # freeze: no collector pauses inside a period

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise ParameterError('realtime.policy', self.policy,
                                 f'must be one of {", ".join(POLICIES)}')
        if not (isinstance(self.priority, int) and 1 <= self.priority <= 99):
            raise ParameterError('realtime.priority', self.priority, 'must be an integer 1..99')
        if self.gc not in GC_MODES:
            raise ParameterError('realtime.gc', self.gc, f'must be one of {", ".join(GC_MODES)}')
        if not isinstance(self.lock_memory, bool):
            raise ParameterError('realtime.lock_memory', self.lock_memory, 'must be true or false')
        usable = sorted(os.sched_getaffinity(0))
        if any(c not in usable for c in self.cpus):
            raise ParameterError('realtime.cpus', list(self.cpus),
                                 f'must be CPUs this process may use: {usable}')

    @classmethod
    def from_params(cls, params) -> 'RealtimeOptions':
        """Take the ``realtime.*`` keys present in ``params``."""
        kw = {f: params[f'realtime.{f}'] for f in cls.__dataclass_fields__
              if f'realtime.{f}' in params and params[f'realtime.{f}'] is not None}
        if 'cpus' in kw:
            cpus = kw['cpus']
            try:
                kw['cpus'] = tuple(int(c) for c in (
                    cpus.replace(',', ' ').split() if isinstance(cpus, str) else cpus))
            except (TypeError, ValueError):
                raise ParameterError('realtime.cpus', cpus, 'must be CPU numbers, comma-separated '
                                     '("" for any)') from None
        return cls(**kw)


def apply_realtime(options: RealtimeOptions, warn, threads: Sequence[int] = ()) -> List[str]:
    """
    Apply ``options`` to the calling thread (memory locking: the process).

    ``threads``: other thread ids to schedule alike (``middleware_threads()``:
    the DDS threads that deliver the loop's samples).

    Returns what was applied, one phrase each; what the OS refuses is one
    ``warn`` line with the reason and the fix, and the loop runs on without it.
    """
    done = []
    if options.policy != 'other':
        policy = getattr(os, POLICIES[options.policy])
        try:
            os.sched_setscheduler(0, policy, os.sched_param(int(options.priority)))
            done.append(f'{POLICIES[options.policy]} priority {options.priority}')
            for tid in threads:
                try:
                    os.sched_setscheduler(tid, policy, os.sched_param(int(options.priority)))
                except OSError:
                    pass             # a thread that ended meanwhile
            if threads:
                done.append(f'{len(threads)} middleware threads too')
        except OSError as exc:
            warn(f'realtime: {POLICIES[options.policy]} priority {options.priority} refused '
                 f'({exc.strerror}); the loop runs at normal priority. Fix: {RT_FIX}')
    if options.cpus:
        os.sched_setaffinity(0, options.cpus)
        done.append(f'CPU {",".join(map(str, options.cpus))}')
    if options.lock_memory:
        # MCL_ONFAULT: lock pages as the loop touches them; without it mlockall
        # pre-faults every mapped page (measured: 51 -> 444 MB RSS per node)
        libc = ctypes.CDLL(None, use_errno=True)
        if (libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0
                or libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0):
            done.append('memory locked')
        else:
            err = ctypes.get_errno()
            warn(f'realtime: mlockall refused ({os.strerror(err)}); page faults may stall '
                 f'the loop. Fix: {RT_FIX}')
    if options.gc == 'freeze':
        # objects alive now (modules, the controller) are never scanned again;
        # automatic collections stop and the loop collects young garbage at
        # its safe point (after the command went out), see collect()
        gc.collect()
        gc.freeze()
        gc.disable()
        done.append('gc frozen')
    return done


def middleware_threads() -> List[int]:
    """
    Return the ids of this process's other threads (call it from the loop thread).

    In a node that runs its loop in the main thread before starting any other,
    these are the middleware's (started by rclpy.init): they deliver the loop's
    samples, and at normal priority they are its latency.
    """
    me = threading.get_native_id()
    try:
        return [int(t) for t in os.listdir('/proc/self/task') if int(t) != me]
    except OSError:
        return []


def below_loop(loop: Optional[RealtimeOptions]) -> None:
    """
    Schedule the calling thread one priority below a realtime loop of its process.

    Every Python thread holds the GIL while it runs.  At normal scheduling a
    service thread can be descheduled holding it (by the recorder, by any
    process) and the loop then waits for the GIL: priority inversion, measured
    as controller periods of 20-35 ms.  One realtime priority below the loop it
    is not descheduled by normal work and hands the GIL over within the switch
    interval.  ``loop`` None (a lockstep loop), normal policy, or a refused
    policy: normal scheduling.
    """
    if loop is None or loop.policy == 'other':
        normal_scheduling()
        return
    try:
        os.sched_setscheduler(0, getattr(os, POLICIES[loop.policy]),
                              os.sched_param(max(1, int(loop.priority) - 1)))
    except OSError:
        normal_scheduling()


def normal_scheduling() -> None:
    """Return the calling thread to normal scheduling (threads inherit the creator's)."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


class SafePointCollector:
    """Collect the youngest generation at a loop's safe point, every ``every`` calls."""

    def __init__(self, every: int = 100):
        self.every, self.calls, self.pauses = every, 0, []

    def __call__(self) -> None:
        if gc.isenabled():
            return                       # automatic collection: nothing to do here
        self.calls += 1
        if self.calls % self.every == 0:
            t0 = time.perf_counter()
            gc.collect(0)
            self.pauses.append(time.perf_counter() - t0)


MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4


def realtime_interpreter(switch_interval: float = 2e-4) -> None:
    """
    Make the GIL change hands quickly between the loop thread and the executor.

    The default switch interval (5 ms) lets a busy thread hold the GIL for five
    control periods.
    """
    sys.setswitchinterval(switch_interval)
