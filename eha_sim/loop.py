# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The offline adapter of the closed loop, typed for mypyc: the rig model as its I/O.

``closed_loop`` runs ``scenario``'s samples through ``control/loop.py``'s
``Loop`` (the sequence ftdotc_node runs too): ``OfflineIo`` samples the rig at
the control rate (a lockstep loop whose steady clock is the rig's time),
applies ``inject`` (what the loop receives), hands the command through the
valve's range (``Rig.sanitize_command``, as sim_node) or an open-loop
experiment, and ``Valve`` delays it (``delay_samples``, ``jitter``) before the
rig integrates it.  Stalls are samples the loop never sees.  Each sample is
logged into one preallocated row-major buffer of floats rather than a dict per
sample (a Python float per cell; numpy scalars per cell are slower, compiled or
not).  Compiled with the rig, the supervisor and the controller
(``control/compiled.py``) it calls them natively; interpreted it is the same
code and gives the same numbers to the bit (test_compiled.py).
"""

import collections
import gc
import math
from typing import Callable, Deque, Dict, Final, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from eha_control.control.controllers import Controller
from eha_control.control.loop import Loop
from eha_control.control.signals import Measurement
from eha_control.control.supervisor import Event, sample, Sample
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


class OfflineIo:
    """The rig as the loop's I/O and clock: one sample per period, the command held."""

    def __init__(self, scenario: Scenario, rig: Rig, full_state: bool,
                 inject: Optional[Inject]) -> None:
        self.rig = rig
        self.full_state = full_state
        self.inject = inject
        self.open_loop = scenario.open_loop
        self.u = 0.0                    # what the valve holds (the last command)
        self.t_ns = 0
        self.now = 0.0
        self.samples: Dict[str, Sample] = {}
        self.meas = Measurement(t=0.0, y=0.0, p_load=0.0, spool=0.0)
        self.intact = True
        self.d = (0.0, 0.0, 0.0)        # the true lumped disturbances

    def take(self, k: int) -> None:
        """Sample the rig: the node's view, stamps in ns (sim_node stamps rig time)."""
        t_ns = int(round(self.rig.t * 1e9))
        meas, d2, d3, d5 = self.rig.sample(self.full_state, t_ns / 1e9)
        now = meas.t
        samples = {'piston': sample(t_ns, meas.y, now), 'p_load': sample(t_ns, meas.p_load, now),
                   'spool': sample(t_ns, meas.spool, now)}
        intact = True        # untouched samples are the measurement's (a rig's are finite)
        if self.inject is not None:
            samples, now = self.inject(k, samples, now)
            intact = (samples.get('piston') == Sample(t_ns, meas.y, meas.t)
                      and samples.get('p_load') == Sample(t_ns, meas.p_load, meas.t)
                      and samples.get('spool') == Sample(t_ns, meas.spool, meas.t))
        self.t_ns, self.now, self.samples, self.intact = t_ns, now, samples, intact
        self.meas, self.d = meas, (d2, d3, d5)

    def read(self) -> Tuple[Mapping[str, Optional[Sample]], Optional[Measurement]]:
        """Return this sample's (injected) samples, and its full state when untouched."""
        return self.samples, self.meas if self.intact else None

    def write(self, stamp_ns: int, u: Optional[float]) -> Tuple[Optional[float], bool]:
        """Hand the command to the valve (None: it keeps its command) through its range."""
        if u is None:
            u = self.u
        if self.open_loop is not None:
            u = self.open_loop(self.rig.t)
        # the valve's command range, as sim_node applies it: what is logged as u
        self.u, clipped = self.rig.sanitize_command(u)
        return self.u, self.open_loop is not None or clipped is not None

    def steady(self) -> float:
        """Return the steady clock: the rig's time as the loop received the sample."""
        return self.now

    def wall_ns(self) -> int:
        """Return the stamps' clock: the rig's time."""
        return self.t_ns


class Valve:
    """The loop's latency: commands reach the valve late (delay_samples or jitter)."""

    def __init__(self, scenario: Scenario) -> None:
        # a realtime rig applies the command of sample k at k + 1 or k + 2; the
        # controller is not told: on a rig it does not know the latency
        self.pending: Deque[float] = collections.deque([0.0] * scenario.delay_samples)
        # jitter: commands in flight (arrival s, u), in order; the valve takes the newest arrived
        self.in_flight: Deque[Tuple[float, float]] = collections.deque()
        self.rng = np.random.default_rng(scenario.seed + 1)
        self.jitter = scenario.jitter
        self.dt = 1.0 / scenario.control_rate
        self.arrived = -math.inf
        self.held = 0.0

    def reaching(self, u: float, t: float) -> float:
        """Take the command sent at ``t``; return the one the valve holds until the next."""
        jitter = self.jitter
        if jitter is not None:
            typical, spread, spike, spike_every = jitter
            late = typical + spread * abs(self.rng.standard_normal())
            if self.rng.random() < self.dt / spike_every:
                late += spike
            self.arrived = max(self.arrived, t + late)    # one writer: in order
            self.in_flight.append((self.arrived, u))
            while self.in_flight and self.in_flight[0][0] <= t + 1e-12:
                self.held = self.in_flight.popleft()[1]
            return self.held
        if self.pending:
            self.pending.append(u)
            return self.pending.popleft()
        return u


class Schedule:
    """A scenario's setpoints (time s, position m), as a reference topic sends them."""

    def __init__(self, setpoints: Sequence[Tuple[float, float]]) -> None:
        self.points: Deque[Tuple[float, float]] = collections.deque(setpoints)

    def due(self, stamp_ns: int) -> Optional[float]:
        """Return the newest setpoint due at ``stamp_ns`` (None: none)."""
        t = stamp_ns / 1e9
        target = None
        while self.points and self.points[0][0] <= t + 1e-12:
            target = self.points.popleft()[1]
        return target

    def give(self, controller: Controller, position: float, now: float) -> None:
        """Hand it to the controller (before the step of its time)."""
        controller.setpoint(position)


def closed_loop(loop: Loop, io: OfflineIo, scenario: Scenario,
                progress: Optional[Callable[[float], None]] = None
                ) -> Tuple[Dict[str, np.ndarray], List[Tuple[int, Event]]]:
    """Run ``scenario``'s samples; return the logged columns and the supervisor's events."""
    # the loop makes short-lived tuples and dicts and no cycles: without the
    # cyclic collector's passes over them a study run is about 5 % faster
    collecting = gc.isenabled()
    gc.disable()
    try:
        return _closed_loop(loop, io, scenario, progress)
    finally:
        if collecting:
            gc.enable()


def _closed_loop(loop: Loop, io: OfflineIo, scenario: Scenario,
                 progress: Optional[Callable[[float], None]]
                 ) -> Tuple[Dict[str, np.ndarray], List[Tuple[int, Event]]]:
    events: List[Tuple[int, Event]] = []
    dt = 1.0 / scenario.control_rate
    n = int(round(scenario.duration * scenario.control_rate)) + 1
    buf: List[float] = [math.nan] * (n * WIDTH)
    report_every = max(1, n // 50)
    # stalls: samples the loop never sees (the valve holds its command); its
    # next step sees the whole gap as one dt
    every_k, hold_k = 0, 0
    if scenario.stalls:
        every_k = int(round(scenario.stalls[0] / dt))
        hold_k = int(round(scenario.stalls[1] / dt))
    valve = Valve(scenario)
    rig, ctrl = io.rig, loop.controller
    for k in range(n):
        io.take(k)
        if every_k and k >= every_k and 0 < k % every_k < hold_k:
            io.write(io.t_ns, None)                     # stalled: the valve keeps the command
        else:
            for e in loop.update().events:
                events.append((k, e))
        meas = io.meas
        _log_row(buf, k * WIDTH, rig, io.u, io.d, meas.y, meas.p_load, meas.spool,
                 ctrl.latest())
        if progress and k % report_every == 0:
            progress(k / (n - 1))
        if k < n - 1:
            rig.advance(valve.reaching(io.u, meas.t), dt)
    rows = np.fromiter(buf, dtype=float, count=len(buf)).reshape(n, WIDTH)
    return {name: np.ascontiguousarray(rows[:, j]) for j, name in enumerate(LOGGED)}, events


def _log_row(buf: List[float], base: int, rig: Rig, u: float, d: Tuple[float, float, float],
             y_meas: float, p_load_meas: float, spool_meas: float,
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
    buf[base + 13] = d[0]
    buf[base + 14] = d[1]
    buf[base + 15] = d[2]
    # what the sensors gave the controller (noisy): what a bag records
    buf[base + 20] = y_meas
    buf[base + 21] = p_load_meas
    buf[base + 22] = spool_meas
    for i, name in FROM_INTERNALS:
        buf[base + i] = internals.get(name, math.nan)
