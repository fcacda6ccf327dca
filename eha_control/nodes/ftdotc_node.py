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

Loop: ROS only for I/O, as ros2_control does.  The loop thread takes the
three measurement topics itself from one rcl wait set (``nodes/rt.py``:
the executor, in a background thread, serves only the lifecycle and
parameter services and the diagnostics timer; rclpy's executor costs a few
hundred microseconds per callback, which at 3 kHz of measurements missed most
periods and destabilised the loop).  ``loop: realtime`` (default): the
controller steps as soon as a complete new measurement set (three topics, one
stamp) is in, else at the latest at an absolute deadline on the steady clock
1.5 periods after the last step (newest value of each topic); a deadline
without a new sample holds the command and counts a missed period.  The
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
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from eha_control import contract
from eha_control.control import scaling
from eha_control.control.controllers import make_controller
from eha_control.control.params import (ALL_SPEC, misdirected_sections, ParameterError, review,
                                        typed, validate)
from eha_control.control.supervisor import (INPUTS, Limits, Policy, safe_stamp, samples_of,
                                            Supervisor)
from eha_control.nodes import mapping, parameters
from eha_control.nodes.common import (check_namespace, contract_names, CONTROL_SUB_QOS,
                                      joint_state, params_files, PUBLISH_QOS)
from eha_control.nodes.loopstats import LOOP_STATS_PREFIX, LoopStats
from eha_control.nodes.mapping import command_of
from eha_control.nodes.rt import (apply_realtime, LoopTimer, middleware_threads,
                                  PolledSubscriptions, RealtimeOptions, realtime_interpreter,
                                  SafePointCollector, serve)

SERVICE_FAILURES = 5      # exceptions in a row after which the service thread gives up


class FtdotcNode(LifecycleNode):
    """Thin adapter: contract topics in, Controller.step, valve command out."""

    def __init__(self, **kwargs):
        kwargs.setdefault('namespace', contract.DEFAULT_NAMESPACE)   # -r __ns:= moves it
        super().__init__(contract.CONTROLLER_NODE, **kwargs)
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        try:
            foreign = parameters.declare(self)   # typed, each value checked on its own
            resolve = contract_names(self,
                                     check_namespace(self.get_parameter('namespace').value))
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
        self.controller = None
        self.sup = None                  # the supervisor, built by configure
        self.active = False
        self.lockstep = False
        self.lock = threading.Lock()
        self.latest = {}                 # topic -> (stamp_ns, value, monotonic receive)
        self.missed = 0
        self.stats = None                # LoopStats, built by configure; printed at exit
        self.tick_lock = threading.RLock()   # a step never interleaves with a transition
        io = {k: self.get_parameter(k).value for k in ALL_SPEC if k.startswith('io.')}
        try:
            self.command = command_of(io)
            grouped = mapping.subscriptions(mapping.inputs_of(io))
            subscriptions = [(key, mapping.msg_class(key[1], f'io.{inputs[0].key}.type'), inputs)
                             for key, inputs in grouped.items()]
        except ParameterError:
            self.destroy_node()
            raise
        self.pub_command = self.create_publisher(
            self.command.msg_class(), resolve(self.command.topic), PUBLISH_QOS)
        self.pub_state = self.create_publisher(JointState, resolve('~/state'), PUBLISH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        # taken by the loop thread, never by the executor
        self.polled = PolledSubscriptions(self)
        self.inputs = []
        for (topic, kind), msg_type, inputs in subscriptions:   # several inputs on one topic
            self.polled.add(msg_type, resolve(topic), CONTROL_SUB_QOS,
                            raw=kind == 'DynamicJointState')
            self.inputs.append(inputs)
        self.command_topic = self.pub_command.topic_name   # resolved and remapped
        from std_msgs.msg import Float64
        # run-time setpoints (reference.source topic), taken by the executor: a
        # setpoint is rare next to the measurements and waits at most one step
        self.create_subscription(Float64, '~/reference', self.on_reference, 10)
        self.create_timer(1.0 / float(rate), self._graph_and_diagnostics)
        self.interface_lost = False
        self._guard_change_state()

    def _guard_change_state(self) -> None:
        """
        Answer an invalid ChangeState request with success=False instead of raising.

        rclpy's lifecycle service raises RCLError ("Transition is not registered")
        out of the executor for a transition the current state does not have
        (activate while active, deactivate twice: ``ros2 lifecycle set`` checks
        client-side, ``ros2 service call``, launch events and lifecycle managers do
        not), which would end the thread that serves every service of the node.
        """
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        service = getattr(self, '_service_change_state', None)
        if service is None:
            return
        original = service.callback

        def change_state(request, response):
            transition = request.transition.label or str(request.transition.id)
            try:
                return original(request, response)
            except _rclpy.RCLError as exc:
                state = self._state_machine.current_state[1]
                self.get_logger().warning(
                    f'lifecycle: transition {transition} refused in state {state!r} '
                    f'({str(exc).split(",")[0]})')
            except Exception:  # noqa: BLE001 - a transition callback failed: be safe
                self.get_logger().error(
                    f'lifecycle: transition {transition} failed; commanding 0 V\n'
                    + traceback.format_exc())
                self._stop()
            response.success = False
            return response
        service.callback = change_state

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
            params = validate(self._params(), ALL_SPEC)
            controller = make_controller(typed(params))
            loop = params['loop']
            sim_time = bool(self.get_parameter('use_sim_time').value)
        except ParameterError as exc:
            self.get_logger().error(f'configure failed: {exc}')
            self.controller = None
            return TransitionCallbackReturn.FAILURE
        self.controller = controller
        self.lockstep = loop == 'lockstep' or sim_time
        self.sup = Supervisor(controller, Policy.from_params(params), Limits.from_params(params),
                              lockstep=self.lockstep)
        c = self.controller
        self.stats = LoopStats(c.dt_nominal, c.u_max)
        self.get_logger().info(
            f"configured {c.name} ({c.params['mode']}), {c.params['rate_hz']:g} Hz "
            f"{'lockstep' if self.lockstep else 'realtime'} loop, u_max {c.u_max:g} V")
        if c.kind.law == 'chain':
            self.get_logger().info(scaling.describe(self._params()))
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Reset the observer from the current measurements and start the loop."""
        with self.tick_lock:
            self._log(self.sup.activate())   # clears a latch: the explicit reset
            self.active = True
        self.get_logger().info('active')
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Stop the loop and command the safe value."""
        self._stop()
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Drop the controller; configure builds a new one."""
        self.controller = None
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
        with self.lock:
            self.latest[key] = (stamp, value, time.monotonic())
        if self.lockstep and self.active:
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
            if self.controller is None:
                self.get_logger().warning(f'setpoint {msg.data!r} ignored: not configured',
                                          throttle_duration_sec=1.0)
                return
            try:
                self.controller.setpoint(msg.data)
            except ValueError as exc:
                self.get_logger().warning(str(exc), throttle_duration_sec=1.0)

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
        stamp = self._complete_stamp()
        return stamp is not None and stamp != self.sup.last_stepped_ns

    def _latest_stamp(self) -> int:
        with self.lock:
            return max((v[0] for v in self.latest.values()), default=0)

    # -- the loop -------------------------------------------------------------
    def tick(self, step: bool = True) -> None:
        """One control period: the supervisor decides (unless not ``step``), publish."""
        with self.tick_lock:
            if self.controller is None or not self.active:
                return
            with self.lock:
                samples = samples_of(self.latest)
            wall_ns = time.time_ns()
            out = self.sup.tick(samples, time.monotonic(), wall_ns, step)
            # lockstep: a fault's 0 V once, when it begins (a rig that waits needs
            # no more; a flood of them would push its set's answer out of its queue)
            once = self.lockstep and not out.stepped and not out.events
            if out.u is not None and not once:
                self.publish_command(out.stamp_ns, out.u)
                if not out.stepped and not self.lockstep and self.controller.t0 is not None:
                    # the valve holds the safe value from now (stamps share this clock)
                    self.controller.held(out.u, wall_ns * 1e-9)
            if out.stepped:
                internals = self.controller.internals()
                internals['latency'] = (
                    time.monotonic() - max(s.received for s in samples.values())
                    if self.lockstep else (time.time_ns() - out.stamp_ns) * 1e-9)
                names = [k for k in contract.CONTROLLER_STATE_FIELDS if k in internals]
                self.pub_state.publish(
                    joint_state(out.stamp_ns, names, [internals[k] for k in names]))
                nan = math.nan
                self.stats.step(out.stamp_ns, internals['latency'], internals.get('period', nan),
                                internals.get('e1', nan), nan if out.u is None else out.u,
                                self.sup.fault_entries)
            if out.events:
                self._log(out.events)
                self.publish_diagnostics()

    def _log(self, events) -> None:
        # one call site per severity: rclpy refuses a second severity at one site
        logger = self.get_logger()
        for level, text in events:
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
            while not stop.is_set():
                if not self.active or self.lockstep:
                    # inactive: keep the latest values.  Lockstep: steps happen
                    # inside poll, on each complete new set; the watchdog runs by
                    # the steady clock in between (a rig that stops answering is
                    # stale after watchdog.stale_timeout)
                    self.poll(0.05 if not self.active else
                              min(0.05, self.sup.policy.stale_timeout / 4))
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
                if not fresh:
                    self.missed += 1          # a period without a new sample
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

    def publish_command(self, t_ns: int, u: float) -> None:
        """Publish the valve command; never NaN, always inside ±u_max."""
        limit = self.controller.u_max if self.controller else 0.0
        if not math.isfinite(u):
            u = 0.0
        u = min(max(u, -limit), limit)
        self.pub_command.publish(self.command.message(t_ns, u))

    def _graph_and_diagnostics(self) -> None:
        """Timer: look for another commander on the command topic, then report."""
        if self.active and self.sup is not None:
            others = [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                      for i in self.get_publishers_info_by_topic(self.command_topic)
                      if (i.node_name, i.node_namespace) != (self.get_name(),
                                                             self.get_namespace())]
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
        status.hardware_id = 'eha'
        level, status.message = self.sup.status() if self.sup else ('warn', 'not active')
        status.level = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
                        'error': DiagnosticStatus.ERROR}[level]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ('steps', self.sup.steps if self.sup else 0), ('missed_periods', self.missed),
            ('fault', self.sup.fault.name if self.sup else 'INACTIVE'),
            ('controller', self.controller.name if self.controller else 'none'))]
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
    # our own SIGINT/SIGTERM handling: the safe command must go out while the
    # context is still alive
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    realtime_interpreter()
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        node = FtdotcNode()
    except ParameterError as exc:
        rclpy.logging.get_logger('ftdotc_node').error(f'refusing to start: {exc}')
        rclpy.try_shutdown()
        return 2
    skipped = [why for path in params_files(sys.argv if args is None else args)
               for why in misdirected_sections(path, node.get_fully_qualified_name())]
    if skipped:       # rcl skipped them without a word: the gains would be the defaults
        node.get_logger().error('refusing to start: ' + '; '.join(skipped))
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rc = 0
    if node.get_parameter('autostart').value:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            rc = 2          # invalid parameters refuse to start
            stop.set()
        elif node.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            rc = 1
            stop.set()
    try:
        node.spin(executor, stop)
    finally:
        try:
            if node.active:
                node.trigger_deactivate()
        except Exception:  # noqa: BLE001 - the safe command below must still go out
            node.get_logger().error('deactivate on exit failed\n' + traceback.format_exc())
            node.active = False
        node.publish_safe_now()
        if node.interface_lost:
            rc = 1
        node.pub_command.wait_for_all_acked(Duration(seconds=0.5))
        node.pub_state.wait_for_all_acked(Duration(seconds=0.5))
        steps = node.sup.steps if node.sup else 0
        print(f'ftdotc_node: stopped after {steps} steps, {node.missed} missed periods',
              file=sys.stderr, flush=True)
        if node.stats is not None:      # eha demo --record off reads this line
            print(f'{LOOP_STATS_PREFIX}{json.dumps(node.stats.summary())}', file=sys.stderr,
                  flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
