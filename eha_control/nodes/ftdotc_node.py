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

Watchdog: a measurement set that is stale (older than ``watchdog.stale_timeout``
s by the steady clock), NaN or out of its plausible range makes the node
command 0 V at the next period, report ERROR on /diagnostics, and hold that
until the measurements are sound again; after a fault longer than
``watchdog.reset_after`` s it then restarts the observer from them (the
reference keeps its time base), after a shorter one it resumes.  The command
is always clipped to ±u_max.  ``watchdog.latch_faults`` entries into a fault
(from controlling) within ``watchdog.latch_window`` s latch it: 0 V and ERROR
"latched" until the explicit reset, a lifecycle deactivate + activate
(``watchdog.latch_faults: 0`` never latches).
``autostart`` (default true) configures and activates on start, so
``ros2 run eha_control ftdotc_node`` alone runs the controller.
"""

import collections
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
from eha_control.control.controllers import make_controller
from eha_control.control.params import ALL_SPEC, ParameterError, review, typed, validate
from eha_control.control.signals import Measurement
from eha_control.nodes import parameters
from eha_control.nodes.common import (check_namespace, CONTROL_SUB_QOS, joint_state,
                                      joint_value, PUBLISH_QOS, stamp_ns)
from eha_control.nodes.rt import PolledSubscriptions, realtime_interpreter

SERVICE_FAILURES = 5      # exceptions in a row after which the service thread gives up


class FtdotcNode(LifecycleNode):
    """Thin adapter: contract topics in, Controller.step, valve command out."""

    def __init__(self, **kwargs):
        super().__init__('ftdotc_node', **kwargs)
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import FluidPressure, JointState
        try:
            foreign = parameters.declare(self)   # typed, each value checked on its own
            ns = check_namespace(self.get_parameter('namespace').value)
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
        self.active = False
        self.lock = threading.Lock()
        self.latest = {}                 # topic -> (stamp_ns, value, monotonic receive)
        self.last_stepped_ns = None
        self.fault = 'not active'
        self.fault_since = None
        self.needs_reset = True
        self.force_reset = False         # a fault that leaves the observer unusable
        self.prev_set = None             # (stamp ns, monotonic receive) of the newest set
        self.stamp_fault = None
        self.latched = None              # the latch's reason; cleared by activate
        self.fault_entries = collections.deque()   # monotonic times of fault entries
        self.latch_faults, self.latch_window = 5, 10.0
        self.steps = 0
        self.missed = 0
        self.last_u = 0.0
        self.tick_lock = threading.RLock()   # a step never interleaves with a transition
        self.pub_command = self.create_publisher(
            JointState, contract.topic(ns, contract.VALVE_COMMAND), PUBLISH_QOS)
        self.pub_state = self.create_publisher(
            JointState, contract.topic(ns, contract.CONTROLLER_STATE), PUBLISH_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        # taken by the loop thread, never by the executor
        self.polled = PolledSubscriptions(self)
        self.inputs = []
        for key, joint, msg_type, name in (
                ('piston', 'piston', JointState, contract.PISTON),
                ('p_load', None, FluidPressure, contract.LOAD_PRESSURE),
                ('spool', 'spool', JointState, contract.SPOOL)):
            self.polled.add(msg_type, contract.topic(ns, name), CONTROL_SUB_QOS)
            self.inputs.append((key, joint))
        self.create_timer(1.0 / float(rate), self.publish_diagnostics)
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
        """Validate the parameters and build the controller."""
        try:
            params = validate(self._params(), ALL_SPEC)
            settings = typed(params)
            self.controller = make_controller(settings)
            watchdog = settings.watchdog
            self.stale_timeout = watchdog.stale_timeout
            self.reset_after = watchdog.reset_after
            self.max_stamp_jump = watchdog.max_stamp_jump
            self.latch_faults, self.latch_window = watchdog.latch_faults, watchdog.latch_window
            loop = params['loop']
            sim_time = bool(self.get_parameter('use_sim_time').value)
        except ParameterError as exc:
            self.get_logger().error(f'configure failed: {exc}')
            self.controller = None
            return TransitionCallbackReturn.FAILURE
        self.lockstep = loop == 'lockstep' or sim_time
        c = self.controller
        self.get_logger().info(
            f"configured {c.name} ({c.params['mode']}), {c.params['rate_hz']:g} Hz "
            f"{'lockstep' if self.lockstep else 'realtime'} loop, u_max {c.u_max:g} V")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Reset the observer from the current measurements and start the loop."""
        self.needs_reset = True
        if self.latched:
            self.get_logger().info('watchdog: latch reset by activate')
            self.force_reset = True      # the observer restarts from the current set
        self.latched = None              # deactivate + activate is the explicit reset
        self.fault_entries.clear()
        self.fault = 'waiting for measurements'
        self.active = True
        self.deadline = time.monotonic()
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
            self.fault = 'not active'

    # -- measurements ---------------------------------------------------------
    def on_measurement(self, key: str, msg, joint) -> None:
        """Store the newest sample; in lockstep, a complete new set triggers a step."""
        value = msg.fluid_pressure if joint is None else joint_value(msg, joint)
        with self.lock:
            self.latest[key] = (stamp_ns(msg.header.stamp), float(value), time.monotonic())
        if self.lockstep and self.active:
            stamp = self._complete_stamp()
            if stamp is None:
                return
            if stamp != self.last_stepped_ns:
                self.tick()
            elif key == 'spool':
                # the rig re-sent a set we answered: our command was lost (discovery)
                self.publish_command(stamp, self.last_u)

    def _complete_stamp(self):
        """Return the stamp shared by the three newest samples, or None."""
        with self.lock:
            s = [self.latest.get(k) for k in ('piston', 'p_load', 'spool')]
        if all(s) and s[0][0] == s[1][0] == s[2][0]:
            return s[0][0]
        return None

    def poll(self, timeout: float) -> bool:
        """Take the arrived measurements (waiting up to timeout); True if a new set is in."""
        for index, msg, _ in self.polled.wait(timeout):
            key, joint = self.inputs[index]
            self.on_measurement(key, msg, joint)
        stamp = self._complete_stamp()
        return stamp is not None and stamp != self.last_stepped_ns

    def _latest_stamp(self) -> int:
        with self.lock:
            return max((v[0] for v in self.latest.values()), default=0)

    def _check(self, sample):
        """Return (Measurement or None, fault text or None)."""
        if any(sample.get(k) is None for k in ('piston', 'p_load', 'spool')):
            missing = [k for k in ('piston', 'p_load', 'spool') if sample.get(k) is None]
            return None, f'no measurement yet on {missing}'
        (t_y, y, r_y), (_, p, r_p), (_, v, r_v) = (
            sample['piston'], sample['p_load'], sample['spool'])
        meas = Measurement(t=t_y / 1e9, y=y, p_load=p, spool=v)   # division: exact k ms
        if not meas.is_sound():
            return None, f'non-finite measurement: y={y}, p_load={p}, spool={v}'
        for name, value in ((contract.PISTON, y), (contract.LOAD_PRESSURE, p),
                            (contract.SPOOL, v)):
            lo, hi = contract.PLAUSIBLE[name]
            if not lo <= value <= hi:
                return None, f'{name} = {value:.6g} outside its plausible range [{lo}, {hi}]'
        # the steady time since the set was received; in realtime also the time
        # since it was sampled (stamps share the controller's clock, by the
        # contract), so a backlog of old samples delivered late never counts as
        # fresh.  In lockstep stamps are the rig's time: the receive age alone (a
        # rig that stopped answering is as dead as a realtime one).
        age = time.monotonic() - min(r_y, r_p, r_v)
        if not self.lockstep:
            age = max(age, time.time_ns() * 1e-9 - min(t_y, sample['p_load'][0],
                                                       sample['spool'][0]) * 1e-9)
        if age > self.stale_timeout:
            return None, (f'stale measurements: newest set is {1e3 * age:.1f} ms old '
                          f'(limit {1e3 * self.stale_timeout:.1f} ms)')
        return meas, None

    def _check_stamp(self, sample):
        """
        Return a fault text if the newest set's stamp went back or jumped ahead, else None.

        The stamp of a new set must not be earlier than the previous set's, and
        not ahead by more than ``watchdog.max_stamp_jump`` periods: in realtime
        ahead of the system clock (stamps share the controller's clock, by the
        contract; a driver that paused and resumes is not ahead), in lockstep
        ahead of the previous set (the rig's time is its own).  A faulty stamp
        keeps its fault until a set follows it soundly, which then restarts the
        observer (``force_reset``).
        """
        t_ns = sample['piston'][0]
        prev = self.prev_set
        if prev is not None and t_ns == prev[0]:
            return self.stamp_fault
        self.prev_set = (t_ns, sample['piston'][2])
        limit = self.max_stamp_jump * self.controller.dt_nominal
        ahead = (t_ns - (prev[0] if self.lockstep and prev else time.time_ns())) * 1e-9
        if prev is not None and t_ns < prev[0]:
            self.stamp_fault = (f'stamp glitch: measurement stamp went back by '
                                f'{1e-6 * (prev[0] - t_ns):.3f} ms')
        elif (prev is not None or not self.lockstep) and ahead > limit:
            self.stamp_fault = (f'stamp glitch: measurement stamp is {1e3 * ahead:.3f} ms '
                                f'ahead of the {"previous set" if self.lockstep else "clock"} '
                                f'(limit {1e3 * limit:.3f} ms)')
        else:
            self.stamp_fault = None
        if self.stamp_fault:
            self.force_reset = True
        return self.stamp_fault

    def _enter_fault(self, fault: str, error: bool = False) -> None:
        """Log and report a fault once per kind; command 0 V; restart on recovery."""
        if self.fault is None and self.latch_faults > 0:
            # an entry into a fault from controlling: enough of them latch
            now = time.monotonic()
            entries = self.fault_entries
            entries.append(now)
            while entries and now - entries[0] > self.latch_window:
                entries.popleft()
            if len(entries) >= self.latch_faults:
                self._latch(fault)
                return
        if self.fault is None or fault.split(':')[0] != self.fault.split(':')[0]:
            if error:
                self.get_logger().error(f'watchdog: {fault}; commanding 0 V')
            else:
                self.get_logger().warning(f'watchdog: {fault}; commanding 0 V')
            self.fault_since = time.monotonic()
            self.fault = fault
            self.publish_diagnostics()
        self.fault = fault
        self.needs_reset = True
        self.publish_command(self._safe_stamp(), 0.0)

    def _latch(self, fault: str) -> None:
        """Latch the watchdog: 0 V and ERROR until deactivate + activate."""
        self.latched = (f'latched after {len(self.fault_entries)} faults within '
                        f'{self.latch_window:g} s (last: {fault}); '
                        f'deactivate + activate to reset')
        self.fault = self.latched
        self.last_u = 0.0                # a re-sent lockstep set is answered with 0 V
        self.fault_since = time.monotonic()
        self.needs_reset = True
        self.get_logger().error(f'watchdog: {self.latched}; commanding 0 V')
        self.publish_command(self._safe_stamp(), 0.0)
        self.publish_diagnostics()

    # -- the loop -------------------------------------------------------------
    def tick(self, step: bool = True) -> None:
        """One control period: watchdog, controller step (unless not ``step``), publish."""
        with self.tick_lock:
            self._tick(step)

    def _tick(self, step: bool = True) -> None:
        c = self.controller
        if c is None or not self.active:
            return
        if self.latched:
            self.publish_command(self._safe_stamp(), 0.0)   # until the explicit reset
            return
        with self.lock:
            sample = dict(self.latest)
        meas, fault = self._check(sample)
        if not fault and not step:
            return                       # the watchdog between lockstep sets
        if not fault:
            fault = self._check_stamp(sample)
        if fault:
            # log and report once per kind of fault, not every period
            self._enter_fault(fault)
            return
        t_ns = sample['piston'][0]
        if t_ns == self.last_stepped_ns:
            return                       # no new sample: the valve holds the last command
        recovered = None
        if self.needs_reset:
            # a short fault leaves the observer running (dt is measured, so it just
            # integrates over the gap); a long one, or one that left the observer
            # unusable (stamp glitch, non-finite output), restarts it
            restart = (self.fault_since is None or self.force_reset
                       or time.monotonic() - self.fault_since > self.reset_after)
            if (self.lockstep and not self.force_reset and self.last_stepped_ns is not None
                    and 0 < t_ns - self.last_stepped_ns <= 1.5e9 * c.dt_nominal):
                restart = False      # lockstep: the rig only waited; no sample was lost
            if restart or c.t0 is None:
                c.reset(meas, keep_time_origin=c.t0 is not None)
            self.needs_reset = False
            self.force_reset = False
            recovered = 'restarting the observer' if restart else 'resuming'
        u = c.step(meas)
        self.last_u = u
        self.last_stepped_ns = t_ns
        self.steps += 1
        received = max(sample[k][2] for k in ('piston', 'p_load', 'spool'))
        internals = c.internals()
        bad = {k: v for k, v in internals.items()
               if isinstance(v, float) and not math.isfinite(v)}
        if bad or not math.isfinite(u):
            # Controller.step returns 0 V for a non-finite command; that is a fault
            # with a name, not a silent 0 V under an OK status: restart the observer
            # from the next sound set
            names = ', '.join(f'{k}={v}' for k, v in sorted(bad.items())) or f'u={u}'
            self.force_reset = True
            self.last_u = 0.0
            self._enter_fault(f'non-finite controller output: {names}', error=True)
            return
        if recovered:           # only once a step has succeeded again
            if self.fault not in (None, 'waiting for measurements'):
                self.get_logger().info(f'watchdog: measurements sound again, {recovered}')
            self.fault = None
            self.fault_since = None
            self.publish_diagnostics()
        internals['latency'] = (time.time_ns() - t_ns) * 1e-9 if not self.lockstep else \
            time.monotonic() - received
        self.publish_command(t_ns, u)
        names = [k for k in contract.CONTROLLER_STATE_FIELDS if k in internals]
        self.pub_state.publish(joint_state(t_ns, names, [internals[k] for k in names]))

    def _guarded_tick(self, step: bool = True) -> None:
        try:
            self.tick(step)
        except Exception as exc:  # noqa: BLE001 - never leave the valve at a stale value
            self.get_logger().error(f'control step failed: {exc!r}; commanding 0 V')
            self.publish_command(self._latest_stamp(), 0.0)
            self.needs_reset = True

    def spin(self, executor, stop: threading.Event) -> None:
        """
        Run the node: the executor in a background thread, the loop in this one.

        Realtime: step on a complete new set, or at the deadline 1.5 periods
        after the last step (watchdog, newest values); lockstep: step on each
        complete new set.
        """
        def serve():
            # never die silently: an exception out of a service or timer callback
            # is logged and serving goes on; if serving keeps failing, the
            # lifecycle and parameter interface is lost: command 0 V and stop
            failures = 0
            while not stop.is_set():
                try:
                    executor.spin_once(timeout_sec=0.05)
                    failures = 0
                except Exception as exc:  # noqa: BLE001
                    if stop.is_set() or not self.context.ok():
                        return
                    failures += 1
                    self.get_logger().error(
                        f'service thread: {exc!r} caught ({failures} in a row)\n'
                        + traceback.format_exc())
                    if failures >= SERVICE_FAILURES:
                        self.get_logger().error(
                            'service thread: lifecycle and parameter services lost; '
                            'commanding 0 V and stopping')
                        self.interface_lost = True
                        self._stop()
                        stop.set()
                        self.polled.wake()
                        return
        services = threading.Thread(target=serve, daemon=True)
        services.start()
        deadline = time.monotonic()
        try:
            while not stop.is_set():
                if not self.active:
                    self.poll(0.05)           # inactive: keep the latest values
                    deadline = time.monotonic()
                    continue
                if self.lockstep:
                    # steps happen inside poll, on each complete new set; the
                    # watchdog runs by the steady clock in between: a rig that
                    # stops answering is stale after watchdog.stale_timeout
                    self.poll(min(0.05, self.stale_timeout / 4))
                    if self.last_stepped_ns is not None and \
                            self._complete_stamp() in (None, self.last_stepped_ns):
                        self._guarded_tick(step=False)
                    deadline = time.monotonic()
                    continue
                period = self.controller.dt_nominal
                fresh = self.poll(max(0.0, deadline - time.monotonic()))
                now = time.monotonic()
                if not fresh and now < deadline:
                    continue
                if not fresh:
                    self.missed += 1          # a period without a new sample
                self._guarded_tick()
                deadline = (now + 1.5 * period) if fresh else (deadline + period)
                if time.monotonic() > deadline:
                    deadline = time.monotonic() + period   # late: no burst of ticks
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
        self.publish_command(self._safe_stamp(), 0.0)

    def _safe_stamp(self) -> int:
        """
        Stamp of a safe command: the newest measurement stamp (realtime).

        In lockstep that stamp + 1 ns: still rig time, but it answers no set, so
        the rig does not take it for the answer of a set (it is not), and a bag
        keeps the command that did answer the last set.
        """
        latest = self._latest_stamp()
        if not latest:
            return self.get_clock().now().nanoseconds
        return latest + 1 if getattr(self, 'lockstep', False) else latest

    def publish_command(self, t_ns: int, u: float) -> None:
        """Publish the valve command; never NaN, always inside ±u_max."""
        limit = self.controller.u_max if self.controller else 0.0
        if not math.isfinite(u):
            u = 0.0
        u = min(max(u, -limit), limit)
        self.pub_command.publish(joint_state(t_ns, ['valve'], effort=[u]))

    def publish_diagnostics(self) -> None:
        """Report state, watchdog and loop counters on /diagnostics."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        status = DiagnosticStatus()
        status.name = 'eha_control: ftdotc_node'
        status.hardware_id = 'eha'
        if self.fault is None:
            status.level, status.message = DiagnosticStatus.OK, 'controlling'
        elif self.fault in ('not active', 'waiting for measurements'):
            status.level, status.message = DiagnosticStatus.WARN, self.fault
        else:
            status.level, status.message = DiagnosticStatus.ERROR, 'watchdog: ' + self.fault
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ('steps', self.steps), ('missed_periods', self.missed),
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
        print(f'ftdotc_node: stopped after {node.steps} steps, {node.missed} missed periods',
              file=sys.stderr, flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == '__main__':
    sys.exit(main())
