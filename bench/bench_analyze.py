# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Benchmark ``eha analyze``-style reading of a long bag (not a unit test).

``python bench/bench_analyze.py [--minutes 10] [--rate 1000] [--keep DIR]``

Writes a bag of every contract topic (piston, load_pressure, spool,
valve_command, ftdotc_node/state with 14 fields, sim/truth, /clock, and
/diagnostics at 1 Hz) with the recorder's BagWriter and chunk policy, then
times, in a fresh process each: (1) ``read_run`` alone, (2) ``read_run`` +
``trajectory_from_run`` + ``compute_metrics`` + loop timing (``analyze_bag``
without plots), (3) the same with the PNG plots.  Reports messages/s and
peak memory (``ru_maxrss`` of the measuring process, and tracemalloc's peak of
Python allocations, numpy included).
"""

import argparse
import json
from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent


def measure(bag: str, mode: str) -> dict:
    """Run one measurement in this process; return the numbers."""
    import tracemalloc
    sys.path.insert(0, str(ROOT))
    from eha_control.analysis.report import analyze_bag
    from eha_control.bag import read_run
    trace = mode.endswith('+trace')
    mode = mode.replace('+trace', '')
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    if mode == 'read':
        run = read_run(bag)
        n = run.info.message_count
        extra = {}
    else:
        out = Path(tempfile.mkdtemp()) if mode == 'plots' else None
        res = analyze_bag(bag, out=out, plots=mode == 'plots')
        n = res['bag']['messages']
        extra = {'J': res['J'], 'samples': res['samples']}
    dt = time.perf_counter() - t0
    peak_py = tracemalloc.get_traced_memory()[1] if trace else None
    return {'mode': mode, 'seconds': dt, 'messages': n, 'msgs_per_s': n / dt,
            'maxrss_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            'tracemalloc_peak_mb': peak_py / 2**20 if peak_py else None, **extra}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--minutes', type=float, default=10.0)
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--keep', type=Path, help='write the bag here and keep it')
    ap.add_argument('--measure', nargs=2, metavar=('BAG', 'MODE'), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(*args.measure)))
        return 0
    sys.path.insert(0, str(ROOT))
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag

    work = Path(tempfile.mkdtemp())
    bag = args.keep or work / 'bench_bag'
    if not bag.exists():
        t0 = time.perf_counter()
        traj = synthetic_trajectory(duration=args.minutes * 60, rate=args.rate, seed=0)
        counts = write_trajectory_bag(traj, bag, metadata={'bench': True})
        print(f'wrote {sum(counts.values())} messages ({args.minutes} min at {args.rate} Hz) '
              f'in {time.perf_counter() - t0:.1f} s: {bag}', file=sys.stderr)
        del traj
    size = sum(f.stat().st_size for f in bag.glob('*.mcap'))
    results = {'bag_mb': size / 1e6}
    for mode in ('read', 'analyze', 'plots', 'analyze+trace'):
        out = subprocess.run([sys.executable, __file__, '--measure', str(bag), mode],
                             check=True, capture_output=True, text=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        results[mode.replace('+', '_')] = r
        print(f'{mode:<14} {r["seconds"]:6.2f} s  {r["msgs_per_s"]:>10,.0f} msgs/s  '
              f'maxrss {r["maxrss_mb"]:.0f} MB'
              + (f'  tracemalloc peak {r["tracemalloc_peak_mb"]:.0f} MB'
                 if r['tracemalloc_peak_mb'] else ''), file=sys.stderr)
    print(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
