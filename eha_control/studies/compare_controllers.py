# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Controller comparison: every controller x scenario variant x seed, in parallel.

The logic of ``eha compare-controllers`` (no ROS).  A *case* is one closed-loop
simulation (``eha_sim.simulate.run``); cases run in a process pool and
return their metrics and a decimated trace of e1, e2 and u.  Variants of a
scenario (``variants``):

* ``nominal``: the scenario, noise off;  ``noise``: measurement noise on;
* ``m+20%`` ... ``friction-20%``: the true plant's mass, bulk modulus, flow gain
  k_q or friction (Coulomb and breakaway) off by +-20 % while every controller
  keeps the nominal model; noise off;
* ``deadzone+50%``: the valve's dead zone 50 % wider than the controller's
  nominal overlap; noise off.

The seed only changes the noise realisation, so noise-free variants are
deterministic and run once; ``noise`` runs once per seed and the tables give
mean +- standard deviation over seeds.
"""

import json
import math
from pathlib import Path
import time
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.analysis.metrics import heading, scale
from eha_control.analysis.stats import mean_sd
from eha_control.control.spec import TRACKING_CONTROLLERS
from eha_control.progress import Progress
from eha_control.studies.executor import borrowed, Executor, jsonable
from eha_control.tables import markdown_table

DEFAULT_SCENARIOS = ('paper_tracking', 'realistic_tracking')
DEFAULT_CONTROLLERS = TRACKING_CONTROLLERS
PARAMETER_ERRORS = (('m', 'm'), ('beta', 'beta_e'), ('kq', 'k_q'))
ERROR = 0.2
DEADZONE_WIDENING = 1.5
TRACE_POINTS = 2000

# Table columns: metric key, displayed unit, format (headings: analysis.metrics.METRICS).
COLUMNS = (
    ('J', '', '.4f'), ('rms_e1', 'mm', '.3f'), ('rms_e1_after_1s', 'mm', '.3f'),
    ('max_abs_e1_after_1s', 'mm', '.3f'), ('rms_e2', 'm/s', '.4f'), ('t_conv_e1', 's', '.3f'),
    ('t_conv_e2', 's', '.3f'), ('u_rms', 'V', '.2f'), ('u_max', 'V', '.2f'),
    ('u_tv', 'V', '.1f'),
)


def variants(scenario: str) -> List[Tuple[str, Dict[str, object]]]:
    """Return (name, load_scenario overrides) of every variant of ``scenario``."""
    from eha_sim.scenarios import load_scenario

    base = load_scenario(scenario)
    fr, va = base.rig.friction, base.rig.valve
    out: List[Tuple[str, Dict[str, object]]] = [('nominal', {'noise': False}),
                                                ('noise', {'noise': True})]
    for sign, factor in (('+', 1.0 + ERROR), ('-', 1.0 - ERROR)):
        for label, key in PARAMETER_ERRORS:
            out.append((f'{label}{sign}20%', {'noise': False, f'rig.model_error.{key}': factor}))
        out.append((f'friction{sign}20%', {
            'noise': False, 'rig.friction.coulomb': fr.coulomb * factor,
            'rig.friction.breakaway': fr.breakaway * factor}))
    out.append(('deadzone+50%', {
        'noise': False,
        'rig.valve.deadzone_pos': va.deadzone_pos * DEADZONE_WIDENING,
        'rig.valve.deadzone_neg': va.deadzone_neg * DEADZONE_WIDENING,
        # the controller keeps the data-sheet overlap
        'controller.model.deadzone_pos': va.deadzone_pos,
        'controller.model.deadzone_neg': va.deadzone_neg}))
    return out


def gain_overrides(flat: Dict[str, object]) -> Tuple[Optional[str], Dict[str, object]]:
    """Split a gain file's flat parameters into (its controller, scenario overrides)."""
    flat = dict(flat)
    controller = flat.pop('controller', None)
    return controller, {'controller.' + k: v for k, v in flat.items()}


def make_cases(scenarios: Sequence[str], controllers: Sequence[str], seeds: int,
               duration: Optional[float] = None,
               gains: Optional[Dict[str, Dict[str, object]]] = None,
               variant_names: Optional[Sequence[str]] = None,
               extra: Optional[Dict[str, object]] = None) -> List[dict]:
    """Return every case: controller x scenario variant x seed (noise variant only)."""
    from eha_sim.scenarios import load_scenario

    cases = []
    for scenario in scenarios:
        base_seed = load_scenario(scenario).seed
        for vname, overrides in variants(scenario):
            if variant_names and vname not in variant_names:
                continue
            run_seeds = range(seeds) if overrides.get('noise') else range(1)
            for controller in controllers:
                for s in run_seeds:
                    ov = dict(overrides)
                    ov.update((gains or {}).get(controller, {}))
                    ov.update(extra or {})
                    ov['seed'] = base_seed + s
                    if duration is not None:
                        ov['duration'] = float(duration)
                    cases.append({'scenario': scenario, 'variant': vname,
                                  'controller': controller, 'seed': ov['seed'],
                                  'overrides': ov})
    return cases


def run_case(case: dict) -> dict:
    """Simulate one case (in a worker process): metrics and a decimated trace."""
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run

    start = time.perf_counter()
    scenario = load_scenario(case['scenario'], case['overrides'])
    try:
        traj, metrics = run(scenario, controller=case['controller'])
    except (ArithmeticError, RuntimeError) as exc:     # e.g. eha_sim.rig.RigDiverged
        metrics = {'finite': False, 'error': repr(exc)}
        trace = {'t': [], 'e1': [], 'e2': [], 'u': []}
    else:
        step = max(1, len(traj) // TRACE_POINTS)
        trace = {'t': traj['t'][::step].tolist(),
                 'e1': (traj['y'] - traj['y_ref'])[::step].tolist(),
                 'e2': (traj['v'] - traj['v_ref'])[::step].tolist(),
                 'u': traj['u'][::step].tolist()}
    out = dict(case)
    out.update(metrics=metrics, trace=trace, wall_time=time.perf_counter() - start,
               sim_duration=scenario.duration)
    return out


# -- aggregation ---------------------------------------------------------
def _value(m: dict, key: str) -> float:
    v = m.get(key)
    if v is None:
        # convergence times are None when the error never settles
        return math.inf if key.startswith('t_conv') or key == 'J' else math.nan
    return float(v)


def aggregate(results: Iterable[dict]) -> Dict[Tuple[str, str, str], dict]:
    """Group by (scenario, variant, controller): mean, sd, min, max over seeds."""
    groups: Dict[Tuple[str, str, str], List[dict]] = {}
    for r in results:
        groups.setdefault((r['scenario'], r['variant'], r['controller']), []).append(r)
    out = {}
    for key, rs in groups.items():
        stats = {'n': len(rs), 'seeds': [r['seed'] for r in rs],
                 'finite': all(r['metrics']['finite'] for r in rs)}
        for k, _, _ in COLUMNS:
            x = np.array([_value(r['metrics'], k) for r in rs])
            if np.all(np.isfinite(x)):
                stats[k] = mean_sd(x)
            else:
                stats[k] = {'mean': None, 'sd': None, 'min': None, 'max': None,
                            'non_finite': int(np.sum(~np.isfinite(x)))}
        out[key] = stats
    return out


def _cell(stat: dict, factor: float, fmt: str) -> str:
    if stat['mean'] is None:
        return 'never' if stat.get('non_finite') else 'n/a'
    text = format(stat['mean'] * factor, fmt)
    if stat['sd'] and stat['sd'] * factor >= 0.5 * 10 ** -int(fmt[1:-1]):
        text += ' ± ' + format(stat['sd'] * factor, fmt)
    return text


def claim(agg: Dict[Tuple[str, str, str], dict], scenario: str = 'paper_tracking',
          variant: str = 'nominal') -> Optional[dict]:
    """
    Check the paper's claim on ``scenario``: J(ftdotc) <= 0.7 J(ofcdr), faster convergence.

    Returns None when either controller or the scenario was not run.
    """
    a, b = agg.get((scenario, variant, 'ftdotc')), agg.get((scenario, variant, 'ofcdr'))
    if not a or not b:
        return None

    def mean(stats, k):
        v = stats[k]['mean']
        return math.inf if v is None else v

    j_a, j_b = mean(a, 'J'), mean(b, 'J')
    reduction = 1.0 - j_a / j_b if math.isfinite(j_a) and j_b > 0 else -math.inf
    conv = {k: (mean(a, k), mean(b, k)) for k in ('t_conv_e1', 't_conv_e2')}
    faster = all(x < y for x, y in conv.values())
    after = {k: (mean(a, k), mean(b, k)) for k in ('rms_e1_after_1s', 'max_abs_e1_after_1s')}
    holds = reduction >= 0.3 and faster
    lines = [
        f'Paper claim on {scenario} ({variant}): FT-DOTC J at least 30 % below ofcdr '
        f'and faster convergence: {"HOLDS" if holds else "DOES NOT HOLD"}.',
        f'- J: ftdotc {j_a:.4f}, ofcdr {j_b:.4f}: {100 * reduction:.1f} % lower '
        f'(needed >= 30 %) -> {"yes" if reduction >= 0.3 else "no"}.',
    ]
    for k, (x, y) in conv.items():
        lines.append(f'- {k} (band {"5 mm" if k.endswith("e1") else "0.05 m/s"}): '
                     f'ftdotc {x:.3f} s, ofcdr {y:.3f} s -> '
                     f'{"faster" if x < y else "not faster"}.')
    x, y = after['rms_e1_after_1s']
    lines.append(f'- After the start transient: RMS e1 over t > 1 s ftdotc {1e3 * x:.3f} mm, '
                 f'ofcdr {1e3 * y:.3f} mm ({y / x if x else math.inf:.1f}x); max|e1| t > 1 s '
                 f'{1e3 * after["max_abs_e1_after_1s"][0]:.3f} mm vs '
                 f'{1e3 * after["max_abs_e1_after_1s"][1]:.3f} mm.')
    lines.append('- J is dominated by the first 0.2 s (y_d\'(0) = 1 m/s with the piston at '
                 'rest), which every controller shares; see docs/baselines.md.')
    return {'scenario': scenario, 'variant': variant, 'holds': holds,
            'J_ftdotc': j_a, 'J_ofcdr': j_b, 'J_reduction': reduction,
            'faster_convergence': faster,
            't_conv': {k: {'ftdotc': x, 'ofcdr': y} for k, (x, y) in conv.items()},
            'after_1s': {k: {'ftdotc': x, 'ofcdr': y} for k, (x, y) in after.items()},
            'text': '\n'.join(lines)}


def markdown(agg: Dict[Tuple[str, str, str], dict], scenarios: Sequence[str],
             controllers: Sequence[str], variant_order: Sequence[str], seeds: int,
             header: str = '') -> str:
    """Render the comparison as Markdown: one Table-2-like table per scenario variant."""
    lines = ['# Controller comparison', '']
    if header:
        lines += [header, '']
    lines += [f'Cells: mean ± standard deviation over {seeds} seed(s) where the seed '
              'matters (the noise variant); noise-free variants are deterministic (one run). '
              'Convergence time: from then on |e1| <= 5 mm, |e2| <= 0.05 m/s; "never" = '
              'not settled by the end.', '']
    for scenario in scenarios:
        for variant in variant_order:
            rows = [(c, agg.get((scenario, variant, c))) for c in controllers]
            rows = [(c, s) for c, s in rows if s]
            if not rows:
                continue
            rows.sort(key=lambda cs: (cs[1]['rms_e1_after_1s']['mean'] is None,
                                      cs[1]['rms_e1_after_1s']['mean'] or 0.0))
            n = max(s['n'] for _, s in rows)
            cells = [[c + ('' if s['finite'] else ' (non-finite!)')]
                     + [_cell(s[k], scale(k, u), fmt) for k, u, fmt in COLUMNS] for c, s in rows]
            lines += [f'## {scenario} / {variant} ({n} run(s) per controller)', '',
                      markdown_table(['controller'] + [heading(k, u) for k, u, _ in COLUMNS],
                                     cells), '']
        lines += robustness_table(agg, scenario, controllers, variant_order)
    return '\n'.join(lines)


def robustness_table(agg, scenario: str, controllers: Sequence[str],
                     variant_order: Sequence[str], key: str = 'rms_e1_after_1s') -> List[str]:
    """One line per controller, one column per variant: RMS e1 after 1 s in mm."""
    present = [v for v in variant_order if any((scenario, v, c) in agg for c in controllers)]
    if len(present) < 2:
        return []
    cells = [[c] + [_cell(agg[(scenario, v, c)][key], scale(key, 'mm'), '.3f')
                    if (scenario, v, c) in agg else '-' for v in present] for c in controllers]
    return [f'### {scenario}: RMS e1 for t > 1 s [mm] across variants', '',
            markdown_table(['controller'] + present, cells), '']


def plot_overlays(results: Sequence[dict], out: Path) -> List[Path]:
    """One PNG per scenario variant: e1, e2, u of every controller overlaid (first seed)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    groups: Dict[Tuple[str, str], Dict[str, dict]] = {}
    for r in results:
        per = groups.setdefault((r['scenario'], r['variant']), {})
        if r['controller'] not in per or r['seed'] < per[r['controller']]['seed']:
            per[r['controller']] = r
    paths = []
    for (scenario, variant), per in groups.items():
        fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
        for controller, r in per.items():
            tr = r['trace']
            t = np.asarray(tr['t'])
            axes[0].plot(t, 1e3 * np.asarray(tr['e1']), lw=0.9, label=controller)
            axes[1].plot(t, np.asarray(tr['e2']), lw=0.9, label=controller)
            axes[2].plot(t, np.asarray(tr['u']), lw=0.9, label=controller)
        axes[0].set_yscale('symlog', linthresh=0.1)
        axes[1].set_yscale('symlog', linthresh=1e-3)
        axes[0].set_ylabel('e1 = y - y_d [mm] (symlog)')
        axes[1].set_ylabel('e2 = v - v_d [m/s] (symlog)')
        axes[2].set_ylabel('u [V]')
        axes[2].set_xlabel('t [s]')
        for ax in axes:
            ax.grid(True, which='both', alpha=0.3)
        axes[0].legend(loc='upper right', ncol=len(per))
        seed = min(r['seed'] for r in per.values())
        fig.suptitle(f'{scenario} / {variant} (seed {seed}): tracking errors and valve command')
        fig.tight_layout()
        path = out / f'{scenario}__{_safe(variant)}.png'
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def _safe(name: str) -> str:
    return name.replace('+', 'plus').replace('-', 'minus').replace('%', 'pct')


def compare_controllers(scenarios: Sequence[str] = DEFAULT_SCENARIOS,
                        controllers: Sequence[str] = DEFAULT_CONTROLLERS,
                        seeds: int = 3, out: Optional[Path] = None,
                        gains: Optional[Dict[str, Dict[str, object]]] = None,
                        duration: Optional[float] = None,
                        variant_names: Optional[Sequence[str]] = None,
                        workers: Optional[int] = None, plots: bool = True,
                        progress: bool = True, header: str = '',
                        executor: Optional[Executor] = None) -> dict:
    """
    Run the comparison; write comparison.md, comparison.json and PNGs into ``out``.

    ``gains`` maps a controller name to ``load_scenario`` overrides (from
    ``gain_overrides``).  Returns the JSON document (with ``markdown``).  The
    runs go to ``executor``, else to an ``Executor(workers=workers)`` of their own.
    """
    cases = make_cases(scenarios, controllers, seeds, duration, gains, variant_names)
    bar = Progress('compare-controllers', len(cases), log=True) if progress else None
    start = time.perf_counter()
    with borrowed(executor, workers=workers) as ex:
        results = ex.map(run_case, cases, bar, name='compare-controllers',
                         batch=ex.batch_for(len(cases), per_worker=8))
        ran = ex.report()
    wall = time.perf_counter() - start
    agg = aggregate(results)
    order = []
    for s in scenarios:
        for v, _ in variants(s):
            if v not in order and (not variant_names or v in variant_names):
                order.append(v)
    check = claim(agg)
    info = (f'{len(cases)} simulations in {wall:.1f} s on {ex.describe()}. '
            + (f'Tuned gains: {", ".join(sorted(gains))}.' if gains else
               'Gains: the package defaults (config/ftdotc.yaml).')
            + (f' Duration overridden to {duration:g} s.' if duration else ''))
    text = markdown(agg, scenarios, controllers, order, seeds,
                    header=(header + '\n\n' if header else '') + info)
    if check:
        text += '\n## The paper\'s claim\n\n' + check['text'] + '\n'
    doc = {
        'scenarios': list(scenarios), 'controllers': list(controllers), 'seeds': seeds,
        'variants': order, 'workers': ran['workers'], 'executor': ran, 'wall_time': wall,
        'duration_override': duration,
        'gains': gains or {},
        'runs': [{k: v for k, v in r.items() if k != 'trace'} for r in results],
        'aggregate': [{'scenario': s, 'variant': v, 'controller': c, **stats}
                      for (s, v, c), stats in agg.items()],
        'claim': check, 'markdown': text,
    }
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'comparison.md').write_text(text)
        (out / 'comparison.json').write_text(json.dumps(jsonable(doc), indent=1) + '\n')
        doc['plots'] = [str(p) for p in plot_overlays(results, out)] if plots else []
    return doc
