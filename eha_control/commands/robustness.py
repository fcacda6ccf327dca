# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha robustness``: controllers side by side over the robustness box (docs/robustness.md)."""

import argparse
import json
from pathlib import Path
import sys

from eha_control.errors import UsageError
from eha_control.control.params import CONTROLLERS
from eha_control.options import writable_dir
from eha_control.studies.executor import add_arguments


def register(sub) -> None:
    """Add the ``robustness`` sub-command."""
    p = sub.add_parser(
        'robustness',
        help='run the robustness box (config/robustness.yaml): corners + Monte Carlo')
    p.add_argument('--controllers', default='ftdotc,pid', metavar='C1,C2',
                   help=f'comma-separated, of {", ".join(CONTROLLERS)} (default: %(default)s)')
    p.add_argument('--rig', default='all', metavar='RIG',
                   help='comma-separated rigs: of the box, of config/rigs or rig files '
                        '(their references scaled to stroke and valve), or all: the box\'s '
                        'and every built-in rig (default: %(default)s)')
    p.add_argument('--samples', type=int, metavar='N',
                   help='Monte Carlo variants per rig (default: the box\'s, 200)')
    p.add_argument('--seed', type=_seed, metavar='S',
                   help='Monte Carlo seed (default: the box\'s, 0)')
    p.add_argument('--duration', type=float, metavar='T',
                   help='seconds per run (default: the box\'s, 10)')
    p.add_argument('--axes', metavar='A1,A2',
                   help='only these axes of the box (default: all)')
    p.add_argument('--mc-only', action='store_true',
                   help='only the Monte Carlo sample, no nominal and corner runs (timing)')
    p.add_argument('--box', type=Path, metavar='FILE',
                   help='box file (default: config/robustness.yaml)')
    p.add_argument('--out', type=Path, default=Path('runs/robustness'),
                   help='output directory for results.json and robustness.png '
                        '(default: %(default)s)')
    p.add_argument('--json', action='store_true',
                   help='print summary, records and wall time as one JSON object')
    add_arguments(p)
    p.set_defaults(func=run)


def _names(text: str, what: str, allowed, one: str) -> list:
    names = [n.strip() for n in text.split(',') if n.strip()]
    if not names:
        raise UsageError(f'--{what} names nothing')
    for n in names:
        if allowed is not None and n not in allowed:
            raise UsageError(f'unknown {one} {n!r}; allowed: {", ".join(allowed)}')
    if len(set(names)) != len(names):
        raise UsageError(f'--{what} names one twice: {text}')
    return names


def _seed(text: str) -> int:
    """Return ``--seed``'s value: an integer >= 0 (argparse names the option on refusal)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f'{text!r} must be an integer >= 0')
    return value


def run(args) -> int:
    """Check the arguments, run the box, print the tables (or JSON), write the files."""
    from eha_control.studies.executor import check_args, from_args, jsonable
    from eha_control.studies.robustness import (BoxError, builtin_rigs, load_box, robustness,
                                                select_axes, with_rigs)

    controllers = _names(args.controllers, 'controllers', CONTROLLERS, 'controller')
    try:
        box = load_box(args.box)
        box = select_axes(box, _names(args.axes, 'axes', [a.name for a in box.axes], 'axis')
                          if args.axes else None)
    except BoxError as exc:
        raise UsageError(str(exc)) from None
    names = (list(box.rigs) + [r for r in builtin_rigs() if r not in box.rigs]
             if args.rig == 'all' else _names(args.rig, 'rig', None, 'rig'))
    try:
        box, rigs = with_rigs(box, names)
    except BoxError as exc:
        raise UsageError(str(exc)) from None
    if args.samples is not None and args.samples < 0:
        raise UsageError(f'--samples must be >= 0, got {args.samples}')
    if args.duration is not None and not args.duration > 1.0:
        raise UsageError(f'--duration must be > 1 s (metrics are taken after 1 s), '
                         f'got {args.duration}')
    check_args(args)                              # --workers, --scheduler
    writable_dir('--out', args.out, args.out)     # before the budget: nothing is lost
    try:
        with from_args(args) as executor:
            doc = robustness(box, rigs, controllers, samples=args.samples, seed=args.seed,
                             duration=args.duration, out=args.out,
                             corners=not args.mc_only, executor=executor)
    except BoxError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(jsonable({k: v for k, v in doc.items() if k != 'markdown'})))
    else:
        print(doc['markdown'])
    print(f'eha robustness: {doc["runs"]} runs in {doc["wall_time"]:.1f} s on '
          f'{doc["executor_text"]}; wrote '
          f'{doc["results"]} and {doc["plot"]}', file=sys.stderr)
    return 0
