# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The simulated rig: the EHA model (1) with friction, dead zone, bias, disturbances.

State x = (y, dy/dt, P_L, v_e, dv_e/dt).  A fixed-step RK4 integrates the plant
at ``integrator.rate_hz`` (10 kHz by default) with the valve command held
between controller samples.  The code is plain typed scalar Python on purpose:
mypyc compiles it to C doubles (``control/compiled.py``), and interpreted it is
still several times faster than numpy calls for a five-state ODE.  The
parameters are copied into float attributes once, so the right-hand side
reads no dataclass, and the disturbances eta(t) are evaluated once per
distinct stage time (stage 2 and 3 share t + h/2, stage 4 is the next step's
stage 1): the same numbers, half the sines.
"""

import math
from typing import Dict, Final, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.control.model import dead_zone, NominalModel
from eha_control.control.signals import finite, Measurement, TANH
from eha_sim.params import RigDiverged, RigParams

__all__ = ['friction_force', 'Rig', 'RigDiverged']

State = Tuple[float, float, float, float, float]
Eta = Tuple[float, float, float]
NOISE_BLOCK: Final = 1024     # noise samples drawn per numpy call


def friction_force(v: float, coulomb: float, breakaway: float, v_stribeck: float,
                   v_smooth: float) -> float:
    """
    Return the smooth Coulomb + Stribeck friction F_f(v) in N (viscous b is in the model).

    (F_C + (F_S - F_C) exp(-(v / v_s)^2)) tanh(v / v_smooth); plain floats, as
    the rig's right-hand side calls it in its hot loop (and skips it for a rig
    without friction, whose v_s may be 0).
    """
    r = v / v_stribeck
    return (coulomb + (breakaway - coulomb) * math.exp(-r * r)) * TANH(v / v_smooth)


class Rig:
    """Simulated electro-hydraulic actuator with sensors (position, P_L, spool)."""

    def __init__(self, params: RigParams, seed: int = 0, noise: bool = True,
                 nominal: Optional[NominalModel] = None) -> None:
        self.params = params
        # the nominal model the lumped disturbances d_i are defined against
        self.nominal: NominalModel = nominal or params.nominal
        pl, fr, va, relief = params.plant, params.friction, params.valve, params.relief
        self._A: float = pl.A_p
        self._b: float = pl.b
        self._m: float = pl.m
        self._Ps: float = pl.P_s
        self._k_v: float = pl.k_v
        self._c_flow: float = 2.0 * pl.beta_e / pl.V0 * pl.k_q
        self._w2: float = pl.omega_v ** 2
        self._c5: float = 2.0 * pl.zeta_v * pl.omega_v
        self._k_e: float = pl.k_e
        self._bias: float = va.bias
        self._dz_p: float = va.deadzone_pos
        self._dz_n: float = va.deadzone_neg
        self._fc: float = fr.coulomb
        self._fs: float = fr.breakaway
        self._vs: float = fr.v_stribeck
        self._vc: float = fr.v_smooth
        self._has_friction: bool = fr.coulomb != 0.0 or fr.breakaway != 0.0
        stroke = params.stroke
        self._has_stroke: bool = stroke is not None
        self._y_min: float = stroke.y_min if stroke is not None else 0.0
        self._y_max: float = stroke.y_max if stroke is not None else 0.0
        self._stiffness: float = stroke.stiffness if stroke is not None else 0.0
        self._damping: float = stroke.damping if stroke is not None else 0.0
        # relief flow k_r (|P_L| - P_s) as a pressure rate, and the vent's rate cap
        self._relief_rate: float = 2.0 * pl.beta_e / pl.V0 * relief.k_r
        self._inv_vent_rate: float = 1.0 / relief.vent_rate_max
        self._ay: float = params.eta_y.amplitude
        self._wy: float = params.eta_y.omega
        self._py: float = params.eta_y.phase
        self._ap: float = params.eta_p_load.amplitude
        self._wp: float = params.eta_p_load.omega
        self._pp: float = params.eta_p_load.phase
        self._av: float = params.eta_spool.amplitude
        self._wv: float = params.eta_spool.omega
        self._pv: float = params.eta_spool.phase
        self._rate_hz: float = params.integrator_rate_hz
        # the largest pressure rate beyond P_s (relief plus capped vent), 1/s
        self._stiff_rate: float = (2.0 * pl.beta_e / pl.V0 * relief.k_r
                                   + relief.vent_rate_max)
        self._u_max: float = va.u_max
        self._noise_dt: float = params.noise.sample_time
        self._sigma: Tuple[float, float, float] = params.noise.sigma()
        self.seed = int(seed)
        self.noise = bool(noise)
        self.reset()

    # -- state -------------------------------------------------------------
    def reset(self, y0: float = 0.0) -> None:
        """Zero initial state (the paper's), optionally at position y0."""
        self.t = 0.0
        self.x: List[float] = [float(y0), 0.0, 0.0, 0.0, 0.0]
        self.u = 0.0
        self.domain_events = 0          # samples where |P_L| reached P_s
        self._rng = np.random.default_rng(self.seed)
        self._noise_index: Optional[int] = None
        self._noise: Tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._draws: List[float] = []       # standard normals drawn, not yet used
        self._next = 0
        self._dt = math.nan                 # the step of advance's sub-step counts
        self._n = self._fine = 1

    @property
    def state(self) -> Tuple[float, ...]:
        """Return the true state x = (y, v, P_L, v_e, dv_e/dt)."""
        return tuple(self.x)

    # -- dynamics ----------------------------------------------------------
    def derivatives(self, t: float, x: Sequence[float], u: float) -> State:
        """Right-hand side of (1) plus end stops; returns dx/dt as a tuple."""
        return self._rhs(x[0], x[1], x[2], x[3], x[4], u, self._eta(t))

    def _eta(self, t: float) -> Eta:
        """Return the disturbances eta_y, eta_P, eta_v at time t."""
        return (self._ay * math.sin(self._wy * t + self._py),
                self._ap * math.sin(self._wp * t + self._pp),
                self._av * math.sin(self._wv * t + self._pv))

    def _rhs(self, y: float, v: float, pL: float, ve: float, vd: float, u: float,
             eta: Eta) -> State:
        """Right-hand side with the disturbances at its time given (the hot path)."""
        force = self._A * pL - self._b * v
        if self._has_friction:
            force -= friction_force(v, self._fc, self._fs, self._vs, self._vc)
        if self._has_stroke:
            if y > self._y_max:
                force -= self._stiffness * (y - self._y_max) + self._damping * max(v, 0.0)
            elif y < self._y_min:
                force -= self._stiffness * (y - self._y_min) + self._damping * min(v, 0.0)
        opening = dead_zone(ve, self._dz_p, self._dz_n)
        root_arg = self._Ps - abs(pL)
        if root_arg >= 0.0:
            # (1) as printed: the paper's orifice law inside its domain
            flow = self._c_flow * opening * math.sqrt(root_arg)
        else:
            # beyond P_s: the valve vents the over-pressured chamber (into the
            # supply or to tank) through a rate-limited root, and the cross-port
            # relief valve opens; both always drive |P_L| back towards P_s
            over = -root_arg
            gain = self._c_flow * abs(opening)
            vent = (gain * over / math.sqrt(over + math.pow(gain * self._inv_vent_rate, 2.0))
                    if gain != 0.0 else 0.0)
            relief = self._relief_rate * over
            flow = -(vent + relief) if pL > 0.0 else vent + relief
        w2 = self._w2
        return (v, force / self._m + eta[0],
                -self._k_v * v + flow + eta[1],
                vd, -w2 * ve - self._c5 * vd + w2 * (self._k_e * u + self._bias) + eta[2])

    def _rk4(self, t: float, x0: float, x1: float, x2: float, x3: float, x4: float,
             u: float, h: float, e1: Eta) -> Tuple[State, bool, Eta]:
        """
        One classical RK4 step from the disturbances ``e1`` at t.

        Returns the new state, whether a stage reached |P_L| >= P_s, and the
        disturbances at t + h (the next step's first stage).
        """
        h2, h6 = 0.5 * h, h / 6.0
        a0, a1, a2, a3, a4 = self._rhs(x0, x1, x2, x3, x4, u, e1)
        e2 = self._eta(t + h2)
        p1 = x2 + h2 * a2
        b0, b1, b2, b3, b4 = self._rhs(x0 + h2 * a0, x1 + h2 * a1, p1, x3 + h2 * a3,
                                       x4 + h2 * a4, u, e2)
        p2 = x2 + h2 * b2
        c0, c1, c2, c3, c4 = self._rhs(x0 + h2 * b0, x1 + h2 * b1, p2, x3 + h2 * b3,
                                       x4 + h2 * b4, u, e2)
        e4 = self._eta(t + h)
        p3 = x2 + h * c2
        d0, d1, d2, d3, d4 = self._rhs(x0 + h * c0, x1 + h * c1, p3, x3 + h * c3,
                                       x4 + h * c4, u, e4)
        y2 = x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2)
        # the largest |P_L| of the stages, as max() picks it (the first of equals)
        peak = abs(x2)
        if abs(p1) > peak:
            peak = abs(p1)
        if abs(p2) > peak:
            peak = abs(p2)
        if abs(p3) > peak:
            peak = abs(p3)
        if abs(y2) > peak:
            peak = abs(y2)
        return ((x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                 y2, x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
                 x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4)), peak >= self._Ps, e4)

    def advance(self, u: float, dt: float) -> None:
        """
        Integrate over dt with the command u held (RK4, fixed sub-steps).

        A sub-step whose stages reach |P_L| >= P_s is redone in as many finer
        RK4 steps as the relief's stiffness needs (h * rate <= 1): the relief is
        stiff, the rest of the plant is not, and a run that stays inside the
        domain is integrated exactly as before.
        """
        if not finite(u):
            raise ValueError(f'rig command u = {u} is not finite; use sanitize_command')
        if dt != self._dt:      # the sub-step counts of this dt (a loop's is constant)
            self._n = max(1, int(round(dt * self._rate_hz)))
            self._fine = max(1, int(math.ceil(dt / self._n * self._stiff_rate)))
            self._dt = dt
        n, fine = self._n, self._fine
        h = dt / n
        P_s = self._Ps
        x = self.x
        x0, x1, x2, x3, x4 = x[0], x[1], x[2], x[3], x[4]
        t = self.t
        eta = self._eta(t)
        for _ in range(n):
            new, hot, eta_next = self._rk4(t, x0, x1, x2, x3, x4, u, h, eta)
            if hot and fine > 1:
                hf = h / fine
                for i in range(fine):
                    ti = t + i * hf
                    new = self._rk4(ti, x0, x1, x2, x3, x4, u, hf, self._eta(ti))[0]
                    x0, x1, x2, x3, x4 = new
            x0, x1, x2, x3, x4 = new
            t += h
            eta = eta_next      # t + h of this step is the next step's t, to the bit
            if abs(x2) >= P_s:
                self.domain_events += 1
        if not (finite(x0) and finite(x1) and finite(x2) and finite(x3) and finite(x4)):
            raise RigDiverged(f'rig state became non-finite at t = {t:.6f} s: '
                              f'{[x0, x1, x2, x3, x4]}')
        # sample times on the 1 ns grid of ROS stamps: no drift from summing h
        self.x, self.t, self.u = [x0, x1, x2, x3, x4], round(self.t + dt, 9), u

    def sanitize_command(self, u: float) -> Tuple[float, Optional[str]]:
        """Return (value to apply, warning): NaN -> 0 V, out of range -> clipped."""
        limit = self._u_max
        if not finite(u):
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
        index = int(math.floor(self.t / self._noise_dt + 1e-9))
        if index != self._noise_index:
            sy, sp, sv = self._sigma
            if self._next == len(self._draws):
                # in blocks: a Generator fills an array in order, so the stream is
                # the same as three at a time, without a numpy call per sample
                self._draws = self._rng.standard_normal(3 * NOISE_BLOCK).tolist()
                self._next = 0
            z, i = self._draws, self._next
            self._noise = (sy * z[i], sp * z[i + 1], sv * z[i + 2])
            self._next = i + 3
            self._noise_index = index
        return self._noise

    def measure(self, full_state: bool = False) -> Measurement:
        """Sample the sensors at the current time (noisy unless noise=False)."""
        return self.sample(full_state)[0]

    def truth(self) -> Dict[str, float]:
        """
        Return the true velocity, spool rate and lumped disturbances d_i of (2).

        d_i = dx_i/dt - (nominal right-hand side of (2)), with the nominal model a
        controller is given, so that parameter errors are part of Delta too.
        """
        d2, d3, d5 = self._lumped(self.derivatives(self.t, self.x, self.u))
        x = self.x
        return {'velocity': x[1], 'spool_rate': x[4], 'd2': d2, 'd3': d3, 'd5': d5}

    def _lumped(self, d: State) -> Tuple[float, float, float]:
        """Return d2, d3, d5 from the true derivatives ``d`` at the current state."""
        nom = self.nominal
        v, pL, ve, vd = self.x[1], self.x[2], self.x[3], self.x[4]
        root = math.sqrt(max(nom.P_s - abs(pL), 0.0))
        return (d[1] - nom.f2(v, pL),
                d[2] - (-nom.k_v * v + nom.c_g * root * nom.opening(ve)),
                d[4] - nom.f5(ve, vd, self.u))

    def sample(self, full_state: bool, t: Optional[float] = None
               ) -> Tuple[Measurement, float, float, float]:
        """
        Return ``measure(full_state)`` and ``truth()``'s d2, d3, d5 from one evaluation of (1).

        ``t``: the measurement's stamp when it is not the rig's time (a loop's
        stamp on the nanosecond grid).  The offline loop's one call per sample.
        """
        ny, np_, nv = self._sensor_noise()
        y, v, pL, ve, vd = self.x[0], self.x[1], self.x[2], self.x[3], self.x[4]
        d = self.derivatives(self.t, self.x, self.u)
        m = Measurement(t=self.t if t is None else t, y=y + ny, p_load=pL + np_,
                        spool=ve + nv)
        if full_state:
            m.velocity, m.spool_rate = v, vd
            m.accel, m.p_load_rate, m.spool_accel = d[1], d[2], d[4]
        d2, d3, d5 = self._lumped(d)
        return m, d2, d3, d5
