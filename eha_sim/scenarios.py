# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Scenarios: a rig, a reference or open-loop input, noise, duration, seed.

``config/scenarios/<name>.yaml`` keys: description, rig, rig_overrides,
duration, control_rate, seed, noise, mode, controller (parameter overrides),
delay_samples (loop latency: commands reach the valve that many periods late),
open_loop (optional: the valve input is then this signal and the controller
only observes), initial_position (m, where the piston rests at t = 0),
setpoints (a list of [time s, position m]: what a run-time reference topic
would send, through the same pre-filter; needs controller.reference.source:
topic), stalls ({every: s, hold: s}: from t = every on, once every ``every``
seconds the controller does not run for ``hold`` seconds and the valve holds
its command, as when a realtime loop stalls), jitter ({typical: s, spread: s,
spike: s, spike_every: s}: each command reaches the valve typical + spread |N(0,1)|
seconds after its sample, plus ``spike`` once every ``spike_every`` seconds on
average, in order; at each period the valve takes the newest arrived, as a
realtime rig over ROS does).  ``--set`` overrides use the
same tree: ``duration=5``, ``controller.gains.a1=30``,
``rig.friction.coulomb=800``.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import re
from typing import Callable, Dict, Optional, Tuple

import yaml

from eha_control.control.param_files import load_params_file
from eha_control.control.params import (controller_part, flat_group, flatten, merged, nearest,
                                        ParameterError, typed, validate)
from eha_control.control.spec import Params
from eha_control.resources import config_dir, read_yaml, resolve_config
from eha_sim.params import deep_merge, load_rig, RigParams


@dataclass
class Scenario:
    """A fully resolved scenario."""

    name: str
    description: str
    rig: RigParams
    rig_file: Path
    rig_overrides: Dict
    duration: float
    control_rate: float
    seed: int
    noise: bool
    controller_params: Dict[str, object]     # flat, as the file and --set give them
    settings: Params                          # the same, validated and typed (once)
    open_loop: Optional[Callable[[float], float]] = None
    delay_samples: int = 0
    source: Dict = field(default_factory=dict)
    initial_position: float = 0.0
    setpoints: Tuple[Tuple[float, float], ...] = ()
    stalls: Optional[Tuple[float, float]] = None     # (every, hold) s
    jitter: Optional[Tuple[float, float, float, float]] = None  # typical, spread, spike, every


def list_scenarios():
    """Return (name, description) of every scenario in config/scenarios."""
    out = []
    for path in sorted((config_dir() / 'scenarios').glob('*.yaml')):
        with open(path) as f:
            tree = yaml.safe_load(f) or {}
        out.append((path.stem, ' '.join(str(tree.get('description', '')).split())))
    return out


# Top-level scenario keys (the module docstring says what each means).
SCENARIO_KEYS = ('control_rate', 'controller', 'delay_samples', 'description', 'duration',
                 'initial_position', 'mode', 'noise', 'open_loop', 'rig', 'rig_overrides',
                 'seed', 'setpoints', 'stalls', 'jitter')
OPEN_LOOP_KEYS = ('amplitude', 'omega', 'type')
STALL_KEYS = ('every', 'hold')
JITTER_KEYS = ('typical', 'spread', 'spike', 'spike_every')
MAX_DURATION = 3600.0       # s: an offline run this long already takes hours
MIN_PERIODS = 2             # a run shorter than two control periods has no metrics


def _check_keys(tree: dict, where) -> None:
    """Refuse scenario keys that match nothing (``durration``, ``open_loop.omeg``)."""
    for key, value in tree.items():
        top = str(key).split('.')[0]
        if top not in SCENARIO_KEYS:
            raise ValueError(f'{where(key)}unknown scenario key {top!r} (did you mean '
                             f'{nearest(top, SCENARIO_KEYS)}? known: {", ".join(SCENARIO_KEYS)})')
        if top == 'open_loop':
            sub = str(key).split('.')[1:]
            names = sub[:1] if sub else (list(value) if isinstance(value, dict) else [])
            for name in names:
                if name not in OPEN_LOOP_KEYS:
                    raise ValueError(f'{where(key)}unknown scenario key '
                                     f'{"open_loop." + str(name)!r} (did you mean open_loop.'
                                     f'{nearest(str(name), OPEN_LOOP_KEYS)}? '
                                     f'known: {", ".join(OPEN_LOOP_KEYS)})')


def _yaml_number(value):
    """Return a number YAML 1.1 read as a string (``1.0e9``: no dot before the e) as a float."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _number(value, name: str, rule: str, ok) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not ok(float(value)):
        shown = f'{value:g}' if isinstance(value, float) else repr(value)
        raise ValueError(f'{name} = {shown} must be {rule}')
    return float(value)


def _open_loop(spec) -> Optional[Callable[[float], float]]:
    if not spec:
        return None
    if not isinstance(spec, dict):
        raise ValueError(f'open_loop must be a mapping (type, amplitude, omega), not {spec!r}')
    if spec.get('type', 'sine') != 'sine':
        raise ValueError(f"open_loop.type = {spec.get('type')!r} must be 'sine'")
    for key in ('amplitude', 'omega'):
        if key not in spec:
            raise ValueError(f'open_loop lacks the key {key!r}')
        _number(spec[key], f'open_loop.{key}', 'a finite number', math.isfinite)
    a, w = float(spec['amplitude']), float(spec['omega'])
    return lambda t: a * math.sin(w * t)


def _setpoints(value, params: Dict[str, object]) -> Tuple[Tuple[float, float], ...]:
    """Return the [time, position] pairs, in time order; they need reference.source topic."""
    if not value:
        return ()
    if not isinstance(value, list):
        raise ValueError(f'setpoints = {value!r} must be a list of [time s, position m]')
    out = []
    for i, pair in enumerate(value):
        if not (isinstance(pair, list) and len(pair) == 2):
            raise ValueError(f'setpoints[{i}] = {pair!r} must be a pair [time s, position m]')
        t = _number(pair[0], f'setpoints[{i}] time', 'finite and >= 0',
                    lambda x: math.isfinite(x) and x >= 0.0)
        y = _number(pair[1], f'setpoints[{i}] position', 'finite', math.isfinite)
        out.append((t, y))
    if params['reference.source'] != 'topic':
        raise ValueError(f"setpoints need controller.reference.source: topic, not "
                         f"{params['reference.source']!r}")
    return tuple(sorted(out))


def _stalls(value) -> Optional[Tuple[float, float]]:
    if value is None:
        return None
    if not isinstance(value, dict) or sorted(value) != sorted(STALL_KEYS):
        raise ValueError(f'stalls = {value!r} must be a mapping with exactly the keys '
                         f'{", ".join(STALL_KEYS)} (seconds)')
    every = _number(value['every'], 'stalls.every', '> 0', lambda v: v > 0)
    hold = _number(value['hold'], 'stalls.hold', f'> 0 and < stalls.every = {every:g}',
                   lambda v: 0 < v < every)
    return every, hold


def _jitter(value) -> Optional[Tuple[float, float, float, float]]:
    if value is None:
        return None
    if not isinstance(value, dict) or sorted(value) != sorted(JITTER_KEYS):
        raise ValueError(f'jitter = {value!r} must be a mapping with exactly the keys '
                         f'{", ".join(JITTER_KEYS)} (seconds)')
    typical, spread, spike = (_number(value[k], f'jitter.{k}', 'finite and >= 0',
                                      lambda v: math.isfinite(v) and v >= 0)
                              for k in JITTER_KEYS[:3])
    every = _number(value['spike_every'], 'jitter.spike_every', '> 0', lambda v: v > 0)
    return typical, spread, spike, every


def _delay(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 \
            or int(value) != value:
        raise ValueError(f'delay_samples = {value!r} must be a non-negative integer')
    return int(value)


def check_duration(duration, control_rate: float) -> float:
    """Return ``duration`` if finite, >= MIN_PERIODS control periods and <= MAX_DURATION."""
    low = MIN_PERIODS / control_rate
    return _number(duration, 'duration',
                   f'finite and >= {MIN_PERIODS} control periods ({low:g} s at '
                   f'{control_rate:g} Hz) and <= {MAX_DURATION:g} s',
                   lambda d: math.isfinite(d) and low <= d <= MAX_DURATION)


def _check_noise_power(rig: RigParams) -> None:
    for name in ('y', 'p_load', 'spool'):
        power = getattr(rig.noise, 'power_' + name)
        if not (math.isfinite(power) and power >= 0.0):
            raise ValueError(f'rig.noise.power.{name} = {power!r} must be finite and >= 0')


def sensor_noise(rig: RigParams) -> Dict[str, float]:
    """Return the sensors.* a controller is told: the rig file's noise, 1 sigma (not perturbed)."""
    noise = rig.source['noise']
    out = {}
    for key, name in (('y', 'sigma_y'), ('p_load', 'sigma_p_load'), ('spool', 'sigma_spool')):
        sigma = math.sqrt(float(noise['power'][key]) / float(noise['sample_time']))
        if sigma > 0.0:     # a noise-free rig keeps the default sensors
            out['sensors.' + name] = sigma
    return out


def default_controller_params() -> Dict[str, object]:
    """DEFAULT_PARAMS overlaid with config/ftdotc.yaml (the node's parameter file)."""
    return merged(controller_part(load_params_file(config_dir() / 'ftdotc.yaml')))


def _read_tree(path: Path) -> dict:
    try:
        tree = read_yaml(path, yaml.safe_load)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ValueError(f'not valid YAML{at}: {problem}') from None
    if tree is None:
        return {}
    if not isinstance(tree, dict):
        raise ValueError(f'must be a mapping of scenario keys, not a {type(tree).__name__}')
    return tree


def load_scenario(name_or_path: str, overrides: Optional[dict] = None) -> Scenario:
    """
    Load a scenario by name or path and apply dotted ``--set`` style overrides.

    Every problem (unknown key, a value outside its rule, a file that is not a
    scenario) raises ValueError with one line naming the file or ``--set``.
    """
    path = resolve_config('scenarios', str(name_or_path))
    overrides = overrides or {}

    def where(text: str) -> str:
        """Blame ``--set`` if the key the error names came from it, else the file."""
        rig_key = re.search(r"rig key '(rig\.[^']+)'|^(model_error\.[^:]+):", text)
        if rig_key:
            key = rig_key.group(1) or 'rig.' + rig_key.group(2)
        else:
            key = text.split(' = ')[0].split()[-1] if ' = ' in text else ''
        names = {key, 'rig.' + key}
        # rig_overrides.X in --set is rig.X
        sets = {re.sub(r'^rig_overrides\.', 'rig.', str(k)) for k in overrides}
        from_set = any(n == k or n.startswith(k + '.') for n in names for k in sets)
        return '--set: ' if from_set else f'{path}: '

    try:
        tree = _read_tree(path)
    except ValueError as exc:
        raise ValueError(f'{path}: {exc}') from None
    _check_keys(tree, lambda key: f'{path}: ')
    _check_keys(overrides, lambda key: f'--set {key}: ')
    try:
        return _resolve(path, tree, overrides)
    except ParameterError:
        raise
    except FileNotFoundError as exc:
        raise ValueError(f'{path}: {exc}') from None
    except ValueError as exc:
        raise ValueError(f'{where(str(exc))}{exc}') from None


def _resolve(path: Path, tree: dict, overrides: dict) -> Scenario:
    rig_tree_overrides = {}
    scenario_overrides = {}
    for key, value in overrides.items():
        if key.startswith('rig.'):
            rig_tree_overrides[key[4:]] = value
        else:
            scenario_overrides[key] = value
    tree = deep_merge(tree, scenario_overrides)
    for key in ('controller', 'rig_overrides'):
        if not isinstance(tree.get(key) or {}, dict):
            raise ValueError(f'{key} must be a mapping of overrides, not {tree[key]!r}')
    if not isinstance(tree.get('rig', 'paper'), str):
        raise ValueError(f"rig = {tree['rig']!r} must be a rig name or YAML file")
    rig_overrides = deep_merge(tree.get('rig_overrides') or {}, rig_tree_overrides)
    rig = load_rig(tree.get('rig', 'paper'), rig_overrides)
    top = rig.integrator_rate_hz     # the rig holds the command between its own samples
    control_rate = _number(_yaml_number(tree.get('control_rate', 1000.0)), 'control_rate',
                           f'a number in (0, {top:g}] Hz (the rig\'s integrator.rate_hz)',
                           lambda r: math.isfinite(r) and 0.0 < r <= top)
    duration = check_duration(tree.get('duration', 10.0), control_rate)
    noise = tree.get('noise', False)
    if not isinstance(noise, bool):
        raise ValueError(f'noise = {noise!r} must be a boolean (true or false)')
    if noise:
        _check_noise_power(rig)
    seed = tree.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f'seed = {seed!r} must be an integer >= 0')
    params = default_controller_params()
    # the rig's nominal model, with the valve's overlap from its data sheet
    # (docs/derivation.md)
    params.update(flat_group(rig.nominal))
    params['u_max'] = rig.valve.u_max
    params.update(sensor_noise(rig))
    params['rate_hz'] = control_rate
    if tree.get('mode'):
        params['mode'] = tree['mode']
    params = merged({**params, **flatten(tree.get('controller') or {})})
    settings = typed(validate(params))
    if tree.get('jitter') is not None and tree.get('delay_samples'):
        raise ValueError('jitter and delay_samples are two models of the loop latency: set one')
    return Scenario(
        name=Path(path).stem,
        description=' '.join(str(tree.get('description', '')).split()),
        rig=rig, rig_file=resolve_config('rigs', str(tree.get('rig', 'paper'))),
        rig_overrides=rig_overrides,
        duration=duration,
        control_rate=control_rate,
        seed=seed,
        noise=noise,
        controller_params=params,
        settings=settings,
        open_loop=_open_loop(tree.get('open_loop')),
        delay_samples=_delay(tree.get('delay_samples', 0)),
        source=tree,
        initial_position=_number(tree.get('initial_position', 0.0), 'initial_position',
                                 'finite', math.isfinite),
        setpoints=_setpoints(tree.get('setpoints'), params),
        stalls=_stalls(tree.get('stalls')),
        jitter=_jitter(tree.get('jitter')),
    )
