# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The FT-DOTC controller as a managed (lifecycle) node: ``ros2 run eha_control ftdotc_node``.

* start: declares every parameter of the spec (control/spec.py) typed, each with
  its own descriptor (nodes/parameters.py); a value of the wrong type, not
  finite or outside its own bound refuses to start (exit 2, one line).
* configure: validates the set (rules (36) and every rule between values); an
  invalid set fails the transition, logging the parameter, its value and the rule.
* ``ros2 param set`` on a configured node: a live gain (gains.a1 ...) applies
  from the next step, the observer keeps its state; anything else is refused
  with the rule it breaks or "needs reconfigure" (rate_hz, mode, controller, ...).
* activate: resets the observer from the current measurements and starts the loop.
* deactivate, shutdown, error, SIGINT/SIGTERM: command the safe (null) value 0 V.

Loop: ROS only for I/O, as ros2_control does: the period's sequence
(measure, supervise, step, hold, command) is control/loop.py's ``Loop``, the
same the offline simulator runs, and this node its I/O and clock.  The loop
thread takes the three measurement topics itself from one rcl wait set (``nodes/rt.py``:
the executor, in a background thread, serves only the lifecycle and
parameter services and the diagnostics timer; rclpy's executor costs a few
hundred microseconds per callback, which at 3 kHz of measurements missed most
periods and destabilised the loop).  ``loop: realtime`` (default): the
controller steps as soon as a complete new measurement set (three topics, one
stamp) is in, else at the latest at an absolute deadline on the steady clock
1.5 periods after the last step (newest value of each topic); a deadline
without a new sample holds the command.  Missed periods are the gaps between
the stamps it stepped on (``analysis.stats.missed_periods``).  The
controller integrates with the measured stamp interval.  ``loop: lockstep``
(or ``use_sim_time: true``) steps once per complete measurement set with a new
stamp, and answers a re-sent set with the command it already computed.

Supervision is ``control/supervisor.py`` (ROS-free, the same the offline
simulator runs): a stale (``watchdog.stale_timeout``, steady clock, also in
lockstep), non-finite or implausible set (``limits.*``: stroke window, |P_L|
against model P_s, spool against k_e u_max), a stamp glitch or a non-finite
controller output is a named fault: 0 V at the next period, ERROR on
/diagnostics, observer restart or resume by ``watchdog.reset_after``; entries
into faults latch (``watchdog.latch_faults`` within ``watchdog.latch_window``)
until deactivate + activate.  Another publisher on the command topic (the
graph, checked at the diagnostics rate) latches at once.  The command is
always clipped to ±u_max and rate limited (``limits.command_rate``, in the
control core).  ``reference.source: topic``: setpoints (std_msgs/Float64, m) on
``~/reference`` go through the pre-filter (control/reference.py); otherwise the
reference is the configured trajectory, blended in from the measured position
(``reference.start``).
``autostart`` (default true) configures and activates on start, so
``ros2 run eha_control ftdotc_node`` alone runs the controller.  At exit it prints
its own loop figures (nodes/loopstats.py) as one line on stderr,
``ftdotc_node: loop statistics {json}``: how ``eha demo --record off`` measures
a loop without a bag.
"""

import json
import math
import os
import signal
import sys
import threading
import time
import traceback

from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import TransitionCallbackReturn

from eha_control import contract
from eha_control.control import scaling
from eha_control.control.loop import Loop, SystemClock
from eha_control.control.param_files import load_params_file, read_params_tree
from eha_control.control.params import ALL_SPEC, ParameterError, review, typed, validate
from eha_control.control.supervisor import INPUTS, safe_stamp, samples_of
from eha_control.nodes import mapping, parameters
from eha_control.nodes.lifecycle import ACTIVATE, CONFIGURE, DEACTIVATE, ManagedNode
from eha_control.nodes.common import (CONTROL_SUB_QOS, joint_state, LATCHED_QOS,
                                      params_files, PUBLISH_QOS, stamp_ns)
from eha_control.nodes.loopstats import LOOP_STATS_PREFIX, LoopStats
from eha_control.nodes.mapping import command_of
from eha_control.nodes.setpoints import Setpoints
from eha_control.nodes.rt import (apply_realtime, LoopTimer, middleware_threads,
                                  PolledSubscriptions, RealtimeOptions, realtime_interpreter,
                                  SafePointCollector, serve)

SERVICE_FAILURES = 5      # exceptions in a row after which the service thread gives up
LOG_BURST = 20            # watchdog events logged per second at most


class FtdotcNode(ManagedNode):
    """The ROS adapter of control/loop.py's Loop: contract topics in, valve command out."""

    def __init__(self, **kwargs):
        kwargs.setdefault('namespace', contract.DEFAULT_NAMESPACE)   # -r __ns:= moves it
        kwargs['automatically_declare_parameters_from_overrides'] = True   # parameters.declare
        kwargs['allow_undeclared_parameters'] = True        # parameters.refuse_unknown
        super().__init__(contract.CONTROLLER_NODE, **kwargs)
        try:
            foreign = parameters.declare(self)   # typed, each value checked on its own
            self.realtime = RealtimeOptions.from_params(
                {k: self.get_parameter(k).value for k in ALL_SPEC if k.startswith('realtime.')})
        except ParameterError:
            self.destroy_node()
            raise
        for name in foreign:
            self.get_logger().warning(f'parameter {name} is not a parameter of ftdotc_node: '
                                      'ignored')
        rate = self.get_parameter('diagnostics_rate').value
        self.add_pre_set_parameters_callback(parameters.coerce_all)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        parameters.refuse_unknown(self)
        self.loop = None                 # control/loop.py's Loop, built by configure
        self.controller = None           # the loop's controller and supervisor
        self.sup = None
        self.active = False
        self.lockstep = False
        self.lock = threading.Lock()
        self.latest = {}                 # topic -> (stamp_ns, value, monotonic receive)
        self._samples = {}               # the loop's last read of them
        self.stats = None                # LoopStats, built by configure; printed at exit
        self.tick_lock = threading.RLock()   # a step never interleaves with a transition
        io = {k: self.get_parameter(k).value for k in ALL_SPEC if k.startswith('io.')}
        self.chambers = {}               # 'p_a'/'p_b' -> (stamp_ns, Pa): the newest of each
        self.area_ratio = io['io.chambers.area_ratio']
        try:
            self._create_io(io)
        except ParameterError:
            self.destroy_node()
            raise
        self.create_timer(1.0 / float(rate), self._graph_and_diagnostics)
        self.interface_lost = False
        self._log_window = [0.0, 0, 0]   # (start, events logged, events not logged)

    def _create_io(self, io) -> None:
        """Create the measurement, command, state, diagnostics and setpoint topics (io.*)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        self.command = command_of(io)
        grouped = mapping.subscriptions(mapping.inputs_of(io))
        subscriptions = [(key, mapping.msg_class(key[1], f'io.{inputs[0].key}.type'), inputs)
                         for key, inputs in grouped.items()]
        self.pub_command = self.create_publisher(
            self.command.msg_class(), self.command.topic, PUBLISH_QOS)
        self.pub_command_stamp = None
        if self.command.type == 'Float64MultiArray':
            # the array has no header: its stamp goes just before it on <topic>/stamp
            from std_msgs.msg import Header
            self.pub_command_stamp = self.create_publisher(
                Header, self.command.topic + '/stamp', PUBLISH_QOS)
        self.pub_state = self.create_publisher(JointState, '~/state', PUBLISH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        # taken by the loop thread, never by the executor
        self.polled = PolledSubscriptions(self)
        self.inputs = []
        for (topic, kind), msg_type, inputs in subscriptions:   # several inputs on one topic
            self.polled.add(msg_type, topic, CONTROL_SUB_QOS,
                            raw=kind == 'DynamicJointState')
            self.inputs.append(inputs)
        self.command_topic = self.pub_command.topic_name   # resolved and remapped
        from std_msgs.msg import Float64
        from trajectory_msgs.msg import JointTrajectory
        # run-time setpoints (reference.source topic), taken by the executor: a
        # setpoint is rare next to the measurements and waits at most one step.
        # Each topic twice: VOLATILE for any publisher, TRANSIENT_LOCAL for a
        # latched one's last message sent before we were there
        self.setpoints = Setpoints(io['io.piston.joint'],
                                   lambda text: self.get_logger().warning(text))
        for qos in (10, LATCHED_QOS):
            self.create_subscription(Float64, '~/reference', self.on_reference, qos)
            self.create_subscription(JointTrajectory, '~/trajectory', self.on_trajectory, qos)

    # -- parameters and transitions ------------------------------------------
    def _params(self):
        """Return every parameter of the spec (the controller's and the node's own)."""
        return parameters.current(self)

    def _on_set_parameters(self, changed) -> SetParametersResult:
        """
        Apply a live gain change bumplessly, or refuse it with the rule or "needs reconfigure".

        rclpy has already refused a wrong type, a value outside its range and a
        read-only parameter; ``review`` checks the rules of the whole new set.
        """
        changes = {p.name: parameters.plain(p.value) for p in changed if p.name in ALL_SPEC}
        if not changes:
            return SetParametersResult(successful=True)
        current = self._params()
        reason = review(current, changes, configured=self.controller is not None)
        if reason:
            self.get_logger().warning(f'parameter change refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        if self.controller is not None:
            with self.tick_lock:             # between two steps, never inside one
                self.controller.retune(typed({**current, **changes}))
            self.get_logger().info('applied from the next step: ' + ', '.join(
                f'{k} = {v!r}' for k, v in changes.items()))
        return SetParametersResult(successful=True)

    def on_configure(self, state) -> TransitionCallbackReturn:
        """Validate the parameters; build the controller and its supervisor."""
        try:
            params = validate(self._params(), ALL_SPEC)    # once: the controller's and the node's
            settings = typed(params)
            sim_time = bool(self.get_parameter('use_sim_time').value)
        except ParameterError as exc:
            self.get_logger().error(f'configure failed: {exc}')
            self.controller = None
            return TransitionCallbackReturn.FAILURE
        self.lockstep = params['loop'] == 'lockstep' or sim_time
        # a lockstep rig never takes a safe command for an answer (control/loop.py)
        self.loop = Loop(settings, self, SystemClock(), self.lockstep,
                         valve_takes_safe=not self.lockstep, setpoints=self.setpoints)
        self.controller, self.sup = self.loop.controller, self.loop.supervisor
        self.setpoints.configured(self.controller, time.monotonic())
        c = self.controller
        self.stats = LoopStats(c.dt_nominal, c.u_max)
        self.get_logger().info(
            f"configured {c.name} ({settings.control.mode}), {settings.control.rate_hz:g} Hz "
            f"{'lockstep' if self.lockstep else 'realtime'} loop, u_max {c.u_max:g} V")
        if c.kind.law == 'chain':
            self.get_logger().info(scaling.describe(self._params()))
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Reset the observer from the current measurements and start the loop."""
        with self.tick_lock:
            self._log(self.sup.activate())   # clears a latch: the explicit reset
            self.stats.resume()              # the inactive gap is no missed period
            self.active = True
            self.publish_diagnostics()       # WAITING: a bag's analysis sees the activation
        self.get_logger().info('active')
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Stop the loop and command the safe value."""
        self._stop()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Drop the controller and its supervisor; configure builds new ones."""
        with self.tick_lock:
            self.loop = self.controller = self.sup = None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Command the safe value before going away."""
        self._stop()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state) -> TransitionCallbackReturn:
        """Command the safe value; the node can be configured again."""
        self._stop()
        return TransitionCallbackReturn.SUCCESS

    def _stop(self) -> None:
        with self.tick_lock:
            self.active = False
            self.publish_safe_now()
            if self.sup is not None:
                self.sup.deactivate()

    # -- measurements ---------------------------------------------------------
    def on_measurement(self, key: str, stamp: int, value: float) -> None:
        """Store the newest sample; in lockstep, a complete new set triggers a step."""
        if key in mapping.CHAMBERS:          # io.chambers.combine: P_L from a pair
            self.chambers[key] = (stamp, value)
            a, b = self.chambers.get('p_a'), self.chambers.get('p_b')
            if a is None or b is None or a[0] != b[0]:
                return
            key, value = 'p_load', mapping.load_pressure(a[1], b[1], self.area_ratio)
        with self.lock:
            self.latest[key] = (stamp, value, time.monotonic())
        if self.lockstep and self.active and self.sup is not None:
            stamp = self._complete_stamp()
            if stamp is None:
                return
            if stamp != self.sup.last_stepped_ns:
                self.tick()
            elif key == 'spool':
                # the rig re-sent a set we answered: our command was lost (discovery)
                self.publish_command(stamp, self.sup.last_u)

    def on_reference(self, msg) -> None:
        """Hand a setpoint (m) to the controller's pre-filter; it applies from the next step."""
        with self.tick_lock:
            self.setpoints.give(self.controller, msg.data, time.monotonic())

    def on_trajectory(self, msg) -> None:
        """Schedule a JointTrajectory's points as setpoints (nodes/setpoints.py)."""
        points = [(int(p.time_from_start.sec) * 1_000_000_000 + p.time_from_start.nanosec,
                   list(p.positions)) for p in msg.points]
        with self.tick_lock:
            self.setpoints.trajectory(msg.joint_names, points, stamp_ns(msg.header.stamp),
                                      self._latest_stamp(), time.monotonic())

    def _complete_stamp(self):
        """Return the stamp shared by the three newest samples, or None."""
        with self.lock:
            s = [self.latest.get(k) for k in INPUTS]
        if all(s) and s[0][0] == s[1][0] == s[2][0]:
            return s[0][0]
        return None

    def poll(self, timeout: float) -> bool:
        """Take the arrived measurements (waiting up to timeout); True if a new set is in."""
        for index, msg, _ in self.polled.wait(timeout):
            for channel in self.inputs[index]:
                self.on_measurement(channel.key, *channel.read(msg))
        sup = self.sup          # None while unconfigured: the rig may publish already
        stamp = self._complete_stamp()
        return sup is not None and stamp is not None and stamp != sup.last_stepped_ns

    def _latest_stamp(self) -> int:
        with self.lock:
            return max((v[0] for v in self.latest.values()), default=0)

    # -- the loop: control/loop.py's I/O -----------------------------------------
    def read(self):
        """Return the newest sample of each measured output (no full state on a rig)."""
        with self.lock:
            self._samples = samples_of(self.latest)
        return self._samples, None

    def write(self, stamp_ns: int, u):
        """Publish the command (None: hold, nothing goes out); return what went out."""
        if u is None:
            return None, False
        sent = self.publish_command(stamp_ns, u)
        return sent, sent != u

    def tick(self, step: bool = True) -> None:
        """One control period of the loop (only its watchdog unless ``step``); report."""
        with self.tick_lock:
            if self.loop is None or not self.active:
                return
            out = self.loop.update(step)
            if out.stepped:
                self._publish_state(out)
            if out.events:
                self._log(out.events)
                self.publish_diagnostics()

    def _publish_state(self, out) -> None:
        """Publish the controller's internals of a step and count it (loop statistics)."""
        internals = self.controller.internals()
        internals.update({k: v[1] for k, v in self.chambers.items()})
        internals['latency'] = (
            time.monotonic() - max(s.received for s in self._samples.values())
            if self.lockstep else (time.time_ns() - out.stamp_ns) * 1e-9)
        names = [k for k in contract.CONTROLLER_STATE_FIELDS if k in internals]
        self.pub_state.publish(joint_state(out.stamp_ns, names, [internals[k] for k in names]))
        nan = math.nan
        self.stats.step(out.stamp_ns, internals['latency'], internals.get('period', nan),
                        internals.get('e1', nan), nan if out.u is None else out.u,
                        self.sup.fault_entries)

    def _log(self, events) -> None:
        # one call site per severity: rclpy refuses a second severity at one site
        logger = self.get_logger()
        for level, text in events:
            # a fault that comes and goes every set (stamps out of order with the
            # latch off) logged 300 lines/s: at most LOG_BURST a second, then a count
            now = time.monotonic()
            if now - self._log_window[0] >= 1.0:
                if self._log_window[2]:
                    logger.warning(f'watchdog: {self._log_window[2]} more events in the last '
                                   'second not logged (/diagnostics has the state)')
                self._log_window = [now, 0, 0]
            self._log_window[1] += 1
            if self._log_window[1] > LOG_BURST:
                self._log_window[2] += 1
                continue
            if level == 'error':
                logger.error(text)
            elif level == 'warning':
                logger.warning(text)
            else:
                logger.info(text)

    def _guarded_tick(self, step: bool = True) -> None:
        try:
            self.tick(step)
        except Exception as exc:  # noqa: BLE001 - never leave the valve at a stale value
            self.get_logger().error(f'control step failed: {exc!r}; commanding 0 V\n'
                                    + traceback.format_exc())
            self.publish_command(self._latest_stamp(), 0.0)

    def spin(self, executor, stop: threading.Event) -> None:
        """
        Run the node: the executor in a background thread, the loop in this one.

        Realtime: step on a complete new set, or at the deadline 1.5 periods
        after the last step (watchdog, newest values); lockstep: step on each
        complete new set.
        """
        # a lockstep loop runs flat out: at SCHED_FIFO it would starve the
        # recorder (measured: gaps in the bag under load); the options are the
        # realtime loop's
        applied = [] if self.lockstep else apply_realtime(
            self.realtime, self.get_logger().warning, middleware_threads())
        self.get_logger().info(f'loop thread: {", ".join(applied) or "no realtime options"}'
                               + (' (lockstep)' if self.lockstep else ''))
        collect = SafePointCollector()

        def lost():
            self.interface_lost = True
            self._stop()
            stop.set()
            self.polled.wake()
        services = serve(executor, stop, self.context, self.get_logger(), lost,
                         SERVICE_FAILURES, None if self.lockstep else self.realtime)
        timer = LoopTimer()
        try:
            while not (stop.is_set() or self.finalized.is_set()):
                if not self.active or self.lockstep:
                    # inactive: keep the latest values.  Lockstep: steps happen
                    # inside poll, on each complete new set; the watchdog runs by
                    # the steady clock in between (a rig that stops answering is
                    # stale after watchdog.stale_timeout)
                    self.poll(0.05 if not self.active else
                              min(0.05, self.sup.watchdog.stale_timeout / 4))
                    if self.active and self.sup.last_stepped_ns is not None and \
                            self._complete_stamp() in (None, self.sup.last_stepped_ns):
                        self._guarded_tick(step=False)
                    collect()
                    timer.at(time.monotonic())
                    continue
                # realtime: step on a complete new set, at the latest at the deadline
                timer.period = self.controller.dt_nominal
                fresh = self.poll(max(0.0, timer.remaining()))
                now = time.monotonic()
                if not fresh and now < timer.deadline:
                    continue
                self._guarded_tick()
                collect()                     # the safe point: the command is out
                if fresh:
                    timer.at(now + 1.5 * timer.period)
                else:
                    timer.next()              # late: skipped, no burst of ticks
        finally:
            stop.set()
            self.polled.wake()
            services.join(timeout=1.0)

    def publish_safe_now(self) -> None:
        """
        Command 0 V (deactivate, shutdown, exit), stamped with the newest measurement stamp.

        That keeps the command on the measurements' time base (in lockstep the
        rig's time, which the node's clock is not unless it uses sim time), as a
        watchdog's safe command is; before any measurement, the node's clock.
        """
        self.publish_command(safe_stamp(self._latest_stamp(), self.get_clock().now().nanoseconds,
                                        getattr(self, 'lockstep', False)), 0.0)

    def publish_command(self, t_ns: int, u: float) -> float:
        """Publish the valve command; never NaN, always inside ±u_max; return it."""
        limit = self.controller.u_max if self.controller else 0.0
        if not math.isfinite(u):
            u = 0.0
        u = min(max(u, -limit), limit)
        if self.pub_command_stamp is not None:
            self.pub_command_stamp.publish(self.command.stamp(t_ns))
        self.pub_command.publish(self.command.message(t_ns, u))
        return u

    def _graph_and_diagnostics(self) -> None:
        """Timer: look for another commander on the command topic, then report."""
        if self.active and self.sup is not None:
            me = (self.get_name(), self.get_namespace())
            infos = self.get_publishers_info_by_topic(self.command_topic)
            others = [f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos
                      if (i.node_name, i.node_namespace) != me]
            # this node has one command publisher: more under its name are a twin's
            twins = sum(1 for i in infos if (i.node_name, i.node_namespace) == me) - 1
            others += [f'{self.get_fully_qualified_name()} (another node of this name)'] * twins
            if others:
                with self.tick_lock:
                    self._log(self.sup.commanders(len(others), ', '.join(sorted(others))))
                    self.publish_safe_now()
        self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        """Report state, watchdog and loop counters on /diagnostics."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        status = DiagnosticStatus()
        status.name = 'eha_control: ' + self.get_fully_qualified_name()
        status.hardware_id = contract.DIAGNOSTICS_HARDWARE_ID
        level, status.message = self.sup.status() if self.sup else ('warn', 'not active')
        status.level = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
                        'error': DiagnosticStatus.ERROR}[level]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in zip(
            contract.DIAGNOSTIC_KEYS, (
                self.sup.steps if self.sup else 0, self.stats.missed if self.stats else 0,
                self.sup.fault_entries if self.sup else 0, self.sup.restarts if self.sup else 0,
                self.sup.fault.name if self.sup else 'INACTIVE',
                self.controller.name if self.controller else 'none'), strict=True)]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.pub_diag.publish(msg)


def main(args=None) -> int:
    """Entry point of ``ftdotc_node``."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    # Fast DDS's shared-memory transport blocks a writer for its port health
    # check (about 1 s) once a SIGKILLed reader's port is full: measured, the
    # watchdog's safe command went out 1 s after the rig was killed instead of
    # 51 ms.  The controller talks UDP (loopback) unless told otherwise.
    os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
    files = params_files(sys.argv if args is None else args)
    try:          # rcl's own error for a missing or broken file is a 15-line traceback
        for path in files:
            read_params_tree(path)
    except ValueError as exc:
        print(f'[ERROR] [ftdotc_node]: refusing to start: {exc}', file=sys.stderr)
        return 2
    # our own SIGINT/SIGTERM handling: the safe command must go out while the
    # context is still alive
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    realtime_interpreter()
    stop = threading.Event()
    # every signal that ends a process by default ends it through the safe command
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1,
                signal.SIGUSR2):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = FtdotcNode()
    except ParameterError as exc:
        rclpy.logging.get_logger('ftdotc_node').error(f'refusing to start: {exc}')
        rclpy.try_shutdown()
        return 2
    try:          # rcl skips a section for another name without a word: the gains
        for path in files:        # would be the defaults
            load_params_file(path, node.get_fully_qualified_name())
    except ValueError as exc:
        node.get_logger().error(f'refusing to start: {exc}')
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rc = 0
    if node.get_parameter('autostart').value:
        if node.change(CONFIGURE) != TransitionCallbackReturn.SUCCESS:
            rc = 2          # invalid parameters refuse to start
            stop.set()
        elif node.change(ACTIVATE) != TransitionCallbackReturn.SUCCESS:
            rc = 1
            stop.set()
    try:
        node.spin(executor, stop)
    finally:
        try:
            if node.active:
                node.change(DEACTIVATE)
        except Exception:  # noqa: BLE001 - the safe command below must still go out
            node.get_logger().error('deactivate on exit failed\n' + traceback.format_exc())
            node.active = False
        node.publish_safe_now()
        if node.interface_lost:
            rc = 1
        node.pub_command.wait_for_all_acked(Duration(seconds=0.5))
        node.pub_state.wait_for_all_acked(Duration(seconds=0.5))
        stats = node.stats or LoopStats(1.0, 0.0)      # never configured: 0 steps, 0 missed
        print(stats.exit_line(), file=sys.stderr, flush=True)
        if node.stats is not None:      # eha demo --record off reads this line
            print(f'{LOOP_STATS_PREFIX}{json.dumps(node.stats.summary())}', file=sys.stderr,
                  flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
