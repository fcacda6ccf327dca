# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
What ``eha identify`` writes: a ftdotc_node parameter file, a rig file, a JSON record.

* ``model.yaml``: ``ftdotc_node: ros__parameters: model: {...}`` with exactly
  the keys of ``model:`` in config/ftdotc.yaml, readable by ``ftdotc_node
  --params-file`` and ``eha simulate/demo --params``; the estimates, their
  1-sigma uncertainties, what was not identified and why, the fit quality and
  the source bags are YAML comments (the node refuses unknown parameters).
* ``model_rig.yaml``: a rig file for the simulator (config/rigs format): the
  prior rig with the identified plant, friction, valve and noise.
* ``model.json``: the same record, machine-readable.
"""

import copy
from dataclasses import fields
import json
import math
from pathlib import Path
from typing import Dict, List, Optional

import yaml

from eha_control import __version__
from eha_control.control.model import NominalModel
from eha_control.control.params import nest
from eha_control.identification.fit import Identification
from eha_control.tables import text_table

LICENCE = ('# Copyright 2026 The eha_control authors\n'
           '# SPDX-License-Identifier: Apache-2.0')
MODEL_KEYS = tuple(f.name for f in fields(NominalModel))


def model_params(result: Identification, prior: Dict[str, float]) -> Dict[str, float]:
    """Return the ``model.*`` values: identified where they are, the prior elsewhere."""
    v = result.value
    values = dict(prior)
    values.update(m=v('m'), beta_e=v('beta_e'), k_e=v('k_e'), omega_v=v('omega_v'),
                  zeta_v=v('zeta_v'), b=v('b'), deadzone_pos=v('deadzone_pos'),
                  deadzone_neg=v('deadzone_neg'),
                  # the nominal model has one flow gain: the mean of the two directions
                  k_q=0.5 * (v('k_q_pos') + v('k_q_neg')))
    return {k: float(values[k]) for k in MODEL_KEYS}


def plausible_positions(y_min: float, y_max: float) -> Dict[str, float]:
    """
    Return the piston's plausible window: the stroke and 5 % of its half beyond.

    The 5 % are the end stops' give and a sensor offset; the supervisor's jump
    and range checks (``limits.*``) and the setpoint window follow from it.
    """
    half = 0.5 * (y_max - y_min)
    return {'limits.position_min': y_min - 0.05 * half,
            'limits.position_max': y_max + 0.05 * half}


def rig_stroke(tree: Optional[dict]) -> Optional[tuple]:
    """Return ``(y_min, y_max)`` of a rig tree's end stops, or None if it has none."""
    try:
        stroke = tree['stroke']
        return float(stroke['y_min']), float(stroke['y_max'])
    except (KeyError, TypeError, ValueError):
        return None


def _g(x: float) -> str:
    return f'{x:.6g}' if math.isfinite(x) else str(x)


def record(result: Identification, prior: Dict[str, float], bags: List[str]) -> dict:
    """Return the JSON record: every estimate, the quality, the noise, what was reported."""
    return {
        'bags': bags, 'version': __version__, 'delay_samples': result.delay,
        'estimates': {n: {'value': e.value, 'sigma': e.sigma, 'prior': e.prior, 'unit': e.unit,
                          'identified': e.identified, 'why': e.why, 'source': e.source}
                      for n, e in result.estimates.items()},
        'known': {k: prior[k] for k in ('A_p', 'V0', 'P_s', 'v_stribeck', 'v_smooth')},
        'noise_sigma': result.noise, 'nrmse': result.quality, 'report': result.report,
        'records': [{'bag': str(r.path), 'samples': len(r.t), 'report': r.report,
                     'excluded': {k: {'segments': s, 'samples': n}
                                  for k, (s, n) in r.excluded.items()}}
                    for r in result.records],
    }


def comments(result: Identification, prior: Dict[str, float], bags: List[str]) -> List[str]:
    """Return the parameter file's header: sources, estimates +- 1 sigma, quality, problems."""
    lines = [LICENCE,
             f'# Identified by eha identify (eha_control {__version__}) from '
             f'{len(bags)} bag(s):']
    lines += [f'#   {b}' for b in bags]
    lines += ['# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE',
              '#       eha simulate --scenario realistic_tracking --params THIS_FILE']
    lines += text_table(
        [(name, _g(e.value), _g(e.sigma), _g(e.prior),
          ('identified' if e.identified else f'NOT IDENTIFIED (prior kept): {e.why}')
          + f' [{e.unit}]') for name, e in result.estimates.items()],
        header=('estimate', 'value', '1-sigma', 'prior', 'status'), align='<>>>',
        widths=(14, 14, 12, 12), gap=' ', indent='#   ').split('\n')
    lines.append('#   known (not fitted): ' + ', '.join(
        f'{k} = {_g(prior[k])}' for k in ('A_p', 'V0', 'P_s', 'v_stribeck', 'v_smooth')))
    lines.append(f'#   command delay: {result.delay} sample(s); model.k_q is the mean of '
                 'k_q_pos and k_q_neg')
    for kind, q in result.quality.items():
        if q:
            lines.append(f'# NRMSE on held-out data, {kind.replace("_", "-")}: ' + ', '.join(
                f'{k} {v:.3g}' for k, v in q.items()))
    noise = ', '.join(f'{k} {_g(v)}' for k, v in result.noise.items())
    lines.append(f'# sensor noise sigma: {noise}')
    for text in result.report + [f'{r.path.name}: {t}' for r in result.records
                                 for t in r.report]:
        lines.append(f'# note: {text}')
    return lines


def write_model(result: Identification, prior: Dict[str, float], bags: List[str],
                path: Path, stroke: Optional[tuple] = None) -> Dict[str, float]:
    """
    Write the parameter file and the JSON record next to it; return model.*.

    With the rig's ``stroke`` the file also sets the plausible window
    (``limits.position_*``), so the node run on it watches and clamps to this
    rig rather than to the defaults' +-2 m.
    """
    model = model_params(result, prior)
    flat = {'model.' + k: v for k, v in model.items()}
    if stroke is not None:
        flat.update(plausible_positions(*stroke))
    body = yaml.safe_dump({'/**/ftdotc_node': {'ros__parameters': nest(flat)}},
                          sort_keys=False)
    path.write_text('\n'.join(comments(result, prior, bags)) + '\n' + body)
    path.with_suffix('.json').write_text(
        json.dumps(record(result, prior, bags), indent=2) + '\n')
    return model


def write_rig(result: Identification, prior: Dict[str, float], rig_tree: dict,
              bags: List[str], path: Path, sample_time: float) -> None:
    """Write the rig file: ``rig_tree`` with the identified values, no model_error."""
    model = model_params(result, prior)
    v = result.value
    tree = copy.deepcopy(rig_tree)
    tree.pop('model_error', None)
    tree['name'] = path.stem
    tree['description'] = f'identified by eha identify from {", ".join(bags)}'
    tree['plant'] = {k: model[k] for k in tree.get('plant', {})} or {
        k: model[k] for k in MODEL_KEYS if not k.startswith('deadzone')}
    tree.setdefault('friction', {}).update(coulomb=v('coulomb'), breakaway=v('breakaway'))
    tree.setdefault('valve', {}).update(deadzone_pos=v('deadzone_pos'),
                                        deadzone_neg=v('deadzone_neg'), bias=v('bias'))
    tree.setdefault('noise', {})['sample_time'] = sample_time
    tree['noise']['power'] = {k: float(s * s * sample_time) for k, s in result.noise.items()}
    header = [LICENCE, '# A rig file for the simulator (config/rigs format): the prior rig with '
              'what eha identify', '# estimated (model.k_q = mean of both directions); '
              'estimates and uncertainties', f'# are in {path.stem[:-4] or path.stem}.yaml '
              'and .json.']
    path.write_text('\n'.join(header) + '\n' + yaml.safe_dump(tree, sort_keys=False))
