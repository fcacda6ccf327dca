# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Gain tuning under one effort constraint for every controller (``eha tune``).

Search: scipy's differential evolution in log-space over a small gain set per
controller (``SPACES``), the population evaluated in parallel (one closed-loop
simulation per candidate), seeded with the start gains and perturbations of
them so that even a tiny budget cannot return something worse than the start.

Objective (minimised; the same for every controller)::

    cost = RMS(e1, t > 1 s) / 1 mm + 10 J
           + 100 [max(0, max|u| / U - 1) + max(0, TV(u) / TV - 1)]

J is the paper's Table 2 index; U = 15 V and TV = 300 V by default (the
effort constraint, a penalty).  The rules (36) are hard constraints: the
bounds of a1 and a2 are derived from them, and a candidate the parameter
validation refuses (``ParameterError``) or whose run is not finite is
infeasible (cost 1e4 / 1e3).  Candidates are rounded to 4 significant digits
before they are evaluated, so the written file is exactly what was measured.
"""

from dataclasses import dataclass, field
import math
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.analysis.metrics import scale
from eha_control.control.params import nest, SPEC
from eha_control.control.scaling import resolve
from eha_control.control.spec import REGISTRY
from eha_control.studies.executor import borrowed, Executor
from eha_control.tables import text_table

# Gains tuned per controller (ROS parameter names) and their search ranges: the
# spec's registry and the ``search`` of each parameter.  a1 and a2 get their
# lower bound from the rules (36); bandwidths stay below 0.9 x the Nyquist rate
# pi * rate_hz (1 kHz: 2827 rad/s).
SPACES: Dict[str, Tuple[str, ...]] = {name: c.tuning for name, c in REGISTRY.items()}
RANGES: Dict[str, Tuple[float, float]] = {name: e.search for name, e in SPEC.items()
                                          if e.search is not None}

PENALTY = 100.0
COST_INVALID = 1.0e4       # refused by the rules (36) / validation
COST_DIVERGED = 1.0e3      # the closed loop produced non-finite values or raised


@dataclass
class Objective:
    """The tuning objective and its effort constraint (identical for all controllers)."""

    u_limit: float = 15.0        # V, max |u|
    tv_limit: float = 300.0      # V, total variation of u over the run
    weight_j: float = 10.0

    def cost(self, m: dict) -> Tuple[float, dict]:
        """Return (cost, its terms) for a run's metrics."""
        if not m.get('finite') or m.get('rms_e1_after_1s') is None or m.get('J') is None:
            return COST_DIVERGED, {'diverged': 1.0}
        tracking = m['rms_e1_after_1s'] / 1e-3 + self.weight_j * m['J']
        excess = (max(0.0, m['u_max'] / self.u_limit - 1.0)
                  + max(0.0, m['u_tv'] / self.tv_limit - 1.0))
        return tracking + PENALTY * excess, {'tracking': tracking, 'effort_excess': excess}

    def describe(self) -> str:
        """One line stating objective and constraint."""
        return (f'cost = RMS e1 (t > 1 s) / 1 mm + {self.weight_j:g} J, subject to '
                f'max|u| <= {self.u_limit:g} V and TV(u) <= {self.tv_limit:g} V '
                f'(penalty {PENALTY:g} per unit of relative excess); rules (36) hard')


def round_sig(x: float, digits: int = 4) -> float:
    """Round to ``digits`` significant digits."""
    if x == 0 or not math.isfinite(x):
        return x
    return float(f'{x:.{digits - 1}e}')


def bounds_for(controller: str, params: Dict[str, object]) -> List[Tuple[float, float]]:
    """Search bounds of the controller's gains, honouring the rules (36) (scaled tau too)."""
    params = resolve(params)
    tau = float(params['gains.tau'])
    b_m = float(params['model.b']) / float(params['model.m'])
    out = []
    for name in SPACES[controller]:
        lo, hi = RANGES[name]
        if name == 'gains.a1':
            lo = 1.02 / tau                      # a1 > 1/tau
        elif name == 'gains.a3' and float(params['gains.kv_cancel']) < 1.0:
            lo = max(lo, 1.02 / tau)             # a3 > 1/tau with the coupling kept
        elif name == 'gains.a2':
            lo = max(1.02 * (1.0 / tau - b_m), 1.0)   # a2 > 1/tau - b/m, a2 > 0
        out.append((lo, max(hi, 2.0 * lo)))
    return out


def evaluate(task: dict) -> dict:
    """Simulate one candidate (in a worker): cost, terms and metrics."""
    from eha_control.control.params import ParameterError
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run

    start = time.perf_counter()
    gains = task['gains']
    out = {'gains': gains, 'metrics': None, 'error': None}
    try:
        overrides = dict(task['overrides'])
        overrides.update({'controller.' + k: v for k, v in gains.items()})
        overrides['controller.controller'] = task['controller']
        scenario = load_scenario(task['scenario'], overrides)
        _, metrics = run(scenario)
    except ParameterError as exc:
        out.update(cost=COST_INVALID, terms={'invalid': 1.0}, error=str(exc))
    except (ArithmeticError, ValueError, RuntimeError) as exc:   # RigDiverged too
        out.update(cost=COST_DIVERGED, terms={'diverged': 1.0}, error=repr(exc))
    else:
        cost, terms = task['objective'].cost(metrics)
        out.update(cost=cost, terms=terms, metrics=metrics)
    out['wall_time'] = time.perf_counter() - start
    return out


@dataclass
class TuneResult:
    """What ``tune`` found: start and best evaluations, history, settings."""

    controller: str
    scenario: str
    names: Tuple[str, ...]
    objective: Objective
    before: dict
    best: dict
    evaluations: List[dict] = field(default_factory=list)
    wall_time: float = 0.0
    workers: int = 1
    bounds: List[Tuple[float, float]] = field(default_factory=list)

    @property
    def improvement(self) -> float:
        """Relative cost reduction, best against start."""
        return 1.0 - self.best['cost'] / self.before['cost']


class _Evaluator:
    """The map-like ``workers`` of differential_evolution: parallel, recorded, shown."""

    def __init__(self, executor: Executor, base: dict, names, progress):
        self.executor, self.base, self.names, self.progress = executor, base, names, progress
        self.history: List[dict] = []

    def task(self, x) -> dict:
        gains = {n: round_sig(float(math.exp(v))) for n, v in zip(self.names, x)}
        return dict(self.base, gains=gains)

    def run(self, tasks: Sequence[dict]) -> List[dict]:
        return self.executor.map(evaluate, tasks, on_result=self._done, name='tune')

    def _done(self, result: dict) -> None:
        self.history.append(result)
        if self.progress:
            best = min(r['cost'] for r in self.history)
            self.progress(len(self.history), best)

    def __call__(self, func, xs) -> List[float]:
        # ``func`` is scipy's wrapper of the (unused) scalar objective; candidates are
        # evaluated here so that their metrics are kept
        return [r['cost'] for r in self.run([self.task(x) for x in xs])]


def _unused_objective(x):      # differential_evolution needs a callable; _Evaluator runs
    raise RuntimeError('candidates are evaluated by the _Evaluator map')


def plan(dim: int, budget: int) -> Tuple[int, int]:
    """Return (population, generations) for ``budget`` simulations in ``dim`` gains."""
    pop = max(5, min(3 * dim, budget // 3))
    return pop, max(0, budget // pop - 1)


def planned_evaluations(controller: str, budget: int) -> int:
    """Return how many simulations ``tune`` runs for ``budget`` (at most ``budget``)."""
    pop, generations = plan(len(SPACES[controller]), budget)
    return pop * (generations + 1)


def start_gains(controller: str, params: Dict[str, object]) -> Dict[str, float]:
    """Return the scenario's current values of the tuned gains (the start point)."""
    params = resolve(params)
    return {n: float(params[n]) for n in SPACES[controller]}


def tune(controller: str, scenario: str = 'paper_tracking', budget: int = 60,
         overrides: Optional[Dict[str, object]] = None, objective: Optional[Objective] = None,
         workers: Optional[int] = None, seed: int = 0,
         progress: Optional[Callable[[int, float], None]] = None,
         executor: Optional[Executor] = None) -> TuneResult:
    """
    Tune ``controller`` on ``scenario`` with about ``budget`` simulations.

    ``overrides`` are ``load_scenario`` overrides (``controller.gains.a1`` sets
    a start gain, ``duration`` shortens every evaluation).  The candidates of a
    generation go to ``executor``, else to an ``Executor(workers=workers)`` of
    their own.
    """
    from scipy.optimize import differential_evolution

    from eha_sim.scenarios import load_scenario

    if controller not in SPACES:
        raise ValueError(f'no tuning space for controller {controller!r}')
    objective = objective or Objective()
    overrides = dict(overrides or {})
    overrides['controller.controller'] = controller
    params = load_scenario(scenario, overrides).controller_params   # validates the start
    names = SPACES[controller]
    x0 = start_gains(controller, params)
    bounds = bounds_for(controller, params)
    # the start point is always inside the search box (a zero gain, e.g. the
    # default pid.kd = 0, has no logarithm: the box starts at its lower bound)
    bounds = [(min(lo, x0[n]) if x0[n] > 0.0 else lo, max(hi, x0[n]))
              for n, (lo, hi) in zip(names, bounds)]
    seed_point = {n: max(x0[n], lo) for n, (lo, _) in zip(names, bounds)}
    lb = np.log([b[0] for b in bounds])
    ub = np.log([b[1] for b in bounds])
    dim = len(names)
    pop, generations = plan(dim, budget)
    rng = np.random.default_rng(seed)
    start = np.log([seed_point[n] for n in names])
    init = [start]
    local = (pop - 1) // 2
    init += [np.clip(start + rng.normal(0.0, 0.4, dim), lb, ub) for _ in range(local)]
    init += [lb + rng.random(dim) * (ub - lb) for _ in range(pop - 1 - local)]
    base = {'controller': controller, 'scenario': scenario, 'objective': objective,
            'overrides': {k: v for k, v in overrides.items() if k != 'controller.controller'}}
    t_start = time.perf_counter()
    with borrowed(executor, workers=workers) as ex:
        ev = _Evaluator(ex, base, names, progress)
        if seed_point != x0:          # the exact start is outside log-space: measure it too
            ev.run([dict(base, gains={n: round_sig(v) for n, v in x0.items()})])
        differential_evolution(
            _unused_objective, list(zip(lb, ub)), init=np.array(init), maxiter=generations,
            popsize=1, mutation=(0.5, 1.0), recombination=0.7, tol=0.0, atol=0.0,
            polish=False, updating='deferred', workers=ev, rng=seed)
        used = ex.workers
    start_rounded = {n: round_sig(v) for n, v in x0.items()}
    before = next(r for r in ev.history if r['gains'] == start_rounded)
    best = min(ev.history, key=lambda r: r['cost'])
    return TuneResult(controller, scenario, names, objective, before, best, ev.history,
                      time.perf_counter() - t_start, used, bounds)


# the metrics a tuning reports, each in its displayed unit (after the cost)
REPORT_KEYS = (('J', ''), ('rms_e1_after_1s', 'mm'), ('max_abs_e1_after_1s', 'mm'),
               ('rms_e1', 'mm'), ('rms_e2', 'm/s'), ('t_conv_e1', 's'), ('t_conv_e2', 's'),
               ('u_max', 'V'), ('u_tv', 'V'), ('u_rms', 'V'))


def before_after(result: TuneResult) -> List[Tuple[str, str, str, str]]:
    """Rows (metric, unit, before, after) for printing."""
    rows = []
    for key, unit in (('cost', ''),) + REPORT_KEYS:
        factor = 1.0 if key == 'cost' else scale(key, unit)
        vals = []
        for r in (result.before, result.best):
            v = r['cost'] if key == 'cost' else (r['metrics'] or {}).get(key)
            vals.append('n/a' if v is None else f'{v * factor:.4g}')
        rows.append((key, unit, vals[0], vals[1]))
    for name in result.names:
        rows.append((name, '', f'{result.before["gains"][name]:.4g}',
                     f'{result.best["gains"][name]:.4g}'))
    return rows


LICENCE = ('# Copyright 2026 The eha_control authors\n'
           '# SPDX-License-Identifier: Apache-2.0')


def write_yaml(result: TuneResult, path, licence: str = LICENCE) -> None:
    """Write the winning gains as a ROS 2 parameter file (``ftdotc_node``)."""
    import yaml

    flat = {'controller': result.controller, **result.best['gains']}
    lines = [licence.rstrip('\n')] if licence else []
    lines += [
        f'# Gains tuned by: eha tune --controller {result.controller} '
        f'--scenario {result.scenario} ({len(result.evaluations)} simulations, '
        f'{result.wall_time:.0f} s)',
        f'# {result.objective.describe()}',
        '# Load: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE',
        '#       eha compare-controllers --gains THIS_FILE',
    ]
    lines += text_table([(key, b, '->', a, unit) for key, unit, b, a in before_after(result)],
                        header=('metric', 'before', '', 'after'), align='<>',
                        widths=(22, 10, 2, 10), gap=' ', indent='#   ').split('\n')
    body = yaml.safe_dump({'/**/ftdotc_node': {'ros__parameters': nest(flat)}},
                          sort_keys=False)
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n' + body)
