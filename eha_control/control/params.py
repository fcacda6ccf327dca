# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The spec's edge: flat dotted parameters and their validation.

Names are flat and dotted exactly as the ROS parameters of ``ftdotc_node``
(``gains.a1``, ``observer.beta2`` ...): the form of YAML files, of ROS and of
``--set``.  ``typed`` turns a validated flat set into the typed groups of
control/spec.py that the components take (``settings_of``: validate, then
typed); past this edge nothing is flat.  ``validate`` checks every value on
its own (type, finite, its own rules), then the rules between values (rule
(36), Nyquist, ...), and names the parameter, its value and the rule when it
refuses.  control/param_files.py reads ROS 2 parameter files as rcl does.
"""

from dataclasses import dataclass, fields
import difflib
import math
from typing import Any, Dict, Mapping, Optional, Tuple

from eha_control.control import spec
from eha_control.control.fields import FROM_MODEL, LIVE, Rule, START
from eha_control.control.scaling import from_model, resolve
from eha_control.control.spec import CONTROLLERS, MODES, Params, ROBUST_FORMS  # noqa: F401


class ParameterError(ValueError):
    """An invalid parameter: carries its name, its value and the rule it breaks."""

    def __init__(self, name: str, value, rule: str):
        self.name, self.value, self.rule = name, value, rule
        super().__init__(f'parameter {name} = {value!r} violates the rule: {rule}')


@dataclass(frozen=True)
class Entry:
    """One flat parameter of the spec."""

    name: str
    group: str              # attribute of spec.Params ('' for ftdotc_node's own)
    default: object         # flat form: lists, not tuples
    kind: type              # float, int, str, bool or list
    unit: str
    description: str
    rules: Tuple[Rule, ...]
    change: str             # LIVE, CONFIGURE or START
    search: Optional[Tuple[float, float]]
    scaled: bool = False    # FROM_MODEL (0) asks for the model-derived value (scaling.py)


def entries(group: str, cls: Any) -> Dict[str, Entry]:
    """Return the flat entries of one spec group class (its fields with their metadata)."""
    out = {}
    head = spec.prefix(cls)
    for f in fields(cls):
        default: Any = f.default
        kind = list if isinstance(default, tuple) else type(default)
        out[head + f.name] = Entry(
            head + f.name, group, list(default) if kind is list else default, kind,
            f.metadata['unit'], f.metadata['description'], f.metadata['rules'],
            f.metadata['change'], f.metadata['search'], f.metadata.get('scaled', False))
    return out


# The controller's parameters (what make_controller, the simulator and the
# watchdog read) and ftdotc_node's own (the process: namespace, loop, ...).
SPEC: Dict[str, Entry] = {}
for _f in fields(Params):
    SPEC.update(entries(_f.name, _f.type))
NODE_SPEC: Dict[str, Entry] = {**entries('', spec.Node), **entries('', spec.Realtime)}
for _io in spec.IO_GROUPS:
    NODE_SPEC.update(entries('', _io))
ALL_SPEC: Dict[str, Entry] = {**SPEC, **NODE_SPEC}
DEFAULT_PARAMS: Dict[str, object] = {n: e.default for n, e in SPEC.items()}
NODE_PARAMS: Dict[str, object] = {n: e.default for n, e in NODE_SPEC.items()}


def _type_error(e: Entry, value) -> Optional[str]:
    """Return the rule a value of the wrong type breaks (bool is not a number)."""
    number = not isinstance(value, bool) and isinstance(value, (int, float))
    if e.kind is float:
        if not number:
            return 'must be a number'
        return None if math.isfinite(value) else 'must be finite (not inf or nan)'
    if e.kind is list:
        if not isinstance(value, (list, tuple)) or not value:
            return 'must be a non-empty list of numbers'
        ok = all(not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
                 for v in value)
        return None if ok else 'every element must be a finite number'
    if e.kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        return 'must be an integer'
    if not isinstance(value, e.kind):
        return f'must be a {"boolean" if e.kind is bool else "string"}'
    return None


def check_value(name: str, value, params: Mapping = DEFAULT_PARAMS,
                spec_: Mapping[str, Entry] = ALL_SPEC) -> None:
    """Check one value on its own (type, finite, its own rules); raise ParameterError."""
    e = spec_[name]
    broken = _type_error(e, value)
    if not broken and e.scaled and value == FROM_MODEL:
        return          # the model-derived value is checked once derived
    for rule in e.rules:
        if broken:
            break
        if not rule.uses and not rule.check(value, params):
            broken = rule.describe(params)
    if broken:
        raise ParameterError(name, value, broken)


def validate(params: Dict[str, object], spec_: Mapping[str, Entry] = SPEC) -> Dict[str, object]:
    """
    Check every rule of ``spec_``; return the params, scaled defaults derived, or raise.

    A scaled parameter at FROM_MODEL is checked as the value scaling.py
    derives for it (rule (36) and the rest hold for the scaled set too).
    """
    for name in spec_:
        check_value(name, params[name], params, spec_)
    derived = set(from_model(params)) & set(spec_) if 'model.m' in params else set()
    if derived:
        try:
            params = resolve(params)
        except ArithmeticError:
            name = sorted(derived)[0]
            raise ParameterError(name, params[name], 'cannot be scaled from this model'
                                 + FROM_MODEL_RULE) from None
    for name in sorted(derived):
        try:
            check_value(name, params[name], params, spec_)
        except ParameterError as exc:
            raise ParameterError(name, exc.value, exc.rule + FROM_MODEL_RULE) from None
    # every value is sound on its own: the rules between values can compute
    for name, e in spec_.items():
        for rule in e.rules:
            if rule.uses and not rule.check(params[name], params):
                raise ParameterError(name, params[name], rule.describe(params)
                                     + (FROM_MODEL_RULE if name in derived else ''))
    return params


# what a refusal of a model-derived value adds: where it came from, what to do
FROM_MODEL_RULE = (' (the value scaled from the model: m, A_p, V0, beta_e, k_e, omega_v, '
                   'P_s, k_q, rate_hz, u_max, sensors.*; check them or give it explicitly)')


def typed(params: Mapping[str, object]) -> Params:
    """Turn a validated flat set into the typed groups (floats, tuples), scaled values derived."""
    params = resolve(params)
    groups = {}
    for f in fields(Params):
        cls: Any = f.type
        head, values = spec.prefix(cls), {}
        for g in fields(cls):
            kind, value = type(g.default), params[head + g.name]
            value_: Any = value
            values[g.name] = (tuple(float(v) for v in value_) if kind is tuple
                              else float(value_) if kind is float else value_)
        groups[f.name] = cls(**values)
    return Params(**groups)


def settings_of(overrides: Optional[Mapping[str, object]] = None) -> Params:
    """Return the typed groups of DEFAULT_PARAMS with ``overrides``, validated (once)."""
    return typed(validate(merged(overrides)))


def flat_group(group: Any) -> Dict[str, object]:
    """Return one typed group in the flat dotted form (lists)."""
    head = spec.prefix(group)
    out: Dict[str, object] = {}
    for g in fields(group):
        value = getattr(group, g.name)
        out[head + g.name] = list(value) if isinstance(value, tuple) else value
    return out


def flat(settings: Params) -> Dict[str, object]:
    """Turn the typed groups into the flat dotted form (lists); inverse of typed."""
    out: Dict[str, object] = {}
    for f in fields(Params):
        out.update(flat_group(getattr(settings, f.name)))
    return out


def fixed_fields(current: Params, new: Params) -> Dict[str, object]:
    """Return the new values, by flat name, of the fields that differ and may not change live."""
    out: Dict[str, object] = {}
    for f in fields(Params):
        a, b = getattr(current, f.name), getattr(new, f.name)
        if a != b:
            head = spec.prefix(a)
            out.update({head + g.name: getattr(b, g.name) for g in fields(a)
                        if g.metadata['change'] != LIVE
                        and getattr(a, g.name) != getattr(b, g.name)})
    return out


def nearest(name: str, known) -> str:
    """Return the known name closest to ``name`` (difflib), or '' if there is none."""
    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    return close[0] if close else ''


def unknown_rule(name: str, known=DEFAULT_PARAMS) -> str:
    """Return the rule an unknown name breaks, naming the nearest known one."""
    if name in NODE_PARAMS and name not in known:
        return 'a setting of the ftdotc_node process, not a controller parameter'
    near = nearest(name, known)
    return 'unknown parameter name' + (f' (did you mean {near}?)' if near else '')


def merged(overrides: Optional[Mapping[str, object]] = None) -> Dict[str, object]:
    """Return DEFAULT_PARAMS with overrides; unknown names are refused."""
    params = dict(DEFAULT_PARAMS)
    for name, value in (overrides or {}).items():
        if name not in DEFAULT_PARAMS:
            raise ParameterError(name, value, unknown_rule(name))
        params[name] = value
    return params


def controller_part(flat_params: Mapping[str, object]) -> Dict[str, object]:
    """Return a node parameter set without ftdotc_node's own settings (for merged)."""
    return {k: v for k, v in flat_params.items() if k not in NODE_PARAMS}


def fixed_changes(current: Mapping, new: Mapping, spec_: Mapping[str, Entry] = ALL_SPEC) -> list:
    """Return the names in ``new`` whose value changes and that may not change live."""
    return [n for n, v in new.items()
            if n in spec_ and spec_[n].change != LIVE and v != current.get(n)]


def review(current: Mapping, changes: Mapping, configured: bool) -> Optional[str]:
    """
    Return why a node refuses to change its parameters (the rule broken), or None.

    Before configure a change is checked on its own (configure checks the
    set); once a controller is built the new set must obey every rule, and
    only live parameters may change: the rest needs a reconfigure (or, for
    ftdotc_node's start settings, a new start).
    """
    candidate = {**current, **changes}
    try:
        if configured:              # the whole set, once
            validate(candidate, ALL_SPEC)
        else:
            for name, value in changes.items():
                if name in ALL_SPEC:
                    check_value(name, value, candidate)
    except ParameterError as exc:
        return str(exc)
    fixed = fixed_changes(current, changes) if configured else []
    if fixed:
        needs = ('a restart of ftdotc_node' if ALL_SPEC[fixed[0]].change == START else
                 'reconfigure (deactivate, cleanup, set, configure)')
        return f'{", ".join(fixed)}: needs {needs}'
    return None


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


def nest(flat_params: Dict[str, object]) -> dict:
    """Flat dotted keys -> nested dict (the ROS parameter file layout); inverse of flatten."""
    tree: dict = {}
    for key, value in flat_params.items():
        node = tree
        parts = key.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return tree
