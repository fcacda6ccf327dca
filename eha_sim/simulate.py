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
The offline closed loop: the rig model and a controller, sample by sample.

The same supervisor and ``Controller.step`` that the ROS node runs step here
at the control rate (a lockstep loop whose steady clock is the rig's time);
the rig integrates the held command between samples.  The command goes
through ``Rig.sanitize_command`` (the valve's range, NaN -> 0 V) exactly as in
``sim_node``, and the controller is told when it was changed.  ``inject``
alters what the loop receives (NaN, stale, late or missing samples), so every
watchdog rule runs offline.  ``setpoints`` reach the controller as a
reference topic's messages reach ftdotc_node (``Controller.setpoint``, before
the step of their time).  No ROS needed.
"""

import collections
import dataclasses
import math
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from eha_control.analysis.metrics import compute_metrics
from eha_control.analysis.trajectory import Trajectory
from eha_control.control.controllers import make_controller
from eha_control.control.supervisor import Event, Fault, Limits, Policy, Sample, Supervisor
from eha_sim.rig import Rig
from eha_sim.scenarios import Scenario

# inject(k, samples, now) -> (samples, now): what the loop receives at sample k
Inject = Callable[[int, Dict[str, Sample], float], Tuple[Dict[str, Sample], float]]

LOGGED = ('t', 'y', 'y_ref', 'v', 'v_ref', 'p_load', 'spool', 'u', 'u_unsat', 'mu',
          'v_hat', 'spool_rate', 'spool_rate_hat',
          'd2', 'd3', 'd5', 'd2_hat', 'd3_hat', 'd5_hat', 'compute_time',
          'y_meas', 'p_load_meas', 'spool_meas')


def run(scenario: Scenario, controller: Optional[str] = None,
        progress: Optional[Callable[[float], None]] = None,
        inject: Optional[Inject] = None) -> Tuple[Trajectory, Dict]:
    """Simulate ``scenario``; returns the trajectory and its metrics."""
    params = dict(scenario.controller_params)
    if controller:
        params['controller'] = controller
    ctrl = make_controller(params)
    sup = Supervisor(ctrl, Policy.from_params(params), Limits.from_params(params),
                     lockstep=True)
    sup.activate()
    events: List[Tuple[int, Event]] = []
    rig = Rig(scenario.rig, seed=scenario.seed, noise=scenario.noise, nominal=ctrl.model)
    rig.reset(scenario.initial_position)
    setpoints = collections.deque(scenario.setpoints)    # as a reference topic sends them
    dt = 1.0 / scenario.control_rate
    n = int(round(scenario.duration * scenario.control_rate)) + 1
    log = {name: np.empty(n) for name in LOGGED}
    full_state = params['mode'] == 'full_state'
    report_every = max(1, n // 50)
    # loop latency: the valve gets each command delay_samples periods late (a
    # realtime rig applies the command of sample k at k + 1 or k + 2)
    pending = collections.deque([0.0] * scenario.delay_samples)
    u_held = u_valve_held = 0.0
    # stalls: samples the controller never sees (the valve holds its command);
    # its next step sees the whole gap as one dt
    every_k, hold_k = ((int(round(scenario.stalls[0] / dt)), int(round(scenario.stalls[1] / dt)))
                       if scenario.stalls else (0, 0))
    # jitter: commands in flight (arrival s, u), in order; the valve takes the newest arrived
    in_flight: collections.deque = collections.deque()
    jitter_rng = np.random.default_rng(scenario.seed + 1)
    typical, spread, spike, spike_every = scenario.jitter or (0.0, 0.0, 0.0, math.inf)
    arrived = -math.inf
    for k in range(n):
        meas = rig.measure(full_state=full_state)
        truth = rig.truth()
        # the node's view: stamps in ns (sim_node stamps rig time), received now
        t_ns = int(round(meas.t * 1e9))
        meas = dataclasses.replace(meas, t=t_ns / 1e9)
        now = meas.t
        samples = {'piston': Sample(t_ns, meas.y, now), 'p_load': Sample(t_ns, meas.p_load, now),
                   'spool': Sample(t_ns, meas.spool, now)}
        if inject is not None:
            samples, now = inject(k, samples, now)
        while setpoints and setpoints[0][0] <= meas.t + 1e-12:
            ctrl.setpoint(setpoints.popleft()[1])
        intact = all(samples.get(key) == Sample(t_ns, getattr(meas, attr), meas.t)
                     for key, attr in (('piston', 'y'), ('p_load', 'p_load'),
                                       ('spool', 'spool')))
        if every_k and k >= every_k and 0 < k % every_k < hold_k:
            u = u_held                                # stalled: the valve keeps the command
            out = None
        else:
            out = sup.tick(samples, now, t_ns, meas=meas if intact else None)
            events.extend((k, e) for e in out.events)
            u = u_held if out.u is None else out.u    # hold: the valve keeps the command
        if scenario.open_loop is not None:
            u = scenario.open_loop(rig.t)
        # the valve's command range, as sim_node applies it: what is logged as u
        # and what (delay_samples later) reaches the valve
        u_valid, clipped = rig.sanitize_command(u)
        if out is not None and ctrl.t0 is not None:
            if not out.stepped and out.u is not None:
                ctrl.held(u_valid, meas.t)    # a fault's safe command reached the valve
            elif scenario.open_loop is not None or clipped:
                ctrl.command_applied(u_valid)     # another command than the step's
        u = u_held = u_valid
        internals = ctrl.internals()
        x = rig.x
        row = {
            't': rig.t, 'y': x[0], 'v': x[1], 'p_load': x[2], 'spool': x[3],
            'spool_rate': x[4], 'u': u, 'd2': truth['d2'], 'd3': truth['d3'],
            'd5': truth['d5'],
            # what the sensors gave the controller (noisy): what a bag records
            'y_meas': meas.y, 'p_load_meas': meas.p_load, 'spool_meas': meas.spool,
        }
        for name in LOGGED:
            log[name][k] = row[name] if name in row else internals.get(name, np.nan)
        if progress and k % report_every == 0:
            progress(k / (n - 1))
        if k < n - 1:
            if scenario.jitter is not None:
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
    if progress:
        progress(1.0)
    traj = Trajectory(log)
    metrics = compute_metrics(traj, u_limit=scenario.rig.valve.u_max,
                              domain_events=rig.domain_events,
                              closed_loop=scenario.open_loop is None)
    # the supervisor's verdict: a latched run failed whatever its errors say
    metrics['faults'] = sup.fault_entries
    metrics['latched'] = sup.fault is Fault.LATCHED
    if metrics['latched']:
        metrics['diverged'] = True
    metrics['events'] = [f'{k / scenario.control_rate:.4f} s {e.level}: {e.text}'
                         for k, e in events]
    metrics['controller'] = ctrl.name
    metrics['scenario'] = scenario.name
    metrics['mode'] = params['mode']
    return traj, metrics
