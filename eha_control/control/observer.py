# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The finite-time disturbance observer FTDO (16)-(17) and what feeds it.

For each channel i = 2, 3, 5 the FTDO integrates
    xhat_i' = phi_i + Delta_hat_i                                   (17)
    Delta_hat_i = z_i - beta_i sig(e_i)^(q/p),  z_i' = -alpha_i(|s_i|) sgn(s_i)   (16)
with e_i = xhat_i - chi_i and s_i = de_i/dt + beta_i sig(e_i)^(q/p), where chi_i is
the channel's state, phi_i its nominal right-hand side, and sig(e)^(q/p) =
sign(e) |e|^(q/p) (the real odd root).  Substituting (17), s_i = z_i - (chi_i' - phi_i):
the FTDO needs chi_i and chi_i', which the sensors do not give for x2, x5 (and
dx3/dt needs the derivative of the measured pressure).  Two front ends supply them:

* ``FullStateFrontEnd``: the true states and derivatives (the paper's proofs).
* ``FilteredFrontEnd`` (output feedback): a third-order state-variable filter
  F(s) = w^3/(s + w)^3 applied to y, P_L, v_e, sqrt(P_s - |P_L|) opening(v_e) and u gives
  F[x], sF[x], s^2F[x] without differentiating.  Because (2) is linear in the
  unmeasured x2 and x5, chi_i = F[x_i], chi_i' = sF[x_i] and phi_i = F[f_i(x)]
  are all exact functions of filtered measurements; the FTDO then estimates
  F[Delta_i], i.e. Delta_i delayed by about 3/w.

Discrete time: sgn() is implemented so that one step never jumps past the
surface it drives to zero (the implicit-Euler idea of Acary and Brogliato), which
keeps the discrete FTDO chattering-free.
"""

from dataclasses import dataclass
import math
from typing import Any, Optional, Tuple

from eha_control.control import spec
from eha_control.control.filters import StateVariableFilter
from eha_control.control.interfaces import Channel, Disturbances, Estimate, FrontEnd
from eha_control.control.model import NominalModel, reduce_frozen
from eha_control.control.signals import command_at, first_order_hold, Measurement, ValveHold


def sig(e: float, gamma: float) -> float:
    """sign(e) |e|^gamma: the real odd root of (16) for gamma = q/p."""
    return math.copysign(math.pow(abs(e), gamma), e)


@dataclass(frozen=True)
class FtdoChannelGains:
    """beta_i and the class-K gain alpha_i(r) = lam_i sqrt(r) + kappa_i r."""

    beta: float
    lam: float
    kappa: float

    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]:
        return reduce_frozen(self)

    def alpha(self, r: float) -> float:
        """Return alpha_i(|s_i|)."""
        return self.lam * math.sqrt(r) + self.kappa * r


class FtdoChannel:
    """One channel of (16)-(17)."""

    def __init__(self, gains: FtdoChannelGains, gamma: float):
        self.g = gains
        self.gamma = gamma
        self.xhat = 0.0
        self.z = 0.0
        self.dhat = 0.0
        self.s = 0.0

    def reset(self, chi: float, z0: float = 0.0) -> None:
        """Start at the measured channel state with zero estimate."""
        self.xhat = chi
        self.z = z0
        self.dhat = z0
        self.s = 0.0

    def update(self, chi: float, chi_dot: float, phi: float, dt: float) -> float:
        """Advance one sample; returns Delta_hat_i."""
        e = self.xhat - chi
        # s = de/dt + beta sig(e)^(q/p) with (17) substituted: s = z - (chi' - phi)
        s = self.z - (chi_dot - phi)
        step = min(dt * self.g.alpha(abs(s)), abs(s))
        self.z -= math.copysign(step, s)
        # beta sig(e)^(q/p), limited so one step does not carry e past zero
        corr = math.copysign(min(self.g.beta * math.pow(abs(e), self.gamma), abs(e) / dt), e)
        self.dhat = self.z - corr
        self.xhat += dt * (phi + self.dhat)
        self.s = s
        return self.dhat


class Ftdo:
    """The three channels (2, 3, 5) sharing p, q."""

    def __init__(self, p: int, q: int, gains: Tuple[FtdoChannelGains, ...]):
        self.gamma = q / p
        self.channels = [FtdoChannel(g, self.gamma) for g in gains]

    def reset(self, chis: Tuple[float, float, float]) -> None:
        """Reset all channels at the given channel states."""
        for ch, chi in zip(self.channels, chis):
            ch.reset(chi)

    def update(self, inputs: Tuple[Channel, Channel, Channel], dt: float) -> Disturbances:
        """Advance all channels; ``inputs`` = ((chi, chi', phi) for channels 2, 3, 5)."""
        c2, c3, c5 = self.channels
        i2, i3, i5 = inputs
        return (c2.update(i2[0], i2[1], i2[2], dt), c3.update(i3[0], i3[1], i3[2], dt),
                c5.update(i5[0], i5[1], i5[2], dt))

    @property
    def dhat(self) -> Disturbances:
        """Return the latest (Delta_hat_2, Delta_hat_3, Delta_hat_5)."""
        c2, c3, c5 = self.channels
        return c2.dhat, c3.dhat, c5.dhat


class FullStateFrontEnd:
    """Channel signals from the true states and derivatives (simulation only)."""

    def __init__(self, model: NominalModel):
        self.model = model

    def prepare(self, dt: float) -> None:
        """Nothing to precompute."""

    def reset(self, meas: Measurement, u: float) -> None:
        """Nothing to reset: the full state is given every sample."""
        if not meas.has_full_state():
            raise ValueError('full_state mode needs the true velocity, spool rate and '
                             'derivatives in every measurement (simulation only)')

    def update(self, meas: Measurement, u_prev: float,
               dt: float) -> Tuple[Channel, Channel, Channel]:
        """Return ((chi, chi', phi) for channels 2, 3, 5)."""
        m = self.model
        x = (meas.y, meas.velocity, meas.p_load, meas.spool, meas.spool_rate)
        inputs = ((x[1], meas.accel, m.f2(x[1], x[2])),
                  (x[2], meas.p_load_rate, m.f3(x[1], x[2], x[3])),
                  (x[4], meas.spool_accel, m.f5(x[3], x[4], u_prev)))
        return inputs

    def channel_states(self, meas: Measurement) -> Tuple[float, float, float]:
        """Return the channel states chi_2, chi_3, chi_5 at a reset."""
        return (meas.velocity, meas.p_load, meas.spool_rate)


class FilteredFrontEnd:
    """Output-feedback channel signals from filtered y, P_L, v_e and u (see module doc)."""

    def __init__(self, model: NominalModel, omega: float):
        self.model = model
        # inputs y, P_L, v_e, h(P_L) opening(v_e) are samples; u is held
        self.svf = StateVariableFilter(omega, ramp=(True, True, True, True, False))

    def _inputs(self, meas: Measurement, u: float):
        m = self.model
        return (meas.y, meas.p_load, meas.spool,
                m.orifice_root(meas.p_load) * m.opening(meas.spool), u)

    def prepare(self, dt: float) -> None:
        """Precompute the filters' discretisation for the nominal period."""
        self.svf.prepare(dt)

    def reset(self, meas: Measurement, u: float) -> None:
        """Start the filters at steady state on the current measurement."""
        self.svf.reset(self._inputs(meas, u))

    def update(self, meas: Measurement, u_prev: float, dt: float,
               flow_gain: float = 1.0) -> Tuple[Channel, Channel, Channel]:
        """
        Return ((chi, chi', phi) for channels 2, 3, 5).

        u_prev is the command held over the step just ended; the SVF's last
        input slot is therefore one sample behind the others, as it should be.
        ``flow_gain`` multiplies the nominal valve gain c_g in phi_3 (adaptation).
        """
        m = self.model
        s = self.svf.update(self._inputs(meas, u_prev), dt)
        self.states = s
        fy, fp, fv, fw, fu = s
        # (2) is linear in the filtered states: phi_i = f_i of them (F[h z] for phi_3)
        return ((fy[1], fy[2], m.f2(fy[1], fp[0])),
                (fp[0], fp[1], -m.k_v * fy[1] + flow_gain * m.c_g * fw[0]),
                (fv[1], fv[2], m.f5(fv[0], fv[1], fu[0])))

    def channel_states(self, meas: Measurement) -> Tuple[float, float, float]:
        """Return the channel states at a reset (velocities zero at steady state)."""
        return (0.0, meas.p_load, 0.0)


class VelocityObserver:
    """
    Estimates of x2 and x5 for the law: (17)'s x2 and x5 rows with output injection.

    (17) integrates xhat_2' = -(b/m) xhat_2 + (A_P/m) x3 + Delta_hat_2 open loop; with
    x2 unmeasured that integrator drifts, so the measured position (and spool
    position for x5) corrects it with poles at -omega (a Luenberger injection).
    """

    SUBSTEPS = 4

    def __init__(self, model: NominalModel, omega_pos: float, omega_spool: float):
        self.model = model
        self.l_pos = (2.0 * omega_pos, omega_pos * omega_pos)
        self.l_spool = (2.0 * omega_spool, omega_spool * omega_spool)
        self.reset(0.0, 0.0)

    def reset(self, y: float, spool: float, p_load: float = 0.0) -> None:
        """Start at the measured positions with zero velocities."""
        self.y, self.v, self.ve, self.vd = y, 0.0, spool, 0.0
        self._previous = (y, p_load, spool)

    def update(self, meas: Measurement, u: float, dhat, dt: float) -> Tuple[float, float]:
        """
        Advance by dt; returns (x2_hat, x5_hat).

        The measurements are samples of continuous signals, so between the last
        sample and this one they are interpolated linearly (first-order hold);
        u is the command held over the step.
        """
        m = self.model
        n = self.SUBSTEPS
        h = dt / n
        # first_order_hold(self._previous, meas, n, at=0.5) inline: no list of
        # tuples of boxed floats each step, the same arithmetic
        y0, p0, v0 = self._previous
        gy, gp, gv = meas.y - y0, meas.p_load - p0, meas.spool - v0
        for j in range(n):
            frac = (j + 0.5) / n
            y, p, ve = y0 + frac * gy, p0 + frac * gp, v0 + frac * gv
            ey = y - self.y
            ev = ve - self.ve
            dy = self.v + self.l_pos[0] * ey
            dv = m.f2(self.v, p) + dhat[0] + self.l_pos[1] * ey
            dve = self.vd + self.l_spool[0] * ev
            dvd = m.f5(ve, self.vd, u) + dhat[2] + self.l_spool[1] * ev
            self.y += h * dy
            self.v += h * dv
            self.ve += h * dve
            self.vd += h * dvd
        self._previous = (meas.y, meas.p_load, meas.spool)
        return self.v, self.vd


class FlowGainAdaptation:
    """
    Online estimate of the valve flow-gain ratio theta = k_q(true) / k_q(nominal).

    The filtered channel 3 is an exact linear regression in theta:
    F[dx3/dt] - phi_3 = (theta - 1) psi + F[rest],  psi = c_g F[h z(v_e)],
    with every term a filter state (FilteredFrontEnd).  A normalised gradient
    theta' = gamma psi eps / (psi^2 + psi_n^2), eps = residual - (theta - 1) psi,
    converges at about gamma (1/s) while the valve is open; it stands still while
    |psi| < psi_n (an effective opening below 0.2 at the nominal gain), where the
    flow says more about the overlap than about k_q; theta stays in
    [THETA_MIN, THETA_MAX].
    """

    THETA_MIN = 0.5
    THETA_MAX = 2.0

    def __init__(self, rate: float, psi_n: float):
        self.rate = rate
        self.psi_n2 = psi_n * psi_n
        self.theta = 1.0   # kept over observer resets: a property of the rig

    def update(self, residual: float, psi: float, dt: float) -> float:
        """Advance by dt; returns theta."""
        if psi * psi < self.psi_n2:
            # near the dead zone the flow carries the overlap's error, not k_q's
            return self.theta
        eps = residual - (self.theta - 1.0) * psi
        # the step never overshoots the regression's own solution (implicit form)
        gain = min(self.rate * dt, 1.0) * psi * psi / (psi * psi + self.psi_n2)
        self.theta += gain * eps / psi
        self.theta = min(max(self.theta, self.THETA_MIN), self.THETA_MAX)
        return self.theta


class FtdoEstimator:
    """
    FT-DOTC's estimator: front end + FTDO (16)-(17) + velocity observer.

    ``update`` returns (x2_hat, x5_hat, Delta_hat); with ``use_ftdo=False`` it
    is Lemma 1's: no disturbance estimate, velocities from the observer alone.
    """

    front_end: FrontEnd       # FullStateFrontEnd or FilteredFrontEnd

    def __init__(self, model: NominalModel, gains: spec.Observer, full_state: bool,
                 use_ftdo: bool = True, omega_pos: Optional[float] = None):
        self.full_state = full_state
        self.use_ftdo = use_ftdo
        g = gains
        self.ftdo = Ftdo(g.p, g.q, (FtdoChannelGains(g.beta2, g.lambda2, g.kappa2),
                                    FtdoChannelGains(g.beta3, g.lambda3, g.kappa3),
                                    FtdoChannelGains(g.beta5, g.lambda5, g.kappa5)))
        if full_state:
            self.front_end = FullStateFrontEnd(model)
        else:
            self.front_end = FilteredFrontEnd(model, g.filter_omega)
        self.adaptation = None
        if g.kq_adapt_rate > 0.0 and use_ftdo and not full_state:
            self.adaptation = FlowGainAdaptation(g.kq_adapt_rate,
                                                 0.2 * model.c_g * math.sqrt(model.P_s))
        self.model = model
        # Lemma 1 (no Delta_hat) brings its own, faster position injection
        self.velocity_observer = VelocityObserver(
            model, g.omega_pos if omega_pos is None else omega_pos, g.omega_spool)
        self.period = math.inf          # the nominal period (prepare)
        self.last = Measurement(math.nan, math.nan, math.nan, math.nan)  # the last sample
        self.valve = ValveHold()        # a fault's safe value (hold)

    def prepare(self, dt: float) -> None:
        """Precompute discretisations for the nominal period (the longest sub-step)."""
        self.front_end.prepare(dt)
        self.period = dt

    def reset(self, meas: Measurement, u: float) -> None:
        """Start from the current measurements."""
        self.front_end.reset(meas, u)
        self.ftdo.reset(self.front_end.channel_states(meas))
        self.velocity_observer.reset(meas.y, meas.spool, meas.p_load)
        self.last = meas
        self.valve.clear()

    @property
    def flow_gain(self) -> float:
        """Return the estimated k_q(true) / k_q(nominal) (1 without adaptation)."""
        return self.adaptation.theta if self.adaptation is not None else 1.0

    def update(self, meas: Measurement, u_prev: float, dt: float) -> Estimate:
        """
        Advance by dt; returns (x2_hat, x5_hat, (Delta_hat_2, _3, _5)).

        The FTDO and the velocity observer are explicit discretisations, stable
        for the nominal period: a longer dt (a loop that stalled, a missed
        sample) is integrated in sub-steps of at most the period, between the
        last and this sample interpolated linearly (first-order hold), with the
        valve's command held.  Measured on the paper rig, bursts of 4-11 ms
        holds every 2 s made it diverge when the long dt was one step.
        After ``hold`` the sub-steps from its time on integrate its command.
        """
        last, period, safe = self.last, self.period, self.valve.take()
        self.last = meas
        if dt > 1.5 * period and not self.full_state:
            n = int(math.ceil(dt / period))
            h = dt / n
            held = first_order_hold((last.y, last.p_load, last.spool), meas, n)
            for j, (y, p, ve) in enumerate(held):      # the last one is meas itself
                t = last.t + (j + 1) * h
                # the command over this sub-step: at its midpoint
                u = command_at(t - 0.5 * h, u_prev, safe)
                est = self._update(meas if j == n - 1 else Measurement(t, y, p, ve), u, h)
            return est
        return self._update(meas, command_at(meas.t - 0.5 * dt, u_prev, safe), dt)

    def hold(self, u: float, t: float) -> None:
        """Hear that the valve holds u from time t on (a fault's safe value), until update."""
        self.valve.hold(u, t)

    def _update(self, meas: Measurement, u_prev: float, dt: float) -> Estimate:
        dhat: Disturbances
        if self.adaptation is not None:
            front_end = self.front_end
            assert isinstance(front_end, FilteredFrontEnd)    # as __init__ chose it
            # phi_3 with the estimate of the last step, then the estimate moves on
            inputs = front_end.update(meas, u_prev, dt, self.adaptation.theta)
            fy, fp, fv, fw, fu = front_end.states
            m = self.model
            psi = m.c_g * fw[0]
            # residual of the unadapted nominal model: exactly (theta - 1) psi + rest
            self.adaptation.update(fp[1] + m.k_v * fy[1] - psi, psi, dt)
            dhat = self.ftdo.update(inputs, dt)
        elif self.use_ftdo:
            dhat = self.ftdo.update(self.front_end.update(meas, u_prev, dt), dt)
        else:
            dhat = (0.0, 0.0, 0.0)
        if self.full_state:
            return meas.velocity, meas.spool_rate, dhat
        x2, x5 = self.velocity_observer.update(meas, u_prev, dhat, dt)
        return x2, x5, dhat
