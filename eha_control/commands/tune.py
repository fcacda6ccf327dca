# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha tune``: gains under the common effort constraint, written as a parameter file."""

import json
import math
from pathlib import Path
import sys

from eha_control.control.spec import TRACKING_CONTROLLERS
from eha_control.errors import UsageError
from eha_control.options import parse_sets, writable_dir
from eha_control.studies.executor import add_arguments, check_args, from_args
from eha_control.tables import text_table


def register(sub) -> None:
    """Add the ``tune`` sub-command."""
    p = sub.add_parser('tune', help='tune a controller\'s gains (scipy differential evolution)')
    p.add_argument('--controller', required=True, choices=TRACKING_CONTROLLERS)
    p.add_argument('--scenario', default='paper_tracking',
                   help='scenario to tune on (default: %(default)s)')
    p.add_argument('--budget', type=int,
                   help='number of simulations (default: 60, about 1 min on 2 cores); with '
                        '--robust the number of candidate gain sets, each run on the tuning '
                        'subset (default: 48)')
    p.add_argument('--out', type=Path,
                   help='parameter file to write (default: runs/tuned/CONTROLLER_SCENARIO.yaml)')
    p.add_argument('--start', type=Path, metavar='FILE',
                   help='start from the gains in this parameter file')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='scenario override, e.g. duration=5 or controller.gains.a1=21 '
                        '(start gains)')
    p.add_argument('--max-u', type=float, default=15.0,
                   help='effort constraint: max |u| in V (default: %(default)s)')
    p.add_argument('--max-tv', type=float,
                   help='effort constraint: total variation of u in V (default: 300; with '
                        '--robust 1500 per run, on every variant)')
    p.add_argument('--robust', action='store_true',
                   help='FT-DOTC only: minimise the worst case of RMS e1 after 1 s over a box '
                        'of variants around the nominal model; writes OUT, OUT.md and OUT.png')
    p.add_argument('--box', type=Path, metavar='FILE',
                   help='--robust: the box\'s axes (default: config/robustness.yaml)')
    p.add_argument('--params', type=Path, metavar='FILE',
                   help='--robust: a parameter file (e.g. eha identify\'s model.yaml) applied '
                        'to the controller before the start gains')
    p.add_argument('--widen', type=float, metavar='F',
                   help='--robust with --params model.yaml of eha identify: the model axes '
                        'of the box are its estimates +- F x 1-sigma (read from model.json '
                        'beside it)')
    p.add_argument('--samples', type=int, metavar='N',
                   help='--robust: Monte Carlo variants of the box (default: the first 40 of '
                        'the box\'s seeded sample)')
    p.add_argument('--duration', type=float, metavar='S',
                   help='--robust: seconds per variant run (default: the box\'s, 10)')
    p.add_argument('--search-latency', action='store_true',
                   help='--robust: search the predictor\'s latency_samples (0..4) with the '
                        'gains (default: kept as the scenario has it)')
    p.add_argument('--quantile', type=float, default=1.0,
                   help='--robust: the quantile of RMS e1 minimised (default: 1 = worst case)')
    p.add_argument('--seed', type=int, default=0, help='optimiser seed (default: 0)')
    p.add_argument('--json', action='store_true', help='print the result as JSON on stdout')
    add_arguments(p)
    p.set_defaults(func=run)


def _positive(option: str, value) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f'{option} {value:g}: must be a finite number > 0')


def check_out(out: Path, robust: bool) -> None:
    """Refuse an existing output or one that cannot be written, before any run."""
    paths = [out] + ([out.with_suffix('.md'), out.with_suffix('.png')] if robust else [])
    for p in paths:
        if p.exists():
            raise UsageError(f'--out {out}: {p} exists; choose another path (nothing is '
                             'overwritten)')
    writable_dir('--out', out, out.parent)


def run(args) -> int:
    """Tune, print before/after, write the parameter file."""
    check_args(args)                  # --workers, --scheduler: before --out is made
    _positive('--max-u', args.max_u)
    _positive('--max-tv', args.max_tv)
    if args.robust:
        return run_robust(args)
    for option in ('box', 'params', 'samples', 'duration', 'widen'):
        if getattr(args, option) is not None:
            raise UsageError(f'--{option} needs --robust')
    if args.quantile != 1.0 or args.search_latency:
        raise UsageError('--quantile and --search-latency need --robust')
    args.budget = 60 if args.budget is None else args.budget
    args.max_tv = 300.0 if args.max_tv is None else args.max_tv
    from eha_control.control.param_files import load_params_file
    from eha_control.control.params import ParameterError
    from eha_control.progress import Progress
    from eha_control.studies.compare_controllers import gain_overrides
    from eha_control.studies.tuning import Objective, planned_evaluations, tune, write_yaml

    if args.budget < 5:
        raise UsageError('--budget must be >= 5 simulations')
    overrides = {}
    if args.start:
        controller, overrides = gain_overrides(load_params_file(args.start))
        if controller not in (None, args.controller):
            raise UsageError(f'{args.start} holds {controller} gains, not {args.controller}')
    overrides.update(parse_sets(args.set))
    out = args.out or Path('runs/tuned') / f'{args.controller}_{Path(args.scenario).stem}.yaml'
    check_out(out, robust=False)
    objective = Objective(u_limit=args.max_u, tv_limit=args.max_tv)
    bar = Progress(f'tune {args.controller}', planned_evaluations(args.controller, args.budget),
                   log=True)

    def progress(done: int, best: float) -> None:
        bar.label = f'tune {args.controller} (best cost {best:.4g})'
        bar(min(done, bar.total))

    try:
        with from_args(args) as executor:
            result = tune(args.controller, args.scenario, args.budget, overrides, objective,
                          seed=args.seed, progress=progress, executor=executor)
            ran = executor.describe()
    except ParameterError as exc:
        raise UsageError(f'start gains: {exc}') from None
    write_yaml(result, out)
    _report(args, result, objective, ran, out)
    if result.best['error']:
        print(f'note: best candidate reported {result.best["error"]}', file=sys.stderr)
    return 0


def run_robust(args) -> int:
    """``eha tune --robust``: tune over the box, write the file and its certificate."""
    from eha_control.control.params import ParameterError
    from eha_control.options import params_overrides
    from eha_control.studies import robust_tuning as rt
    from eha_control.studies.robustness import BoxError
    from eha_control.studies.tuning import LICENCE

    budget = _robust_checks(args)
    box = _robust_box(args)
    base = {**params_overrides(args.params), **parse_sets(args.set)}
    objective = rt.RobustObjective(u_limit=args.max_u,
                                   tv_limit=1500.0 if args.max_tv is None else args.max_tv,
                                   quantile=args.quantile)

    def progress(label: str, done: int, new: int) -> None:
        print(f'tune --robust: {label}: {new} runs ({done} done)', file=sys.stderr, flush=True)

    try:
        with from_args(args) as executor:
            result = rt.tune_robust(
                args.scenario, budget, base, box, objective, samples=args.samples,
                duration=args.duration, seed=args.seed, executor=executor,
                latency=args.search_latency,
                progress=progress)
    except ParameterError as exc:
        raise UsageError(f'start gains: {exc}') from None
    except BoxError as exc:
        raise UsageError(f'--box: {exc}') from None
    _robust_report(result, objective, rt.write_files(result, args.out, LICENCE), args.json)
    return 0


def _robust_checks(args) -> int:
    """Refuse what --robust cannot take, before any run; return the budget."""
    if args.controller != 'ftdotc':
        raise UsageError(f'--robust tunes ftdotc only, not {args.controller}')
    if args.start:
        raise UsageError('--robust starts from the scenario\'s gains (the scaled defaults); '
                         'give explicit start gains with --set or --params')
    budget = 48 if args.budget is None else args.budget
    if budget < 2:
        raise UsageError(f'--budget {budget}: --robust needs >= 2 candidate sets')
    if args.samples is not None and args.samples < 0:
        raise UsageError(f'--samples {args.samples}: must be >= 0')
    _positive('--duration', args.duration)
    if args.duration is not None and args.duration <= 1.0:
        raise UsageError(f'--duration {args.duration:g}: must be > 1 s (metrics after 1 s)')
    if not (math.isfinite(args.quantile) and 0.5 <= args.quantile <= 1.0):
        raise UsageError(f'--quantile {args.quantile}: must be in [0.5, 1] (a high quantile)')
    if args.out is None:
        raise UsageError('--robust needs --out FILE (the tuned parameter file)')
    check_out(args.out, robust=True)
    return budget


def _robust_box(args):
    """Return the box: the file's (default config/robustness.yaml), widened to a 1-sigma."""
    from eha_control.studies import robust_tuning as rt
    from eha_control.studies.robustness import BoxError, load_box

    try:
        box = load_box(args.box)
    except (BoxError, OSError) as exc:
        raise UsageError(f'--box: {exc}') from None
    if args.widen is not None:
        _positive('--widen', args.widen)
        if args.params is None:
            raise UsageError('--widen needs --params model.yaml (from eha identify)')
        record = args.params.with_suffix('.json')
        try:
            box = rt.sigma_box(box, json.loads(record.read_text()), args.widen, str(record))
        except (OSError, ValueError) as exc:
            raise UsageError(f'--widen: cannot read the 1-sigma of {record} ({exc})') from None
    return box


def _robust_report(result, objective, files, as_json: bool) -> None:
    """Print the robust tuning's result: JSON, or the summary over the box."""
    from eha_control.studies import robust_tuning as rt
    from eha_control.studies.executor import jsonable

    summary = result.summary()
    if as_json:
        doc = {'scenario': result.scenario, 'objective': objective.describe(),
               'candidates': result.candidates, 'simulations': result.simulations,
               'wall_time': result.wall_time, 'executor': result.executor,
               'start': result.start, 'tuned': result.best,
               'start_cost': result.start_cost, 'tuned_cost': result.best_cost,
               'subset': result.subset, 'summary': summary, 'files': list(files),
               'records': result.records}
        print(json.dumps(jsonable(doc), default=str))
        return
    print(f'tuned ftdotc --robust on {result.scenario}: {result.candidates} candidate sets, '
          f'{result.simulations} simulations in {result.wall_time:.1f} s on {result.executor}')
    print(objective.describe())
    print(f'cost on the tuning subset ({len(result.subset)} variants): '
          f'{result.start_cost:.4g} -> {result.best_cost:.4g}')
    print(f'over the box ({len(result.variants)} variants):')
    print(text_table([(label, rt._mm(s['worst_rms_e1_after_1s']),
                       rt._mm(s['median_rms_e1_after_1s']), str(s['diverged']))
                      for label, s in summary.items()],
                     header=('', 'worst [mm]', 'median [mm]', 'diverged'), align='<>>>',
                     widths=(16,), indent='  '))
    print(f'wrote {", ".join(files)}')


def _report(args, result, objective, ran: str, out: Path) -> None:
    """Print the nominal tuning's result: JSON, or before/after."""
    from eha_control.studies.tuning import before_after, SPACES

    if args.json:
        print(json.dumps({
            'controller': result.controller, 'scenario': result.scenario,
            'objective': objective.describe(), 'evaluations': len(result.evaluations),
            'wall_time': result.wall_time, 'workers': result.workers, 'executor': ran,
            'before': {k: result.before[k] for k in ('gains', 'cost', 'metrics')},
            'after': {k: result.best[k] for k in ('gains', 'cost', 'metrics')},
            'improvement': result.improvement, 'file': str(out)}))
    else:
        print(f'tuned {args.controller} on {args.scenario}: {len(result.evaluations)} '
              f'simulations in {result.wall_time:.1f} s on {ran}')
        print(f'gains searched: {", ".join(SPACES[args.controller])}')
        print(objective.describe())
        print(text_table([(key, b, a, unit) for key, unit, b, a in before_after(result)],
                         header=('metric', 'before', 'after'), align='<>>',
                         widths=(22, 12, 12), gap=' ', indent='  '))
        print(f'cost {result.before["cost"]:.4g} -> {result.best["cost"]:.4g} '
              f'({100 * result.improvement:.1f} % lower); wrote {out}')
