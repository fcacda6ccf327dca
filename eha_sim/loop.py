# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The offline closed loop's sample-by-sample part, typed for mypyc.

``closed_loop`` is the loop of ``simulate.run`` (which builds the objects and
computes the metrics): measure -> supervise -> step -> hold -> command ->
integrate, logged into one preallocated row-major buffer of floats rather
than a dict per sample (a Python float per cell; numpy scalars per cell are
slower, compiled or not).  Compiled with the rig, the supervisor and the
controller (``control/compiled.py``) it calls them natively; interpreted it
is the same code and gives the same numbers to the bit (test_compiled.py).
"""

import collections
import gc
import math
from typing import Callable, Deque, Dict, Final, List, Optional, Tuple

import numpy as np

from eha_control.control.controllers import Controller
from eha_control.control.supervisor import Event, Output, sample, Sample, Supervisor
from eha_sim.rig import Rig
from eha_sim.scenarios import Scenario

# inject(k, samples, now) -> (samples, now): what the loop receives at sample k
Inject = Callable[[int, Dict[str, Sample], float], Tuple[Dict[str, Sample], float]]

LOGGED = ('t', 'y', 'y_ref', 'v', 'v_ref', 'p_load', 'spool', 'u', 'u_unsat', 'mu',
          'v_hat', 'spool_rate', 'spool_rate_hat',
          'd2', 'd3', 'd5', 'd2_hat', 'd3_hat', 'd5_hat', 'compute_time',
          'y_meas', 'p_load_meas', 'spool_meas')
# the columns a controller's internals give (NaN where it has none), by index in LOGGED
FROM_INTERNALS: Final = tuple((i, name) for i, name in enumerate(LOGGED) if name in (
    'y_ref', 'v_ref', 'u_unsat', 'mu', 'v_hat', 'spool_rate_hat', 'd2_hat', 'd3_hat',
    'd5_hat', 'compute_time'))
WIDTH: Final = len(LOGGED)


def closed_loop(scenario: Scenario, ctrl: Controller, sup: Supervisor, rig: Rig,
                full_state: bool, progress: Optional[Callable[[float], None]] = None,
                inject: Optional[Inject] = None
                ) -> Tuple[Dict[str, np.ndarray], List[Tuple[int, Event]]]:
    """Run ``scenario``'s samples; return the logged columns and the supervisor's events."""
    # the loop makes short-lived tuples and dicts and no cycles: without the
    # cyclic collector's passes over them a study run is about 5 % faster
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _closed_loop(scenario, ctrl, sup, rig, full_state, progress, inject)
    finally:
        if collecting:
            gc.enable()


def _closed_loop(scenario: Scenario, ctrl: Controller, sup: Supervisor, rig: Rig,
                 full_state: bool, progress: Optional[Callable[[float], None]],
                 inject: Optional[Inject]
                 ) -> Tuple[Dict[str, np.ndarray], List[Tuple[int, Event]]]:
    events: List[Tuple[int, Event]] = []
    # as a reference topic sends them
    setpoints: Deque[Tuple[float, float]] = collections.deque(scenario.setpoints)
    control_rate: float = scenario.control_rate
    dt = 1.0 / control_rate
    n = int(round(scenario.duration * control_rate)) + 1
    buf: List[float] = [math.nan] * (n * WIDTH)
    report_every = max(1, n // 50)
    # loop latency: the valve gets each command delay_samples periods late (a
    # realtime rig applies the command of sample k at k + 1 or k + 2)
    pending: Deque[float] = collections.deque([0.0] * scenario.delay_samples)
    u_held = u_valve_held = 0.0
    # stalls: samples the controller never sees (the valve holds its command);
    # its next step sees the whole gap as one dt
    every_k, hold_k = 0, 0
    if scenario.stalls:
        every_k = int(round(scenario.stalls[0] / dt))
        hold_k = int(round(scenario.stalls[1] / dt))
    # jitter: commands in flight (arrival s, u), in order; the valve takes the newest arrived
    in_flight: Deque[Tuple[float, float]] = collections.deque()
    jitter_rng = np.random.default_rng(scenario.seed + 1)
    jitter = scenario.jitter
    typical, spread, spike, spike_every = jitter or (0.0, 0.0, 0.0, math.inf)
    open_loop = scenario.open_loop
    arrived = -math.inf
    for k in range(n):
        # the node's view: stamps in ns (sim_node stamps rig time), received now
        t_ns = int(round(rig.t * 1e9))
        meas, d2, d3, d5 = rig.sample(full_state, t_ns / 1e9)
        now = meas.t
        samples = {'piston': sample(t_ns, meas.y, now), 'p_load': sample(t_ns, meas.p_load, now),
                   'spool': sample(t_ns, meas.spool, now)}
        intact = True        # untouched samples are the measurement's (a rig's are finite)
        if inject is not None:
            samples, now = inject(k, samples, now)
            intact = (samples.get('piston') == Sample(t_ns, meas.y, meas.t)
                      and samples.get('p_load') == Sample(t_ns, meas.p_load, meas.t)
                      and samples.get('spool') == Sample(t_ns, meas.spool, meas.t))
        while setpoints and setpoints[0][0] <= meas.t + 1e-12:
            ctrl.setpoint(setpoints.popleft()[1])
        out: Optional[Output] = None
        if every_k and k >= every_k and 0 < k % every_k < hold_k:
            u = u_held                                # stalled: the valve keeps the command
        else:
            out = sup.tick(samples, now, t_ns, meas=meas if intact else None)
            for e in out.events:
                events.append((k, e))
            u = u_held if out.u is None else out.u    # hold: the valve keeps the command
        if open_loop is not None:
            u = open_loop(rig.t)
        # the valve's command range, as sim_node applies it: what is logged as u
        # and what (delay_samples later) reaches the valve
        u_valid, clipped = rig.sanitize_command(u)
        if out is not None and ctrl.t0 is not None:
            if not out.stepped and out.u is not None:
                ctrl.held(u_valid, meas.t)    # a fault's safe command reached the valve
            elif open_loop is not None or clipped:
                ctrl.command_applied(u_valid)     # another command than the step's
        u = u_held = u_valid
        _log_row(buf, k * WIDTH, rig, u, d2, d3, d5, meas.y, meas.p_load, meas.spool,
                 ctrl.latest())
        if progress and k % report_every == 0:
            progress(k / (n - 1))
        if k < n - 1:
            if jitter is not None:
                late = typical + spread * abs(jitter_rng.standard_normal())
                if jitter_rng.random() < dt / spike_every:
                    late += spike
                arrived = max(arrived, meas.t + late)    # one writer: in order
                in_flight.append((arrived, u))
                while in_flight and in_flight[0][0] <= meas.t + 1e-12:
                    u_valve_held = in_flight.popleft()[1]
                u_valve = u_valve_held
            elif pending:
                # the controller is not told: on a rig it does not know the latency
                pending.append(u)
                u_valve = pending.popleft()
            else:
                u_valve = u
            rig.advance(u_valve, dt)
    rows = np.fromiter(buf, dtype=float, count=len(buf)).reshape(n, WIDTH)
    return {name: np.ascontiguousarray(rows[:, j]) for j, name in enumerate(LOGGED)}, events


def _log_row(buf: List[float], base: int, rig: Rig, u: float, d2: float, d3: float,
             d5: float, y_meas: float, p_load_meas: float, spool_meas: float,
             internals: Dict[str, float]) -> None:
    """Write one sample's row in LOGGED order: the true state, then what the sensors gave."""
    x = rig.x
    buf[base] = rig.t
    buf[base + 1] = x[0]
    buf[base + 3] = x[1]
    buf[base + 5] = x[2]
    buf[base + 6] = x[3]
    buf[base + 7] = u
    buf[base + 11] = x[4]
    buf[base + 13] = d2
    buf[base + 14] = d3
    buf[base + 15] = d5
    # what the sensors gave the controller (noisy): what a bag records
    buf[base + 20] = y_meas
    buf[base + 21] = p_load_meas
    buf[base + 22] = spool_meas
    for i, name in FROM_INTERNALS:
        buf[base + i] = internals.get(name, math.nan)
