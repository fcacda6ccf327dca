# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha analyze BAG``: metrics, loop timing, observer error, plots and report.md.

``eha analyze DIR``, DIR a directory of bags (a campaign): every bag analysed
on the studies' executor, one table (campaign.csv, campaign.md: one row per
run, its metrics and the supervisor's record) and campaign.png.
"""

import json
from pathlib import Path
import sys

from eha_control.errors import UsageError
from eha_control.studies.executor import add_arguments

SUPERVISOR_LINES = 20     # the console's share of the supervisor's record (report.md: all)


def default_out(bag: Path) -> Path:
    """Return the default output directory: ``<bag>_analysis`` beside the bag."""
    bag = Path(bag)
    stem = bag.stem if bag.is_file() else bag.name
    return bag.parent / f'{stem}_analysis'


def register(sub) -> None:
    """Add the ``analyze`` sub-command."""
    p = sub.add_parser('analyze', help='analyse a recorded bag (metrics, timing, plots)',
                       description=__doc__)
    p.add_argument('bag', type=Path, help='rosbag2 MCAP bag directory or .mcap file, or a '
                                          'directory of bags (a campaign)')
    p.add_argument('--out', type=Path, help='output directory (default: <bag>_analysis)')
    p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    p.add_argument('--area-ratio', type=float, metavar='A_B/A_A',
                   help='single-rod cylinder: P_L = P_A - ratio * P_B when the bag has only '
                        'P_A and P_B (default: the run metadata\'s area_ratio, else 1)')
    add_arguments(p)
    p.set_defaults(func=run)


def run_campaign(args, out: Path) -> int:
    """Analyse every bag under ``args.bag`` on the executor; print the table (or JSON)."""
    from eha_control.progress import Progress
    from eha_control.studies.campaign import campaign
    from eha_control.studies.executor import from_args, jsonable

    bar = Progress(f'analyze {args.bag.name}', log=True)
    with from_args(args) as executor:
        doc = campaign(args.bag, out=out, executor=executor, plots=not args.no_plots,
                       progress=bar, area_ratio=args.area_ratio)
    bar.close()
    if args.json:
        print(json.dumps(jsonable({k: v for k, v in doc.items() if k != 'markdown'}),
                         default=str))
    else:
        print(doc['markdown'])
    print(f'eha analyze: {doc["bags"]} bags, {doc["messages_per_s"]:,.0f} messages/s; wrote '
          f'{doc["csv"]}, {doc["table"]}' + (f' and {doc["plot"]}' if 'plot' in doc else ''),
          file=sys.stderr)
    return 1 if doc['unreadable'] else 0


def run(args) -> int:
    """Analyse the bag and print a summary (or JSON)."""
    from eha_control.analysis.metrics import summary_table
    from eha_control.analysis.report import analyze_bag, supervisor_lines
    from eha_control.bag import BagError
    from eha_control.progress import Progress

    from eha_control.studies.campaign import find_bags, is_bag

    out = args.out or default_out(args.bag)
    # a directory of bags is a campaign; a directory without any: the bag error below
    if args.bag.is_dir() and not is_bag(args.bag) and find_bags(args.bag):
        return run_campaign(args, out)
    bar = Progress(f'reading {args.bag.name}', unit='MB', scale=1e-6, delay=0.5)
    try:
        result = analyze_bag(args.bag, out=out, plots=not args.no_plots, progress=bar,
                             area_ratio=args.area_ratio)
    except BagError as exc:
        raise UsageError(str(exc)) from None
    except (ValueError, FloatingPointError) as exc:
        if args.no_plots:
            raise
        # a plot matplotlib/numpy cannot draw (a short bag: periods equal to the last
        # bit give "Too many bins") must not cost the analysis: report without plots
        print(f'eha analyze: warning: plots skipped ({exc})', file=sys.stderr)
        result = analyze_bag(args.bag, out=out, plots=False, area_ratio=args.area_ratio)
        result['plots_skipped'] = str(exc)
    finally:
        bar.close()
    b = result['bag']
    if b['truncated'] or not b['closed']:          # BagInfo.damaged, as a record
        print(f'eha analyze: warning: {b["summary"]}', file=sys.stderr)
    if args.json:
        print(json.dumps(result, default=str))
        return 0
    print(f'{b["path"]}: {b["summary"]}')
    print(summary_table(result))
    print(f'  velocity: {result["velocity_source"]}')
    mp = result['timing'].get('measurement_period')
    if mp:
        print(f'  loop: {mp["rate_hz"]:.1f} Hz, jitter p99 {mp["jitter_p99"] * 1e3:.3f} ms, '
              f'missed {100 * mp["missed_fraction"]:.3f} %')
    st = result['timing'].get('steps')
    if st:      # the definition of ftdotc_node's exit line
        lost = st.get('dropped_by_recorder')
        print(f'  controller: {st["count"]} steps, {st["missed"]} missed periods '
              f'({100 * st["missed_fraction"]:.3f} %)'
              + (f'; {lost} of its state messages the recorder dropped count as missed'
                 if lost else ''))
    lat = result['timing'].get('latency_reported') or {}
    if lat.get('n'):
        print(f'  latency (controller): median {lat["median"] * 1e3:.3f} ms, '
              f'p99 {lat["p99"] * 1e3:.3f} ms')
    for line in supervisor_lines(result['supervision'], limit=SUPERVISOR_LINES):
        print('  ' + line)
    print(f'wrote {result["report"]}')
    return 0
