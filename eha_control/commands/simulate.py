# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha simulate``: the offline closed loop (no ROS), metrics and trajectory."""

import json
from pathlib import Path
import sys

from eha_control.analysis.metrics import summary_table
from eha_control.control import scaling
from eha_control.control.params import CONTROLLERS
from eha_control.control.spec import REGISTRY
from eha_control.errors import UsageError
from eha_control.options import params_overrides, parse_sets
from eha_control.progress import Progress


def register(sub) -> None:
    """Add the ``simulate`` sub-command."""
    p = sub.add_parser('simulate', help='run the closed loop offline (no ROS)')
    p.add_argument('--scenario', default='paper_tracking',
                   help='scenario name (eha scenarios) or YAML file')
    p.add_argument('--controller', choices=CONTROLLERS, help='override the controller')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a scenario key, e.g. duration=5, controller.gains.a1=30, '
                        'rig.friction.coulomb=800')
    p.add_argument('--params', type=Path, metavar='FILE',
                   help='a ftdotc_node parameter file (eha identify, eha tune): its values '
                        'override the scenario controller\'s (--set overrides it)')
    p.add_argument('--out', type=Path, help='write trajectory.csv and metrics.json here')
    p.add_argument('--bag', type=Path, help='also write the run as a bag of the topic '
                   'contract here (measured values, as eha demo records)')
    p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    p.set_defaults(func=run)


def run(args) -> int:
    """Simulate, print metrics, optionally write files."""
    from eha_sim.rig import RigDiverged
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run as simulate

    # --controller in the scenario too: the bag's metadata name the controller that ran
    chosen = {'controller.controller': args.controller} if args.controller else {}
    scenario = load_scenario(args.scenario, {**params_overrides(args.params), **chosen,
                                             **parse_sets(args.set)})
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise UsageError(f'--out {args.out}: exists and is not a directory')
    if args.bag is not None and args.bag.exists():
        raise UsageError(f'--bag {args.bag}: exists; choose another path')
    bar = Progress('simulate', scenario.duration, unit='s')
    try:
        traj, metrics = simulate(scenario, controller=args.controller, progress=None if args.json
                                 else lambda frac: bar(frac * scenario.duration))
    except RigDiverged as exc:      # the plant itself went non-finite: no result to show
        bar.close()
        print(f'eha simulate: error: {exc}; the run has no result', file=sys.stderr)
        return 1
    bar.close()
    gain_set = (scaling.describe(scenario.controller_params)
                if REGISTRY[metrics['controller']].law == 'chain' else None)
    if args.json:
        if gain_set:        # stdout carries the JSON object alone
            print(gain_set, file=sys.stderr)
        print(json.dumps(metrics), flush=True)
    else:
        print(f'scenario {scenario.name} ({metrics["mode"]}), controller {metrics["controller"]}, '
              f'{scenario.duration:g} s')
        if gain_set:
            print(gain_set)
        print(summary_table(metrics), flush=True)
    _write(args, traj, metrics, scenario)
    return 0 if metrics['finite'] else 1


def _write(args, traj, metrics, scenario) -> None:
    """Write --out (trajectory.csv, metrics.json) and --bag, after the result is printed."""
    if args.out:
        # the result is printed first: a failing --out loses nothing that finished
        try:
            args.out.mkdir(parents=True, exist_ok=True)
            traj.write_csv(args.out / 'trajectory.csv')
            (args.out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')
        except OSError as exc:
            raise UsageError(f'--out {args.out}: cannot write the run ({exc.strerror or exc}); '
                             'the metrics above are complete') from None
        if not args.json:
            print(f'wrote {args.out / "trajectory.csv"} and {args.out / "metrics.json"}')
    if args.bag:
        from eha_control.bag.synth import write_run_bag   # rosbags, mcap: only for --bag

        try:
            write_run_bag(traj, scenario, args.bag)
        except OSError as exc:
            raise UsageError(f'--bag {args.bag}: cannot write the bag ({exc})') from None
        if not args.json:
            print(f'bag: {args.bag}')
