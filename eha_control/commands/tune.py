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

"""``eha tune``: gains under the common effort constraint, written as a parameter file."""

import json
from pathlib import Path
import sys

from eha_control.errors import UsageError
from eha_control.commands.simulate import parse_sets
from eha_control.control.spec import TRACKING_CONTROLLERS
from eha_control.studies.executor import add_arguments, from_args


def register(sub) -> None:
    """Add the ``tune`` sub-command."""
    p = sub.add_parser('tune', help='tune a controller\'s gains (scipy differential evolution)')
    p.add_argument('--controller', required=True, choices=TRACKING_CONTROLLERS)
    p.add_argument('--scenario', default='paper_tracking',
                   help='scenario to tune on (default: %(default)s)')
    p.add_argument('--budget', type=int, default=60,
                   help='number of simulations (default: %(default)s, about 1 min on 2 cores)')
    p.add_argument('--out', type=Path,
                   help='parameter file to write (default: runs/tuned/CONTROLLER_SCENARIO.yaml)')
    p.add_argument('--start', type=Path, metavar='FILE',
                   help='start from the gains in this parameter file')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='scenario override, e.g. duration=5 or controller.gains.a1=21 '
                        '(start gains)')
    p.add_argument('--max-u', type=float, default=15.0,
                   help='effort constraint: max |u| in V (default: %(default)s)')
    p.add_argument('--max-tv', type=float, default=300.0,
                   help='effort constraint: total variation of u in V (default: %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='optimiser seed (default: 0)')
    p.add_argument('--json', action='store_true', help='print the result as JSON on stdout')
    add_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Tune, print before/after, write the parameter file."""
    from eha_control.progress import Progress
    from eha_control.studies.compare_controllers import gain_overrides
    from eha_control.control.params import load_params_file, ParameterError
    from eha_control.studies.tuning import (before_after, Objective,
                                            planned_evaluations, SPACES, tune, write_yaml)

    if args.budget < 5:
        raise UsageError('--budget must be >= 5 simulations')
    overrides = {}
    if args.start:
        controller, overrides = gain_overrides(load_params_file(args.start))
        if controller not in (None, args.controller):
            raise UsageError(f'{args.start} holds {controller} gains, not {args.controller}')
    overrides.update(parse_sets(args.set))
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
    out = args.out or Path('runs/tuned') / f'{args.controller}_{Path(args.scenario).stem}.yaml'
    out.parent.mkdir(parents=True, exist_ok=True)
    write_yaml(result, out)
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
        print(f'  {"metric":<22} {"before":>12} {"after":>12}')
        for key, unit, b, a in before_after(result):
            print(f'  {key:<22} {b:>12} {a:>12} {unit}'.rstrip())
        print(f'cost {result.before["cost"]:.4g} -> {result.best["cost"]:.4g} '
              f'({100 * result.improvement:.1f} % lower); wrote {out}')
    if result.best['error']:
        print(f'note: best candidate reported {result.best["error"]}', file=sys.stderr)
    return 0
