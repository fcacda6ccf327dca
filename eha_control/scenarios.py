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
Scenarios: a rig, a reference or open-loop input, noise, duration, seed.

``config/scenarios/<name>.yaml`` keys: description, rig, rig_overrides,
duration, control_rate, seed, noise, mode, controller (parameter overrides),
delay_samples (loop latency: commands reach the valve that many periods late),
open_loop (optional: the valve input is then this signal and the controller
only observes).  ``--set`` overrides use the same tree: ``duration=5``,
``controller.gains.a1=30``, ``rig.friction.coulomb=800``.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Callable, Dict, Optional

import yaml

from eha_control.params import flatten, load_params_file, merged, validate
from eha_control.resources import config_dir, resolve_config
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
    controller_params: Dict[str, object]
    open_loop: Optional[Callable[[float], float]] = None
    delay_samples: int = 0
    source: Dict = field(default_factory=dict)


def list_scenarios():
    """Return (name, description) of every scenario in config/scenarios."""
    out = []
    for path in sorted((config_dir() / 'scenarios').glob('*.yaml')):
        with open(path) as f:
            tree = yaml.safe_load(f) or {}
        out.append((path.stem, ' '.join(str(tree.get('description', '')).split())))
    return out


def _open_loop(spec: Optional[dict]) -> Optional[Callable[[float], float]]:
    if not spec:
        return None
    if spec.get('type', 'sine') != 'sine':
        raise ValueError(f"open_loop.type = {spec.get('type')!r} must be 'sine'")
    a, w = float(spec['amplitude']), float(spec['omega'])
    return lambda t: a * math.sin(w * t)


def _delay(value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 \
            or int(value) != value:
        raise ValueError(f'delay_samples = {value!r} must be a non-negative integer')
    return int(value)


def default_controller_params() -> Dict[str, object]:
    """DEFAULT_PARAMS overlaid with config/ftdotc.yaml (the node's parameter file)."""
    return merged(load_params_file(config_dir() / 'ftdotc.yaml'))


def load_scenario(name_or_path: str, overrides: Optional[dict] = None) -> Scenario:
    """Load a scenario by name or path and apply dotted ``--set`` style overrides."""
    path = resolve_config('scenarios', str(name_or_path))
    with open(path) as f:
        tree = yaml.safe_load(f) or {}
    rig_tree_overrides = {}
    scenario_overrides = {}
    for key, value in (overrides or {}).items():
        if key.startswith('rig.'):
            rig_tree_overrides[key[4:]] = value
        else:
            scenario_overrides[key] = value
    tree = deep_merge(tree, scenario_overrides)
    rig_overrides = deep_merge(tree.get('rig_overrides') or {}, rig_tree_overrides)
    rig = load_rig(tree.get('rig', 'paper'), rig_overrides)
    control_rate = float(tree.get('control_rate', 1000.0))
    params = default_controller_params()
    params.update(rig.nominal.as_params())
    # the valve's nominal overlap is known from its data sheet (docs/derivation.md)
    params['model.deadzone_pos'] = rig.nominal.deadzone_pos
    params['model.deadzone_neg'] = rig.nominal.deadzone_neg
    params['u_max'] = rig.valve.u_max
    params['rate_hz'] = control_rate
    if tree.get('mode'):
        params['mode'] = tree['mode']
    params = merged({**params, **flatten(tree.get('controller') or {})})
    validate(params)
    return Scenario(
        name=Path(path).stem,
        description=' '.join(str(tree.get('description', '')).split()),
        rig=rig, rig_file=resolve_config('rigs', str(tree.get('rig', 'paper'))),
        rig_overrides=rig_overrides,
        duration=float(tree.get('duration', 10.0)),
        control_rate=control_rate,
        seed=int(tree.get('seed', 0)),
        noise=bool(tree.get('noise', False)),
        controller_params=params,
        open_loop=_open_loop(tree.get('open_loop')),
        delay_samples=_delay(tree.get('delay_samples', 0)),
        source=tree,
    )
