# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The offline closed loop: the rig model and a controller, sample by sample.

The loop ftdotc_node runs (control/loop.py's ``Loop``: the supervisor and
``Controller.step``) steps here at the control rate, its I/O the rig model
(eha_sim/loop.py: a lockstep loop whose steady clock is the rig's time); the
rig integrates the held command between samples.  The command goes
through ``Rig.sanitize_command`` (the valve's range, NaN -> 0 V) exactly as in
``sim_node``, and the controller is told when it was changed.  ``inject``
alters what the loop receives (NaN, stale, late or missing samples), so every
watchdog rule runs offline.  ``setpoints`` reach the controller as a
reference topic's messages reach ftdotc_node (``Controller.setpoint``, before
the step of their time).  No ROS needed.
"""

from typing import Callable, Dict, Optional, Tuple

from eha_control.analysis.metrics import compute_metrics
from eha_control.control.loop import Loop
from eha_control.control.params import settings_of
from eha_control.control.supervisor import Fault
from eha_control.trajectory import Trajectory
from eha_sim.loop import closed_loop, Inject, LOGGED, OfflineIo, Schedule
from eha_sim.rig import Rig
from eha_sim.scenarios import Scenario

__all__ = ['Inject', 'LOGGED', 'run']


def run(scenario: Scenario, controller: Optional[str] = None,
        progress: Optional[Callable[[float], None]] = None,
        inject: Optional[Inject] = None) -> Tuple[Trajectory, Dict]:
    """Simulate ``scenario``; returns the trajectory and its metrics."""
    settings = scenario.settings
    if controller:              # the scenario's set with another controller, validated again
        settings = settings_of({**scenario.controller_params, 'controller': controller})
    rig = Rig(scenario.rig, seed=scenario.seed, noise=scenario.noise, nominal=settings.model)
    rig.reset(scenario.initial_position)
    io = OfflineIo(scenario, rig, settings.control.mode == 'full_state', inject)
    loop = Loop(settings, io, io, lockstep=True, setpoints=Schedule(scenario.setpoints))
    sup, ctrl = loop.supervisor, loop.controller
    sup.activate()
    log, events = closed_loop(loop, io, scenario, progress)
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
    metrics['mode'] = settings.control.mode
    return traj, metrics
