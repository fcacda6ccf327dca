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

"""
The realtime table of issue 11: ``eha demo --loop realtime`` per option set.

``python bench/realtime_table.py [--duration 20] [--scenario paper_tracking]
[--sets none,fifo,cpus,mlock,gc,all] [--lockstep]`` runs one recorded demo per
set of realtime options (``eha demo --realtime``), analyses each bag and
prints one Markdown row each: missed periods, measurement-to-command latency
(median, p99, max, as the controller reports it), the largest controller dt,
recorder drops, and max / RMS |e1| after 1 s; ``--lockstep`` adds the
lockstep run of the same scenario, the tracking reference of the targets.
A benchmark, not a test: its figures depend on the machine and its load.
"""

import argparse
import json
from pathlib import Path
import subprocess
import sys
import tempfile


def run(scenario: str, duration: float, loop: str, realtime: str, out: Path) -> dict:
    """Run one demo and analyse its bag; return the row's figures (or the error)."""
    demo = subprocess.run(
        [sys.executable, '-m', 'eha_control', 'demo', '--scenario', scenario, '--loop', loop,
         '--realtime', realtime, '--duration', f'{duration:g}', '--json', '--out', str(out)],
        capture_output=True, text=True, timeout=duration * 5 + 120)
    if demo.returncode not in (0, 1) or not demo.stdout.strip():
        return {'error': demo.stderr.strip().splitlines()[-1:]}
    metrics = json.loads(demo.stdout.strip().splitlines()[-1])
    analyzed = subprocess.run(
        [sys.executable, '-m', 'eha_control', 'analyze', metrics['bag'], '--json', '--no-plots'],
        capture_output=True, text=True, timeout=600)
    timing = json.loads(analyzed.stdout)['timing']
    lat = timing['latency_reported']
    return {'missed_pct': 100 * timing['measurement_period']['missed_fraction'],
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
    ap.add_argument('--lockstep', action='store_true')
    ap.add_argument('--json', action='store_true')
    args = ap.parse_args(argv)
    rows = []
    runs = [('realtime', s) for s in args.sets.split(',')]
    if args.lockstep:
        runs.append(('lockstep', 'all'))
    with tempfile.TemporaryDirectory(prefix='eha_rt_') as tmp:
        for i, (loop, options) in enumerate(runs):
            print(f'[{i + 1}/{len(runs)}] {args.scenario} {loop} --realtime {options}',
                  file=sys.stderr, flush=True)
            rows.append((loop, options, run(args.scenario, args.duration, loop, options,
                                            Path(tmp) / f'{i}')))
    print(f'| {args.scenario}, {args.duration:g} s | missed % | latency median / p99 / max ms '
          '| dt max ms | drops | max / RMS e1 after 1 s mm | faults |')
    print('|---|---|---|---|---|---|---|')
    for loop, options, r in rows:
        if 'error' in r:
            print(f'| {loop} {options} | error: {r["error"]} ||||||')
            continue
        print(f'| {loop}, --realtime {options} | {r["missed_pct"]:.2f} | '
              f'{r["lat_median_ms"]:.2f} / {r["lat_p99_ms"]:.2f} / {r["lat_max_ms"]:.1f} | '
              f'{r["dt_max_ms"]:.1f} | {r["drops"]} | {r["max_e1_mm"]:.3g} / '
              f'{r["rms_e1_mm"]:.3g}{" (diverged)" if r["diverged"] else ""} | {r["faults"]} |')
    if args.json:
        print(json.dumps([{'loop': lp, 'realtime': o, **r} for lp, o, r in rows]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
