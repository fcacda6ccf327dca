# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The simulated rig as a ROS 2 node: ``ros2 run eha_control sim_node``.

It plays the part of a valve driver: publishes the contract's measurements
(piston, load_pressure, spool, all stamped with their sample time) and its
ground truth on ``sim/truth``, and applies the command of ``valve_command``.

Parameters: ``rig`` (name in config/rigs or a YAML path), ``rig_overrides``
(JSON of dotted keys), ``seed``, ``noise``, ``rate_hz`` (1000), ``initial_position``
(m, the piston at rest there at t = 0), ``duration``
(s of simulated time, 0 = run until stopped), ``loop`` (realtime by default, as
a driver; lockstep for eha demo and the tests), ``command_timeout`` (the driver
rule), all declared in nodes/settings.py.  Topics are relative names in the
node's namespace, ``/eha`` unless ``-r __ns:=/rig3`` moves it:

* ``lockstep``: publishes ``/clock`` and the measurement set stamped t_k, waits
  for the command whose header.stamp is t_k, then advances one period:
  deterministic, as fast as the controller answers.  A set with no answer is
  re-sent every ``resend_period`` s (so the order in which nodes start does
  not matter).  The rig starts once ``wait_for_subscribers`` subscribers
  listen to the piston topic (``wait_timeout`` s at most).
* ``realtime``: a thread sleeping to absolute deadlines samples the rig every
  period on the wall clock and applies the latest command (held); a command
  older than ``command_timeout`` s is replaced by the safe value 0 V.

A NaN or out-of-range command is never applied: a throttled warning names it
and the safe (or clipped) value is used.
"""

import collections
import dataclasses
import json
import sys
import threading
import time

from eha_control import contract
from eha_control.control.model import NominalModel
from eha_control.control.params import validate
from eha_control.nodes import parameters
from eha_control.nodes.common import (COMMAND_SUB_QOS, fluid_pressure, joint_state,
                                      joint_value, PUBLISH_QOS, seconds_to_ns, stamp_ns)
from eha_control.nodes.settings import SIM_SPEC
from eha_control.nodes.rt import (apply_realtime, below_loop, LoopTimer,
                                  middleware_threads, PolledSubscriptions, RealtimeOptions,
                                  realtime_interpreter, SafePointCollector)
from eha_sim.params import load_rig
from eha_sim.rig import Rig, RigDiverged


CATCH_UP = 0.1      # s: the longest pause of the loop the rig integrates (6 ms of RK4 here)


def driver_rule(now: float, received, answered_ns: int, newest_ns: int, timeout: float) -> str:
    """
    Return why the valve must be nulled now, or '' (docs/topic-contract.md, the driver rule).

    A command is fresh while it arrived at most ``timeout`` s ago (steady clock)
    and answers a set at most ``timeout`` s older than the newest one the driver
    sent: a controller resumed after a freeze (SIGSTOP/SIGCONT) first answers
    the old set it was stepping, and that answer must not move the valve.
    """
    if received is None:
        return 'no command yet'
    if now - received > timeout:
        return f'no command for {1e3 * (now - received):.1f} ms (command_timeout ' \
               f'{1e3 * timeout:g} ms)'
    if newest_ns - answered_ns > timeout * 1e9:
        return f'the command answers a set {1e-6 * (newest_ns - answered_ns):.1f} ms old ' \
               f'(command_timeout {1e3 * timeout:g} ms)'
    return ''


def nominal_model(base: NominalModel, overrides) -> NominalModel:
    """Return ``base`` with the ``model.*`` values of ``overrides``; refuse another key."""
    names = {f'model.{f.name}' for f in dataclasses.fields(NominalModel)}
    for key in overrides:
        if key not in names:
            raise ValueError(f'nominal_model: {key!r} is not a model parameter '
                             f'(the keys are {", ".join(sorted(names))})')
    return dataclasses.replace(base, **{k[len('model.'):]: float(v)
                                        for k, v in overrides.items()})


class SimNode:
    """Wraps a ``Rig`` in publishers and a command subscription."""

    def __init__(self, node):
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import FluidPressure, JointState
        self.node = node
        for name in parameters.declare(node, SIM_SPEC, ('realtime.',)):
            node.get_logger().warning(f'parameter {name} is not a parameter of sim_node: ignored')
        parameters.refuse_unknown(node)
        p = validate(parameters.current(node, SIM_SPEC), SIM_SPEC)
        self.realtime = RealtimeOptions.from_params(
            {k: v for k, v in p.items() if k.startswith('realtime.')})
        self.collect = SafePointCollector()
        self.p = p
        rig = load_rig(p['rig'], json.loads(p['rig_overrides'] or '{}'))
        # the truth's Delta is defined against the controller's nominal model, as
        # eha simulate defines it (model.* keys; none: the rig's nominal values)
        nominal = json.loads(p['nominal_model'] or '{}')
        self.rig = Rig(rig, seed=int(p['seed']), noise=bool(p['noise']),
                       nominal=nominal_model(rig.nominal, nominal) if nominal else None)
        self.rig.reset(p['initial_position'])      # at rest there, as eha simulate starts it
        # lockstep latency: each answer reaches the valve delay_samples sets later
        self.pending = collections.deque([0.0] * int(p['delay_samples']))
        self.dt = 1.0 / float(p['rate_hz'])
        self.lockstep = p['loop'] == 'lockstep'
        self.topic = {t: t for t in (         # relative: in the node's namespace
            contract.PISTON, contract.LOAD_PRESSURE, contract.SPOOL, contract.SIM_TRUTH,
            contract.VALVE_COMMAND)}
        self.pub_piston = node.create_publisher(JointState, self.topic[contract.PISTON],
                                                PUBLISH_QOS)
        self.pub_pressure = node.create_publisher(
            FluidPressure, self.topic[contract.LOAD_PRESSURE], PUBLISH_QOS)
        self.pub_spool = node.create_publisher(JointState, self.topic[contract.SPOOL],
                                               PUBLISH_QOS)
        self.pub_truth = node.create_publisher(JointState, self.topic[contract.SIM_TRUTH],
                                               PUBLISH_QOS)
        self.pub_clock = node.create_publisher(Clock, contract.CLOCK, 10) if self.lockstep \
            else None
        self._clock_type = Clock
        # the loop thread takes the commands itself (nodes/rt.py), never the executor
        self.polled = PolledSubscriptions(node)
        self.polled.add(JointState, self.topic[contract.VALVE_COMMAND], COMMAND_SUB_QOS)
        self.lock = threading.Lock()
        self.u = 0.0
        self.u_received = None       # monotonic time of the last command (realtime)
        self.u_stamp = 0             # the stamp of the set it answers
        self.nulled = True           # the driver rule holds the valve at 0 V (realtime)
        self.t_ns = 0                # stamp of the published, unanswered set (lockstep)
        self.last_warning = 0.0
        self.finished = threading.Event()   # the rig reached its duration
        self.done = threading.Event()       # and (lockstep) its last set was answered
        self.steps = 0
        self.missed = 0                  # realtime: missed periods, counted on the stamps
        self.stamp_offset_ns = 0     # realtime: wall-clock stamp of rig time 0
        self.finished_at = None

    # -- commands ------------------------------------------------------------
    def _sanitize(self, value: float) -> float:
        applied, warning = self.rig.sanitize_command(value)
        if warning and time.monotonic() - self.last_warning > 1.0:
            self.last_warning = time.monotonic()
            self.node.get_logger().warning(warning)
        return applied

    def poll(self, timeout: float) -> int:
        """Take the arrived commands (waiting up to timeout); return how many."""
        msgs = self.polled.wait(timeout)
        for _, msg, _ in msgs:
            self.on_command(msg)
        return len(msgs)

    def on_command(self, msg) -> None:
        """Lockstep: the answer to the pending set advances the rig; realtime: hold it."""
        u = self._sanitize(joint_value(msg, 'valve', 'effort'))
        if not self.lockstep:
            with self.lock:
                self.u, self.u_received = u, time.monotonic()
                self.u_stamp = stamp_ns(msg.header.stamp)
            return
        if stamp_ns(msg.header.stamp) != self.t_ns or self.done.is_set():
            return                   # a late or duplicate answer to an older set
        if self.finished.is_set():
            self.done.set()          # the last set is answered (and so recorded)
            return
        if self.pending:
            self.pending.append(u)
            u = self.pending.popleft()
        self.advance(u)
        self.publish()

    # -- the rig -------------------------------------------------------------
    def advance(self, u: float) -> None:
        """Integrate one period with u held; stop at the configured duration."""
        try:
            self.rig.advance(u, self.dt)
        except RigDiverged as exc:
            self.node.get_logger().error(str(exc))
            self.finished.set()
            return
        self.steps += 1
        duration = float(self.p['duration'])
        if duration > 0 and self.rig.t >= duration - 1e-9:
            self.finished.set()
        if self.steps % int(round(0.5 / self.dt)) == 0:
            print(f'sim_node: t = {self.rig.t:.3f} s', file=sys.stderr, flush=True)

    def publish(self) -> None:
        """Publish /clock (lockstep), the measurement set and the truth at the rig's time."""
        t_ns = seconds_to_ns(self.rig.t) + self.stamp_offset_ns
        meas = self.rig.measure()
        truth = self.rig.truth()
        if self.pub_clock is not None:
            clock = self._clock_type()
            clock.clock.sec, clock.clock.nanosec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
            self.pub_clock.publish(clock)
        self.t_ns = t_ns
        # the measurements first: the controller waits for them, not for the truth
        self.pub_piston.publish(joint_state(t_ns, ['piston'], [meas.y]))
        self.pub_pressure.publish(fluid_pressure(t_ns, meas.p_load))
        self.pub_spool.publish(joint_state(t_ns, ['spool'], [meas.spool]))
        self.pub_truth.publish(joint_state(t_ns, contract.SIM_TRUTH_FIELDS,
                                           [truth[k] for k in contract.SIM_TRUTH_FIELDS]))
        self.last_publish = time.monotonic()

    def resend(self) -> None:
        """Lockstep: re-send an unanswered set (a controller that started late)."""
        if not self.done.is_set() and \
                time.monotonic() - self.last_publish > float(self.p['resend_period']):
            self.publish()

    def run_realtime(self) -> None:
        """
        Sample every period on the wall clock (absolute deadlines), command held.

        Between deadlines the loop thread waits for commands on its own wait set.
        """
        period = self.dt
        timer = LoopTimer(period)
        last = timer.deadline
        timeout = float(self.p['command_timeout'])
        duration = float(self.p['duration'])
        while not self.finished.is_set() and self.node.context.ok():
            now, wall_ns = time.monotonic(), time.time_ns()
            with self.lock:
                reason = driver_rule(now, self.u_received, self.u_stamp, self.t_ns, timeout)
                u = 0.0 if reason else self.u
            if bool(reason) != self.nulled:
                self.nulled = bool(reason)
                self.node.get_logger().info(f'valve nulled: {reason}' if reason else
                                            'valve commanded: fresh commands')
            # the plant follows the wall clock: integrate the time really elapsed
            # (a real rig moves on while the computer pauses; capped at 10 periods
            # the rig lagged its stamps: 12 mm after a 23 ms pause at 1 m/s); beyond
            # CATCH_UP the rig pauses too (the watchdog's stale limit is shorter)
            elapsed = min(max(now - last, 0.0), CATCH_UP)
            last = now
            if elapsed > 0:
                self.rig.advance(u, elapsed)
            # the stamp is the sampling instant the rig was advanced to, not the
            # (later) publish: a catch-up after a stall takes a while to integrate
            self.stamp_offset_ns = wall_ns - seconds_to_ns(self.rig.t)
            previous = self.t_ns
            self.publish()
            # as analysis/timing.py counts them in a bag: a gap of g periods
            # (g >= 1.5) is round(g) - 1 missed (eha demo --record off reports it)
            gap = (self.t_ns - previous) / (period * 1e9) if self.steps else 0.0
            if gap >= 1.5:
                self.missed += int(round(gap)) - 1
            self.steps += 1
            if self.steps % int(round(0.5 / period)) == 0:
                print(f'sim_node: t = {self.rig.t:.3f} s', file=sys.stderr, flush=True)
            if duration > 0 and self.rig.t >= duration:
                self.finished.set()
            self.collect()               # the safe point: the set is out
            timer.next()                 # missed deadlines are skipped, not burst
            timer.wait(self.poll)        # commands are taken while waiting


def wait_for_subscribers(sim, ok) -> None:
    """Wait (while ``ok()``) for ``wait_for_subscribers`` readers of the piston topic."""
    wanted = int(sim.p['wait_for_subscribers'])
    deadline = time.monotonic() + float(sim.p['wait_timeout'])
    while ok() and sim.pub_piston.get_subscription_count() < wanted and \
            time.monotonic() < deadline:
        time.sleep(0.05)
    if ok() and sim.pub_piston.get_subscription_count() < wanted:
        sim.node.get_logger().warning(
            f'only {sim.pub_piston.get_subscription_count()} of {wanted} subscribers '
            f"after {sim.p['wait_timeout']} s; starting anyway")


def main(args=None) -> int:
    """Entry point of ``sim_node``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=args)
    realtime_interpreter()
    node = rclpy.create_node('sim_node', namespace=contract.DEFAULT_NAMESPACE,
                             automatically_declare_parameters_from_overrides=True,
                             allow_undeclared_parameters=True)   # refuse_unknown
    try:
        sim = SimNode(node)
    except (ValueError, FileNotFoundError) as exc:   # ParameterError is a ValueError
        node.get_logger().error(str(exc))
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    serving = threading.Event()
    serving.set()

    def serve():        # parameter services only; the loop below does the I/O
        below_loop(None if sim.lockstep else sim.realtime)
        while serving.is_set() and rclpy.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races end the service thread
                return
    # lockstep runs flat out: at SCHED_FIFO it would starve the recorder
    applied = [] if sim.lockstep else apply_realtime(sim.realtime, node.get_logger().warning,
                                                     middleware_threads())
    services = threading.Thread(target=serve, daemon=True)
    services.start()
    node.get_logger().info(f'loop thread: {", ".join(applied) or "no realtime options"}')
    node.get_logger().info(
        f"rig {sim.p['rig']} in a {sim.p['loop']} loop at {sim.p['rate_hz']:g} Hz, "
        f"topics under {node.get_namespace()}")
    try:
        # start only when the controller (and a recorder, if asked for) listen:
        # discovery takes a while, and a lockstep run must not start unrecorded
        wait_for_subscribers(sim, rclpy.ok)
        if sim.lockstep:
            sim.publish()
        if not sim.lockstep and rclpy.ok():
            sim.run_realtime()
        while rclpy.ok() and not sim.done.is_set():
            sim.poll(0.05)
            if sim.lockstep:
                # by the time since the set went out, whatever else arrived: a
                # controller's 0 V between sets is no answer to it
                sim.resend()
            sim.collect()
            if sim.finished.is_set() and not sim.lockstep:
                break
            if sim.finished.is_set() and sim.finished_at is None:
                sim.finished_at = time.monotonic()
            if sim.finished_at is not None and time.monotonic() - sim.finished_at > 2.0:
                break                   # the last set was never answered
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - RCLError: the context went away (SIGINT)
        if rclpy.ok():
            raise
        node.get_logger().info(f'stopping: {exc}')
    finally:
        sim.finished.set()
        serving.clear()
        services.join(timeout=1.0)
        print(f'sim_node: stopped at t = {sim.rig.t:.3f} s after {sim.steps} steps, '
              f'{sim.rig.domain_events} domain events, {sim.missed} missed periods',
              file=sys.stderr, flush=True)
        from rclpy.duration import Duration
        if rclpy.ok():
            for pub in (sim.pub_piston, sim.pub_pressure, sim.pub_spool, sim.pub_truth):
                pub.wait_for_all_acked(Duration(seconds=1.0))   # the recorder gets the tail
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
