# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha compare BAG_OR_DIR ...``: side-by-side metrics of several runs, ordered by J."""

import json
import math
from pathlib import Path
import sys
from typing import List

from eha_control.analysis.metrics import METRIC
from eha_control.errors import UsageError
from eha_control.tables import markdown_table, text_table

COLUMNS = ('J', 'rms_e1', 'rms_e2', 'max_abs_e1_after_1s', 't_conv_e1', 'u_rms', 'u_tv',
           'rmse_d2', 'rmse_d3', 'rmse_d5', 'duration')


def find_bags(paths) -> List[Path]:
    """
    Expand the arguments into bags.

    A bag (a directory with .mcap/metadata.yaml, or a .mcap file) stays itself;
    any other directory contributes the bags directly inside it.
    """
    out = []
    for p in paths:
        p = Path(p)
        if p.is_file() or (p.is_dir() and (any(p.glob('*.mcap'))
                                           or (p / 'metadata.yaml').exists())):
            out.append(p)
        elif p.is_dir():
            found = sorted(c for c in p.iterdir() if (c.is_dir() and any(c.glob('*.mcap')))
                           or c.suffix == '.mcap')
            if not found:
                raise UsageError(f'{p}: neither a bag nor a directory containing bags')
            out.extend(found)
        else:
            raise UsageError(f'{p}: no such file or directory')
    return out


def _sort_key(row):
    j = row.get('J')
    return (j is None or not math.isfinite(j), j if j is not None else 0.0)


def comparability(row: dict, ref: dict):
    """Return why ``row`` is not comparable with the reference run by J, or None."""
    why = []
    if row is not ref and row['scenario'] != ref['scenario']:
        why.append(f'scenario {row["scenario"] or "unknown"} (the first run: '
                   f'{ref["scenario"] or "unknown"})')
    d, d_ref = row.get('duration'), ref.get('duration')
    if row is not ref and d is not None and d_ref is not None \
            and abs(d - d_ref) > max(0.01 * d_ref, 2e-3):
        why.append(f'duration {d:.4g} s (the first run: {d_ref:.4g} s)')
    if not row['complete']:
        why.append(f'incomplete bag: {row["bag_summary"]}')
    if not why:
        return None
    return f'{row["run"]}: ' + '; '.join(why) + ' - its J is not comparable'


def compare(paths, out: Path, plots: bool = True):
    """Analyse each bag (no per-run plots), write compare.md/.json and overlays."""
    from eha_control.analysis.report import analyze_bag
    from eha_control.bag import read_trajectory

    bags = find_bags(paths)
    rows = []
    for bag in bags:
        res = analyze_bag(bag, out=None, plots=False)
        row = {k: res.get(k) for k in COLUMNS}
        row['run'] = bag.name
        row['path'] = str(bag)
        row['controller'] = res.get('controller')
        mp = res['timing'].get('measurement_period') or {}
        row['missed_fraction'] = mp.get('missed_fraction')
        row['complete'] = res['bag']['closed'] and not res['bag']['truncated']
        row['scenario'] = (res.get('parameters') or {}).get('scenario')
        row['bag_summary'] = res['bag']['summary']
        rows.append(row)
    for row in rows:
        row['warning'] = comparability(row, rows[0])
    names = [r['run'] for r in rows]
    if len(set(names)) != len(names):   # same basename in different places
        for r in rows:
            r['run'] = str(Path(r['path']))
    rows.sort(key=_sort_key)
    for rank, r in enumerate(rows, 1):
        r['rank'] = rank
    out.mkdir(parents=True, exist_ok=True)
    pngs = []
    if plots:
        from eha_control.analysis.plots import plot_compare
        trajs = [(f'{r["rank"]}. {r["run"]} ({r["controller"] or "?"}, J = {_fmt(r["J"])})',
                  read_trajectory(r['path'])) for r in rows]
        pngs = plot_compare(trajs, out)
    (out / 'compare.json').write_text(json.dumps({'runs': rows}, indent=2) + '\n')
    (out / 'compare.md').write_text(render(rows, pngs, out))
    return rows, pngs


def _fmt(v):
    if v is None:
        return 'n/a'
    return f'{v:.4g}' if isinstance(v, float) else str(v)


def render(rows, pngs, out: Path) -> str:
    """Return the Markdown comparison (ranked by J, best first)."""
    head = ['rank', 'run', 'controller'] + [
        f'{k} [{METRIC[k].unit}]' if METRIC[k].unit else k for k in COLUMNS] + ['missed periods']
    cells = [[str(r['rank']), f'`{r["run"]}`' + ('' if r['complete'] else ' (incomplete)'),
              r['controller'] or '?'] + [_fmt(r[k]) for k in COLUMNS]
             + [_fmt(r['missed_fraction'])] for r in rows]
    lines = ['# Run comparison (ordered by J, best first)', '', markdown_table(head, cells), '']
    for r in rows:
        if r.get('warning'):
            lines += [f'* warning: {r["warning"]}']
    if any(r.get('warning') for r in rows):
        lines.append('')
    for p in pngs:
        lines += [f'![{Path(p).stem}]({Path(p).relative_to(out)})', '']
    return '\n'.join(lines)


def register(sub) -> None:
    """Add the ``compare`` sub-command."""
    p = sub.add_parser('compare', help='compare runs side by side, ordered by J',
                       description=__doc__)
    p.add_argument('bags', nargs='+', type=Path, metavar='BAG_OR_DIR')
    p.add_argument('--out', type=Path, default=Path('compare'),
                   help='output directory (default: ./compare)')
    p.add_argument('--json', action='store_true', help='print the rows as JSON on stdout')
    p.add_argument('--no-plots', action='store_true')
    p.set_defaults(func=run)


def run(args) -> int:
    """Compare and print the ranking."""
    from eha_control.bag import BagError
    try:
        rows, _ = compare(args.bags, args.out, plots=not args.no_plots)
    except BagError as exc:
        raise UsageError(str(exc)) from None
    for r in rows:      # one line per run whose J cannot be ranked with the others
        if r.get('warning'):
            print(f'eha compare: warning: {r["warning"]}', file=sys.stderr)
    if args.json:
        print(json.dumps({'runs': rows}))
        return 0
    if rows:
        print(text_table([(f'{r["rank"]}.', f'J={_fmt(r["J"])}', f'rms_e1={_fmt(r["rms_e1"])}',
                           r['controller'] or '?', r['run']) for r in rows],
                         align='>', widths=(4, 12, 17, 8), gap=' '))
    print(f'wrote {args.out / "compare.md"} and {args.out / "compare.json"}')
    return 0
