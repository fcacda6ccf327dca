# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A campaign: every bag under a directory analysed on the studies' executor, one table.

``eha analyze DIR`` when DIR holds bags rather than being one.  Each bag is
read and analysed as ``eha analyze BAG`` does (``report.analyze_bag``, no
plots), in a worker; the rows come back in the bags' sorted order and go to
``campaign.csv`` and ``campaign.md`` (one row per run: what ran, the metrics,
the supervisor's record) and ``campaign.png`` (RMS e1 after 1 s per run,
coloured by scenario).  A bag that cannot be read is a row with its error, not
the end of the campaign.
"""

import csv
import json
import math
from pathlib import Path
import time
from typing import Dict, List, Optional, Sequence

from eha_control.studies.executor import borrowed, Executor, jsonable
from eha_control.tables import markdown_table

# the columns of campaign.csv, in order
RUN_COLUMNS = ('run', 'scenario', 'controller', 'loop', 'seed', 'duration')
METRIC_COLUMNS = ('finite', 'diverged', 'rms_e1_after_1s', 'max_abs_e1_after_1s', 'rms_e1',
                  'rms_e2', 't_conv_e1', 'u_max', 'u_rms', 'u_tv')
SUPERVISOR_COLUMNS = ('faults', 'latched', 'restarts', 'events')
BAG_COLUMNS = ('messages', 'chunks', 'bytes', 'truncated', 'analyze_seconds', 'error')
COLUMNS = RUN_COLUMNS + METRIC_COLUMNS + SUPERVISOR_COLUMNS + BAG_COLUMNS


def is_bag(path: Path) -> bool:
    """Return True for a bag: an ``.mcap`` file, or a directory with metadata.yaml or .mcap."""
    path = Path(path)
    if path.is_file():
        return path.suffix == '.mcap'
    return path.is_dir() and ((path / 'metadata.yaml').is_file()
                              or any(path.glob('*.mcap')))


def find_bags(root: Path) -> List[Path]:
    """Return the bags under ``root`` (not inside one another), sorted; analyses skipped."""
    root = Path(root)
    found: List[Path] = []

    def walk(d: Path) -> None:
        for p in sorted(d.iterdir()):
            if p.name.endswith('_analysis') or p.name.startswith('.'):
                continue
            if p.is_dir():
                if is_bag(p):
                    found.append(p)
                else:
                    walk(p)
            elif p.suffix == '.mcap':
                found.append(p)
    walk(root)
    return found


def row(result: dict, name: str) -> Dict[str, object]:
    """Return a campaign row from one ``analyze_bag`` result."""
    params = result.get('parameters') or {}
    sup = result.get('supervision') or {}
    bag = result.get('bag') or {}
    out: Dict[str, object] = {
        'run': name, 'scenario': params.get('scenario'),
        'controller': result.get('controller'), 'loop': params.get('loop'),
        'seed': params.get('seed'), 'duration': result.get('duration')}
    out.update({k: result.get(k) for k in METRIC_COLUMNS})
    out.update(faults=sup.get('faults'), latched=sup.get('latched'),
               restarts=sup.get('restarts'), events=len(sup.get('events') or ()))
    out.update(messages=bag.get('messages'), chunks=bag.get('chunks'), bytes=bag.get('bytes'),
               truncated=bag.get('truncated'), analyze_seconds=bag.get('analyze_seconds'),
               error=None)
    return out


def analyze_one(task: dict) -> Dict[str, object]:
    """Analyse one bag in a worker; its row (an unreadable bag: a row with ``error``)."""
    from eha_control.analysis.report import analyze_bag

    try:
        result = analyze_bag(task['path'], plots=False, area_ratio=task.get('area_ratio'))
    except (ValueError, ArithmeticError, OSError) as exc:
        empty = {k: None for k in COLUMNS}
        empty.update(run=task['name'], error=str(exc).splitlines()[0] if str(exc) else
                     type(exc).__name__)
        return empty
    return row(result, task['name'])


def _cell(v) -> str:
    if v is None:
        return ''
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ('inf' if v > 0 else '-inf' if v < 0 else 'nan')
    return str(v)


def write_csv(rows: Sequence[dict], path: Path) -> None:
    """Write the rows as CSV (floats exact, missing values empty)."""
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([_cell(r.get(k)) for k in COLUMNS])


def _md(v, key: str) -> str:
    if v is None:
        return '-'
    if isinstance(v, bool):
        return 'yes' if v else 'no'
    if isinstance(v, float):
        if key in ('rms_e1_after_1s', 'max_abs_e1_after_1s', 'rms_e1'):
            return f'{1e3 * v:.4g}'
        return f'{v:.4g}'
    return str(v)


MD_COLUMNS = (('run', ''), ('scenario', ''), ('controller', ''), ('diverged', ''),
              ('rms_e1_after_1s', 'mm'), ('max_abs_e1_after_1s', 'mm'), ('u_max', 'V'),
              ('u_tv', 'V'), ('faults', ''), ('latched', ''), ('restarts', ''),
              ('messages', ''), ('error', ''))


def markdown(rows: Sequence[dict], header: str) -> str:
    """Return the campaign as a Markdown table (e1 in mm) under ``header``."""
    head = [k.replace('_', ' ') + (f' [{u}]' if u else '') for k, u in MD_COLUMNS]
    cells = [[_md(r.get(k), k) for k, _ in MD_COLUMNS] for r in rows]
    return '\n'.join([header, '', markdown_table(head, cells)]) + '\n'


def plot(rows: Sequence[dict], path: Path) -> Path:
    """One PNG: RMS e1 after 1 s per run (log), coloured by scenario; failures on top."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    groups: Dict[str, List[int]] = {}
    for i, r in enumerate(rows):
        name = 'unreadable' if r.get('error') else str(
            r.get('scenario') or r.get('controller') or 'unknown scenario')
        groups.setdefault(name, []).append(i)
    vals = [r.get('rms_e1_after_1s') for r in rows]
    ok = [v for v, r in zip(vals, rows) if v is not None and v > 0 and math.isfinite(v)
          and not r.get('diverged')]
    lo = min(ok) / 3 if ok else 1e-6
    top = (max(ok) * 3 if ok else 1e-3) * 3
    fig, ax = plt.subplots(figsize=(max(10.0, min(26.0, 0.12 * len(rows) + 8)), 5.0))
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for j, (name, idx) in enumerate(groups.items()):
        col = colors[j % len(colors)]
        good = [i for i in idx if vals[i] is not None and vals[i] > 0
                and math.isfinite(vals[i]) and not rows[i].get('diverged')]
        bad = [i for i in idx if i not in good]
        ax.plot(good, [1e3 * vals[i] for i in good], 'o', color=col, ms=5,
                label=f'{name} ({len(idx)} runs)')
        faulted = [i for i in good if rows[i].get('faults')]
        if faulted:
            ax.plot(faulted, [1e3 * vals[i] for i in faulted], 's', mfc='none', mec='k',
                    ms=9)
        if bad:
            ax.plot(bad, [1e3 * top] * len(bad), 'x', color=col, ms=10, mew=2.5)
    ax.plot([], [], 's', mfc='none', mec='k', label='supervisor fault(s)')
    ax.plot([], [], 'x', color='k', label='diverged / unreadable')
    ax.axhspan(1e3 * top / 1.7, 1e3 * top * 1.7, color='tab:red', alpha=0.08)
    ax.set_yscale('log')
    ax.set_ylim(1e3 * lo, 1e3 * top * 1.7)
    ax.set_xlim(-1, len(rows))
    ax.text(len(rows) - 0.5, 1e3 * top, 'diverged / unreadable', color='tab:red', ha='right',
            va='center', fontsize=8)
    if len(rows) <= 40:
        ax.set_xticks(range(len(rows)))
        ax.set_xticklabels([str(r['run']) for r in rows], rotation=30, ha='right', fontsize=8)
    else:
        ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel('run (campaign order: the bags sorted by path)')
    ax.set_ylabel('RMS e1 after 1 s [mm]')
    ax.set_title(f'Campaign: {len(rows)} runs, RMS e1 after 1 s per run')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0))   # beside, not over
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def campaign(root: Path, out: Optional[Path] = None, executor: Optional[Executor] = None,
             plots: bool = True, progress=None, area_ratio: Optional[float] = None) -> dict:
    """
    Analyse every bag under ``root``; write campaign.csv/.md/.json (and .png) into ``out``.

    Returns the document: ``rows`` (bag order), ``messages``, ``wall_time``,
    ``messages_per_s`` (aggregate), ``workers`` and ``executor``.
    """
    root = Path(root)
    bags = find_bags(root)
    if not bags:
        raise ValueError(f'{root}: not a bag, and no bag in it (a bag is a directory with '
                         'metadata.yaml or .mcap files, or a .mcap file)')
    tasks = [{'path': str(b), 'name': str(b.relative_to(root)), 'area_ratio': area_ratio}
             for b in bags]
    start = time.perf_counter()
    with borrowed(executor) as ex:
        if progress:
            progress.total = len(tasks)
        rows = ex.map(analyze_one, tasks, progress, batch=ex.batch_for(len(tasks)),
                      name='analyze')
        ran = ex.report()
    wall = time.perf_counter() - start
    messages = sum(int(r['messages'] or 0) for r in rows)
    failed = [r['run'] for r in rows if r.get('error')]
    header = (f'# Campaign {root}\n\n{len(rows)} bags, {messages} messages in {wall:.1f} s '
              f'({messages / wall:,.0f} messages/s) on {ex.describe()}'
              + (f'; {len(failed)} unreadable: {", ".join(failed)}' if failed else '') + '.')
    doc = {'root': str(root), 'bags': len(rows), 'messages': messages, 'wall_time': wall,
           'messages_per_s': messages / wall, 'workers': ran['workers'], 'executor': ran,
           'unreadable': failed, 'columns': list(COLUMNS), 'rows': rows,
           'markdown': markdown(rows, header)}
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(rows, out / 'campaign.csv')
        (out / 'campaign.md').write_text(doc['markdown'])
        doc['csv'], doc['table'] = str(out / 'campaign.csv'), str(out / 'campaign.md')
        if plots:
            doc['plot'] = str(plot(rows, out / 'campaign.png'))
        (out / 'campaign.json').write_text(
            json.dumps(jsonable({k: v for k, v in doc.items() if k != 'markdown'}),
                       indent=1, default=str) + '\n')
    return doc
