# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha compare-controllers``: every controller on every scenario variant, Table 2 style."""

import json
from pathlib import Path
import sys

from eha_control.errors import UsageError
from eha_control.control.spec import TRACKING_CONTROLLERS
from eha_control.studies.executor import add_arguments, from_args


def register(sub) -> None:
    """Add the ``compare-controllers`` sub-command."""
    from eha_control.studies.compare_controllers import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS

    p = sub.add_parser(
        'compare-controllers',
        help='compare controllers on scenario variants (noise, parameter error, dead zone)')
    p.add_argument('--scenarios', nargs='+', default=list(DEFAULT_SCENARIOS), metavar='S',
                   help='scenario names or YAML files (default: %(default)s)')
    p.add_argument('--controllers', nargs='+', default=list(DEFAULT_CONTROLLERS),
                   choices=TRACKING_CONTROLLERS, metavar='C',
                   help='controllers (default: %(default)s)')
    p.add_argument('--seeds', type=int, default=3,
                   help='noise realisations of the noise variant (default: %(default)s)')
    p.add_argument('--variants', nargs='+', metavar='V',
                   help='only these variants (nominal, noise, m+20%%, beta-20%%, kq+20%%, '
                        'friction-20%%, deadzone+50%% ...)')
    p.add_argument('--gains', nargs='+', type=Path, default=[], metavar='FILE',
                   help='tuned gain files (eha tune); each applies to the controller it names')
    p.add_argument('--duration', type=float, help='override the scenario duration (s)')
    p.add_argument('--out', type=Path, default=Path('runs/compare_controllers'),
                   help='output directory (default: %(default)s)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG overlays')
    p.add_argument('--json', action='store_true',
                   help='print the aggregate and the claim as JSON on stdout')
    add_arguments(p)
    p.set_defaults(func=run)


def load_gains(paths) -> dict:
    """Gain files -> {controller: scenario overrides}; one file per controller."""
    from eha_control.studies.compare_controllers import gain_overrides
    from eha_control.control.param_files import load_params_file

    gains = {}
    for path in paths:
        controller, overrides = gain_overrides(load_params_file(path))
        if controller not in TRACKING_CONTROLLERS:
            raise UsageError(f'{path}: names no controller (expected "controller: NAME" '
                             f'with NAME one of {", ".join(TRACKING_CONTROLLERS)})')
        if controller in gains:
            raise UsageError(f'{path}: a second gain file for {controller}')
        gains[controller] = overrides
    return gains


def run(args) -> int:
    """Run the comparison, print the Markdown table (or JSON), write the files."""
    from eha_control.studies.compare_controllers import compare_controllers, variants
    from eha_control.control.params import ParameterError
    from eha_sim.scenarios import load_scenario

    if args.seeds < 1:
        raise UsageError('--seeds must be >= 1')
    gains = load_gains(args.gains)
    for scenario in args.scenarios:
        try:
            known = [v for v, _ in variants(scenario)]
            for controller in args.controllers:
                load_scenario(scenario, {'controller.controller': controller,
                                         **gains.get(controller, {})})
        except ParameterError as exc:
            raise UsageError(f'{scenario}: {exc}') from None
        for v in args.variants or ():
            if v not in known:
                raise UsageError(f'unknown variant {v!r}; known: {", ".join(known)}')
    with from_args(args) as executor:
        doc = compare_controllers(args.scenarios, args.controllers, args.seeds, out=args.out,
                                  gains=gains, duration=args.duration,
                                  variant_names=args.variants, plots=not args.no_plots,
                                  progress=True, executor=executor)
    if args.json:
        print(json.dumps({'aggregate': doc['aggregate'], 'claim': doc['claim']}, default=str))
    else:
        print(doc['markdown'])
        print(f'wrote {args.out / "comparison.md"}, {args.out / "comparison.json"}'
              + (f' and {len(doc.get("plots", []))} PNGs' if not args.no_plots else ''),
              file=sys.stderr)
    finite = all(r['metrics']['finite'] for r in doc['runs'])
    return 0 if finite else 1
