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
Controller parameters: defaults, loading from ROS parameter files, validation.

Names are flat and dotted exactly as the ROS parameters of ``ftdotc_node``
(``gains.a1``, ``observer.beta2`` ...), so one file (config/ftdotc.yaml) serves
the node and the offline simulator.  Validation enforces the tuning rules (36)
and names the parameter, its value and the rule when it refuses a set.
"""

import math
from pathlib import Path
from typing import Dict, Optional

import yaml

from eha_control.control.reference import REFERENCE_TYPES

CONTROLLERS = ('ftdotc', 'lemma1', 'ofcdr', 'eso', 'pid')
MODES = ('output_feedback', 'full_state')
ROBUST_FORMS = ('compensation', 'literal')

# Nominal model defaults: the paper rig (config/rigs/paper.yaml).
_MODEL = {
    'model.m': 440.0, 'model.A_p': 0.01, 'model.V0': 0.004, 'model.beta_e': 1.0e9,
    'model.k_e': 0.49, 'model.omega_v': 152.0, 'model.zeta_v': 0.92, 'model.P_s': 1.0e7,
    'model.b': 2000.0, 'model.k_q': 1.0e-6,
}
_DEADZONE = {'model.deadzone_pos': 0.3, 'model.deadzone_neg': 0.3}

DEFAULT_PARAMS: Dict[str, object] = {
    'controller': 'ftdotc',
    'mode': 'output_feedback',
    'robust_form': 'compensation',
    'rate_hz': 1000.0,
    'u_max': 10.0,
    # transformation (4)/(34) and backstepping gains (36)
    'gains.tau': 0.05,
    'gains.delta_t': 0.15,
    'gains.a1': 21.0,
    'gains.a2': 400.0,
    'gains.a3': 29.7,
    'gains.a4': 23.0,
    'gains.a5': 425.0,
    'gains.theta2': 0.1,
    'gains.theta3': 1.0e6,
    'gains.theta5': 8.28,
    'gains.phi2': 0.05,
    'gains.phi3': 1.0e5,
    'gains.phi5': 1.0,
    'gains.c23': 1.0,
    'gains.c34': 1.0e-16,
    'gains.c45': 46.9,
    # Lemma 1: known bounds k_i > |Delta_i| (with the nominal dead zone compensated)
    # and the boundary layers of their smooth signs
    'bounds.k2': 2.0,
    'bounds.k3': 2.0e6,
    'bounds.k5': 1500.0,
    'bounds.phi2': 0.05,
    'bounds.phi3': 1.0e5,
    'bounds.phi5': 20.0,
    # without Delta_hat the velocity observer is biased by 2 |Delta_2| / omega_pos,
    # so Lemma 1 in output feedback uses a faster one
    'bounds.omega_pos': 800.0,
    # FTDO (16)-(17)
    'observer.p': 5,
    'observer.q': 3,
    'observer.beta2': 18.1,
    'observer.beta3': 1.0e4,
    'observer.beta5': 50.0,
    'observer.lambda2': 300.0,
    'observer.lambda3': 3.0e6,
    'observer.lambda5': 100.0,
    'observer.kappa2': 300.0,
    'observer.kappa3': 300.0,
    'observer.kappa5': 300.0,
    'observer.filter_omega': 579.0,
    'observer.omega_pos': 210.0,
    'observer.omega_spool': 883.0,
    # ofcdr (reconstruction of [35]): Levant sliding-mode observers; bounds on
    # |dDelta_2/dt|, |dDelta_3/dt|, |dDelta_5/dt|
    'ofcdr.L_pos': 1000.0,
    'ofcdr.L_pressure': 1.0e10,
    'ofcdr.L_spool': 1.0e4,
    # eso: extended state observers, all poles at -omega
    'eso.omega_pos': 150.0,
    'eso.omega_pressure': 500.0,
    'eso.omega_spool': 600.0,
    # pid: gains per unit of K = k_q k_e sqrt(P_s) / A_P (m/s per V)
    'pid.kp': 25.0,
    'pid.ki': 100.0,
    'pid.kd': 0.0,
    'pid.tf': 0.005,
    'pid.kff': 1.0,
    'pid.kaw': 1.0,
    # reference trajectory
    'reference.type': 'sine',
    'reference.amplitude': 1.0,
    'reference.omega': 1.0,
    'reference.phase': 0.0,
    'reference.offset': 0.0,
    'reference.amplitudes': [0.5, 0.25],
    'reference.omegas': [1.0, 3.0],
    'reference.phases': [0.0, 0.0],
    'reference.levels': [0.0, 0.05, -0.05, 0.0],
    'reference.period': 2.0,
    'reference.transition': 0.5,
    'gains.antiwindup': 0.0,
    'gains.dz_width': 0.0094,
    'gains.dz_filter_omega': 300.0,
    'gains.kv_cancel': 0.0,
    'latency_samples': 3,
    'observer.kq_adapt_rate': 3.84,
    **_MODEL,
    **_DEADZONE,
}


class ParameterError(ValueError):
    """An invalid parameter: carries its name, its value and the rule it breaks."""

    def __init__(self, name: str, value, rule: str):
        self.name, self.value, self.rule = name, value, rule
        super().__init__(f'parameter {name} = {value!r} violates the rule: {rule}')


def flatten(tree: dict, prefix: str = '') -> Dict[str, object]:
    """Nested dict -> flat dotted keys."""
    out: Dict[str, object] = {}
    for key, value in tree.items():
        name = prefix + str(key)
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def nest(flat: Dict[str, object]) -> dict:
    """Flat dotted keys -> nested dict (the ROS parameter file layout); inverse of flatten."""
    tree: dict = {}
    for key, value in flat.items():
        node = tree
        parts = key.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return tree


def load_params_file(path, node: str = 'ftdotc_node') -> Dict[str, object]:
    """Read a ROS 2 parameter file: the ``node`` section, else ``/**``, flattened."""
    with open(Path(path)) as f:
        tree = yaml.safe_load(f) or {}
    for section in (node, '/' + node, '/**'):
        if section in tree and 'ros__parameters' in tree[section]:
            return flatten(tree[section]['ros__parameters'])
    raise ValueError(f'{path}: no "{node}: ros__parameters:" or "/**:" section')


def merged(overrides: Optional[Dict[str, object]] = None) -> Dict[str, object]:
    """Return DEFAULT_PARAMS with overrides; unknown names are refused."""
    params = dict(DEFAULT_PARAMS)
    for name, value in (overrides or {}).items():
        if name not in DEFAULT_PARAMS:
            raise ParameterError(name, value, 'unknown parameter name (see config/ftdotc.yaml)')
        params[name] = value
    return params


def _number(params, name: str) -> float:
    value = params[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, 'must be a number')
    if not math.isfinite(value):
        raise ParameterError(name, value, 'must be finite (not inf or nan)')
    return float(value)


def _positive(params, name: str, rule: str = 'must be > 0') -> float:
    value = _number(params, name)
    if not value > 0.0:          # also refuses NaN
        raise ParameterError(name, params[name], rule)
    return value


def _choice(params, name: str, choices) -> str:
    if params[name] not in choices:
        raise ParameterError(name, params[name], f'must be one of {", ".join(choices)}')
    return params[name]


def _number_list(params, name: str) -> list:
    value = params[name]
    if not isinstance(value, (list, tuple)) or not value:
        raise ParameterError(name, value, 'must be a non-empty list of numbers')
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(name, value, 'every element must be a finite number')
    return list(value)


def _multisine(params) -> None:
    """reference.amplitudes, .omegas and .phases: finite lists of one length."""
    n = len(_number_list(params, 'reference.amplitudes'))
    for name in ('reference.omegas', 'reference.phases'):
        if len(_number_list(params, name)) != n:
            raise ParameterError(name, params[name],
                                 f'one element per reference.amplitudes entry ({n})')


def validate(params: Dict[str, object]) -> Dict[str, object]:
    """Check every rule; return the params unchanged or raise ParameterError."""
    _choice(params, 'controller', CONTROLLERS)
    _choice(params, 'mode', MODES)
    _choice(params, 'robust_form', ROBUST_FORMS)
    _choice(params, 'reference.type', REFERENCE_TYPES)
    for name in ('reference.amplitude', 'reference.omega', 'reference.phase',
                 'reference.offset', 'reference.period', 'reference.transition'):
        _number(params, name)
    if params['reference.type'] == 'multisine':
        _multisine(params)
    _positive(params, 'rate_hz')
    _positive(params, 'u_max')
    for name in _MODEL:
        _positive(params, name)
    for name in _DEADZONE:
        if not _number(params, name) >= 0.0:
            raise ParameterError(name, params[name], 'dead zone width must be >= 0')
    _positive(params, 'gains.dz_width', 'smoothing width of the dead-zone inverse > 0')
    tau = _positive(params, 'gains.tau', 'tau > 0 (the constant printed as "t" in (4))')
    _positive(params, 'gains.delta_t', 'delta_t > 0 (34)')
    if _number(params, 'gains.delta_t') / tau > 700.0:
        raise ParameterError('gains.delta_t', params['gains.delta_t'],
                             f'delta_t / tau <= 700 so mu_max fits a double (tau = {tau})')
    a1 = _number(params, 'gains.a1')
    if not a1 > 1.0 / tau:
        raise ParameterError('gains.a1', params['gains.a1'],
                             f'a1 > 1/tau = {1.0 / tau:.6g} (36)')
    b_m = _number(params, 'model.b') / _number(params, 'model.m')
    a2 = _number(params, 'gains.a2')
    if not (a2 > 1.0 / tau - b_m and a2 > 0.0):
        raise ParameterError('gains.a2', params['gains.a2'],
                             f'a2 > 1/tau - b/m = {1.0 / tau - b_m:.6g} and a2 > 0 (36)')
    for i in (3, 4, 5):
        _positive(params, f'gains.a{i}', f'a{i} > 0 (36)')
    for name in ('gains.theta2', 'gains.theta3', 'gains.theta5'):
        _positive(params, name, 'Theta_bar_i > alpha_i^-1(sigma_i) > 0 (Theorem 2)')
    for name in ('gains.phi2', 'gains.phi3', 'gains.phi5'):
        _positive(params, name, 'boundary layer of the smooth sign must be > 0')
    if not 0.0 <= _number(params, 'gains.kv_cancel') <= 1.0:
        raise ParameterError('gains.kv_cancel', params['gains.kv_cancel'],
                             'share of the hydraulic coupling cancelled: 0 <= kv_cancel <= 1')
    if _number(params, 'gains.kv_cancel') < 1.0 and not _number(params, 'gains.a3') > 1.0 / tau:
        raise ParameterError('gains.a3', params['gains.a3'],
                             f'a3 > 1/tau = {1.0 / tau:.6g} when the hydraulic coupling is kept '
                             '(kv_cancel < 1; docs/derivation.md 10.2)')
    rate = _number(params, 'observer.kq_adapt_rate')
    if not 0.0 <= rate <= 0.1 * _number(params, 'rate_hz'):
        raise ParameterError('observer.kq_adapt_rate', params['observer.kq_adapt_rate'],
                             'flow-gain adaptation rate 0 <= rate <= 0.1 rate_hz (1/s; 0 = off)')
    lat = params['latency_samples']
    if isinstance(lat, bool) or not isinstance(lat, int) or not 0 <= lat <= 20:
        raise ParameterError('latency_samples', lat,
                             'an integer number of control periods, 0 <= latency_samples <= 20')
    if not _number(params, 'gains.antiwindup') >= 0.0:
        raise ParameterError('gains.antiwindup', params['gains.antiwindup'],
                             'anti-windup rate must be >= 0 (0 = off)')
    for name in ('ofcdr.L_pos', 'ofcdr.L_pressure', 'ofcdr.L_spool', 'pid.tf'):
        _positive(params, name)
    for name in ('pid.kp', 'pid.ki', 'pid.kd', 'pid.kff', 'pid.kaw'):
        if not _number(params, name) >= 0.0:
            raise ParameterError(name, params[name], 'PID gains must be >= 0')
    for name in ('gains.c23', 'gains.c34', 'gains.c45'):
        _positive(params, name, 'cross-coupling weight must be > 0 (a Lyapunov weight)')
    for name in ('bounds.k2', 'bounds.k3', 'bounds.k5'):
        _positive(params, name, 'k_i > |Delta_i| > 0 (Lemma 1)')
    for name in ('bounds.phi2', 'bounds.phi3', 'bounds.phi5'):
        _positive(params, name, 'boundary layer of the smooth sign must be > 0')
    p, q = params['observer.p'], params['observer.q']
    for name, v in (('observer.p', p), ('observer.q', q)):
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0 or v % 2 == 0:
            raise ParameterError(name, v, 'p and q must be positive odd integers (16)')
    if not p > q:
        raise ParameterError('observer.q', q, f'p > q, so q must be < p = {p} (16)')
    for i in (2, 3, 5):
        _positive(params, f'observer.beta{i}', 'beta > 0 (16)')
        lam = _number(params, f'observer.lambda{i}')
        kap = _number(params, f'observer.kappa{i}')
        if lam < 0.0 or kap < 0.0 or lam + kap <= 0.0:
            # name the one that is negative (lambda when both are zero)
            name, val, other = ((f'observer.kappa{i}', kap, f'lambda = {lam}') if kap < 0.0 <= lam
                                else (f'observer.lambda{i}', lam, f'kappa = {kap}'))
            raise ParameterError(
                name, val,
                f'alpha_{i}(r) = lambda r^1/2 + kappa r must be class K: lambda, kappa >= 0, '
                f'not both zero ({other})')
        if kap / _number(params, 'rate_hz') >= 1.0:
            raise ParameterError(f'observer.kappa{i}', kap,
                                 f'kappa * dt < 1 for a stable discrete update '
                                 f'(rate_hz = {params["rate_hz"]})')
    nyquist = 3.141592653589793 * _number(params, 'rate_hz')
    for name in ('observer.filter_omega', 'observer.omega_pos', 'observer.omega_spool',
                 'bounds.omega_pos', 'eso.omega_pos', 'eso.omega_pressure', 'eso.omega_spool',
                 'gains.dz_filter_omega'):
        w = _positive(params, name)
        if w >= nyquist:
            raise ParameterError(name, w, f'must be below the Nyquist rate pi * rate_hz = '
                                 f'{nyquist:.6g} rad/s')
    return params
