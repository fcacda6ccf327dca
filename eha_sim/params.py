# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Rig configurations: YAML files in ``config/rigs/`` turned into typed parameters.

Values from the paper's Table 1 and documented estimates (``docs/parameters.md``)
sit side by side in the YAML; ``model_error`` multiplies true rig values (plant
parameters, friction, dead zone, bias, sensor noise) while the controller keeps
the nominal ones (robustness tests).  An optional ``relief`` section sets the
model that keeps |P_L| <= P_s (defaults RELIEF_K_R, RELIEF_VENT_RATE_MAX).
"""

import copy
from dataclasses import dataclass, fields
import math
from pathlib import Path
from typing import Dict, Optional

import yaml

from eha_control.control.model import NominalModel
from eha_control.control.params import nearest
from eha_control.resources import read_yaml, resolve_config


def deep_set(tree: dict, dotted: str, value) -> None:
    """Set ``tree['a']['b'] = value`` for ``dotted = 'a.b'`` (creating levels)."""
    keys = dotted.split('.')
    node = tree
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise ValueError(f'cannot set {dotted!r}: {k!r} is not a section')
    node[keys[-1]] = value


def deep_merge(base: dict, overrides: Optional[dict]) -> dict:
    """Return ``base`` with ``overrides`` applied; dotted keys are split."""
    out = copy.deepcopy(base)
    for key, value in (overrides or {}).items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            deep_set(out, key, value)
    return out


# What keeps |P_L| <= P_s (docs/parameters.md, docs/derivation.md section 1): an
# idealised cross-port relief valve cracking at P_s with k_r = 1e-7 m^3/(s Pa),
# i.e. 0.03 m^3/s (the paper valve's full flow, 1800 L/min) at 3 % override;
# with the Table 1 chamber a pressure rate 2 beta_e k_r / V0 = 5e4 1/s.  Beyond
# P_s the control valve's orifice vents too, its root's slope capped at
# RELIEF_VENT_RATE_MAX (1/s) so that it stays smooth.  The rig integrates
# sub-steps that reach P_s finely enough for both (h * rate <= 1).
RELIEF_K_R = 1e-7
RELIEF_VENT_RATE_MAX = 5e4


class RigDiverged(RuntimeError):
    """The plant state became non-finite: stop rather than record garbage (eha_sim.rig)."""


@dataclass(frozen=True)
class Friction:
    """The parameters of ``eha_sim.rig.friction_force``."""

    coulomb: float      # N
    breakaway: float    # N, peak static friction
    v_stribeck: float   # m/s
    v_smooth: float     # m/s, tanh smoothing of sign(v)


@dataclass(frozen=True)
class Valve:
    """The true valve: its (possibly asymmetric) dead zone, spool bias and command range."""

    deadzone_pos: float   # v_e units, no flow for 0 <= v_e < deadzone_pos
    deadzone_neg: float   # v_e units, no flow for -deadzone_neg < v_e <= 0
    bias: float           # v_e0, spool position bias
    u_max: float          # V, command range the valve accepts


@dataclass(frozen=True)
class Sinusoid:
    """amplitude * sin(omega t + phase)."""

    amplitude: float
    omega: float
    phase: float = 0.0

    def __call__(self, t: float) -> float:
        """Evaluate at time t."""
        return self.amplitude * math.sin(self.omega * t + self.phase)


@dataclass(frozen=True)
class Noise:
    """
    Band-limited white noise (Simulink block semantics): held for sample_time.

    Each channel draws a Gaussian of variance power / sample_time every
    sample_time seconds, so ``power`` is the PSD height of the white noise.
    """

    sample_time: float
    power_y: float        # m^2 s
    power_p_load: float   # Pa^2 s
    power_spool: float    # (v_e units)^2 s

    def sigma(self) -> tuple:
        """Return the per-sample standard deviations (y, p_load, spool)."""
        return tuple(math.sqrt(p / self.sample_time)
                     for p in (self.power_y, self.power_p_load, self.power_spool))


@dataclass(frozen=True)
class Stroke:
    """End stops: a stiff spring-damper beyond [y_min, y_max]."""

    y_min: float
    y_max: float
    stiffness: float   # N/m
    damping: float     # N s/m


@dataclass(frozen=True)
class Relief:
    """
    What keeps |P_L| physical beyond P_s (docs/derivation.md section 1).

    A cross-port relief valve cracking at P_s passes k_r (|P_L| - P_s) from the
    over-pressured chamber, and the control valve vents it through its orifice
    with the root's slope capped at ``vent_rate_max`` (a smooth, RK4-stable root).
    """

    k_r: float = RELIEF_K_R                        # m^3/(s Pa)
    vent_rate_max: float = RELIEF_VENT_RATE_MAX    # 1/s


@dataclass(frozen=True)
class RigParams:
    """Everything the rig model needs, true plant and nominal model separately."""

    name: str
    plant: NominalModel        # true values (nominal times model_error)
    nominal: NominalModel      # what a controller is told
    friction: Friction
    valve: Valve
    eta_y: Sinusoid            # m/s^2
    eta_p_load: Sinusoid       # Pa/s
    eta_spool: Sinusoid        # 1/s^2
    noise: Noise
    stroke: Optional[Stroke]
    integrator_rate_hz: float
    source: Dict               # the merged YAML tree, stored with every run
    relief: Relief = Relief()  # what bounds |P_L| beyond P_s


# model_error keys besides the plant's: what each multiplies on the true rig, and
# the rule its multiplier obeys ('>= 0': zero switches the effect off)
RIG_ERRORS = {
    'coulomb': ('friction.coulomb', '>= 0'),
    'breakaway': ('friction.breakaway', '>= 0'),
    'deadzone': ('valve.deadzone_pos and valve.deadzone_neg', '>= 0'),
    'bias': ('valve.bias', '>= 0'),
    'noise': ('the sensor noise standard deviations (power x noise^2)', '>= 0'),
}


# the plant section gives every field of the model but the overlap (valve.*)
PLANT_KEYS = tuple(f.name for f in fields(NominalModel) if not f.name.startswith('deadzone'))


def _plant_keys(plant) -> None:
    """Refuse a plant section that lacks a model parameter or names an unknown one."""
    if not isinstance(plant, dict):
        raise ValueError(f'plant must be a section of model parameters, not {plant!r}')
    missing = [k for k in PLANT_KEYS if k not in plant]
    unknown = [k for k in plant if k not in PLANT_KEYS]
    if missing or unknown:
        raise ValueError(f'plant: {"lacks " + ", ".join(missing) if missing else ""}'
                         f'{"; " if missing and unknown else ""}'
                         f'{"unknown " + ", ".join(map(str, unknown)) if unknown else ""} '
                         f'(the keys are {", ".join(PLANT_KEYS)})')


def _model_errors(errors, plant_keys) -> Dict[str, float]:
    """Check ``model_error``: known keys, finite multipliers, > 0 (plant) or >= 0."""
    if not isinstance(errors, dict):
        raise ValueError(f'model_error must be a section of multipliers, not {errors!r}')
    allowed = sorted(plant_keys) + sorted(RIG_ERRORS)
    out = {}
    for key, value in errors.items():
        if key not in plant_keys and key not in RIG_ERRORS:
            raise ValueError(f'model_error.{key}: unknown plant parameters or rig effects '
                             f'[{key!r}] (did you mean {nearest(str(key), allowed)}?); '
                             f'allowed keys: {", ".join(allowed)}')
        rule = RIG_ERRORS[key][1] if key in RIG_ERRORS else '> 0'
        try:
            factor = float(value)
        except (TypeError, ValueError):
            factor = math.nan
        ok = math.isfinite(factor) and (factor >= 0.0 if rule == '>= 0' else factor > 0.0)
        if not ok:
            raise ValueError(f'model_error.{key} = {value!r} must be finite and {rule}')
        out[key] = factor
    return out


def _sinusoid(d: Optional[dict]) -> Sinusoid:
    d = d or {}
    return Sinusoid(float(d.get('amplitude', 0.0)), float(d.get('omega', 0.0)),
                    float(d.get('phase', 0.0)))


def rig_from_tree(tree: dict, name: str = 'custom') -> RigParams:
    """Build RigParams from a parsed (and possibly overridden) YAML tree."""
    try:
        va = tree['valve']
        # the nominal model a controller is told: the plant values and the valve's
        # data-sheet overlap (docs/derivation.md, "Dead zone")
        overlap = {'deadzone_pos': float(va['deadzone_pos']),
                   'deadzone_neg': float(va['deadzone_neg'])}
        _plant_keys(tree['plant'])
        nominal = NominalModel(**{k: float(v) for k, v in tree['plant'].items()}, **overlap)
        errors = _model_errors(tree.get('model_error') or {}, set(tree['plant']))
        # the true valve's overlap is the rig's (valve.*), not the model's
        plant = NominalModel(**{k: float(v) * errors.get(k, 1.0)
                                for k, v in tree['plant'].items()},
                             deadzone_pos=0.0, deadzone_neg=0.0)
        fr, no = tree['friction'], tree['noise']
        stroke = tree.get('stroke')
        relief = tree.get('relief') or {}
        dz, noise2 = errors.get('deadzone', 1.0), errors.get('noise', 1.0) ** 2
        params = RigParams(
            name=str(tree.get('name', name)),
            plant=plant, nominal=nominal,
            friction=Friction(float(fr['coulomb']) * errors.get('coulomb', 1.0),
                              float(fr['breakaway']) * errors.get('breakaway', 1.0),
                              float(fr['v_stribeck']), float(fr['v_smooth'])),
            # the true valve; the nominal overlap above stays the data sheet's
            valve=Valve(float(va['deadzone_pos']) * dz, float(va['deadzone_neg']) * dz,
                        float(va['bias']) * errors.get('bias', 1.0), float(va['u_max'])),
            eta_y=_sinusoid(tree.get('disturbance', {}).get('eta_y')),
            eta_p_load=_sinusoid(tree.get('disturbance', {}).get('eta_p_load')),
            eta_spool=_sinusoid(tree.get('disturbance', {}).get('eta_spool')),
            noise=Noise(float(no['sample_time']), float(no['power']['y']) * noise2,
                        float(no['power']['p_load']) * noise2,
                        float(no['power']['spool']) * noise2),
            stroke=None if not stroke else Stroke(
                float(stroke['y_min']), float(stroke['y_max']),
                float(stroke['stiffness']), float(stroke['damping'])),
            integrator_rate_hz=float(tree.get('integrator', {}).get('rate_hz', 10000.0)),
            source=tree,
            relief=Relief(float(relief.get('k_r', RELIEF_K_R)),
                          float(relief.get('vent_rate_max', RELIEF_VENT_RATE_MAX))),
        )
    except KeyError as exc:
        raise ValueError(f'rig configuration {name!r} lacks the key {exc}') from None
    except (TypeError, AttributeError) as exc:    # a section or value of the wrong type
        raise ValueError(f'rig configuration {name!r}: a value has the wrong type ({exc})') \
            from None
    _validate(params)
    return params


MAX_FINE_STEPS = 1.0e4     # the paper rig's relief needs 10


def _validate(p: RigParams) -> None:
    for model in (p.plant, p.nominal):
        for f in fields(model):
            key, value = f'plant.{f.name}', getattr(model, f.name)
            if not value > 0.0 and 'deadzone' not in key:
                raise ValueError(f'rig parameter {key} = {value} must be > 0')
    if not (math.isfinite(p.relief.k_r) and p.relief.k_r >= 0.0):
        raise ValueError(f'rig parameter relief.k_r = {p.relief.k_r} must be finite and >= 0')
    if not (math.isfinite(p.relief.vent_rate_max) and p.relief.vent_rate_max > 0.0):
        raise ValueError(f'rig parameter relief.vent_rate_max = {p.relief.vent_rate_max} '
                         'must be finite and > 0')
    if p.noise.sample_time <= 0.0:
        raise ValueError(f'rig parameter noise.sample_time = {p.noise.sample_time} must be > 0')
    if p.integrator_rate_hz <= 0.0:
        raise ValueError(f'rig parameter integrator.rate_hz = {p.integrator_rate_hz} '
                         'must be > 0')
    # the relief's fine RK4 steps per integrator step (Rig.advance): beyond this the
    # run never ends (relief.k_r = 5e16 asked for 1e24 of them)
    fine = (2.0 * p.plant.beta_e / p.plant.V0 * p.relief.k_r + p.relief.vent_rate_max) \
        / p.integrator_rate_hz
    if not fine <= MAX_FINE_STEPS:
        raise ValueError(f'rig parameter relief.k_r = {p.relief.k_r:g} needs {fine:.3g} fine '
                         f'steps per integrator step (its pressure rate 2 beta_e k_r / V0 over '
                         f'integrator.rate_hz); at most {MAX_FINE_STEPS:g}: the relief is too '
                         'stiff to integrate')
    if p.friction.coulomb > 0 and (p.friction.v_stribeck <= 0 or p.friction.v_smooth <= 0):
        raise ValueError('rig parameters friction.v_stribeck and friction.v_smooth must be > 0')
    if p.stroke and not p.stroke.y_min < p.stroke.y_max:
        raise ValueError(f'rig stroke y_min = {p.stroke.y_min} must be < y_max = '
                         f'{p.stroke.y_max}')


# Keys a rig file may leave out (rig_from_tree has defaults for them); every other
# override key must exist in the rig's YAML tree, and model_error.* is checked by
# _model_errors.
OPTIONAL_RIG_KEYS = frozenset(
    ['name', 'description', 'model_error', 'relief', 'relief.k_r', 'relief.vent_rate_max',
     'stroke', 'integrator', 'integrator.rate_hz', 'disturbance']
    + [f'stroke.{k}' for k in ('y_min', 'y_max', 'stiffness', 'damping')]
    + [f'disturbance.{eta}{k}' for eta in ('eta_y', 'eta_p_load', 'eta_spool')
       for k in ('', '.amplitude', '.omega', '.phase')])


# Sections a rig file may set to null: no end stops, the default relief, no model error.
NULLABLE_RIG_SECTIONS = ('stroke', 'relief', 'model_error')


def rig_keys(tree: dict, prefix: str = '') -> set:
    """Return every dotted key of a rig tree (sections and values) and the optional ones."""
    keys = set() if prefix else set(OPTIONAL_RIG_KEYS)
    for key, value in tree.items():
        keys.add(prefix + str(key))
        if isinstance(value, dict):
            keys |= rig_keys(value, prefix + str(key) + '.')
    return keys


def _children(known: set, dotted: str) -> list:
    """Return the keys directly below ``dotted``."""
    depth = len(dotted.split('.')) if dotted else 0
    return sorted({k.split('.')[depth] for k in known
                   if k.startswith(dotted + '.' if dotted else '') and len(k.split('.')) > depth})


def _numeric(value) -> bool:
    """Return True for a finite number, or a string float() reads as one (YAML 1.1: 1e5)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return False
    try:
        return math.isfinite(float(value))
    except (ValueError, OverflowError):
        return False


def check_override_keys(tree: dict, overrides: Optional[dict], prefix: str = '') -> None:
    """
    Refuse override keys that name nothing in the rig tree (``friction.columb``).

    The error names the nearest key; a section replaced by a value (``friction:
    5``) is refused too.  ``model_error.*`` has its own check (_model_errors).
    """
    known = rig_keys(tree)
    for key, value in (overrides or {}).items():
        dotted = prefix + str(key)
        if dotted == 'model_error' or dotted.startswith('model_error.'):
            continue
        parent = '.'.join(dotted.split('.')[:-1])
        if dotted not in known:
            below = _children(known, parent)
            where = (f'known keys of rig.{parent}: {", ".join(below)}' if below else
                     f'rig.{parent} is a value, not a section' if parent else 'no keys')
            raise ValueError(f'unknown rig key {"rig." + dotted!r} (did you mean '
                             f'rig.{nearest(dotted, known)}? {where})')
        section = _children(known, dotted)
        if section and not isinstance(value, dict) and not (
                value is None and dotted in NULLABLE_RIG_SECTIONS):
            raise ValueError(f'rig key {"rig." + dotted!r} is a section ({", ".join(section)}), '
                             f'not a value: {value!r}')
        node: object = tree           # a number replaced by anything else: say so
        for k in dotted.split('.'):
            node = node.get(k) if isinstance(node, dict) else None
        if _numeric(node) and not _numeric(value) and not isinstance(value, dict):
            raise ValueError(f'rig.{dotted} = {value!r} must be a finite number')
        if isinstance(value, dict):
            check_override_keys(tree, value, dotted + '.')


def load_rig(name_or_path: str, overrides: Optional[dict] = None) -> RigParams:
    """Load ``config/rigs/<name>.yaml`` (or a YAML path) and apply dotted overrides."""
    path = resolve_config('rigs', str(name_or_path))
    tree = read_yaml(path, yaml.safe_load)
    if not isinstance(tree, dict):
        raise ValueError(f'rig file {path}: must be a mapping of rig sections, '
                         f'not {type(tree).__name__}')
    check_override_keys(tree, overrides)
    tree = deep_merge(tree, overrides)
    return rig_from_tree(tree, Path(path).stem)
