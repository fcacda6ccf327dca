# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Baseline estimators and controllers for the comparison with FT-DOTC.

* ``LevantEstimator``: the observer of the ``ofcdr`` reconstruction of the paper's
  benchmark [35] (output-feedback backstepping with a Levant robust exact
  differentiator disturbance observer), here Levant's differentiator around the
  known part of the model, i.e. a sliding-mode disturbance observer.  [35] is
  not available: this follows the paper's description of it and is named a
  reconstruction everywhere.
* ``EsoEstimator``: linear extended state observers (all poles at -omega_o), the
  estimator of the ``eso`` baseline (ESO-based backstepping).
* ``PidController``: PID position loop with velocity feed-forward, filtered
  derivative and back-calculation anti-windup, the industry default.

docs/baselines.md gives the equations and the gains.
"""

import math
from typing import Tuple

from eha_control.control.interfaces import Estimate
from eha_control.control import spec
from eha_control.control.model import NominalModel
from eha_control.control.signals import command_at, first_order_hold, Measurement, ValveHold


def _sig(x: float, p: float) -> float:
    return math.copysign(abs(x) ** p, x)


class LevantObserver:
    """
    Levant's robust exact differentiator around a known model: a sliding-mode observer.

    For a channel of relative degree n (1 or 2) from the measurement f with
    d^n f/dt^n = drift + d, and |dd/dt| <= L, the non-recursive form
    (Levant 2003) is, with s = z0 - f,
      n = 2: z0' = z1 - 2 L^(1/3) sig(s)^(2/3),  z1' = drift + z2 - 2.12 L^(2/3) sig(s)^(1/3),
             z2' = -1.1 L sgn(s)
      n = 1: z0' = drift + z1 - 1.5 L^(1/2) sig(s)^(1/2),  z1' = -1.1 L sgn(s)
    so z1 (n = 2) is the rate and the last state the disturbance estimate.
    Explicit Euler sub-steps; the measurement is interpolated linearly.
    """

    def __init__(self, order: int, lipschitz: float):
        if order not in (1, 2):
            raise ValueError(f'observer order {order} must be 1 or 2')
        self.order = order
        L = lipschitz
        self.k: Tuple[float, ...]
        if order == 2:
            self.k = (2.0 * L ** (1 / 3), 2.12 * L ** (2 / 3), 1.1 * L)
        else:
            self.k = (1.5 * L ** 0.5, 1.1 * L)
        self.z = [0.0] * (order + 1)

    def reset(self, value: float) -> None:
        """Rest at ``value``, zero rate and disturbance."""
        self.z = [value] + [0.0] * self.order

    def derivative(self, f: float, drift: float):
        """Right-hand side of the observer for measurement f and model drift."""
        z, k = self.z, self.k
        s = z[0] - f
        sgn = math.copysign(1.0, s) if s else 0.0
        if self.order == 2:
            return (z[1] - k[0] * _sig(s, 2 / 3), drift + z[2] - k[1] * _sig(s, 1 / 3),
                    -k[2] * sgn)
        return (drift + z[1] - k[0] * _sig(s, 0.5), -k[1] * sgn)


class LevantEstimator:
    """OFCDR reconstruction: Levant sliding-mode observers on the three channels."""

    SUBSTEPS = 10

    def __init__(self, model: NominalModel, gains: spec.Ofcdr):
        self.model = model
        self.pos = LevantObserver(2, gains.L_pos)
        self.pressure = LevantObserver(1, gains.L_pressure)
        self.spool = LevantObserver(2, gains.L_spool)
        self.valve = ValveHold()        # a fault's safe value (hold)

    def prepare(self, dt: float) -> None:
        """Nothing to precompute."""

    def reset(self, meas: Measurement, u: float) -> None:
        """Start at the measurements with zero rates and disturbances."""
        self.pos.reset(meas.y)
        self.pressure.reset(meas.p_load)
        self.spool.reset(meas.spool)
        self.previous = (meas.y, meas.p_load, meas.spool)
        self.valve.clear()

    def hold(self, u: float, t: float) -> None:
        """Hear that the valve holds u from time t on (a fault's safe value), until update."""
        self.valve.hold(u, t)

    def update(self, meas: Measurement, u_prev: float, dt: float) -> Estimate:
        """Return (x2_hat, x5_hat, Delta_hat)."""
        safe = self.valve.take()
        m = self.model
        n = self.SUBSTEPS
        h = dt / n
        for j, (y, p, ve) in enumerate(first_order_hold(self.previous, meas, n)):
            # the command over this sub-step, at its midpoint
            u = command_at(meas.t - dt + (j + 0.5) * h, u_prev, safe)
            v, vd = self.pos.z[1], self.spool.z[1]
            steps = ((self.pos, self.pos.derivative(y, m.f2(v, p))),
                     (self.pressure, self.pressure.derivative(p, m.f3(v, p, ve))),
                     (self.spool, self.spool.derivative(ve, m.f5(ve, vd, u))))
            for obs, d in steps:
                obs.z = [a + h * b for a, b in zip(obs.z, d)]
        self.previous = (meas.y, meas.p_load, meas.spool)
        return self.pos.z[1], self.spool.z[1], (self.pos.z[2], self.pressure.z[1],
                                                self.spool.z[2])


class EsoEstimator:
    """
    Linear extended state observers, all poles at -omega (binomial gains).

    Position channel (y, v, d2), pressure channel (P_L, d3), spool channel
    (v_e, v_e', d5); explicit Euler sub-steps with linearly interpolated samples.
    """

    SUBSTEPS = 8

    def __init__(self, model: NominalModel, gains: spec.Eso):
        self.model = model
        w1, w2, w3 = gains.omega_pos, gains.omega_pressure, gains.omega_spool
        self.l_pos = (3 * w1, 3 * w1 * w1, w1 ** 3)
        self.l_p = (2 * w2, w2 * w2)
        self.l_sp = (3 * w3, 3 * w3 * w3, w3 ** 3)
        self.valve = ValveHold()        # a fault's safe value (hold)

    def prepare(self, dt: float) -> None:
        """Nothing to precompute."""

    def reset(self, meas: Measurement, u: float) -> None:
        """Start at the measurements with zero rates and estimates."""
        self.y, self.v, self.d2 = meas.y, 0.0, 0.0
        self.p, self.d3 = meas.p_load, 0.0
        self.ve, self.vd, self.d5 = meas.spool, 0.0, 0.0
        self.previous = (meas.y, meas.p_load, meas.spool)
        self.valve.clear()

    def hold(self, u: float, t: float) -> None:
        """Hear that the valve holds u from time t on (a fault's safe value), until update."""
        self.valve.hold(u, t)

    def update(self, meas: Measurement, u_prev: float, dt: float) -> Estimate:
        """Return (x2_hat, x5_hat, Delta_hat)."""
        safe = self.valve.take()
        m = self.model
        n = self.SUBSTEPS
        h = dt / n
        for j, (y, p, ve) in enumerate(first_order_hold(self.previous, meas, n)):
            # the command over this sub-step, at its midpoint
            u = command_at(meas.t - dt + (j + 0.5) * h, u_prev, safe)
            ey, ep, ev = y - self.y, p - self.p, ve - self.ve
            dy = self.v + self.l_pos[0] * ey
            dv = m.f2(self.v, p) + self.d2 + self.l_pos[1] * ey
            dd2 = self.l_pos[2] * ey
            dp = m.f3(self.v, p, ve) + self.d3 + self.l_p[0] * ep
            dd3 = self.l_p[1] * ep
            dve = self.vd + self.l_sp[0] * ev
            dvd = m.f5(ve, self.vd, u) + self.d5 + self.l_sp[1] * ev
            dd5 = self.l_sp[2] * ev
            self.y += h * dy
            self.v += h * dv
            self.d2 += h * dd2
            self.p += h * dp
            self.d3 += h * dd3
            self.ve += h * dve
            self.vd += h * dvd
            self.d5 += h * dd5
        self.previous = (meas.y, meas.p_load, meas.spool)
        return self.v, self.vd, (self.d2, self.d3, self.d5)


class PidLaw:
    """
    PID position loop with velocity feed-forward and back-calculation anti-windup.

    u = kff y_d' + kp e + ki int(e) + kd (y_d' - filtered dy/dt).
    """

    def __init__(self, gains: spec.Pid, velocity_gain: float):
        self.velocity_gain = velocity_gain
        self.tf = gains.tf
        self.retune(gains)
        self.reset(0.0)

    def retune(self, gains: spec.Pid) -> None:
        """Take new gains from the next step on; the integral and the filter keep their state."""
        # normalised gains (1/s, 1/s^2, -, -) -> volts per metre etc.
        self.kp, self.ki, self.kd, self.kff = (
            g / self.velocity_gain for g in (gains.kp, gains.ki, gains.kd, gains.kff))
        self.kaw = gains.kaw

    def reset(self, y: float) -> None:
        """Zero integral, derivative filter at rest at y."""
        self.integral = 0.0
        self.y_f = y
        self.dy_f = 0.0

    def compute(self, y: float, ref, dt: float, u_max: float) -> Tuple[float, float]:
        """Return (u_unsat, velocity estimate) for this sample."""
        e = ref[0] - y
        # derivative on the measurement, first-order filter with time constant tf
        alpha = dt / (self.tf + dt)
        y_f = self.y_f + alpha * (y - self.y_f)
        self.dy_f = (y_f - self.y_f) / dt
        self.y_f = y_f
        u = (self.kff * ref[1] + self.kp * e + self.ki * self.integral
             + self.kd * (ref[1] - self.dy_f))
        u_sat = min(max(u, -u_max), u_max)
        self.integral += dt * (e + self.kaw * (u_sat - u))
        return u, self.dy_f
