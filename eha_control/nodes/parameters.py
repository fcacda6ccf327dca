# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The spec as ROS 2 parameters of ftdotc_node: typed declarations, descriptors.

Every spec parameter is declared with a descriptor of its own: its type (from
the default), a description (text, unit, when a change applies), its rules
(``additional_constraints``), a FloatingPointRange / IntegerRange where a rule
is a bound, and ``read_only`` for the settings only a node start applies.
rclpy then refuses a wrong type or a value outside the range itself; the node's
set-parameters callback (``params.review``) refuses the rest, naming the rule
or "needs reconfigure".
"""

import math
from typing import Dict, List, Mapping, Tuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.parameter import Parameter

from eha_control.control import fields
from eha_control.control.params import (ALL_SPEC, check_value, Entry, nearest, ParameterError,
                                        unknown_rule)
from eha_control.control.scaling import resolve

INT64 = (-2 ** 63, 2 ** 63 - 1)
RCLPY_OWN = ('use_sim_time', 'start_type_description_service')   # rclpy declares them
# names with one of these prefixes can only be meant for ftdotc_node: a typo is refused
SPEC_PREFIXES = tuple(sorted({n.split('.')[0] + '.' for n in ALL_SPEC if '.' in n}))
CHANGE = {fields.LIVE: 'a change applies live, from the next control step',
          fields.CONFIGURE: 'a change needs a reconfigure (deactivate, cleanup, set, configure)',
          fields.START: 'read-only: set at node start'}


def plain(value):
    """Return a parameter value as Python (arrays as lists)."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    return list(value) if isinstance(value, (list, tuple)) or type(
        value).__name__ == 'array' else value


def coerce(entry: Entry, value):
    """Return an integer given for a double as a double (``-p rate_hz:=500``, ``param set``)."""
    def number(v):
        return float(v) if isinstance(v, int) and not isinstance(v, bool) else v
    if entry.kind is float:
        return number(value)
    if entry.kind is list and isinstance(value, list):
        return [number(v) for v in value]
    return value


def descriptor(entry: Entry, params) -> ParameterDescriptor:
    """Return the descriptor of one parameter, its rules with the numbers of ``params``."""
    unit = f' [{entry.unit}]' if entry.unit else ''
    rules = '; '.join(r.describe(params) for r in entry.rules)
    d = ParameterDescriptor(
        name=entry.name, description=entry.description + unit,
        additional_constraints=(rules + '; ' if rules else '') + CHANGE[entry.change],
        read_only=entry.change == fields.START)
    # a scaled parameter's FROM_MODEL lies outside its rules' range: no ROS range
    own = [r for r in entry.rules if not r.uses and not entry.scaled]
    low = max((r.low for r in own), default=-math.inf)
    high = min((r.high for r in own), default=math.inf)
    if entry.kind is float and (low > -math.inf or high < math.inf):
        d.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    if entry.kind is int and (low > -math.inf or high < math.inf):
        d.integer_range = [IntegerRange(
            from_value=int(low) if low > -math.inf else INT64[0],
            to_value=int(high) if high < math.inf else INT64[1], step=0)]
    return d


def declare(node, spec_: Mapping[str, Entry] = ALL_SPEC,
            prefixes: Tuple[str, ...] = SPEC_PREFIXES) -> List[str]:
    """
    Declare every parameter of ``spec_`` on ``node``; return the names of foreign overrides.

    ``node`` is created with ``automatically_declare_parameters_from_overrides``.
    The overrides (``-p``, ``--params-file``) are checked first, each value on
    its own: a wrong type, a non-finite number or a broken bound raises
    ParameterError (one line, exit 2) instead of rclpy's traceback, and an
    unknown name in one of the spec's groups (``gains.a7``) is a typo.  Names
    outside them may be meant for other nodes (a shared ``/**`` section).
    """
    # the overrides are the node's declared parameters (rclpy's own aside), read
    # on the public API and declared again below with their descriptors
    names = node.list_parameters([], 0).names
    overrides = {name: plain(node.get_parameter(name).value) for name in names
                 if name not in RCLPY_OWN}
    values: Dict[str, object] = {n: e.default for n, e in spec_.items()}
    foreign = []
    for name, value in overrides.items():
        if name in spec_:
            check_value(name, value, values, spec_)
            values[name] = coerce(spec_[name], value)
        elif name.startswith(prefixes):
            raise ParameterError(name, value, unknown_rule(name, spec_))
        else:
            foreign.append(name)
    for name in overrides:
        node.undeclare_parameter(name)
    # the rules' texts name the numbers that will run (the controller's scaled defaults)
    numbers = resolve(values) if spec_ is ALL_SPEC else values
    for name, entry in spec_.items():
        node.declare_parameter(name, values[name], descriptor(entry, numbers),
                               ignore_override=True)
    return foreign


def refuse_unknown(node) -> None:
    """
    Refuse a live set of any name ``node`` has not declared, naming the nearest one.

    Call it after the node's last declaration; the node is created with
    ``allow_undeclared_parameters`` so that such a set reaches this callback:
    rclpy's own refusal names nothing ("undeclared parameter(s): []", rclpy
    7.1.6 consumes its generator of names before it lists them).
    """
    known = tuple(node.list_parameters([], 0).names)
    label = node.get_name()

    def callback(changed) -> SetParametersResult:
        for p in changed:
            if p.name not in known:
                near = nearest(p.name, known)
                return SetParametersResult(successful=False, reason=(
                    f'{p.name}: not a parameter of {label}'
                    + (f' (did you mean {near}?)' if near else '')))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def coerce_all(parameters: List[Parameter]) -> List[Parameter]:
    """Pre-set callback: integers given for doubles become doubles (``param set gains.a1 30``)."""
    ints = (Parameter.Type.INTEGER, Parameter.Type.INTEGER_ARRAY)
    return [Parameter(p.name, value=coerce(ALL_SPEC[p.name], plain(p.value)))
            if p.name in ALL_SPEC and ALL_SPEC[p.name].kind in (float, list) and p.type_ in ints
            else p for p in parameters]


def current(node, spec_: Mapping[str, Entry] = ALL_SPEC) -> Dict[str, object]:
    """Return every parameter of ``spec_`` on ``node`` as Python values."""
    return {name: plain(node.get_parameter(name).value) for name in spec_}
