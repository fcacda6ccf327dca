# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The realtime table of issue 11: ``eha demo --loop realtime`` per option set.

``python bench/realtime_table.py [--duration 20] [--scenario paper_tracking]
[--sets none,fifo,cpus,mlock,gc,all] [--recorder on|off|on,off] [--lockstep]``
runs one recorded demo per set of realtime options (``eha demo --realtime``),
analyses each bag and prints one Markdown row each: missed periods,
measurement-to-command latency (median, p99, max, as the controller reports
it), the largest controller dt, recorder drops, and max / RMS |e1| after 1 s;
``--lockstep`` adds the lockstep run of the same scenario, the tracking
reference of the targets.

``--recorder on,off`` is the A/B of "the recorder never disturbs the loop":
each set runs with the recorder and then without it (``eha demo --record
off``), back to back, and both runs are measured the same way, by the
controller itself (nodes/loopstats.py: its latency histogram, largest dt, the
stamps it stepped on, e1 at its steps; the rig's skipped periods from
sim_node's closing line), printed as the "controller" rows; the recorded run
also gets its bag row.  Columns: "missed %" is the rig's (gaps in the piston
stamps; for the controller rows counted by sim_node itself), "not stepped %"
the measurement sets the controller never stepped on (bag: unanswered).
A benchmark, not a test: its figures depend on the machine and its load.
"""

import argparse
import json
from pathlib import Path
import subprocess
import sys
import tempfile


def run(scenario: str, duration: float, loop: str, realtime: str, out: Path,
        record: str = 'on') -> dict:
    """Run one demo (and analyse its bag); return the rows' figures by source (or the error)."""
    demo = subprocess.run(
        [sys.executable, '-m', 'eha_control', 'demo', '--scenario', scenario, '--loop', loop,
         '--realtime', realtime, '--duration', f'{duration:g}', '--json', '--out', str(out),
         '--record', record],
        capture_output=True, text=True, timeout=duration * 5 + 120)
    if demo.returncode not in (0, 1) or not demo.stdout.strip():
        return {'error': demo.stderr.strip().splitlines()[-1:]}
    metrics = json.loads(demo.stdout.strip().splitlines()[-1])
    rows = {'controller': controller_row(metrics)}
    if record == 'on':
        rows['bag'] = bag_row(metrics)
        rows['controller']['drops'] = rows['bag']['drops']
    return rows


def controller_row(metrics: dict) -> dict:
    """Return the row figures the controller measured itself (``eha demo``'s ``loop``)."""
    st = metrics.get('loop') or {}
    if not st:
        return {'error': ['no loop statistics from the controller']}

    def ms(v):
        return None if v is None else 1e3 * v
    return {'missed_pct': 100 * st.get('rig_missed_fraction', float('nan')),
            # the sets the rig published that the controller never stepped on
            'not_stepped_pct': (100 * (1 - st['steps'] / st['rig_steps'])
                                if st.get('rig_steps') else None),
            'lat_median_ms': ms(st['latency_median']), 'lat_p99_ms': ms(st['latency_p99']),
            'lat_max_ms': ms(st['latency_max']), 'dt_max_ms': ms(st['period_max']),
            'drops': None, 'max_e1_mm': ms(st['max_abs_e1_after_1s']),
            'rms_e1_mm': ms(st['rms_e1_after_1s']), 'faults': st['faults'],
            'diverged': metrics['diverged']}


def bag_row(metrics: dict) -> dict:
    """Analyse the run's bag; return the row figures ``eha analyze`` gives."""
    analyzed = subprocess.run(
        [sys.executable, '-m', 'eha_control', 'analyze', metrics['bag'], '--json', '--no-plots'],
        capture_output=True, text=True, timeout=600)
    timing = json.loads(analyzed.stdout)['timing']
    lat = timing['latency_reported']
    return {'missed_pct': 100 * timing['measurement_period']['missed_fraction'],
            'not_stepped_pct': 100 * (timing['commands']['unanswered_fraction'] or 0.0),
            'lat_median_ms': 1e3 * lat['median'], 'lat_p99_ms': 1e3 * lat['p99'],
            'lat_max_ms': 1e3 * lat['max'], 'dt_max_ms': 1e3 * timing['controller_period']['max'],
            'drops': timing['recorder']['drops'],
            'max_e1_mm': 1e3 * metrics['max_abs_e1_after_1s'],
            'rms_e1_mm': 1e3 * metrics['rms_e1_after_1s'], 'faults': metrics['faults'],
            'diverged': metrics['diverged']}


def main(argv=None) -> int:
    """Print the table (and, with --json, the rows as JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--scenario', default='paper_tracking')
    ap.add_argument('--duration', type=float, default=20.0)
    ap.add_argument('--sets', default='none,fifo,cpus,mlock,gc,all')
    ap.add_argument('--recorder', default='on', choices=('on', 'off', 'on,off', 'off,on'),
                    help='on,off: each set with the recorder, then without (the A/B)')
    ap.add_argument('--lockstep', action='store_true')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    ab = ',' in args.recorder       # the A/B: controller rows for both arms
    runs = [('realtime', s, rec) for s in args.sets.split(',')
            for rec in args.recorder.split(',')]
    if args.lockstep:
        runs.append(('lockstep', 'all', 'on'))
    rows = []
    with tempfile.TemporaryDirectory(prefix='eha_rt_') as tmp:
        for i, (loop, options, rec) in enumerate(runs):
            print(f'[{i + 1}/{len(runs)}] {args.scenario} {loop} --realtime {options} '
                  f'--record {rec}', file=sys.stderr, flush=True)
            got = run(args.scenario, args.duration, loop, options, Path(tmp) / f'{i}', rec)
            if 'error' in got:
                rows.append((loop, options, rec, 'run', got))
                continue
            for source in ('bag', 'controller'):
                if source in got and (source == 'bag' or ab or rec == 'off'):
                    rows.append((loop, options, rec, source, got[source]))
    print(f'| {args.scenario}, {args.duration:g} s | missed % | not stepped % | latency median '
          '/ p99 / max ms | dt max ms | drops | max / RMS e1 after 1 s mm | faults |')
    print('|---|---|---|---|---|---|---|---|')
    for loop, options, rec, source, r in rows:
        name = f'{loop}, --realtime {options}, recorder {rec} ({source})'
        if 'error' in r:
            print(f'| {name} | error: {r["error"]} |||||||')
            continue
        print(f'| {name} | {_f(r["missed_pct"], ".2f")} | {_f(r["not_stepped_pct"], ".2f")} | '
              f'{_f(r["lat_median_ms"], ".2f")} / {_f(r["lat_p99_ms"], ".2f")} / '
              f'{_f(r["lat_max_ms"], ".1f")} | {_f(r["dt_max_ms"], ".1f")} | '
              f'{"-" if r["drops"] is None else r["drops"]} | {_f(r["max_e1_mm"], ".3g")} / '
              f'{_f(r["rms_e1_mm"], ".3g")}{" (diverged)" if r["diverged"] else ""} | '
              f'{r["faults"]} |')
    if args.json:
        print(json.dumps([{'loop': lp, 'realtime': o, 'recorder': rec, 'source': src, **r}
                          for lp, o, rec, src, r in rows]))
    return 0


def _f(value, spec: str) -> str:
    return 'n/a' if value is None else format(value, spec)


if __name__ == '__main__':
    sys.exit(main())
