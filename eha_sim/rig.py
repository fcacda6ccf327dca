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
The simulated rig: the EHA model (1) with friction, dead zone, bias, disturbances.

State x = (y, dy/dt, P_L, v_e, dv_e/dt).  A fixed-step RK4 integrates the plant
at ``integrator.rate_hz`` (10 kHz by default) with the valve command held
between controller samples.  The code is plain scalar Python on purpose: for a
five-state ODE it is several times faster than numpy calls.
"""

import math
from typing import Dict, Optional, Tuple

import numpy as np

from eha_control.control.model import dead_zone, NominalModel
from eha_control.control.signals import Measurement
from eha_sim.params import friction_force, RigParams


class RigDiverged(RuntimeError):
    """The plant state became non-finite: stop rather than record garbage."""


def _rk4(f, t, x, u, h, P_s):
    """One classical RK4 step; also says whether a stage reached |P_L| >= P_s."""
    x0, x1, x2, x3, x4 = x
    h2, h6 = 0.5 * h, h / 6.0
    a0, a1, a2, a3, a4 = f(t, x0, x1, x2, x3, x4, u)
    p1 = x2 + h2 * a2
    b0, b1, b2, b3, b4 = f(t + h2, x0 + h2 * a0, x1 + h2 * a1, p1, x3 + h2 * a3,
                           x4 + h2 * a4, u)
    p2 = x2 + h2 * b2
    c0, c1, c2, c3, c4 = f(t + h2, x0 + h2 * b0, x1 + h2 * b1, p2, x3 + h2 * b3,
                           x4 + h2 * b4, u)
    p3 = x2 + h * c2
    d0, d1, d2, d3, d4 = f(t + h, x0 + h * c0, x1 + h * c1, p3, x3 + h * c3, x4 + h * c4, u)
    y2 = x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2)
    hot = max(abs(x2), abs(p1), abs(p2), abs(p3), abs(y2)) >= P_s
    return ((x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1), y2,
             x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3), x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4)), hot)


class Rig:
    """Simulated electro-hydraulic actuator with sensors (position, P_L, spool)."""

    def __init__(self, params: RigParams, seed: int = 0, noise: bool = True,
                 nominal: Optional[NominalModel] = None):
        self.params = params
        # the nominal model the lumped disturbances d_i are defined against
        self.nominal = nominal or params.nominal
        self._rhs = self._make_rhs()
        # the largest pressure rate beyond P_s (relief plus capped vent), 1/s
        pl = params.plant
        self._stiff_rate = (2.0 * pl.beta_e / pl.V0 * params.relief.k_r
                            + params.relief.vent_rate_max)
        self.seed = int(seed)
        self.noise = bool(noise)
        self.reset()

    # -- state -------------------------------------------------------------
    def reset(self, y0: float = 0.0) -> None:
        """Zero initial state (the paper's), optionally at position y0."""
        self.t = 0.0
        self.x = [float(y0), 0.0, 0.0, 0.0, 0.0]
        self.u = 0.0
        self.domain_events = 0          # samples where |P_L| reached P_s
        self._rng = np.random.default_rng(self.seed)
        self._noise_index: Optional[int] = None
        self._noise = (0.0, 0.0, 0.0)

    @property
    def state(self) -> Tuple[float, ...]:
        """Return the true state x = (y, v, P_L, v_e, dv_e/dt)."""
        return tuple(self.x)

    # -- dynamics ----------------------------------------------------------
    def derivatives(self, t: float, x, u: float):
        """Right-hand side of (1) plus end stops; returns dx/dt as a tuple."""
        return self._rhs(t, *x, u)

    def _make_rhs(self):
        """Build the right-hand side as a closure over plain floats (the hot path)."""
        p = self.params
        pl, fr, va = p.plant, p.friction, p.valve
        A, b, m, Ps, k_v = pl.A_p, pl.b, pl.m, pl.P_s, pl.k_v
        c_flow = 2.0 * pl.beta_e / pl.V0 * pl.k_q
        w2, c5 = pl.omega_v ** 2, 2.0 * pl.zeta_v * pl.omega_v
        k_e, bias = pl.k_e, va.bias
        dz_p, dz_n = va.deadzone_pos, va.deadzone_neg
        fc, fs, vs, vc = fr.coulomb, fr.breakaway, fr.v_stribeck, fr.v_smooth
        has_friction = fc != 0.0 or fs != 0.0
        stroke = p.stroke
        # relief flow k_r (|P_L| - P_s) as a pressure rate, and the vent's rate cap
        relief_rate = 2.0 * pl.beta_e / pl.V0 * p.relief.k_r
        inv_vent_rate = 1.0 / p.relief.vent_rate_max
        (ay, wy, py), (ap, wp, pp), (av, wv, pv) = (
            (e.amplitude, e.omega, e.phase) for e in (p.eta_y, p.eta_p_load, p.eta_spool))
        friction, sqrt, sin = friction_force, math.sqrt, math.sin

        def rhs(t, y, v, pL, ve, vd, u):
            force = A * pL - b * v
            if has_friction:
                force -= friction(v, fc, fs, vs, vc)
            if stroke is not None:
                if y > stroke.y_max:
                    force -= stroke.stiffness * (y - stroke.y_max) + stroke.damping * max(v, 0.0)
                elif y < stroke.y_min:
                    force -= stroke.stiffness * (y - stroke.y_min) + stroke.damping * min(v, 0.0)
            opening = dead_zone(ve, dz_p, dz_n)
            root_arg = Ps - abs(pL)
            if root_arg >= 0.0:
                # (1) as printed: the paper's orifice law inside its domain
                flow = c_flow * opening * sqrt(root_arg)
            else:
                # beyond P_s: the valve vents the over-pressured chamber (into the
                # supply or to tank) through a rate-limited root, and the cross-port
                # relief valve opens; both always drive |P_L| back towards P_s
                over = -root_arg
                gain = c_flow * abs(opening)
                vent = gain * over / sqrt(over + (gain * inv_vent_rate) ** 2) if gain else 0.0
                flow = -(vent + relief_rate * over) if pL > 0.0 else vent + relief_rate * over
            return (v, force / m + ay * sin(wy * t + py),
                    -k_v * v + flow + ap * sin(wp * t + pp),
                    vd, -w2 * ve - c5 * vd + w2 * (k_e * u + bias) + av * sin(wv * t + pv))
        return rhs

    def advance(self, u: float, dt: float) -> None:
        """
        Integrate over dt with the command u held (RK4, fixed sub-steps).

        A sub-step whose stages reach |P_L| >= P_s is redone in as many finer
        RK4 steps as the relief's stiffness needs (h * rate <= 1): the relief is
        stiff, the rest of the plant is not, and a run that stays inside the
        domain is integrated exactly as before.
        """
        if not math.isfinite(u):
            raise ValueError(f'rig command u = {u} is not finite; use sanitize_command')
        n = max(1, int(round(dt * self.params.integrator_rate_hz)))
        h = dt / n
        f = self._rhs
        P_s = self.params.plant.P_s
        fine = max(1, int(math.ceil(h * self._stiff_rate)))
        x = tuple(self.x)
        t = self.t
        for _ in range(n):
            x_new, hot = _rk4(f, t, x, u, h, P_s)
            if hot and fine > 1:
                hf = h / fine
                x_new = x
                for i in range(fine):
                    x_new = _rk4(f, t + i * hf, x_new, u, hf, P_s)[0]
            x = x_new
            t += h
            if abs(x[2]) >= P_s:
                self.domain_events += 1
        if not all(math.isfinite(a) for a in x):
            raise RigDiverged(f'rig state became non-finite at t = {t:.6f} s: {list(x)}')
        # sample times on the 1 ns grid of ROS stamps: no drift from summing h
        self.x, self.t, self.u = list(x), round(self.t + dt, 9), u

    def sanitize_command(self, u: float) -> Tuple[float, Optional[str]]:
        """Return (value to apply, warning): NaN -> 0 V, out of range -> clipped."""
        limit = self.params.valve.u_max
        if not math.isfinite(u):
            return 0.0, f'valve command {u} is not finite; applying the safe value 0 V'
        if abs(u) > limit:
            return math.copysign(limit, u), (
                f'valve command {u:.4g} V outside +-{limit:g} V; clipped')
        return u, None

    # -- sensors -----------------------------------------------------------
    def _sensor_noise(self) -> Tuple[float, float, float]:
        """Band-limited white noise, held over its sample time, seeded."""
        if not self.noise:
            return (0.0, 0.0, 0.0)
        n = self.params.noise
        index = int(math.floor(self.t / n.sample_time + 1e-9))
        if index != self._noise_index:
            sy, sp, sv = n.sigma()
            z = self._rng.standard_normal(3)
            self._noise = (sy * z[0], sp * z[1], sv * z[2])
            self._noise_index = index
        return self._noise

    def measure(self, full_state: bool = False) -> Measurement:
        """Sample the sensors at the current time (noisy unless noise=False)."""
        ny, np_, nv = self._sensor_noise()
        y, v, pL, ve, vd = self.x
        m = Measurement(t=self.t, y=y + ny, p_load=pL + np_, spool=ve + nv)
        if full_state:
            d = self.derivatives(self.t, self.x, self.u)
            m.velocity, m.spool_rate = v, vd
            m.accel, m.p_load_rate, m.spool_accel = d[1], d[2], d[4]
        return m

    def truth(self) -> Dict[str, float]:
        """
        Return the true velocity, spool rate and lumped disturbances d_i of (2).

        d_i = dx_i/dt - (nominal right-hand side of (2)), with the nominal model a
        controller is given, so that parameter errors are part of Delta too.
        """
        nom = self.nominal
        y, v, pL, ve, vd = self.x
        d = self.derivatives(self.t, self.x, self.u)
        root = math.sqrt(max(nom.P_s - abs(pL), 0.0))
        return {
            'velocity': v,
            'spool_rate': vd,
            'd2': d[1] - nom.f2(v, pL),
            'd3': d[2] - (-nom.k_v * v + nom.c_g * root * nom.opening(ve)),
            'd5': d[4] - nom.f5(ve, vd, self.u),
        }
