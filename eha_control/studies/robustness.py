# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The robustness box: perturbations of the true rig, expanded into runs (no ROS).

The logic of ``eha robustness``.  The box (``config/robustness.yaml``,
docs/robustness.md) has *axes* (multipliers applied to the true rig as
``rig.model_error.<key>`` overrides, and the loop latency ``delay_samples``),
*rigs* (a base scenario each, its error target and its references) and a
Monte Carlo section.  ``expand`` turns it into variants:

* ``nominal``: every axis nominal, once per reference;
* corners: one axis at one end of its range, every other axis nominal, on every
  reference (latency: every delay from 1 to its maximum); an end equal to the
  nominal value (noise x1, latency 0) is the nominal run and is not repeated;
* ``mc<i>``: N combined variants, every axis drawn uniformly in its range with
  ``numpy.random.default_rng(seed)`` (latency a uniform integer), reference
  ``i mod len(references)``, noise seed the scenario's plus ``i``.

Only the rig changes: the controller's ``model.*`` parameters are pinned to the
base scenario's unperturbed values in every variant.  Runs go to the studies'
executor (studies/executor.py: ``compare_controllers.run_case`` per run, on an
embedded dask LocalCluster or a cluster's scheduler).
"""

from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from eha_control.analysis.metrics import heading, scale
from eha_control.progress import Progress
from eha_control.resources import config_dir
from eha_control.studies.executor import borrowed, Executor, jsonable
from eha_control.tables import markdown_table

# rig.model_error keys a multiplier axis may name: the plant's, and the
# rig-side ones of eha_sim/params.py (friction, dead zone, bias, noise level)
PLANT_KEYS = ('m', 'A_p', 'V0', 'beta_e', 'k_e', 'omega_v', 'zeta_v', 'P_s', 'b', 'k_q')
RIG_KEYS = ('coulomb', 'breakaway', 'deadzone', 'bias', 'noise')
MODEL_ERROR_KEYS = PLANT_KEYS + RIG_KEYS
LATENCY = 'latency'
RECORD_KEYS = ('rms_e1_after_1s', 'max_abs_e1_after_1s', 'u_max', 'u_tv',
               'sat_frac_after_1s', 'domain_events', 'finite')


class BoxError(ValueError):
    """An invalid robustness box file: the message names the offending entry."""


@dataclass(frozen=True)
class Axis:
    """One perturbation axis: a multiplier on rig keys, or the loop latency."""

    name: str
    keys: Tuple[str, ...]     # rig.model_error keys; empty for the latency axis
    low: float
    high: float

    @property
    def latency(self) -> bool:
        """Return True for the ``delay_samples`` axis (integer samples, nominal 0)."""
        return not self.keys

    @property
    def nominal(self) -> float:
        """Return the unperturbed value: 0 samples of latency, a multiplier of 1."""
        return 0 if self.latency else 1.0

    def corners(self) -> List[float]:
        """Return the single-axis test values: both ends (every latency from 1 on)."""
        if self.latency:
            return [d for d in range(int(self.low), int(self.high) + 1) if d != 0]
        return [v for v in (self.low, self.high) if v != self.nominal]

    def label(self, value) -> str:
        """Return a short name for the axis at ``value``: ``m x1.3``, ``latency 3``."""
        return f'{self.name} {int(value)}' if self.latency else f'{self.name} x{value:g}'


@dataclass(frozen=True)
class RigBox:
    """A rig of the box: its base scenario, error target, speed limit, references."""

    name: str
    scenario: str
    target: float                     # m, RMS e1 after 1 s
    v_max: float                      # m/s the valve delivers
    references: Dict[str, dict]       # name -> controller.reference.* values
    base: Dict[str, object] = field(default_factory=dict)   # scenario overrides of every run


@dataclass(frozen=True)
class Box:
    """The robustness box of config/robustness.yaml."""

    axes: Tuple[Axis, ...]
    rigs: Dict[str, RigBox]
    samples: int
    seed: int
    duration: float
    source: str = ''

    def axis(self, name: str) -> Axis:
        """Return the axis called ``name``."""
        for a in self.axes:
            if a.name == name:
                return a
        raise KeyError(name)


def default_box_file() -> Path:
    """Return config/robustness.yaml."""
    return config_dir() / 'robustness.yaml'


def _range(where: str, value) -> Tuple[float, float]:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float))
                   or not math.isfinite(v) for v in value)
            or not value[0] <= value[1]):
        raise BoxError(f'{where}: range must be [low, high] with finite low <= high, '
                       f'got {value!r}')
    return float(value[0]), float(value[1])


def _section(tree, key: str, where: str) -> dict:
    value = tree.get(key)
    if not isinstance(value, dict) or not value:
        raise BoxError(f'{where}: needs a non-empty mapping "{key}:"')
    return value


def _unknown(where: str, tree: dict, allowed: Sequence[str]) -> None:
    extra = sorted(set(tree) - set(allowed))
    if extra:
        raise BoxError(f'{where}: unknown key(s) {", ".join(map(str, extra))} '
                       f'(allowed: {", ".join(allowed)})')


def _axis(name: str, spec) -> Axis:
    where = f'axis {name!r}'
    if not isinstance(spec, dict):
        raise BoxError(f'{where}: must be a mapping, got {spec!r}')
    if 'delay_samples' in spec:
        _unknown(where, spec, ('delay_samples',))
        lo, hi = _range(where, spec['delay_samples'])
        if lo != int(lo) or hi != int(hi) or lo < 0:
            raise BoxError(f'{where}: delay_samples must be non-negative integers, '
                           f'got {spec["delay_samples"]!r}')
        return Axis(name, (), lo, hi)
    _unknown(where, spec, ('keys', 'range'))
    keys = spec.get('keys')
    if not isinstance(keys, list) or not keys:
        raise BoxError(f'{where}: needs "keys: [...]" (rig.model_error keys) or '
                       '"delay_samples: [low, high]"')
    for k in keys:
        if k not in MODEL_ERROR_KEYS:
            raise BoxError(f'{where}: unknown rig.model_error key {k!r} '
                           f'(known: {", ".join(MODEL_ERROR_KEYS)})')
    lo, hi = _range(where, spec.get('range'))
    if lo < 0:
        raise BoxError(f'{where}: a multiplier range must be >= 0, got {[lo, hi]}')
    return Axis(name, tuple(keys), lo, hi)


def _rig(name: str, spec) -> RigBox:
    where = f'rig {name!r}'
    if not isinstance(spec, dict):
        raise BoxError(f'{where}: must be a mapping')
    _unknown(where, spec, ('scenario', 'target_rms_e1_after_1s', 'v_max', 'references'))
    refs = _section(spec, 'references', where)
    for rname, ref in refs.items():
        if not isinstance(ref, dict):
            raise BoxError(f'{where}: reference {rname!r} must be a mapping of '
                           f'controller.reference.* values ({{}} = the scenario\'s)')
    try:
        target, v_max = float(spec['target_rms_e1_after_1s']), float(spec['v_max'])
        scenario = str(spec['scenario'])
    except KeyError as exc:
        raise BoxError(f'{where}: lacks the key {exc}') from None
    except (TypeError, ValueError) as exc:
        raise BoxError(f'{where}: {exc}') from None
    if not (target > 0 and v_max > 0):
        raise BoxError(f'{where}: target_rms_e1_after_1s and v_max must be > 0')
    return RigBox(name, scenario, target, v_max, {str(k): dict(v) for k, v in refs.items()})


def box_from_tree(tree, source: str = '') -> Box:
    """Build and check a Box from a parsed YAML tree (BoxError names what is wrong)."""
    where = source or 'robustness box'
    if not isinstance(tree, dict):
        raise BoxError(f'{where}: must be a mapping with axes, monte_carlo, rigs')
    _unknown(where, tree, ('axes', 'monte_carlo', 'rigs'))
    axes = tuple(_axis(str(n), s) for n, s in _section(tree, 'axes', where).items())
    if sum(a.latency for a in axes) > 1:
        raise BoxError(f'{where}: at most one delay_samples axis')
    rigs = {str(n): _rig(str(n), s) for n, s in _section(tree, 'rigs', where).items()}
    mc = tree.get('monte_carlo') or {}
    if not isinstance(mc, dict):
        raise BoxError(f'{where}: monte_carlo must be a mapping')
    _unknown(f'{where}: monte_carlo', mc, ('samples', 'seed', 'duration'))
    samples, seed = mc.get('samples', 200), mc.get('seed', 0)
    duration = mc.get('duration', 10.0)
    for key, v in (('samples', samples), ('seed', seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise BoxError(f'{where}: monte_carlo.{key} must be a non-negative integer, '
                           f'got {v!r}')
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
            or not duration > 1.0:
        raise BoxError(f'{where}: monte_carlo.duration must be > 1 s (metrics after 1 s), '
                       f'got {duration!r}')
    return Box(axes, rigs, samples, seed, float(duration), source)


def load_box(path=None) -> Box:
    """Load the box from ``path`` (default config/robustness.yaml)."""
    path = Path(path) if path else default_box_file()
    try:
        with open(path) as f:
            tree = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise BoxError(f'{path}: not valid YAML: {" ".join(str(exc).split())}') from None
    return box_from_tree(tree, str(path))


GENERIC_SCENARIO = 'rig_tracking'     # the base of a rig the box does not list
REFERENCE_SHARE = 0.4       # of the half-stroke: the sine's amplitude
SPEED_SHARE = 0.25          # of K u_max: its peak speed (0.5 rad/s to 1 Hz)


def derived_rig(rig: str) -> RigBox:
    """
    Return a box entry for a rig the box does not list (a name of config/rigs or a file).

    Its base is config/scenarios/<name>_tracking.yaml (its sine) when that
    exists, else rig_tracking with the rig set and a sine of REFERENCE_SHARE of
    the half-stroke at SPEED_SHARE of the no-load speed K u_max; beside it the
    realistic rig's other references scaled to that sine (multi-sine,
    trapezoid, stick-slip); the target is 1 % of the sine's amplitude.
    """
    from eha_sim.params import load_rig
    from eha_sim.scenarios import list_scenarios, load_scenario

    try:
        r = load_rig(rig)
    except (OSError, ValueError) as exc:
        raise BoxError(f'--rig {rig}: not a rig of the box, nor a rig name or file ({exc})') \
            from None
    own = f'{r.name}_tracking'
    n = r.nominal
    v_max = n.k_q * n.k_e * math.sqrt(n.P_s) / n.A_p * r.valve.u_max
    offset = 0.5 * (r.stroke.y_max + r.stroke.y_min) if r.stroke else 0.0
    if own in dict(list_scenarios()) and Path(rig).stem == rig:
        scenario, base, sine = own, {}, {}
        ref = load_scenario(own).controller_params
        a, w = abs(float(ref['reference.amplitude'])), float(ref['reference.omega'])
    else:
        scenario, base = GENERIC_SCENARIO, {'rig': rig}
        half = 0.5 * (r.stroke.y_max - r.stroke.y_min) if r.stroke else 1.0
        a = REFERENCE_SHARE * half
        w = min(max(SPEED_SHARE * v_max / a, 0.5), 2.0 * math.pi)
        sine = {'type': 'sine', 'amplitude': a, 'omega': w, 'phase': 0.0, 'offset': offset}
    refs = {
        'sine': sine,
        'multisine': {'type': 'multisine', 'amplitudes': [0.5 * a, 0.3 * a, 0.2 * a],
                      'omegas': [0.7 * w, 1.9 * w, 4.3 * w], 'phases': [0.44, -3.08, -1.27],
                      'offset': offset},
        'trapezoid': {'type': 'steps', 'levels': [offset + x * a for x in
                                                  (0.0, 0.4, 0.4, -0.4, -0.4, 0.0)],
                      'period': 2.0, 'transition': 1.5},
        'stick_slip': {'type': 'sine', 'amplitude': 0.1 * a, 'omega': 1.2566, 'phase': 0.0,
                       'offset': offset},
    }
    return RigBox(r.name, scenario, 0.01 * a, v_max, refs, base)


def builtin_rigs() -> List[str]:
    """Return the names of config/rigs."""
    return sorted(p.stem for p in (config_dir() / 'rigs').glob('*.yaml'))


def with_rigs(box: Box, rigs: Sequence[str]) -> Tuple[Box, List[str]]:
    """Return ``box`` with every rig of ``rigs`` it does not list derived, and their keys."""
    added, keys = dict(box.rigs), []
    for rig in rigs:
        if rig not in added:
            entry = derived_rig(rig)
            rig = entry.name if entry.name not in added else rig
            added[rig] = entry
        keys.append(rig)
    return Box(box.axes, added, box.samples, box.seed, box.duration, box.source), keys


def select_axes(box: Box, names: Optional[Sequence[str]]) -> Box:
    """Return ``box`` restricted to the axes ``names`` (all when None)."""
    if not names:
        return box
    known = [a.name for a in box.axes]
    for n in names:
        if n not in known:
            raise BoxError(f'unknown axis {n!r}; the box has: {", ".join(known)}')
    return Box(tuple(a for a in box.axes if a.name in names), box.rigs, box.samples,
               box.seed, box.duration, box.source)


# -- expansion -----------------------------------------------------------
def nominal_point(box: Box) -> Dict[str, float]:
    """Return every axis at its nominal value."""
    return {a.name: a.nominal for a in box.axes}


def pinned_model(scenario: str, base: Optional[dict] = None) -> Dict[str, object]:
    """Return the base scenario's controller model.* and sensors.* as overrides (kept fixed)."""
    from eha_sim.scenarios import load_scenario

    params = load_scenario(scenario, base).controller_params
    return {'controller.' + k: v for k, v in params.items()
            if k.startswith(('model.', 'sensors.'))}


def overrides(box: Box, rig: RigBox, point: Dict[str, float], reference: str,
              duration: float, pinned: Dict[str, object]) -> Dict[str, object]:
    """Return the load_scenario overrides of one variant (rig perturbed, model pinned)."""
    ov: Dict[str, object] = {**rig.base, 'duration': float(duration)}
    for a in box.axes:
        value = point[a.name]
        if a.latency:
            if value:
                ov['delay_samples'] = int(value)
        elif value != 1.0:
            for key in a.keys:
                ov[f'rig.model_error.{key}'] = float(value)
    ov.update({'controller.reference.' + k: v for k, v in rig.references[reference].items()})
    ov.update(pinned)
    return ov


def sample_points(box: Box, samples: int, seed: int) -> List[Dict[str, float]]:
    """Return ``samples`` combined points, each axis uniform in its range (reproducible)."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(samples):
        p = {}
        for a in box.axes:
            if a.latency:
                p[a.name] = int(rng.integers(int(a.low), int(a.high) + 1))
            else:
                p[a.name] = float(rng.uniform(a.low, a.high))
        points.append(p)
    return points


def expand(box: Box, rig: str, samples: Optional[int] = None, seed: Optional[int] = None,
           duration: Optional[float] = None, pinned: Optional[dict] = None,
           corners: bool = True) -> List[dict]:
    """
    Return every variant of ``rig``: nominal and corners per reference, then the MC sample.

    Each variant: ``name`` (unique in the rig), ``kind`` (nominal, corner, mc),
    ``axis`` and ``value`` (corners), ``reference``, ``point`` (every axis's
    value), ``seed`` (noise) and ``overrides`` for ``load_scenario``.  With
    ``corners=False`` only the Monte Carlo sample.
    """
    from eha_sim.scenarios import load_scenario

    rb = box.rigs[rig]
    samples = box.samples if samples is None else samples
    seed = box.seed if seed is None else seed
    duration = box.duration if duration is None else duration
    pinned = pinned_model(rb.scenario, rb.base) if pinned is None else pinned
    base_seed = load_scenario(rb.scenario, rb.base).seed
    out = []

    def add(name, kind, point, reference, noise_seed, axis=None, value=None):
        ov = overrides(box, rb, point, reference, duration, pinned)
        ov['seed'] = noise_seed
        out.append({'rig': rig, 'scenario': rb.scenario, 'name': name, 'kind': kind,
                    'axis': axis, 'value': value, 'reference': reference,
                    'point': dict(point), 'seed': noise_seed, 'overrides': ov})

    nominal = nominal_point(box)
    for ref in (rb.references if corners else ()):
        add(f'nominal/{ref}', 'nominal', nominal, ref, base_seed)
        for a in box.axes:
            for v in a.corners():
                add(f'{a.label(v)}/{ref}', 'corner', dict(nominal, **{a.name: v}), ref,
                    base_seed, a.name, v)
    refs = list(rb.references)
    for i, p in enumerate(sample_points(box, samples, seed)):
        add(f'mc{i:03d}/{refs[i % len(refs)]}', 'mc', p, refs[i % len(refs)], base_seed + i)
    return out


def corner_count(box: Box, rig: str) -> int:
    """Return the number of nominal + corner variants of ``rig``."""
    per_ref = 1 + sum(len(a.corners()) for a in box.axes)
    return per_ref * len(box.rigs[rig].references)


def check_variants(variants: Sequence[dict]) -> None:
    """
    Load the scenario of a representative variant of every axis: a BoxError if one fails.

    Catches a rig that does not know a model_error key before any run starts.
    """
    from eha_sim.scenarios import load_scenario

    seen = set()
    for v in variants:
        key = (v['rig'], v['axis'] or v['kind'], v['reference'] if v['kind'] != 'mc' else '')
        if key in seen:
            continue
        seen.add(key)
        try:
            load_scenario(v['scenario'], v['overrides'])
        except (ValueError, KeyError) as exc:
            raise BoxError(f'rig {v["rig"]}, variant {v["name"]}: {exc}') from None


def peak_velocity(scenario: str, reference: dict, duration: float,
                  base: Optional[dict] = None) -> float:
    """Return max |y_d'| over [0, duration] of a box reference on its scenario."""
    from eha_control.control.reference import make_reference
    from eha_sim.scenarios import load_scenario

    sc = load_scenario(scenario, {**(base or {}), **{'controller.reference.' + k: v
                                                     for k, v in reference.items()}})
    ref = make_reference(sc.controller_params)
    return max(abs(ref.jet(t)[1]) for t in np.linspace(0.0, duration, 4001))


# -- running -------------------------------------------------------------
def diverged(metrics: dict) -> bool:
    """Return the run's ``diverged`` flag, or: not finite, an error, or a domain event."""
    if 'diverged' in metrics:
        return bool(metrics['diverged'])
    return (not metrics.get('finite', False) or 'error' in metrics
            or bool(metrics.get('domain_events')) or metrics.get('rms_e1_after_1s') is None)


def run_variant(case: dict) -> dict:
    """Run one case in a worker (``compare_controllers.run_case``): its record, no trace."""
    from eha_control.studies.compare_controllers import run_case

    r = run_case(case)
    m = r['metrics']
    record = {k: v for k, v in case.items() if k != 'overrides'}
    record.update({k: m.get(k) for k in RECORD_KEYS if k in m})
    record['diverged'] = diverged(m)
    if 'error' in m:
        record['error'] = m['error']
    record['wall_time'] = r['wall_time']
    return record


# -- summaries -----------------------------------------------------------
def rms_or_inf(record: dict) -> float:
    """Return the RMS e1 after 1 s of a record; inf for a diverged run."""
    v = record.get('rms_e1_after_1s')
    return math.inf if record['diverged'] or v is None else float(v)


def stats(records: Sequence[dict], target: Optional[float] = None) -> dict:
    """Return ``variants``, ``diverged``, worst and median RMS e1 after 1 s (diverged: inf)."""
    x = np.array([rms_or_inf(r) for r in records]) if records else np.array([math.inf])
    finite = x[np.isfinite(x)]
    out = {'variants': len(records), 'diverged': int(sum(r['diverged'] for r in records)),
           'worst_rms_e1_after_1s': float(np.max(x)),
           'median_rms_e1_after_1s': float(np.median(x)),
           'worst_finite_rms_e1_after_1s': float(np.max(finite)) if len(finite) else None}
    if target is not None:
        out['target_rms_e1_after_1s'] = target
        out['over_target'] = int(np.sum(x > target))
    return out


def axis_worst(records: Sequence[dict], axis: str) -> Tuple[float, bool]:
    """Return the worst RMS e1 after 1 s over the corners of ``axis``, and if one diverged."""
    rs = [r for r in records if r['kind'] == 'corner' and r['axis'] == axis]
    if not rs:
        return math.nan, False
    return max(rms_or_inf(r) for r in rs), any(r['diverged'] for r in rs)


def _fmt(v, scale: float = 1.0, fmt: str = '.3f') -> str:
    if v is None:
        return '-'
    if isinstance(v, float) and math.isinf(v):
        return 'inf'
    return format(v * scale, fmt)


def table(records: Sequence[dict], box: Box, rig: str, controller: str) -> str:
    """
    One Markdown table for a controller on a rig: one row per perturbation.

    Each cell is the worst over the references (diverged counted), then one row
    for the Monte Carlo sample.
    """
    rb = box.rigs[rig]
    rows: Dict[str, List[dict]] = {}
    for r in records:
        key = 'nominal' if r['kind'] == 'nominal' else (
            box.axis(r['axis']).label(r['value']) if r['kind'] == 'corner' else 'Monte Carlo')
        rows.setdefault(key, []).append(r)
    sat = any('sat_frac_after_1s' in r for r in records)
    # (metric, displayed unit, format) of the worst-case columns
    columns = [('rms_e1_after_1s', 'mm', '.3f'), ('max_abs_e1_after_1s', 'mm', '.3f'),
               ('u_max', 'V', '.1f'), ('u_tv', 'V', '.0f')]
    if sat:
        columns.append(('sat_frac_after_1s', '', '.3f'))
    head = ['perturbation', 'runs', 'diverged'] + [
        ('worst ' if k.endswith('e1_after_1s') else '') + heading(k, u) for k, u, _ in columns]
    s = stats(records, rb.target)
    lines = [f'### {controller} on {rig} ({rb.scenario}; target RMS e1 after 1 s '
             f'{1e3 * rb.target:g} mm)', '',
             f'{s["variants"]} runs, {s["diverged"]} diverged, worst '
             f'{_fmt(s["worst_rms_e1_after_1s"], 1e3)} mm, median '
             f'{_fmt(s["median_rms_e1_after_1s"], 1e3)} mm, {s["over_target"]} over target.',
             '']

    def worst(rs, key):
        vals = [r.get(key) for r in rs if r.get(key) is not None]
        if any(r['diverged'] for r in rs) and key == 'rms_e1_after_1s':
            return math.inf
        return max(vals) if vals else None

    cells = [[f'Monte Carlo ({len(rs)} combined)' if key == 'Monte Carlo' else key, str(len(rs)),
              str(sum(r['diverged'] for r in rs))]
             + [_fmt(worst(rs, k), scale(k, u), fmt) for k, u, fmt in columns]
             for key, rs in rows.items()]
    return '\n'.join(lines + [markdown_table(head, cells)]) + '\n'


def summary_table(summary: Dict[str, Dict[str, dict]]) -> str:
    """Render the controllers side by side: one row per rig and controller."""
    return markdown_table(
        ('rig', 'controller', 'variants', 'diverged', 'over target', 'worst RMS e1 t>1s [mm]',
         'median [mm]'),
        [(rig, c, str(s['variants']), str(s['diverged']), str(s.get('over_target', '-')),
          _fmt(s['worst_rms_e1_after_1s'], 1e3), _fmt(s['median_rms_e1_after_1s'], 1e3))
         for rig, per in summary.items() for c, s in per.items()]) + '\n'


def plot(records: Sequence[dict], box: Box, rigs: Sequence[str],
         controllers: Sequence[str], path: Path) -> Path:
    """
    One PNG: per rig, worst RMS e1 after 1 s per axis (log) and the Monte Carlo CDF.

    Diverged runs are drawn as red crosses on a band above the plot area;
    the rig's target is a dashed line.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rigs), 2, figsize=(14, 4.6 * len(rigs)), squeeze=False,
                             gridspec_kw={'width_ratios': [1.6, 1.0]})
    names = ['nominal'] + [a.name for a in box.axes]
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for row, rig in zip(axes, rigs):
        ax, cdf = row
        rb = box.rigs[rig]
        per = {c: [r for r in records if r['rig'] == rig and r['controller'] == c]
               for c in controllers}
        finite_vals = [rms_or_inf(r) for rs in per.values() for r in rs]
        finite_vals = [v for v in finite_vals if math.isfinite(v) and v > 0]
        lo = min(finite_vals + [rb.target]) / 3.0
        hi = max(finite_vals + [rb.target]) * 3.0
        top = hi * 3.0                                # where diverged markers sit
        x = np.arange(len(names))
        width = 0.3 / max(1, len(controllers))
        for j, c in enumerate(controllers):
            ys, div = [], []
            for n in names:
                if n == 'nominal':
                    rs = [r for r in per[c] if r['kind'] == 'nominal']
                    y = max((rms_or_inf(r) for r in rs), default=math.nan)
                    d = any(r['diverged'] for r in rs)
                else:
                    y, d = axis_worst(per[c], n)
                ys.append(y)
                div.append(d)
            xs = x + (j - (len(controllers) - 1) / 2) * width
            ys = np.array(ys)
            # a diverged axis sits in the band on top, joined to the others
            shown = np.where(np.array(div) | np.isinf(ys), top, ys)
            col = colors[j % len(colors)]
            ax.plot(xs, shown, 'o-', color=col, label=c, lw=1.2, ms=6)
            dx = [xx for xx, d in zip(xs, div) if d]
            if dx:
                ax.plot(dx, [top] * len(dx), 'x', color=col, ms=11, mew=3,
                        label=f'{c}: diverged')
        ax.axhline(rb.target, color='k', ls='--', lw=1,
                   label=f'target {1e3 * rb.target:g} mm')
        ax.axhspan(hi * 1.5, top * 2.0, color='tab:red', alpha=0.08)
        ax.text(len(names) - 0.5, top * 1.5, 'diverged', color='tab:red', ha='right',
                va='center', fontsize=9)
        ax.set_yscale('log')
        ax.set_ylim(lo, top * 2.0)
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=30, ha='right')
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.set_ylabel('worst RMS e1, t > 1 s [m]')
        ax.set_title(f'{rig}: worst case over each axis\'s corners and every reference')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(fontsize=8, loc='upper left', ncol=2)
        for j, c in enumerate(controllers):
            mc = np.sort([rms_or_inf(r) for r in per[c] if r['kind'] == 'mc'])
            if not len(mc):
                continue
            frac = np.arange(1, len(mc) + 1) / len(mc)
            ok = np.isfinite(mc)
            n_div = int(np.sum(~ok))
            label = f'{c} ({len(mc)} runs, {n_div} diverged)'
            if ok.any():
                cdf.step(np.r_[mc[ok][0], mc[ok]], np.r_[0.0, frac[ok]], where='post',
                         color=colors[j % len(colors)], label=label)
            else:
                cdf.plot([], [], color=colors[j % len(colors)], label=label)
        cdf.axvline(rb.target, color='k', ls='--', lw=1, label='target')
        cdf.set_xscale('log')
        cdf.set_xlim(lo, hi)
        cdf.set_ylim(0, 1.02)
        cdf.set_xlabel('RMS e1, t > 1 s [m]')
        cdf.set_ylabel('fraction of Monte Carlo runs <= x')
        cdf.set_title(f'{rig}: Monte Carlo CDF (diverged runs never reach it)')
        cdf.grid(True, which='both', alpha=0.3)
        cdf.legend(fontsize=8, loc='upper left')
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def robustness(box: Box, rigs: Sequence[str], controllers: Sequence[str],
               samples: Optional[int] = None, seed: Optional[int] = None,
               duration: Optional[float] = None, workers: Optional[int] = None,
               out: Optional[Path] = None, progress: bool = True,
               corners: bool = True, scheduler: Optional[str] = None,
               executor: Optional[Executor] = None) -> dict:
    """
    Run the box for every controller on every rig; write results.json and robustness.png.

    Returns the document (``summary[rig][controller]`` with ``variants``,
    ``diverged``, ``worst_rms_e1_after_1s``, ``median_rms_e1_after_1s``; the
    per-variant ``records``; ``wall_time``; ``workers`` and ``executor``, what
    ran it; ``markdown``).  Infinite values are null in the JSON file.  The
    runs go to ``executor``, else to one made of ``scheduler`` and ``workers``
    (``Executor``) for this study.
    """
    samples = box.samples if samples is None else samples
    seed = box.seed if seed is None else seed
    duration = box.duration if duration is None else duration
    cases = []
    for rig in rigs:
        variants = expand(box, rig, samples, seed, duration, corners=corners)
        check_variants(variants)
        for v in variants:
            for c in controllers:
                cases.append(dict(v, controller=c, variant=v['name']))
    bar = Progress('robustness', len(cases), log=True) if progress else None
    start = time.perf_counter()
    with borrowed(executor, scheduler, workers) as ex:
        # a chunk of variants per task (8 per worker): the scheduler's and the
        # transport's cost per task paid once per chunk; results in input order
        records = ex.map(run_variant, cases, bar, name='robustness',
                         batch=ex.batch_for(len(cases), per_worker=8))
        ran = ex.report()
    wall = time.perf_counter() - start
    workers = ran['workers']
    summary = {rig: {c: stats([r for r in records if r['rig'] == rig
                               and r['controller'] == c], box.rigs[rig].target)
                     for c in controllers} for rig in rigs}
    for rig in rigs:
        for c in controllers:
            mc = [r for r in records if r['rig'] == rig and r['controller'] == c
                  and r['kind'] == 'mc']
            summary[rig][c]['monte_carlo'] = stats(mc, box.rigs[rig].target)
    text = ['# Robustness box', '',
            f'{len(cases)} runs of {duration:g} s in {wall:.1f} s on {ex.describe()}; '
            f'Monte Carlo N = {samples}, seed {seed}; box {box.source}.', '',
            summary_table(summary)]
    for rig in rigs:
        for c in controllers:
            text.append(table([r for r in records if r['rig'] == rig and r['controller'] == c],
                              box, rig, c))
    doc = {'box': box.source, 'rigs': list(rigs), 'controllers': list(controllers),
           'corners': corners,
           'axes': [a.name for a in box.axes], 'samples': samples, 'seed': seed,
           'duration': duration, 'workers': workers, 'executor': ran,
           'executor_text': ex.describe(), 'runs': len(cases),
           'wall_time': wall,
           'summary': summary, 'records': records, 'markdown': '\n'.join(text)}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        doc['plot'] = str(plot(records, box, rigs, controllers, out / 'robustness.png'))
        doc['results'] = str(out / 'results.json')
        (out / 'results.json').write_text(json.dumps(jsonable(doc), indent=1) + '\n')
    return doc
