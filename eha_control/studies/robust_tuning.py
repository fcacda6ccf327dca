# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Robust gain tuning over a box of variants (``eha tune --robust``).

The box is the robustness box's axes (config/robustness.yaml, or ``--box``)
around one scenario: its own reference only, the true rig perturbed, the
controller's ``model.*`` pinned (studies/robustness.py ``expand``: nominal,
single-axis corners, ``samples`` seeded Monte Carlo variants).

Objective of a gain set over a list of variants (minimised)::

    cost = 1000 * diverged / variants
           + Q_q(RMS e1, t > 1 s) / 1 mm
           + 100 [max(0, max|u| / U - 1) + max(0, max TV(u) / TV - 1)]

Q_q is the q-quantile over the finite runs (q = 1: the worst case); max|u|
and TV(u) are the largest over the variants.  The rules (36) are hard: the
search bounds of a1, a2 (and a3) come from them (tuning.bounds_for) and a set
the validation refuses costs 1e4.

Search: the start (the scenario's gains, by default the scaled defaults) runs
on the whole box; its worst ``SUBSET_WORST`` variants, the nominal one and
``SUBSET_MC`` Monte Carlo variants are the tuning subset.  A (1+lambda)
evolution strategy in log-gain space (lambda = ``OFFSPRING``, step size x1.3
after a generation that improved, x0.8 after one that did not) spends half the
budget; the incumbent then runs on the whole box, its own worst variants join
the subset and the second half is spent.  The best set on the final subset is
kept (the start is a candidate) and run on the whole box; of the sets run
there (start, incumbent, final) and no worse than the start on the subset,
the best on the whole box is the result: never worse than the start on the
tuning subset nor over the box.  It is
certified beside the start and PID's defaults.  The search's runs last SEARCH_DURATION (5 s), the
whole box's the box's duration (10 s): a diverging run costs up to 4x.
Every run goes through ``Executor.map`` in a fixed order with fixed seeds:
the result is the same whatever the executor.
"""

from dataclasses import dataclass, field
import math
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.control.scaling import resolve, SCALED
from eha_control.studies import robustness as rb
from eha_control.studies.executor import Executor
from eha_control.studies.tuning import (bounds_for, COST_DIVERGED, COST_INVALID, PENALTY,
                                        round_sig, SPACES, start_gains)
from eha_control.tables import markdown_table

SUBSET_WORST = 6             # the start's worst variants in the tuning subset
SUBSET_MC = 2                # and this many Monte Carlo variants
SUBSET_ADD = 3               # the incumbent's worst, added after the first half
OFFSPRING = 4                # candidates per generation
SIGMA0 = 0.3                 # initial step, natural log of a gain
LATENCY = 'latency_samples'  # the predictor's assumed latency, searched with the gains
LATENCY_RANGE = 4            # samples: the box's latency axis
LATENCY_STEP = 1.0 / SIGMA0  # its mutation: 1 sample at the initial step
SEARCH_DURATION = 5.0        # s, the search's runs (the whole box runs the box's 10 s)
CERT_SAMPLES = 40            # at most this many of the box's Monte Carlo variants (default)
LABELS = ('ftdotc defaults', 'ftdotc tuned', 'pid defaults')


@dataclass
class RobustObjective:
    """The robust objective: a quantile of RMS e1 after 1 s, effort as constraints."""

    u_limit: float = 15.0          # V, max |u| over the variants
    tv_limit: float = 1500.0       # V, max TV(u) over the variants (per run)
    quantile: float = 1.0          # 1: the worst case

    def cost(self, records: Sequence[dict]) -> float:
        """Return the cost of one gain set's records (one per variant)."""
        if any(r.get('invalid') for r in records):
            return COST_INVALID
        n_div = sum(r['diverged'] for r in records)
        ok = [r for r in records if not r['diverged']]
        if not ok:
            return 2.0 * COST_DIVERGED
        rms = np.quantile([r['rms_e1_after_1s'] for r in ok], self.quantile)
        excess = (max(0.0, max(r['u_max'] for r in ok) / self.u_limit - 1.0)
                  + max(0.0, max(r['u_tv'] for r in ok) / self.tv_limit - 1.0))
        return COST_DIVERGED * n_div / len(records) + rms / 1e-3 + PENALTY * excess

    def describe(self) -> str:
        """One line stating objective and constraints."""
        q = 'worst case' if self.quantile == 1.0 else f'{self.quantile:g} quantile'
        return (f'cost = {q} of RMS e1 (t > 1 s) / 1 mm over the variants + 1000 x the '
                f'diverged fraction, subject to max|u| <= {self.u_limit:g} V and '
                f'TV(u) <= {self.tv_limit:g} V on every variant (penalty {PENALTY:g} per '
                'unit of relative excess); rules (36) hard')


# identification estimates -> the rig.model_error keys of one box axis
SIGMA_AXES = {'m': ('m',), 'beta_e': ('beta_e',), 'k_e': ('k_e',), 'omega_v': ('omega_v',),
              'zeta_v': ('zeta_v',), 'b': ('b',), 'k_q': ('k_q',), 'deadzone': ('deadzone',),
              'friction': ('coulomb', 'breakaway'), 'bias': ('bias',)}
SIGMA_SOURCES = {'m': ('m',), 'beta_e': ('beta_e',), 'k_e': ('k_e',),
                 'omega_v': ('omega_v',), 'zeta_v': ('zeta_v',), 'b': ('b',),
                 'k_q': ('k_q_pos', 'k_q_neg'), 'deadzone': ('deadzone_pos', 'deadzone_neg'),
                 'friction': ('coulomb', 'breakaway'), 'bias': ('bias',)}
MIN_MULTIPLIER = 0.05


def sigma_box(box: rb.Box, record: dict, widen: float, source: str = '') -> rb.Box:
    """
    Return ``box`` with its model axes from an identification's 1-sigma (model.json).

    Every identified estimate with a finite sigma gives a multiplier axis
    [1 - widen s, 1 + widen s] (s = sigma / |value|, the largest of a pair such
    as k_q_pos/k_q_neg; the low end at least MIN_MULTIPLIER); it replaces the
    box's axis on the same rig keys.  Axes of what was not identified (and
    latency, noise) stay as the box has them.  Bias is absolute (its value may
    be 0): it keeps the box's axis.
    """
    est = record.get('estimates') if isinstance(record, dict) else None
    if not isinstance(est, dict):
        raise ValueError('no "estimates" mapping (not a model.json of eha identify)')
    axes = {a.name: a for a in box.axes}
    for name, sources in SIGMA_SOURCES.items():
        if name == 'bias':
            continue
        rel = []
        for src in sources:
            e = est.get(src) or {}
            v, sig = e.get('value'), e.get('sigma')
            if (e.get('identified') and isinstance(v, (int, float)) and v
                    and isinstance(sig, (int, float)) and math.isfinite(sig)):
                rel.append(abs(sig / v))
        if not rel:
            continue
        s = widen * max(rel)
        keys = SIGMA_AXES[name]
        for old in [a for a in axes.values() if set(a.keys) & set(keys)]:
            del axes[old.name]
        axes[name] = rb.Axis(name, keys, round_sig(max(MIN_MULTIPLIER, 1.0 - s), 3),
                             round_sig(1.0 + s, 3))
    ordered = tuple(sorted(axes.values(), key=lambda a: (a.latency, a.name)))
    return rb.Box(ordered, box.rigs, box.samples, box.seed, box.duration,
                  f'{source} 1-sigma x{widen:g} + {box.source}')


def rig_key(scenario: str) -> str:
    """Return the name of the tuning box's one rig: the scenario's stem."""
    from pathlib import Path

    return Path(scenario).stem


def tuning_box(box: rb.Box, scenario: str, base: Dict[str, object]) -> rb.Box:
    """Return ``box`` with one rig: ``scenario`` and its own reference, ``base`` overrides."""
    from eha_sim.scenarios import load_scenario

    p = load_scenario(scenario, base).controller_params
    amp = p.get('reference.amplitude')
    if amp is None:
        amp = sum(abs(float(a)) for a in p.get('reference.amplitudes') or [1.0])
    target = 0.02 * abs(float(amp)) or 1e-3      # issue 22: <= 2 % of the amplitude
    key = rig_key(scenario)
    entry = rb.RigBox(key, scenario, target, 1.0, {'scenario': {}}, dict(base))
    return rb.Box(box.axes, {key: entry}, box.samples, box.seed, box.duration, box.source)


def run_one(task: dict) -> dict:
    """Run one variant with one gain set (in a worker): its record."""
    from eha_control.control.params import ParameterError

    case = {'scenario': task['scenario'], 'controller': task['controller'],
            'overrides': {**task['overrides'],
                          **{'controller.' + k: v for k, v in task['gains'].items()}}}
    out = {'variant': task['name'], 'kind': task['kind'], 'axis': task['axis'],
           'value': task['value'], 'rig': task['rig']}
    try:
        rec = rb.run_variant(dict(task, **case))
    except ParameterError as exc:
        out.update(invalid=True, diverged=True, error=str(exc))
        return out
    except ValueError as exc:         # raised by the closed loop: counted as diverged
        out.update(diverged=True, error=repr(exc))
        return out
    out.update({k: rec.get(k) for k in rb.RECORD_KEYS})
    out['diverged'] = rec['diverged']
    if 'error' in rec:
        out['error'] = rec['error']
    return out


@dataclass
class RobustResult:
    """What ``tune_robust`` found, and the certificate's runs."""

    scenario: str
    names: Tuple[str, ...]
    objective: RobustObjective
    box: rb.Box
    variants: List[dict]
    subset: List[str]
    start: Dict[str, float]
    best: Dict[str, float]
    start_cost: float
    best_cost: float
    params: Dict[str, object]                        # the controller's resolved parameters
    records: Dict[str, List[dict]] = field(default_factory=dict)   # label -> full box
    candidates: int = 0
    simulations: int = 0
    search_duration: float = 0.0
    wall_time: float = 0.0
    executor: str = ''

    def summary(self) -> Dict[str, dict]:
        """Return ``stats`` of each gain set over the whole box."""
        target = self.box.rigs[rig_key(self.scenario)].target
        return {k: rb.stats(v, target) for k, v in self.records.items()}


def _order(records: Sequence[dict]) -> List[str]:
    """Return variant names, worst first (diverged first, ties by name)."""
    ranked = sorted(records, key=lambda r: (-rb.rms_or_inf(r), r['variant']))
    return [r['variant'] for r in ranked]


def tune_robust(scenario: str, budget: int = 48, base: Optional[Dict[str, object]] = None,
                box: Optional[rb.Box] = None, objective: Optional[RobustObjective] = None,
                samples: Optional[int] = None, duration: Optional[float] = None,
                search_duration: Optional[float] = None, latency: bool = False,
                seed: int = 0, executor: Optional[Executor] = None,
                progress: Optional[Callable[[str, int, int], None]] = None) -> RobustResult:
    """
    Tune FT-DOTC's searched gains for the worst case over the box around ``scenario``.

    ``budget`` is the number of candidate gain sets (each run on the tuning
    subset); ``base`` are scenario overrides (``--set``, ``--params``);
    ``samples`` and ``duration`` the box's Monte Carlo size and run length
    (default: the first CERT_SAMPLES of the box's seeded sample, the box's 10 s);
    the search runs ``search_duration`` (default: SEARCH_DURATION or less).
    ``latency``: search the predictor's ``latency_samples`` (0..LATENCY_RANGE)
    with the gains.
    """
    from eha_sim.scenarios import load_scenario

    controller = 'ftdotc'
    objective = objective or RobustObjective()
    base = {k: v for k, v in (base or {}).items() if k != 'controller.controller'}
    base['controller.controller'] = controller
    box = tuning_box(box or rb.load_box(), scenario, base)
    samples = min(box.samples, CERT_SAMPLES) if samples is None else samples
    duration = duration or box.duration
    search_d = min(duration, SEARCH_DURATION) if search_duration is None else search_duration
    variants = rb.expand(box, rig_key(scenario), samples, box.seed, duration)
    short = {v['name']: v for v in rb.expand(box, rig_key(scenario), samples, box.seed,
                                             search_d)}
    rb.check_variants(variants)
    by_name = {v['name']: v for v in variants}
    params = load_scenario(scenario, base).controller_params      # validates the start
    gain_names = SPACES[controller]
    x0 = {n: round_sig(v) for n, v in start_gains(controller, params).items()}
    bounds = [(min(lo, x0[n]), max(hi, x0[n])) for n, (lo, hi)
              in zip(gain_names, bounds_for(controller, params))]
    lb, ub = np.log([b[0] for b in bounds]), np.log([b[1] for b in bounds])
    names = gain_names
    if latency:          # the predictor's latency: an integer, searched linearly
        names = gain_names + (LATENCY,)
        x0[LATENCY] = int(resolve(params)[LATENCY])
        lb, ub = np.r_[lb, 0.0], np.r_[ub, float(LATENCY_RANGE)]
    scale = np.array([1.0] * len(gain_names) + ([LATENCY_STEP] if latency else []))

    def point(x) -> Dict[str, object]:
        out: Dict[str, object] = {n: round_sig(float(math.exp(v)))
                                  for n, v in zip(gain_names, x)}
        if latency:
            out[LATENCY] = int(round(float(x[-1])))
        return out

    def vector(g: Dict[str, object]) -> np.ndarray:
        x = np.log([float(g[n]) for n in gain_names])
        return np.r_[x, float(g[LATENCY])] if latency else x
    t0 = time.perf_counter()
    own = executor is None
    ex = Executor(workers=1) if own else executor
    sims = 0

    def run(gain_sets: Sequence[Dict[str, float]], vnames: Sequence[str], label: str,
            table: Optional[Dict[str, dict]] = None,
            ctrl: str = controller) -> List[List[dict]]:
        nonlocal sims
        table = by_name if table is None else table
        tasks = [dict(table[v], controller=ctrl, gains=g) for g in gain_sets for v in vnames]
        if progress:
            progress(label, sims, len(tasks))
        out = ex.map(run_one, tasks, batch=ex.batch_for(len(tasks)), name='tune-robust')
        sims += len(tasks)
        k = len(vnames)
        return [out[i * k:(i + 1) * k] for i in range(len(gain_sets))]

    everything = [v['name'] for v in variants]
    same = search_d == duration
    full: Dict[Tuple, List[dict]] = {}         # gains -> whole box, certificate's duration
    known: Dict[Tuple, Dict[str, dict]] = {}   # gains -> variant -> record, search duration

    def measure(gains: Dict[str, float], vnames: Sequence[str], label: str) -> List[dict]:
        have = known.setdefault(_key(gains), {})
        missing = [v for v in vnames if v not in have]
        if missing:
            have.update({r['variant']: r for r in run([gains], missing, label, short)[0]})
        return [have[v] for v in vnames]

    def whole_box(gains: Dict[str, float], label: str) -> List[dict]:
        if _key(gains) not in full:
            full[_key(gains)] = run([gains], everything, label)[0]
            if same:
                known.setdefault(_key(gains), {}).update(
                    {r['variant']: r for r in full[_key(gains)]})
        return full[_key(gains)]

    try:
        start_full = whole_box(x0, 'start on the box')
        mc = [v['name'] for v in variants if v['kind'] == 'mc'][:SUBSET_MC]
        subset = list(dict.fromkeys(_order(start_full)[:SUBSET_WORST]
                                    + ['nominal/scenario'] + mc))
        rng = np.random.default_rng(seed)
        best, sigma = dict(x0), SIGMA0
        halves = [budget // 2, budget - budget // 2]
        candidates = 0
        for half, n_cand in enumerate(halves):
            best_cost = objective.cost(measure(best, subset, 'incumbent on the subset'))
            gens = math.ceil(n_cand / OFFSPRING)
            for g in range(gens):
                lam = min(OFFSPRING, n_cand - g * OFFSPRING)
                xb = vector(best)
                sets = [point(np.clip(xb + sigma * scale * rng.normal(size=len(names)), lb, ub))
                        for _ in range(lam)]
                results = run(sets, subset, f'search {half + 1}/2 ({candidates} sets)', short)
                candidates += lam
                costs = [objective.cost(r) for r in results]
                i = int(np.argmin(costs))
                for c, r in zip(sets, results):
                    known.setdefault(_key(c), {}).update({x['variant']: x for x in r})
                if costs[i] < best_cost:
                    best, best_cost, sigma = sets[i], costs[i], sigma * 1.3
                else:
                    sigma *= 0.8
            if half == 0 and _key(best) != _key(x0):
                # the incumbent on the whole box: its own worst variants join the subset
                rec = whole_box(best, 'incumbent on the box')
                subset += [v for v in _order(rec) if v not in subset][:SUBSET_ADD]
        start_cost = objective.cost(measure(x0, subset, 'start on the final subset'))
        best_cost = objective.cost(measure(best, subset, 'tuned on the final subset'))
        if best_cost > start_cost:        # cannot happen with the rule above; kept explicit
            best, best_cost = dict(x0), start_cost
        whole_box(best, 'certify tuned')
        # the subset can mislead (5 s runs, few variants): of the sets run on the
        # whole box (start, incumbent, final) the one best there is kept
        # (among those no worse than the start on the final subset: both hold)
        fair = [k for k in full if k == _key(x0) or objective.cost(
            measure(dict(k), subset, 'incumbent on the final subset')) <= start_cost]
        chosen = min(fair, key=lambda k: (objective.cost(full[k]), k != _key(best)))
        if chosen != _key(best):
            best = dict(chosen)
            best_cost = objective.cost(measure(best, subset, 'chosen on the final subset'))
        tuned = full[chosen]
        pid = run([{}], everything, 'certify pid', ctrl='pid')[0]
    finally:
        ran = ex.describe()
        if own:
            ex.close()
    records = {}
    for label, recs in zip(LABELS, (start_full, tuned, pid)):
        records[label] = [dict(r, controller=label) for r in recs]
    resolved = resolve({**params, **{k: v for k, v in best.items()}})
    return RobustResult(scenario, names, objective, box, variants, subset, x0, best,
                        start_cost, best_cost, resolved, records, candidates, sims,
                        search_d, time.perf_counter() - t0, ran)


def _key(gains: Dict[str, float]) -> Tuple:
    return tuple(sorted(gains.items()))


# -- the parameter file and the certificate --------------------------------
def file_params(result: RobustResult) -> Dict[str, object]:
    """Return what the written file holds: controller, every scaled gain, model.*."""
    p = result.params
    out: Dict[str, object] = {'controller': 'ftdotc'}
    out.update({n: float(p[n]) if not isinstance(p[n], (int, bool)) else p[n]
                for n in SCALED if n in p})
    out.update({n: result.best[n] for n in result.names})
    out.update({k: v for k, v in p.items() if k.startswith('model.')})
    return out


def _source(box: rb.Box) -> str:
    from eha_control.resources import config_dir

    return box.source.replace(str(config_dir()) + '/', 'config/')


def _mm(v) -> str:
    return rb._fmt(v, 1e3)


def write_files(result: RobustResult, out, licence: str) -> Tuple[str, str, str]:
    """Write ``out`` (parameter file), ``out``.md and ``out``.png; return their paths."""
    from pathlib import Path

    import yaml

    from eha_control.control.params import nest

    out = Path(out)
    md, png = out.with_suffix('.md'), out.with_suffix('.png')
    s = result.summary()
    tuned = s[LABELS[1]]
    head = [licence.rstrip('\n'),
            f'# FT-DOTC tuned for the worst case over a box: eha tune --robust --scenario '
            f'{result.scenario} ({result.candidates} candidate sets, {result.simulations} '
            f'simulations, {result.wall_time:.0f} s)',
            f'# {result.objective.describe()}',
            f'# box: {len(result.variants)} variants of {_source(result.box)}; tuned worst '
            f'{_mm(tuned["worst_rms_e1_after_1s"])} mm, median '
            f'{_mm(tuned["median_rms_e1_after_1s"])} mm, {tuned["diverged"]} diverged '
            f'(certificate: {md.name})',
            '# Every scaled gain is explicit and the model.* it was tuned for is here: run it',
            f'#   eha simulate --scenario {result.scenario} --params THIS_FILE',
            '#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml '
            '--params-file THIS_FILE']
    body = yaml.safe_dump({'/**/ftdotc_node': {'ros__parameters': nest(file_params(result))}},
                          sort_keys=False)
    text = '\n'.join(head) + '\n' + body
    recs = [r for v in result.records.values() for r in v]
    rb.plot(recs, result.box, [rig_key(result.scenario)], list(LABELS), png)
    for path, content in ((out, text), (md, certificate(result, out.name, png.name))):
        with open(path, 'x') as f:          # never overwrites (checked before the runs too)
            f.write(content)
    return str(out), str(md), str(png)


def certificate(result: RobustResult, file_name: str, png_name: str) -> str:
    """Return the Markdown certificate of a robust tuning."""
    box = result.box
    s = result.summary()
    axes = ', '.join(f'{a.name} [{a.low:g}, {a.high:g}]' + (' samples' if a.latency else '')
                     for a in box.axes)
    source = _source(box)
    lines = [f'# Robust tuning certificate: {file_name}', '',
             f'Scenario `{result.scenario}`, its own reference; the true rig perturbed, the '
             f'controller\'s model.* pinned to the nominal. Box `{source}`: axes {axes}; '
             f'{len(result.variants)} variants (nominal, single-axis corners, '
             f'{sum(v["kind"] == "mc" for v in result.variants)} Monte Carlo, seed '
             f'{box.seed}), each {result.variants[0]["overrides"]["duration"]:g} s.', '',
             result.objective.describe() + '.', '',
             f'Search: {result.candidates} candidate sets on a tuning subset of '
             f'{len(result.subset)} variants ({", ".join(result.subset)}), runs of '
             f'{result.search_duration:g} s; '
             f'{result.simulations} simulations in {result.wall_time:.0f} s on '
             f'{result.executor}. Cost on the subset: start {result.start_cost:.4g}, tuned '
             f'{result.best_cost:.4g}.', '']
    rows = []
    for label, st in s.items():
        ok = [r for r in result.records[label] if not r['diverged']]
        tv = max((r['u_tv'] for r in ok), default=None)
        um = max((r['u_max'] for r in ok), default=None)
        rows.append((label, str(st['variants']), str(st['diverged']),
                     _mm(st['worst_rms_e1_after_1s']), _mm(st['median_rms_e1_after_1s']),
                     rb._fmt(tv, 1.0, '.0f'), rb._fmt(um, 1.0, '.2f')))
    lines += [markdown_table(('gain set', 'variants', 'diverged', 'worst RMS e1 t>1s [mm]',
                              'median [mm]', 'max TV(u) [V]', 'max abs u [V]'), rows), '',
              markdown_table(('gain', 'start', 'tuned'),
                             [(n, f'{result.start[n]:.4g}', f'{result.best[n]:.4g}')
                              for n in result.names])]
    lines += ['', f'![worst case per axis and Monte Carlo CDF]({png_name})', '']
    for label in LABELS:
        lines.append(rb.table(result.records[label], box, rig_key(result.scenario), label))
    return '\n'.join(lines)
