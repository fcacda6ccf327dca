# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
How a parameter is declared: ``param`` and the ``Rule`` s its value obeys.

A typed group (``NominalModel``, ``ChainGains``, the groups of control/spec.py)
declares each field with ``param``: its default, unit, description, rules and
when a change applies (``live``, ``configure``, ``start``).  The metadata sits
on the class the core runs with, so the concept is written once; params.py
reads it for validation and the flat names, nodes/parameters.py for the ROS
descriptors.  This module imports only the standard library: the compiled hot
path (control/compiled.py) declares its groups with it.
"""

from dataclasses import dataclass, field
import math
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union

LIVE, CONFIGURE, START = 'live', 'configure', 'start'


@dataclass(frozen=True)
class Rule:
    """A condition on a parameter and the text a refusal names."""

    check: Callable[[Any, Mapping[str, Any]], bool]     # (value, all parameters) -> ok
    text: Union[str, Callable[[Mapping[str, Any]], str]]  # callable: the numbers it names
    uses: Tuple[str, ...] = ()     # the other parameters it reads; () = the value alone
    low: float = -math.inf         # the bound it implies, as a ROS range (inclusive)
    high: float = math.inf

    def describe(self, params: Mapping[str, Any]) -> str:
        """Return the rule's text, with the numbers of ``params`` where it names any."""
        return self.text(params) if callable(self.text) else self.text


def above(low: float, text: str = 'must be > 0') -> Rule:
    """Return the rule value > low (as a ROS range only: >= low)."""
    return Rule(lambda v, p: v > low, text, low=low)


def at_least(low: float, text: str) -> Rule:
    """Return the rule value >= low."""
    return Rule(lambda v, p: v >= low, text, low=low)


def within(low: float, high: float, text: str) -> Rule:
    """Return the rule low <= value <= high."""
    return Rule(lambda v, p: low <= v <= high, text, low=low, high=high)


def one_of(choices: Tuple[str, ...], text: str = '') -> Rule:
    """Return the rule: value is one of ``choices``."""
    return Rule(lambda v, p: v in choices, text or f'must be one of {", ".join(choices)}')


def odd() -> Rule:
    """Return the rule of (16): p and q are positive odd integers."""
    return Rule(lambda v, p: v > 0 and v % 2 == 1,
                'p and q must be positive odd integers (16)', low=1)


def below_nyquist() -> Rule:
    """Return the rule: a discretised bandwidth stays below pi * rate_hz."""
    return Rule(lambda v, p: v < math.pi * p['rate_hz'],
                lambda p: 'must be below the Nyquist rate pi * rate_hz = '
                          f'{math.pi * p["rate_hz"]:.6g} rad/s', uses=('rate_hz',))


FROM_MODEL = -1     # the value of a scaled parameter that asks for its model-derived default
_FROM_MODEL_TEXT = '; -1: from the model (control/scaling.py, docs/derivation.md 11)'


def param(default, unit: str, description: str, *rules: Rule, change: str = CONFIGURE,
          search: Optional[Tuple[float, float]] = None, scaled: bool = False) -> Any:
    """
    Declare a parameter: a dataclass field whose metadata is its spec.

    ``scaled``: its default is FROM_MODEL, the value control/scaling.py derives
    from the nominal model, the rate, the command range and the sensors' noise;
    any other value is taken as given (an absolute gain).
    """
    return field(default=type(default)(FROM_MODEL) if scaled else default, metadata={
        'unit': unit, 'description': description + (_FROM_MODEL_TEXT if scaled else ''),
        'rules': rules, 'change': change, 'scaled': scaled,
        'search': search})    # search: the range ``eha tune`` searches (log-space)


# Upper bounds of the gains (issue 21: gains.a1 = 2100 or theta5 = 1e12 were taken
# live and chattered at +-u_max).  Each is the rig's own scale (the nominal model,
# the control rate) a stage cannot usefully exceed, with headroom; docs/parameters.md.
MODEL_NAMES = ('model.m', 'model.A_p', 'model.V0', 'model.beta_e', 'model.k_e',
               'model.omega_v', 'model.P_s', 'model.k_q', 'u_max', 'rate_hz')
SCALES: Dict[str, Tuple[str, Callable[[Mapping[str, Any]], float]]] = {
    # name -> (what it is, its value from the parameters)
    'w_h': ('2 omega_h, twice the hydraulic natural frequency sqrt(2 beta_e A_p^2 / (V0 m))',
            lambda p: 2.0 * math.sqrt(2.0 * p['model.beta_e'] * p['model.A_p'] ** 2
                                      / (p['model.V0'] * p['model.m']))),
    'half_rate': ('rate_hz / 2', lambda p: 0.5 * p['rate_hz']),
    'nyquist': ('pi rate_hz, the Nyquist rate', lambda p: math.pi * p['rate_hz']),
    'acc': ('10 P_s A_p / m, ten times the largest acceleration',
            lambda p: 10.0 * p['model.P_s'] * p['model.A_p'] / p['model.m']),
    'speed': ('10 K u_max, ten times the full-opening speed',
              lambda p: 10.0 * p['model.k_q'] * p['model.k_e'] * math.sqrt(p['model.P_s'])
              / p['model.A_p'] * p['u_max']),
    'p_rate': ('10 (2 beta_e k_q sqrt(P_s) / V0) k_e u_max, ten times the fastest pressure '
               'rate', lambda p: 20.0 * p['model.beta_e'] * p['model.k_q']
               * math.sqrt(p['model.P_s']) / p['model.V0'] * p['model.k_e'] * p['u_max']),
    'pressure': ('10 P_s', lambda p: 10.0 * p['model.P_s']),
    's_rate': ('10 omega_v k_e u_max, ten times the fastest spool rate',
               lambda p: 10.0 * p['model.omega_v'] * p['model.k_e'] * p['u_max']),
    's_acc': ('10 omega_v^2 k_e u_max, ten times the largest spool acceleration',
              lambda p: 10.0 * p['model.omega_v'] ** 2 * p['model.k_e'] * p['u_max']),
    'opening': ('k_e u_max, the full spool opening', lambda p: p['model.k_e'] * p['u_max']),
    # the Levant observers' bounds on a disturbance's rate: the largest value changing
    # at the Nyquist rate
    'jerk': ('10 P_s A_p / m x pi rate_hz', lambda p: 10.0 * p['model.P_s'] * p['model.A_p']
             / p['model.m'] * math.pi * p['rate_hz']),
    'p_acc': ('10 (2 beta_e k_q sqrt(P_s) / V0) k_e u_max x pi rate_hz',
              lambda p: 20.0 * p['model.beta_e'] * p['model.k_q'] * math.sqrt(p['model.P_s'])
              / p['model.V0'] * p['model.k_e'] * p['u_max'] * math.pi * p['rate_hz']),
    's_jerk': ('10 omega_v^2 k_e u_max x pi rate_hz', lambda p: 10.0 * p['model.omega_v'] ** 2
               * p['model.k_e'] * p['u_max'] * math.pi * p['rate_hz']),
}
# a weight or observer gain with no physical ceiling of its own: at most this many
# times its value scaled from the model (docs/derivation.md 11); beta scales with
# the observer's frequency, lambda with its 1.5th power, a weight with its square
MODEL_FACTOR = 1000.0
_SCALED_BY = MODEL_NAMES + ('sensors.sigma_y', 'sensors.sigma_p_load', 'sensors.sigma_spool',
                            'observer.p', 'observer.q')


def _at_most(what: str, limit: Callable[[Mapping[str, Any]], float],
             uses: Tuple[str, ...]) -> Rule:
    """Return the rule value <= limit(parameters), ``what`` naming the limit."""
    def ok(v, p) -> bool:
        try:
            return v <= limit(p)
        except (ArithmeticError, ValueError):
            return True            # the model's own rules name a broken model
    return Rule(ok, lambda p: f'must be <= {what} = {limit(p):.6g}', uses=uses)


def at_most(scale: str) -> Rule:
    """Return the rule value <= one of the rig's SCALES (the gain's upper bound)."""
    what, limit = SCALES[scale]
    return _at_most(what, limit, MODEL_NAMES)


def at_most_unit(name: str) -> Rule:
    """Return the rule of a per-unit PID gain: at most ten times unity (1 = K itself)."""
    return within(0.0, 10.0, f'{name} <= 10, ten times unity per unit of K')


# control/scaling.py's scaled_defaults, registered when it is imported (params.py, the
# validator, imports it): a group's rules cannot import it, as it reads the groups
SCALED_DEFAULTS: List[Callable[[Mapping[str, Any]], Dict[str, float]]] = []


def within_model(name: str) -> Rule:
    """Return the rule value <= MODEL_FACTOR x the value scaled from the model."""
    def limit(p) -> float:
        return MODEL_FACTOR * SCALED_DEFAULTS[0](p)[name]
    return _at_most(f'{MODEL_FACTOR:g} x its value scaled from the model', limit, _SCALED_BY)


LAYER = 'boundary layer of the smooth sign must be > 0'     # a phi of gains.* or bounds.*
