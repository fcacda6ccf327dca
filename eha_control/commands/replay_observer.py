# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha replay-observer BAG``: re-run the observer on a recorded bag and compare (no ROS)."""

import json
from pathlib import Path

from eha_control.errors import UsageError
from eha_control.tables import text_table


def register(sub) -> None:
    """Add the ``replay-observer`` sub-command."""
    p = sub.add_parser('replay-observer', help='re-run the observer on a recorded bag',
                       description=__doc__)
    p.add_argument('bag', type=Path)
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a controller parameter (observer.lambda2=400, or as '
                   'in eha simulate: controller.observer.lambda2=400)')
    p.add_argument('--out', type=Path, help='write replay_observer.png/.json here')
    p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    p.set_defaults(func=run)


def controller_overrides(sets: dict) -> dict:
    """Accept the scenario form ``controller.observer.lambda2`` as well as ``observer.lambda2``."""
    from eha_control.errors import UsageError
    for key in sets:
        if key.split('.')[0] in ('rig', 'duration', 'seed', 'noise', 'scenario'):
            raise UsageError(f'--set {key}: a scenario key; replay-observer re-runs the '
                             'observer on the recorded data, so only controller parameters '
                             '(controller.observer.beta2=...) apply')
    return {(k[len('controller.'):] if k.startswith('controller.') else k): v
            for k, v in sets.items()}


def run(args) -> int:
    """Re-run the observer and print the comparison table."""
    import sys

    from eha_control.analysis.replay import plot_replay, replay, replay_params
    from eha_control.analysis.report import controller_params
    from eha_control.bag import BagError, read_run
    from eha_control.control.params import ParameterError
    from eha_control.options import parse_sets
    from eha_control.progress import Progress

    reading = Progress(f'reading {args.bag.name}', unit='MB', scale=1e-6, delay=0.5)
    rerun = Progress('re-running the observer', delay=0.5)
    try:
        run_ = read_run(args.bag, progress=reading)
        reading.close()
        if run_.info.damaged:
            print(f'eha replay-observer: warning: {args.bag}: {run_.info.summary()}',
                  file=sys.stderr)
        if controller_params(run_.metadata) is None:
            print('eha replay-observer: warning: the bag stores no controller parameters; '
                  'replaying with the defaults (+ --set)', file=sys.stderr)
        overrides = controller_overrides(parse_sets(args.set))
        params = replay_params(run_, overrides)
        res = replay(run_, params, progress=rerun)
    except (BagError, ParameterError) as exc:
        raise UsageError(str(exc)) from None
    finally:
        reading.close()
        rerun.close()
    for note in res.get('notes', ()):
        print(f'eha replay-observer: note: {note}', file=sys.stderr)
    summary = res['summary']
    doc = {'bag': str(args.bag), 'samples': int(len(res['t'])), 'overrides': overrides,
           'estimates': summary, 'notes': res.get('notes', [])}
    if args.out:
        png = plot_replay(res, args.out, args.bag.name)
        doc['plot'] = str(png)
        (args.out / 'replay_observer.json').write_text(json.dumps(doc, indent=2) + '\n')
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f'{args.bag}: replayed {len(res["t"])} samples with controller '
          f'{params.get("controller")}')
    cols = ('rms_diff_vs_recorded', 'max_abs_diff_vs_recorded', 'rmse_replayed_vs_truth',
            'rmse_recorded_vs_truth')
    print(text_table([[name] + [f'{row[c]:.6g}' if row.get(c) is not None else 'n/a'
                                for c in cols] for name, row in summary.items()],
                     header=('estimate',) + cols, align='<' + '>' * len(cols),
                     widths=(16,) + (26,) * len(cols), gap='', indent='  '))
    if args.out:
        print(f'wrote {doc["plot"]}')
    return 0
