# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The parameter spec: every parameter of ftdotc_node, declared once.

Each group is a frozen dataclass whose fields carry (control/fields.py) the
default, the unit, a one-line description, the rules the value obeys and when a
change applies:
``live`` (a running controller takes it at its next step), ``configure`` (a
reconfigure: cleanup, configure) or ``start`` (a node start).  ``REGISTRY``
lists the controllers: what each is built from, the groups it reads and the
gains ``eha tune`` searches.  ``Params`` holds the groups, and they are the
types the core runs with: ``model`` is control/model.py's NominalModel,
``gains`` control/law.py's ChainGains, ``watchdog`` and ``limits`` the
supervisor's.  Everything else is derived from here: defaults
and validation (params.py), the ROS declarations (nodes/parameters.py),
config/ftdotc.yaml and the table of docs/parameters.md
(tools/write_ftdotc_yaml.py), the tuning spaces (studies/tuning.py).
"""

from dataclasses import dataclass, fields
from typing import Any, ClassVar, Mapping, Tuple

from eha_control import contract
from eha_control.control.fields import (above, at_least, at_most, at_most_unit, below_nyquist,
                                        LAYER, LIVE, MODEL_NAMES, odd, one_of, param, Rule,
                                        SCALES, START, within, within_model)
from eha_control.control.law import ChainGains
from eha_control.control.model import NominalModel
REFERENCE_TYPES = ('hold', 'sine', 'multisine', 'steps', 'zero')   # control/reference.py builds
REFERENCE_SOURCES = ('trajectory', 'topic')
REFERENCE_STARTS = ('blend', 'immediate')


# -- the controllers -----------------------------------------------------------

@dataclass(frozen=True)
class ControllerType:
    """One controller: what it is built from, what it reads, what ``eha tune`` searches."""

    summary: str
    estimator: str                # 'ftdo', 'bounds' (no disturbance estimate), 'levant', 'eso'
    law: str                      # 'chain' ((8)-(14), (22)-(24)), 'pid' or 'identification'
    groups: Tuple[str, ...]       # parameter groups read besides control, model, reference
    tuning: Tuple[str, ...]       # the gains ``eha tune`` searches
    transformation: bool = False  # mu(t) of (4)/(34); otherwise mu = 1
    full_state: bool = False      # may run with mode full_state (the simulator's states)
    experiment: bool = False      # excites the rig to identify it: no tracking controller


_CHAIN = ('gains.a1', 'gains.a2', 'gains.a3', 'gains.a4', 'gains.a5')
REGISTRY = {
    'ftdotc': ControllerType(
        'FTDO (16)-(17) + FT-DOTC law (22)-(24)', 'ftdo', 'chain', ('gains', 'observer'),
        _CHAIN + ('observer.lambda2', 'observer.filter_omega'), True, True),
    'lemma1': ControllerType(
        'the chain with known bounds k_i (8)-(14), no disturbance observer', 'bounds',
        'chain', ('gains', 'bounds', 'observer'), _CHAIN + ('bounds.omega_pos',), True, True),
    'ofcdr': ControllerType(
        'reconstruction of the benchmark [35]: the chain (mu = 1), Levant observers',
        'levant', 'chain', ('gains', 'ofcdr'),
        _CHAIN + ('ofcdr.L_pos', 'ofcdr.L_pressure', 'ofcdr.L_spool')),
    'eso': ControllerType(
        'the chain (mu = 1) around linear extended state observers', 'eso', 'chain',
        ('gains', 'eso'), _CHAIN + ('eso.omega_pos', 'eso.omega_pressure', 'eso.omega_spool')),
    'pid': ControllerType(
        'PID position loop with feed-forward and anti-windup', '', 'pid', ('pid',),
        ('pid.kp', 'pid.ki', 'pid.kd')),
    'identification': ControllerType(
        'identification experiment: low-gain PID, multi-sine dither, constant openings',
        '', 'identification', ('identification',), (), experiment=True),
}
# the controllers that track a reference (what comparisons and studies run)
TRACKING_CONTROLLERS = tuple(n for n, c in REGISTRY.items() if not c.experiment)
CONTROLLERS = tuple(REGISTRY)
MODES = ('output_feedback', 'full_state')
ROBUST_FORMS = ('compensation', 'literal')
LOOPS = ('realtime', 'lockstep')


def _full_state_allowed() -> Rule:
    names = [n for n, c in REGISTRY.items() if c.full_state]
    return Rule(lambda v, p: v != 'full_state' or REGISTRY[p['controller']].full_state,
                lambda p: f'full_state is for {" and ".join(names)} '
                          f'(controller = {p["controller"]})',
                uses=('controller',))


# -- the groups ----------------------------------------------------------------

@dataclass(frozen=True)
class Control:
    """What every controller shares: which one, its mode, rate, command range, latency."""

    controller: str = param('ftdotc', '', 'the controller that runs (control/spec.py REGISTRY)',
                            one_of(CONTROLLERS))
    mode: str = param('output_feedback', '', 'output_feedback: y, P_L, v_e measured; '
                      "full_state: the simulator's true states (the paper's proofs)",
                      one_of(MODES), _full_state_allowed())
    robust_form: str = param('compensation', '', 'rho_i = Delta_hat + Theta tanh (compensation) '
                             'or (Delta_hat + Theta) tanh (literal, as printed; derivation G9)',
                             one_of(ROBUST_FORMS))
    rate_hz: float = param(1000.0, 'Hz', 'control rate: the nominal period of every '
                           'discretisation and of the predictor', above(0.0))
    u_max: float = param(10.0, 'V', 'valve command range: u is clipped to +-u_max',
                         Rule(lambda v, p: 0.0 < v <= 1000.0, 'must be in (0, 1000] V (a valve '
                              "command range; 1000 V is the paper rig's 'no saturation')",
                              low=0.0, high=1000.0))
    latency_samples: int = param(
        3, 'periods', 'loop latency assumed: observers integrate the command the valve holds, '
        'the law acts on the state predicted that far (derivation 10.1; the model\'s: 3, '
        'fewer on a rig too fast to predict that far, derivation 11)',
        within(0, 20, 'an integer number of control periods, 0 <= latency_samples <= 20'),
        scaled=True)


_BOUND = 'k_i > |Delta_i| > 0 (Lemma 1)'


@dataclass(frozen=True)
class Bounds:
    """Lemma 1: known bounds k_i > |Delta_i| and their smooth signs (controller lemma1)."""

    k2: float = param(2.0, 'm/s^2', 'bound k_2 > |Delta_2| (friction, eta_y)',
                      above(0.0, _BOUND), at_most('acc'), change=LIVE)
    k3: float = param(2.0e6, 'Pa/s', 'bound k_3 > |Delta_3| with the nominal dead zone '
                      'compensated', above(0.0, _BOUND), at_most('p_rate'), change=LIVE)
    k5: float = param(1500.0, '1/s^2', 'bound k_5 > |Delta_5| (spool bias, eta_ve)',
                      above(0.0, _BOUND), at_most('s_acc'), change=LIVE)
    phi2: float = param(0.05, 'm/s', 'boundary layer of k_2 tanh(E2~/phi2)',
                        above(0.0, LAYER), at_most('speed'), change=LIVE)
    phi3: float = param(1.0e5, 'Pa', 'boundary layer of k_3 tanh(x3~/phi3)',
                        above(0.0, LAYER), at_most('pressure'), change=LIVE)
    phi5: float = param(20.0, '1/s', 'boundary layer of k_5 tanh(x5~/phi5)',
                        above(0.0, LAYER), at_most('s_rate'), change=LIVE)
    omega_pos: float = param(800.0, 'rad/s', 'velocity observer poles without Delta_hat '
                             '(biased by 2 |Delta_2| / omega_pos, so faster)',
                             above(0.0), below_nyquist(), search=(100.0, 2800.0))


def _class_k(i: int) -> Rule:
    return Rule(lambda v, p: v + p[f'observer.kappa{i}'] > 0.0,
                lambda p: f'alpha_{i}(r) = lambda r^1/2 + kappa r must be class K: lambda, '
                          f'kappa >= 0, not both zero (kappa = {p[f"observer.kappa{i}"]})',
                uses=(f'observer.kappa{i}',))


def _lam(i: int, search=None):
    return param(0.0, '', f'sqrt gain lambda_{i} of alpha_{i}(r) = lambda r^1/2 + kappa r '
                 '(G12)', at_least(0.0, f'alpha_{i}(r) must be class K: lambda >= 0'),
                 _class_k(i), within_model(f'observer.lambda{i}'), search=search, scaled=True)


def _kappa(i: int):
    return param(0.0, '1/s', f'linear gain kappa_{i} of alpha_{i}(r)',
                 at_least(0.0, f'alpha_{i}(r) must be class K: kappa >= 0'),
                 Rule(lambda v, p: v / p['rate_hz'] < 1.0,
                      lambda p: 'kappa * dt < 1 for a stable discrete update '
                                f'(rate_hz = {p["rate_hz"]})', uses=('rate_hz',)),
                 scaled=True)


_ADAPT = 'flow-gain adaptation rate 0 <= rate <= 0.1 rate_hz (1/s; 0 = off)'


@dataclass(frozen=True)
class Observer:
    """FTDO (16)-(17), its output-feedback front end and velocity observer (derivation 4)."""

    p: int = param(5, '', 'denominator of the exponent q/p of sig(e)^(q/p) (16)', odd())
    q: int = param(3, '', 'numerator of the exponent q/p (16)', odd(),
                   Rule(lambda v, p: p['observer.p'] > v,
                        lambda p: f'p > q, so q must be < p = {p["observer.p"]} (16)',
                        uses=('observer.p',)))
    beta2: float = param(0.0, '', 'beta_2 of (16), velocity channel',
                         above(0.0, 'beta > 0 (16)'), within_model('observer.beta2'),
                         scaled=True)
    beta3: float = param(0.0, '', 'beta_3 of (16), pressure channel',
                         above(0.0, 'beta > 0 (16)'), within_model('observer.beta3'),
                         scaled=True)
    beta5: float = param(0.0, '', 'beta_5 of (16), spool channel',
                         above(0.0, 'beta > 0 (16)'), within_model('observer.beta5'),
                         scaled=True)
    lambda2: float = _lam(2, search=(30.0, 3000.0))
    lambda3: float = _lam(3)
    lambda5: float = _lam(5)
    kappa2: float = _kappa(2)
    kappa3: float = _kappa(3)
    kappa5: float = _kappa(5)
    filter_omega: float = param(0.0, 'rad/s', 'bandwidth of the state-variable filter '
                                'w^3/(s + w)^3 of output feedback (FTDO delay about 3/w)',
                                above(1.0e-3, 'must be > 1e-3 rad/s (the filter\'s '
                                      'discretisation scales its states by w^-2)'),
                                below_nyquist(), search=(100.0, 2800.0), scaled=True)
    omega_pos: float = param(0.0, 'rad/s', 'double pole of the position injection of the '
                             'velocity observer (G11)', above(0.0), below_nyquist(), scaled=True)
    omega_spool: float = param(0.0, 'rad/s', 'double pole of the spool injection of the '
                               'spool-rate observer (G11)', above(0.0), below_nyquist(),
                               scaled=True)
    kq_adapt_rate: float = param(
        0.0, '1/s', 'rate of the online estimate of k_q(true) / k_q(nominal) (0 = off; '
        'derivation 10.3)', at_least(0.0, _ADAPT),
        Rule(lambda v, p: v <= 0.1 * p['rate_hz'], _ADAPT, uses=('rate_hz',)), scaled=True)


@dataclass(frozen=True)
class Ofcdr:
    """ofcdr (reconstruction of [35]): Levant observers, bounds on |dDelta_i/dt|."""

    L_pos: float = param(1000.0, 'm/s^3', 'bound on |dDelta_2/dt|, position channel',
                         above(0.0), at_most('jerk'), search=(10.0, 1.0e5))
    L_pressure: float = param(1.0e10, 'Pa/s^2', 'bound on |dDelta_3/dt|, pressure channel',
                              above(0.0), at_most('p_acc'), search=(1.0e8, 1.0e12))
    L_spool: float = param(1.0e4, '1/s^3', 'bound on |dDelta_5/dt|, spool channel',
                           above(0.0), at_most('s_jerk'), search=(1.0e2, 1.0e6))


@dataclass(frozen=True)
class Eso:
    """eso: linear extended state observers, all poles at -omega."""

    omega_pos: float = param(150.0, 'rad/s', 'poles of the observer of y, velocity, Delta_2',
                             above(0.0), below_nyquist(), search=(30.0, 2800.0))
    omega_pressure: float = param(500.0, 'rad/s', 'poles of the observer of P_L, Delta_3',
                                  above(0.0), below_nyquist(), search=(50.0, 2800.0))
    omega_spool: float = param(600.0, 'rad/s', 'poles of the observer of v_e, its rate, '
                               'Delta_5', above(0.0), below_nyquist(), search=(50.0, 2800.0))


_PID = 'PID gains must be >= 0'


@dataclass(frozen=True)
class Pid:
    """pid: gains per unit of K = k_q k_e sqrt(P_s) / A_P (m/s per V): one set, both rigs."""

    kp: float = param(25.0, '1/s', 'proportional gain', at_least(0.0, _PID), at_most('w_h'),
                      change=LIVE, search=(1.0, 300.0))
    ki: float = param(100.0, '1/s^2', 'integral gain', at_least(0.0, _PID),
                      Rule(lambda v, p: v <= SCALES['w_h'][1](p) ** 2,
                           lambda p: f'must be <= (2 omega_h)^2 = {SCALES["w_h"][1](p) ** 2:.6g}',
                           uses=MODEL_NAMES), change=LIVE, search=(0.1, 1.0e4))
    kd: float = param(0.0, '', 'derivative gain (on the filtered measurement)',
                      at_least(0.0, _PID), at_most_unit('kd'), change=LIVE,
                      search=(1.0e-3, 3.0))
    tf: float = param(0.005, 's', 'time constant of the derivative filter', above(0.0))
    kff: float = param(1.0, '', 'velocity feed-forward gain', at_least(0.0, _PID),
                       at_most_unit('kff'), change=LIVE)
    kaw: float = param(1.0, '', 'back-calculation anti-windup gain', at_least(0.0, _PID),
                       at_most_unit('kaw'), change=LIVE)


def _per_amplitude() -> Rule:
    """Return the rule: a multisine has one omega and one phase per amplitude."""
    return Rule(lambda v, p: p['reference.type'] != 'multisine'
                or len(v) == len(p['reference.amplitudes']),
                lambda p: f'one element per reference.amplitudes entry '
                          f'({len(p["reference.amplitudes"])})',
                uses=('reference.type', 'reference.amplitudes'))


def _span(p: Mapping[str, Any]) -> Tuple[float, float]:
    """Return the lowest and highest position of the configured trajectory (m)."""
    kind, offset = p['reference.type'], p['reference.offset']
    if kind == 'steps':
        return min(p['reference.levels']), max(p['reference.levels'])
    reach = {'sine': abs(p['reference.amplitude']),
             'multisine': sum(abs(a) for a in p['reference.amplitudes'])}.get(kind, 0.0)
    return offset - reach, offset + reach


def _window(p: Mapping[str, Any]) -> Tuple[float, float]:
    """Return the soft stroke window of flat parameters (Limits.window)."""
    margin = p['limits.stroke_margin']
    return p['limits.position_min'] + margin, p['limits.position_max'] - margin


def _inside_window() -> Rule:
    """Return the rule: a configured trajectory stays inside the soft stroke window."""
    def ok(v, p):
        lo, hi = _window(p)
        a, b = _span(p)
        return v == 'hold' or p['reference.source'] != 'trajectory' or lo <= a and b <= hi

    def text(p):
        lo, hi = _window(p)
        a, b = _span(p)
        spans = ('' if p['reference.type'] == 'hold' else
                 f'; the {p["reference.type"]} trajectory spans [{a:.6g}, {b:.6g}] m')
        return (f'a trajectory stays inside the soft stroke window [{lo:.6g}, {hi:.6g}] m '
                f'(limits.position_min/max less limits.stroke_margin){spans}')
    return Rule(ok, text, uses=('reference.source', 'reference.offset', 'reference.amplitude',
                                'reference.amplitudes', 'reference.levels', 'limits.position_min',
                                'limits.position_max', 'limits.stroke_margin'))


@dataclass(frozen=True)
class Reference:
    """The reference y_d(t), C^5 (control/reference.py): a trajectory or run-time setpoints."""

    source: str = param('trajectory', '', 'trajectory: the function of time reference.type; '
                        'topic: setpoints on ~/reference through the pre-filter',
                        one_of(REFERENCE_SOURCES))
    type: str = param('hold', '', 'hold (the position measured at activation), sine, '
                      'multisine, steps (C^5 transitions) or zero', one_of(REFERENCE_TYPES),
                      _inside_window())
    start: str = param('blend', '', 'blend: from the measured position at rest onto the '
                       "trajectory (C^5); immediate: the trajectory at once (the paper's "
                       'start at 1 m/s)', one_of(REFERENCE_STARTS))
    blend_time: float = param(1.0, 's', 'shortest duration of the start blend (longer when '
                              'the max_* limits need it)', above(0.0))
    max_velocity: float = param(0.1, 'm/s', 'setpoint moves: |y_d\'| limit; start blend: '
                                'what it may add to the trajectory\'s velocity', above(0.0))
    max_acceleration: float = param(1.0, 'm/s^2', 'the same for |y_d\'\'|', above(0.0))
    max_jerk: float = param(10.0, 'm/s^3', 'the same for |y_d\'\'\'|', above(0.0))
    amplitude: float = param(1.0, 'm', 'sine: amplitude')
    omega: float = param(1.0, 'rad/s', 'sine: angular frequency')
    phase: float = param(0.0, 'rad', 'sine: phase')
    offset: float = param(0.0, 'm', 'sine, multisine, zero: constant added')
    amplitudes: Tuple[float, ...] = param((0.5, 0.25), 'm', 'multisine: amplitudes')
    omegas: Tuple[float, ...] = param((1.0, 3.0), 'rad/s', 'multisine: angular frequencies',
                                      _per_amplitude())
    phases: Tuple[float, ...] = param((0.0, 0.0), 'rad', 'multisine: phases',
                                      _per_amplitude())
    levels: Tuple[float, ...] = param((0.0, 0.05, -0.05, 0.0), 'm', 'steps: the levels, one '
                                      'per period')
    period: float = param(2.0, 's', 'steps: time from one level to the next', above(0.0))
    transition: float = param(0.5, 's', 'steps: duration of each C^5 transition', above(0.0))


def _window_above_min() -> Rule:
    return Rule(lambda v, p: v > p['identification.y_min'],
                lambda p: f'y_min < y_max (y_min = {p["identification.y_min"]})',
                uses=('identification.y_min',))


_NONNEG = 'must be >= 0'


@dataclass(frozen=True)
class Identification:
    """identification: the experiment of eha identify (docs/identification.md)."""

    y_min: float = param(-0.2, 'm', 'stroke window, low end: below it only the loop acts, '
                         'pushing back')
    y_max: float = param(0.2, 'm', 'stroke window, high end', _window_above_min())
    u_limit: float = param(9.5, 'V', 'the experiment never commands |u| above this (nor '
                           'above u_max)', above(0.0))
    kp: float = param(4.0, '1/s', 'proportional gain of the low-gain position loop (per unit '
                      'of K, as pid.kp)', at_least(0.0, _NONNEG))
    ki: float = param(2.0, '1/s^2', 'its integral gain', at_least(0.0, _NONNEG))
    dither_amplitude: float = param(2.0, 'V', 'peak of the multi-sine command dither',
                                    at_least(0.0, _NONNEG))
    dither_omega_min: float = param(2.0, 'rad/s', 'lowest dither frequency', above(0.0))
    dither_omega_max: float = param(
        500.0, 'rad/s', 'highest dither frequency', below_nyquist(),
        Rule(lambda v, p: v >= p['identification.dither_omega_min'],
             lambda p: 'must be >= dither_omega_min = '
                       f'{p["identification.dither_omega_min"]:g} rad/s',
             uses=('identification.dither_omega_min',)))
    dither_sines: int = param(30, '', 'number of sines of the dither (log-spaced)',
                              within(1, 1000, 'must be an integer 1..1000'))
    seed: int = param(0, '', 'seed of the dither phases', at_least(0, 'must be an integer >= 0'))
    levels: Tuple[float, ...] = param(
        (1.6, -1.6, 2.4, -2.4, 3.6, -3.6, 5.0, -5.0, 7.0, -7.0, 9.0, -9.0), 'V',
        'constant openings, one per segment period (|level| <= u_limit)',
        Rule(lambda v, p: all(abs(x) <= p['identification.u_limit'] for x in v),
             lambda p: f'every |level| must be <= u_limit = {p["identification.u_limit"]:g} V',
             uses=('identification.u_limit',)))
    period: float = param(3.0, 's', 'time from one constant-opening segment to the next',
                          above(0.0))
    hold: float = param(0.8, 's', 'duration of a constant-opening segment (ends early at the '
                        'window)', above(0.0),
                        Rule(lambda v, p: v < p['identification.period'],
                             lambda p: f'must be < period = {p["identification.period"]:g} s',
                             uses=('identification.period',)))
    cycles: int = param(1, '', 'passes through levels; after the last the experiment ends by '
                        'itself: it holds the piston where it is with the loop alone (no '
                        'dither, no opening) and reports phase 3, done (0: repeat forever)',
                        at_least(0, 'must be an integer >= 0'))


_POSITIVE = 'must be > 0'


@dataclass(frozen=True)
class Sensors:
    """The sensors' noise (1 sigma, their data sheets): what the scaled defaults allow for."""

    sigma_y: float = param(1.0e-5, 'm', 'position noise', above(0.0, _POSITIVE))
    sigma_p_load: float = param(1.0e4, 'Pa', 'load-pressure noise', above(0.0, _POSITIVE))
    sigma_spool: float = param(1.0e-3, 'v_e', 'spool-position noise', above(0.0, _POSITIVE))


@dataclass(frozen=True)
class Watchdog:
    """When ftdotc_node stops controlling (0 V) and when it comes back (topic-contract.md)."""

    stale_timeout: float = param(0.05, 's', 'a measurement set older than this is stale: 0 V',
                                 within(1e-9, 10.0, 'must be in (0, 10] s (longer: no '
                                        'watchdog; a driver nulls the valve within 30 ms)'))
    reset_after: float = param(0.1, 's', 'on recovery, a gap since the last stepped set up '
                               'to this resumes the observer over it, a longer one restarts it',
                               above(0.0, 'must be finite and > 0'))
    max_stamp_jump: float = param(10.0, 'periods', "how far a set's stamp may run ahead (of the "
                                  'clock in realtime, of the previous set in lockstep)',
                                  at_least(1.0, 'must be a finite number of periods >= 1'))
    latch_faults: int = param(5, '', 'fault entries within latch_window that latch 0 V until '
                              'deactivate + activate (0: never)',
                              at_least(0, 'must be an integer >= 0'))
    latch_window: float = param(10.0, 's', 'the window of latch_faults',
                                above(0.0, 'must be a finite number > 0'))


@dataclass(frozen=True)
class Limits:
    """Plausible measurements (outside: a fault, 0 V), the soft stroke window, the command."""

    position_min: float = param(-2.0, 'm', 'lowest plausible piston position')
    position_max: float = param(2.0, 'm', 'highest plausible piston position', Rule(
        lambda v, p: v > p['limits.position_min'],
        lambda p: f'position_min < position_max (position_min = {p["limits.position_min"]})',
        uses=('limits.position_min',)))
    stroke_margin: float = param(
        0.01, 'm', 'soft stroke window: setpoints are clamped, and a trajectory must stay, '
        'this far inside [position_min, position_max]',
        at_least(0.0, 'must be >= 0'),
        Rule(lambda v, p: 2.0 * v < p['limits.position_max'] - p['limits.position_min'],
             lambda p: 'the soft stroke window must not be empty: 2 stroke_margin < '
                       'position_max - position_min = '
                       f'{p["limits.position_max"] - p["limits.position_min"]:.6g} m',
             uses=('limits.position_min', 'limits.position_max')))
    pressure_trip: float = param(1.2, '', '|P_L| above pressure_trip * model.P_s trips '
                                 '(a fault: 0 V)', above(0.0))
    command_rate: float = param(
        1000.0, 'u_max/s', '|du/dt| limit, in u_max per second (1000: 0 to u_max in 1 ms); '
        "the controller is told the command it limits to; a fault's 0 V is not limited",
        above(0.0), scaled=True)
    spool_margin: float = param(2.0, '', '|v_e| above spool_margin * model.k_e * u_max (the '
                                "valve's full opening) is implausible", above(0.0))

    def window(self) -> Tuple[float, float]:
        """Return the soft stroke window: the stroke window less stroke_margin at each end."""
        return (self.position_min + self.stroke_margin,
                self.position_max - self.stroke_margin)


@dataclass(frozen=True)
class Node:
    """ftdotc_node's own settings: the process, not the controller."""

    PREFIX: ClassVar[str] = ''

    autostart: bool = param(True, '', 'configure and activate on start', change=START)
    loop: str = param('realtime', '', 'realtime: step on a new set or at a deadline; lockstep: '
                      'one step per set (a simulated rig)',
                      one_of(LOOPS, "must be 'realtime' or 'lockstep'"))
    diagnostics_rate: float = param(10.0, 'Hz', 'rate of /diagnostics',
                                    above(0.0, 'must be a finite number > 0'), change=START)


@dataclass(frozen=True)
class Realtime:
    """How the loop thread runs (ros2_control's defaults; docs/benchmarks.md measures each)."""

    PREFIX: ClassVar[str] = 'realtime.'

    policy: str = param('fifo', '', 'scheduling of the loop thread: fifo, rr or other (normal)',
                        one_of(('fifo', 'rr', 'other'), "must be 'fifo', 'rr' or 'other'"),
                        change=START)
    priority: int = param(50, '', 'its realtime priority (ros2_control: 50)',
                          within(1, 99, 'must be an integer 1..99'), change=START)
    cpus: str = param('', '', 'CPUs the loop thread may run on, comma-separated ("": any)',
                      change=START)
    lock_memory: bool = param(True, '', 'mlockall: no page faults in the loop', change=START)
    gc: str = param('freeze', '', "freeze: no collector pauses inside a period (young garbage "
                    "is collected after the command went out); default: Python's own",
                    one_of(('freeze', 'default'), "must be 'freeze' or 'default'"),
                    change=START)


# -- the input/output mapping: a rig whose driver speaks another dialect -----

INPUT_TYPES = ('JointState', 'FluidPressure', 'DynamicJointState')
COMMAND_TYPES = ('JointState', 'Float64MultiArray')


def _not_zero() -> Rule:
    return Rule(lambda v, p: v != 0, 'must not be 0 (a scale)')


def _topic() -> Rule:
    return Rule(lambda v, p: bool(v.strip()), 'must be a topic name (relative or absolute)')


_MEASURED = ('io.piston.topic', 'io.p_load.topic', 'io.spool.topic', 'io.p_a.topic',
             'io.p_b.topic')


def _not_a_measurement_topic() -> Rule:
    def ok(v, p) -> bool:
        used = [p[k] for k in _MEASURED[:3]] + (
            [p['io.p_a.topic'], p['io.p_b.topic']] if p['io.chambers.combine'] else [])

        def same(a: str, b: str) -> bool:      # a relative name is under some namespace
            return a.strip('/') == b.strip('/') or any(
                x.startswith('/') and not y.startswith('/') and x.endswith('/' + y)
                for x, y in ((a, b), (b, a)))
        return not any(same(v, t) for t in used)
    return Rule(ok, 'must not be a measurement topic (io.*.topic): a command there would '
                'reach the controller as a measurement', uses=_MEASURED + ('io.chambers.combine',))


def _input(name: str, what: str, topic_: str, kind: str, joint_: str, interface_: str, unit: str):
    """Return the mapping group of one measurement: where it is and how to make it SI."""

    @dataclass(frozen=True)
    class Input:
        __doc__ = f'Where {what} comes from (SI value = scale * raw + offset).'
        PREFIX: ClassVar[str] = f'io.{name}.'

        topic: str = param(topic_, '', 'topic it arrives on (relative: in the node\'s namespace)',
                           _topic(), change=START)
        type: str = param(kind, '', 'its message type: ' + ', '.join(INPUT_TYPES) + ' ('
                          'DynamicJointState needs control_msgs: lab machines)',
                          one_of(INPUT_TYPES), change=START)
        joint: str = param(joint_, '', 'joint name in a (Dynamic)JointState ("": the only one)',
                           change=START)
        interface: str = param(interface_, '', 'position, velocity or effort of a JointState; '
                               'the interface name of a DynamicJointState', change=START)
        scale: float = param(1.0, f'{unit}/raw', 'SI per raw unit', _not_zero(), change=START)
        offset: float = param(0.0, unit, 'added after scaling', change=START)
    Input.__name__ = Input.__qualname__ = f'Input_{name}'
    return Input


IoPiston = _input('piston', 'the piston position y', contract.PISTON, 'JointState', 'piston',
                  'position', 'm')
IoPressure = _input('p_load', 'the load pressure P_L', contract.LOAD_PRESSURE,
                    'FluidPressure', '', 'fluid_pressure', 'Pa')
IoSpool = _input('spool', 'the spool position v_e', contract.SPOOL, 'JointState', 'spool',
                 'position', 'v_e')


@dataclass(frozen=True)
class IoCommand:
    """Where the command goes (raw = scale * u + offset)."""

    PREFIX: ClassVar[str] = 'io.command.'

    topic: str = param(contract.VALVE_COMMAND, '', "topic of the command (relative: in the "
                       "node's namespace)", _topic(), _not_a_measurement_topic(), change=START)
    type: str = param('JointState', '', 'JointState (stamped, effort of joint) or '
                      'Float64MultiArray (unstamped, one value: a forward_command_controller '
                      'of the valve joint)', one_of(COMMAND_TYPES), change=START)
    joint: str = param('valve', '', 'joint name of a JointState command', change=START)
    scale: float = param(1.0, 'raw/V', 'raw units per volt', _not_zero(), change=START)
    offset: float = param(0.0, 'raw', 'added after scaling (the raw value of 0 V)',
                          change=START)


IoChamberA = _input('p_a', 'the chamber pressure P_A (io.chambers.combine)', 'joint_states',
                    'JointState', 'cylinder_a', 'effort', 'Pa')
IoChamberB = _input('p_b', 'the chamber pressure P_B (io.chambers.combine)', 'joint_states',
                    'JointState', 'cylinder_b', 'effort', 'Pa')


@dataclass(frozen=True)
class IoChambers:
    """A driver that measures the two chamber pressures instead of P_L."""

    PREFIX: ClassVar[str] = 'io.chambers.'

    combine: bool = param(False, '', 'P_L = P_A - area_ratio P_B from io.p_a and io.p_b '
                          '(io.p_load unused); both are recorded in the controller state',
                          change=START)
    area_ratio: float = param(1.0, '', 'A_B / A_A: the rod-side over the piston-side area (1: '
                              'a symmetric cylinder; the model\'s A_p is A_A)',
                              Rule(lambda v, p: 0.0 < v <= 1.0, 'must be in (0, 1] (A_B <= A_A)',
                                   low=0.0, high=1.0), change=START)


IO_GROUPS = (IoPiston, IoPressure, IoSpool, IoChamberA, IoChamberB, IoChambers, IoCommand)


@dataclass(frozen=True)
class Params:
    """Every controller-side group, typed: what make_controller and the watchdog read."""

    control: Control = Control()
    gains: ChainGains = ChainGains()
    bounds: Bounds = Bounds()
    observer: Observer = Observer()
    ofcdr: Ofcdr = Ofcdr()
    eso: Eso = Eso()
    pid: Pid = Pid()
    identification: Identification = Identification()
    reference: Reference = Reference()
    model: NominalModel = NominalModel()
    sensors: Sensors = Sensors()
    watchdog: Watchdog = Watchdog()
    limits: Limits = Limits()


_PLACES = {f.type: f.name for f in fields(Params)}


def prefix(group: Any) -> str:
    """
    Return the prefix of a group's flat names (``gains.`` ...).

    A group of Params is named by its place there (``control``: no prefix), as
    generate_parameter_library nests a struct; ftdotc_node's own groups carry
    their PREFIX.
    """
    cls: Any = group if isinstance(group, type) else type(group)
    place = _PLACES.get(cls)
    if place is None:
        return cls.PREFIX
    return '' if place == 'control' else place + '.'
