# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The identification experiment: what the ``identification`` controller commands.

A low-gain PID position loop around a slow reference with a seeded multi-sine
command dither on top, and once per ``period`` a segment of constant command
(a constant spool opening) for ``hold`` seconds, cycling through ``levels`` in
both directions.  The dither excites the spool (omega_v, zeta_v, k_e) and the
hydraulic mode (beta_e, m); the constant openings give the flow gain per
direction and the dead zone (velocity against opening).  Two limits hold at
every sample: |u| <= u_limit, and outside the stroke window [y_min, y_max] the
dither and any constant opening stop and only the loop acts, never pushing
further out.  After ``cycles`` passes through ``levels`` (``end_time``) the
experiment ends by itself: the loop alone holds the piston where it was at
that moment (no dither, no constant opening), phase DONE, for as long as the
node runs.  ROS-free; ``IdentificationController`` (control/controllers.py)
wraps it in the step API.
"""

import math
from typing import Tuple

import numpy as np

from eha_control.control import spec
from eha_control.control.baselines import PidLaw

# the phase the experiment is in at a sample (controller state, for the record)
LOOP, HOLD, RECOVER, DONE = 0.0, 1.0, 2.0, 3.0


def multisine(amplitude: float, omega_min: float, omega_max: float, n: int,
              seed: int) -> Tuple[np.ndarray, np.ndarray, float]:
    """
    Return (omegas, phases, scale) of a seeded multi-sine whose peak is ``amplitude``.

    Log-spaced frequencies, random phases; the peak is measured over one period
    of the slowest sine at ten samples per period of the fastest.
    """
    omegas = np.geomspace(omega_min, omega_max, n) if n > 1 else np.array([omega_min])
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, n)
    span = 2.0 * math.pi / omega_min
    t = np.linspace(0.0, span, int(min(2e5, max(1e3, 10.0 * span * omega_max / math.pi))))
    peak = 0.0
    for chunk in np.array_split(t, max(1, len(t) // 20000)):
        peak = max(peak, float(np.abs(np.sin(np.outer(chunk, omegas) + phases).sum(1)).max()))
    return omegas, phases, (amplitude / peak if peak > 0.0 else 0.0)


class Excitation:
    """The experiment's command for a sample: loop + dither, constant opening, or recover."""

    def __init__(self, gains: spec.Identification, velocity_gain: float):
        self.g = gains
        self.loop = PidLaw(spec.Pid(kp=gains.kp, ki=gains.ki, kd=0.0, kff=1.0, kaw=1.0),
                           velocity_gain)
        self.omegas, self.phases, self.scale = multisine(
            gains.dither_amplitude, gains.dither_omega_min, gains.dither_omega_max,
            gains.dither_sines, gains.seed)
        self.reset(0.0)

    @property
    def end_time(self) -> float:
        """Return when the experiment ends (s after its start; inf: never, cycles = 0)."""
        g = self.g
        return g.cycles * len(g.levels) * g.period if g.cycles > 0 else math.inf

    def reset(self, y: float) -> None:
        """Start over at position y: loop at rest, no segment aborted."""
        self.loop.reset(y)
        self.aborted = -1          # the cycle whose constant opening met the window
        self.parked = math.nan     # the position held once the experiment has ended

    def dither(self, t: float) -> float:
        """Return the multi-sine dither at time t (V)."""
        return self.scale * float(np.sin(self.omegas * t + self.phases).sum())

    def compute(self, y: float, ref, t: float, dt: float) -> Tuple[float, float, float]:
        """Return (u, velocity estimate, phase) for this sample; |u| <= u_limit."""
        g = self.g
        limit = g.u_limit
        if t >= self.end_time:
            # done: the loop alone holds the piston where the end found it (inside
            # the window), at rest
            if math.isnan(self.parked):
                self.parked = min(max(y, g.y_min), g.y_max)
            u, v = self.loop.compute(y, (self.parked, 0.0, 0.0, 0.0, 0.0), dt, limit)
            return min(max(u, -limit), limit), v, DONE
        inside = g.y_min <= y <= g.y_max
        # the loop's reference stays inside the window whatever reference.* says
        target = (min(max(ref[0], g.y_min), g.y_max),) + tuple(ref[1:])
        integral = self.loop.integral
        u_loop, v = self.loop.compute(y, target, dt, limit)
        cycle = int(math.floor(t / g.period))
        holding = t - cycle * g.period >= g.period - g.hold and cycle != self.aborted
        if holding and inside:
            level = g.levels[cycle % len(g.levels)]
            # the integrator keeps its value: the loop takes over where it left
            self.loop.integral = integral
            return level, v, HOLD
        if holding:
            self.aborted = cycle
        if not inside:
            # only the loop, and never outwards
            u = min(u_loop, 0.0) if y > g.y_max else max(u_loop, 0.0)
            return min(max(u, -limit), limit), v, RECOVER
        u = u_loop + self.dither(t)
        return min(max(u, -limit), limit), v, LOOP
