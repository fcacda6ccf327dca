# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Controllers with one small step API shared by the ROS node and the simulator.

``make_controller(settings)`` takes the typed groups of spec.Params
(``params.settings_of`` validates a flat set into them, once) and returns a
``Controller``: ``reset(meas)`` at activation, ``step(meas) -> u`` every sample
(integrating with the measured dt), ``internals()`` for the state topic,
``retune(settings)`` for a live change of its gains.  The controllers are
those of ``spec.REGISTRY``, built from its entries: ESTIMATORS and LAWS below
hold the pieces.

* ``ftdotc``: FTDO (16)-(17) + FT-DOTC law (22)-(24).
* ``lemma1``: the backstepping law with known bounds k_i (8)-(14), no observer.
* ``ofcdr``: reconstruction of the paper's benchmark [35]: the same chain with
  mu = 1 around Levant differentiators (eha_control/control/baselines.py).
* ``eso``: the same chain around linear extended state observers.
* ``pid``: PID position loop with feed-forward and anti-windup.
* ``identification``: the identification experiment (control/excitation.py).
"""

import collections
import dataclasses
import math
import time
from typing import Callable, Dict, Final, Optional, Tuple

from eha_control.control.baselines import EsoEstimator, LevantEstimator, PidLaw
from eha_control.control.excitation import Excitation
from eha_control.control.interfaces import Estimator, Jet, TimeTransformation
from eha_control.control.law import BacksteppingLaw, ChainGains
from eha_control.control.model import NominalModel, predict
from eha_control.control.observer import FtdoEstimator
from eha_control.control.params import fixed_fields, ParameterError
from eha_control.control.reference import (limits_of, make_reference, SetpointFilter,
                                           start_reference)
from eha_control.control.signals import finite, Measurement
from eha_control.control.spec import Params, REGISTRY
from eha_control.control.transformation import Transformation


# A setpoint flood retargets the pre-filter at most this often (s): each retarget
# adds a step to the filter's sum, and a step costs the next retarget time
# (400 setpoints at 1 kHz: 40 ms per retarget, measured, inside the control step).
RETARGET_INTERVAL: Final = 0.02


class Controller:
    """Common part of every controller: time base, reference, saturation, internals."""

    safe_command = 0.0

    def __init__(self, settings: Params):
        self.settings = settings
        control = settings.control
        self.name = control.controller
        self.kind = REGISTRY[self.name]
        self.model = settings.model
        self.u_max = control.u_max
        self.dt_nominal = 1.0 / control.rate_hz
        # the configured trajectory; ``reference`` is what the controller follows
        # from its start (reset): the trajectory, its start blend, or the setpoints
        self.trajectory = make_reference(settings.reference)
        self.reference = self.trajectory
        self.target: Optional[float] = None     # the newest setpoint (source topic)
        self._retarget = False
        self._retargeted = -math.inf            # reference time of the last retarget
        self.command_rate = settings.limits.command_rate * self.u_max   # V/s
        self.u_last = self.safe_command         # the last command sent (its rate limit)
        # commands reach the valve this many periods after they are computed
        self.latency = control.latency_samples
        self.t0: Optional[float] = None
        # the loop told (held) what the valve held since the last step
        self.held_known = False
        self._internals: Dict[str, float] = {}

    def retune(self, settings: Params) -> None:
        """
        Take the live gains of ``settings`` from the next step on (bumpless).

        Only parameters the spec marks live may differ from the running ones:
        no observer state, filter or time origin is reset, so the next command
        differs from the unchanged one by what the new gains imply.
        """
        fixed = fixed_fields(self.settings, settings)
        if fixed:
            name = sorted(fixed)[0]
            raise ParameterError(name, fixed[name], 'needs reconfigure')
        self.settings = settings
        self._retune(settings)

    def reset(self, meas: Measurement, keep_time_origin: bool = False) -> None:
        """
        Start the observer from the current measurements.

        The time origin of mu(t) and of the reference is meas.t, unless
        ``keep_time_origin`` (a restart after a watchdog fault keeps it).
        """
        if not meas.is_sound():
            raise ValueError(f'cannot reset the controller from an unsound measurement {meas}')
        restart = keep_time_origin and self.t0 is not None
        t0 = self.t0 if restart and self.t0 is not None else meas.t
        self.t0 = t0
        self.t_prev = meas.t
        self.u_prev = self.u_last = self.safe_command   # the valve holds it over this step
        # the reference starts (again) where the piston is: no jump at activation,
        # nor at a restart after a long fault (the piston drifted meanwhile)
        ref, t = self.settings.reference, meas.t - t0
        if ref.source == 'topic':
            self.reference = SetpointFilter(meas.y, t, limits_of(ref),
                                            self.settings.limits.window())
            self._retarget = self.target is not None
            self._retargeted = -math.inf
        else:
            self.reference = start_reference(self.trajectory, ref, meas.y, t, restart)
        # commands computed but not yet at the valve, oldest first
        self.pending = collections.deque([self.safe_command] * self.latency)
        self.held_known = False
        self._reset(meas)
        self._internals = {}

    def step(self, meas: Measurement) -> float:
        """Return the saturated valve command for this sample (volts)."""
        start = time.perf_counter()
        if self.t0 is None:
            if not meas.is_sound():
                return self.safe_command     # nothing to start from yet
            self.reset(meas)
        dt = meas.t - self.t_prev
        if not dt > 0.0:
            dt = self.dt_nominal    # first sample after reset, or a repeated stamp
        assert self.t0 is not None          # reset set it
        t = meas.t - self.t0
        if self._retarget and t - self._retargeted >= RETARGET_INTERVAL:
            self._retarget = False
            self._retargeted = t
            self.reference.retarget(t, self.target)      # type: ignore[attr-defined]
        try:
            ref = self.reference.jet(t)
            u_unsat, internals = self._compute(meas, t, dt, ref)
        except (ArithmeticError, ValueError):
            # overflow, division by zero or a math domain error on absurd values: a
            # non-finite command like any other (0 V, and the node restarts)
            ref, u_unsat = (math.nan,) * 5, math.nan
            internals = dict.fromkeys(('mu', 'd2_hat', 'd3_hat', 'd5_hat', 'v_hat',
                                       'spool_rate_hat'), math.nan)
        if finite(u_unsat):
            u = min(max(u_unsat, -self.u_max), self.u_max)
            step = self.command_rate * dt       # limits.command_rate, over the measured dt
            u = min(max(u, self.u_last - step), self.u_last + step)
        else:
            u = self.safe_command
        self.u_last = u
        self._saturated(u - u_unsat if finite(u_unsat) else 0.0, dt)
        self.t_prev = meas.t
        self.held_known = False
        # the valve now holds the command sent latency periods ago (this one if 0)
        self.pending.append(u)
        self.u_prev = self.pending.popleft()
        internals['y_ref'] = ref[0]
        internals['v_ref'] = ref[1]
        internals['e1'] = meas.y - ref[0]
        internals['e2'] = internals['v_hat'] - ref[1]
        internals['u_unsat'] = u_unsat
        internals['period'] = dt
        internals['compute_time'] = time.perf_counter() - start
        self._internals = internals
        return u

    def setpoint(self, position: float) -> str:
        """
        Take a run-time target position in m (reference.source topic) for the pre-filter.

        It applies from the next step (the newest of a flood, at most every
        RETARGET_INTERVAL); before the first, the pre-filter starts from the
        measured position and then moves to it.  A target outside the soft
        stroke window is clamped into it: the returned warning says so ('' if not).
        """
        if self.settings.reference.source != 'topic':
            raise ValueError(f'setpoint {position!r} refused: reference.source is '
                             f'{self.settings.reference.source!r}, not topic')
        if not math.isfinite(position):
            raise ValueError(f'setpoint {position!r} refused: must be finite')
        lo, hi = self.settings.limits.window()
        self.target = min(max(float(position), lo), hi)
        self._retarget = self.t0 is not None
        if self.target != position:
            return (f'setpoint {position!r} m clamped to {self.target:g} m: outside the soft '
                    f'stroke window [{lo:g}, {hi:g}] m (limits.position_min/max less '
                    'limits.stroke_margin)')
        return ''

    def command_applied(self, u: float) -> None:
        """
        Tell the observer which command really reached the valve this step.

        The observers integrate k_e omega^2 u; when the valve gets something other
        than the returned command (open-loop tests, a driver that clips further),
        call this after ``step``.
        """
        if math.isfinite(u):
            self.u_last = u         # the next command's rate limit starts from it
            if self.pending:        # it reaches the valve later
                self.pending[-1] = u
            else:
                self.u_prev = u

    def held(self, u: float, t: float) -> None:
        """
        Tell the controller the valve holds ``u`` from time ``t`` on (a fault's safe value).

        Between steps, ``t`` in the measurements' time base (s): until ``t`` the
        valve held the commands as sent, from ``t`` until the next step ``u``,
        which the estimators integrate over the gap (in sub-steps when it is
        long); ``u`` supersedes the commands still in flight (it went out after
        them).  Measured on the paper rig, a 20 ms stall integrated as if 0 V
        had been held all along made it diverge (docs/robustness.md).
        """
        if math.isfinite(u):
            self.u_last = u
            self.pending = collections.deque([u] * self.latency)
            self.held_known = True
            self._held(u, t)

    def internals(self) -> Dict[str, float]:
        """Return the latest reference, errors, mu, estimates and timing."""
        return dict(self._internals)

    def latest(self) -> Dict[str, float]:
        """
        Return ``internals()`` without the copy: for reading only, every period.

        Each step makes a new dict, so what this returned stays as it was.
        """
        return self._internals

    # -- what a controller defines ----------------------------------------
    def _reset(self, meas: Measurement) -> None:
        raise NotImplementedError

    def _held(self, u: float, t: float) -> None:
        """Hold u from t on: without an estimator, the next step's u_prev."""
        self.u_prev = u

    def _compute(self, meas: Measurement, t: float, dt: float,
                 ref: Tuple[float, ...]) -> Tuple[float, Dict[str, float]]:
        raise NotImplementedError

    def _saturated(self, excess: float, dt: float) -> None:
        """Hear how much the valve range clipped this step's command (anti-windup)."""

    def _retune(self, settings: Params) -> None:
        raise NotImplementedError


class _ConstantTransformation:
    """mu = 1: conventional backstepping (the baselines have no time-varying transformation)."""

    mu_max = 1.0

    def jet(self, t: float) -> Jet:
        return (1.0, 0.0, 0.0, 0.0)


class BacksteppingController(Controller):
    """
    The backstepping chain of the paper around one of several estimators.

    ftdotc: FTDO + FT-DOTC law; lemma1: known bounds, no observer; ofcdr and
    eso: the same chain (mu = 1) around the baselines' observers.
    """

    transformation: TimeTransformation
    estimator: Estimator

    def __init__(self, settings: Params):
        super().__init__(settings)
        full_state = settings.control.mode == 'full_state'
        g = settings.gains
        self.antiwindup = g.antiwindup
        self.transformation = (Transformation(g.tau, g.delta_t) if self.kind.transformation
                               else _ConstantTransformation())
        self.estimator = ESTIMATORS[self.kind.estimator](self.model, settings, full_state)
        self.law = BacksteppingLaw(self.model, chain_gains(settings),
                                   literal=settings.control.robust_form == 'literal')
        self.zeta = 0.0
        self._theta_law = 1.0
        self.law_model = self.model

    def _retune(self, settings: Params) -> None:
        self.antiwindup = settings.gains.antiwindup
        self.law.retune(chain_gains(settings))

    def _reset(self, meas: Measurement) -> None:
        self.estimator.reset(meas, self.u_prev)
        self.law.reset()
        self.zeta = 0.0
        # matrix exponentials for the nominal period, before the loop is timed
        self.estimator.prepare(self.dt_nominal)
        if self.law.dz_filter is not None:
            self.law.dz_filter.prepare(self.dt_nominal)

    def _held(self, u: float, t: float) -> None:
        self.estimator.hold(u, t)

    def _compute(self, meas: Measurement, t: float, dt: float,
                 ref: Tuple[float, ...]) -> Tuple[float, Dict[str, float]]:
        x2, x5, dhat = self.estimator.update(meas, self.u_prev, dt)
        theta = getattr(self.estimator, 'flow_gain', 1.0)
        if abs(theta - self._theta_law) > 1e-3:
            # the law and the predictor use the adapted valve gain
            self._theta_law = theta
            self.law.model = self.law_model = dataclasses.replace(
                self.model, k_q=self.model.k_q * theta)
        x = (meas.y, x2, meas.p_load, meas.spool, x5)
        if self.latency:
            # the command computed now acts latency periods from now: design it
            # for the state predicted there (nominal model, Delta_hat held)
            x = predict(self.law_model, x, dhat, self.pending, self.dt_nominal)
            t += self.latency * self.dt_nominal
            ref = self.reference.jet(t)
        mu = self.transformation.jet(t)
        u = self.law.compute(x, dhat, mu, ref, dt, zeta=self.zeta)
        return u, {'mu': mu[0], 'd2_hat': dhat[0], 'd3_hat': dhat[1], 'd5_hat': dhat[2],
                   'v_hat': x2, 'spool_rate_hat': x5, 'k_q_ratio': theta}

    def _saturated(self, excess: float, dt: float) -> None:
        # auxiliary anti-windup system: zeta' = -a_zeta zeta + k_e w^2 (u_sat - u);
        # the last stage then regulates x5~ - zeta instead of x5~ (docs/derivation.md)
        if self.antiwindup > 0.0:
            m = self.model
            a = self.antiwindup
            w2 = math.pow(m.omega_v, 2.0)
            self.zeta = (self.zeta * math.exp(-a * dt)
                         + m.k_e * w2 * excess * (1.0 - math.exp(-a * dt)) / a)


class PidController(Controller):
    """PID position loop (baseline): no model, no observer."""

    def __init__(self, settings: Params):
        super().__init__(settings)
        m = self.model
        # gains are given per unit of the valve-cylinder velocity gain
        # K = k_q k_e sqrt(P_s) / A_P (m/s per V), so one set fits both rigs
        self.law = PidLaw(settings.pid, m.k_q * m.k_e * math.sqrt(m.P_s) / m.A_p)

    def _retune(self, settings: Params) -> None:
        self.law.retune(settings.pid)

    def _reset(self, meas: Measurement) -> None:
        self.law.reset(meas.y)

    def _compute(self, meas: Measurement, t: float, dt: float,
                 ref: Tuple[float, ...]) -> Tuple[float, Dict[str, float]]:
        u, v = self.law.compute(meas.y, ref, dt, self.u_max)
        return u, {'mu': 1.0, 'd2_hat': 0.0, 'd3_hat': 0.0, 'd5_hat': 0.0,
                   'v_hat': v, 'spool_rate_hat': 0.0}


class IdentificationController(Controller):
    """The identification experiment (no model beyond the loop's velocity gain)."""

    def __init__(self, settings: Params):
        super().__init__(settings)
        m = self.model
        self.law = Excitation(settings.identification,
                              m.k_q * m.k_e * math.sqrt(m.P_s) / m.A_p)

    def _retune(self, settings: Params) -> None:
        """Nothing of the experiment is live."""

    def _reset(self, meas: Measurement) -> None:
        self.law.reset(meas.y)

    def _compute(self, meas: Measurement, t: float, dt: float,
                 ref: Tuple[float, ...]) -> Tuple[float, Dict[str, float]]:
        u, v, phase = self.law.compute(meas.y, ref, t, dt)
        return u, {'mu': 1.0, 'd2_hat': 0.0, 'd3_hat': 0.0, 'd5_hat': 0.0,
                   'v_hat': v, 'spool_rate_hat': 0.0, 'phase': phase}


def chain_gains(settings: Params) -> ChainGains:
    """Return the chain's gains: gains.*, with Lemma 1's bounds as its robust terms."""
    if REGISTRY[settings.control.controller].estimator != 'bounds':
        return settings.gains
    b = settings.bounds                 # rho_i = k_i sgn(sigma_i)
    return dataclasses.replace(settings.gains, theta2=b.k2, theta3=b.k3, theta5=b.k5,
                               phi2=b.phi2, phi3=b.phi3, phi5=b.phi5)


# The pieces spec.REGISTRY names: estimators (model, settings, full_state) and laws.
ESTIMATORS: Dict[str, Callable[[NominalModel, Params, bool], Estimator]] = {
    'ftdo': lambda model, s, full_state: FtdoEstimator(model, s.observer, full_state),
    'bounds': lambda model, s, full_state: FtdoEstimator(
        model, s.observer, full_state, use_ftdo=False, omega_pos=s.bounds.omega_pos),
    'levant': lambda model, s, full_state: LevantEstimator(model, s.ofcdr),
    'eso': lambda model, s, full_state: EsoEstimator(model, s.eso),
}
LAWS = {'chain': BacksteppingController, 'pid': PidController,
        'identification': IdentificationController}
CONTROLLER_TYPES = {name: LAWS[kind.law] for name, kind in REGISTRY.items()}


def make_controller(settings: Params) -> Controller:
    """Build the controller of validated typed groups (``params.settings_of``)."""
    return CONTROLLER_TYPES[settings.control.controller](settings)
