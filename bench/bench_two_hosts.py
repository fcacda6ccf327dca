# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Benchmark the loop across two hosts, realtime above all (not a unit test; needs root).

``sudo python bench/bench_two_hosts.py [--duration 4] [--modes realtime,lockstep]
[--repeat 1] [--one-host] [--scenario paper_tracking] [--set KEY=VALUE] [--keep DIR]
[--json]``

Makes the two network namespaces of test/netns.py (rig and ctl, one veth
pair), then runs ``eha demo --loop <mode>`` in ``ctl`` with
``--rig-prefix 'ip netns exec <rig>'``, every participant on
config/fastdds_udp.xml (UDPv4 only), and reads the bag back with the timing
section of ``eha analyze``.  ``--one-host`` adds, back to back under the same
load, the same demo with all three nodes in ``ctl`` (UDP over lo) and in the
machine's own namespace with Fast DDS's default transports (shared memory).
Prints per run: finite, diverged, RMS e1 after 1 s, watchdog faults, missed
periods, measurement jitter p99, observed and reported latency (median,
p99), unanswered sets, the veth's packets and the load average, which these
figures depend on.
"""

import argparse
import contextlib
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'test'))

from netns import Refused, TwoHosts  # noqa: E402 - test/ helper, after the path

PROFILE = ROOT / 'config' / 'fastdds_udp.xml'
DDS_VARIABLES = ('ROS_STATIC_PEERS', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY',
                 'ROS_DISCOVERY_SERVER', 'FASTDDS_BUILTIN_TRANSPORTS',
                 'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def one_run(label, mode, prefix, rig_prefix, env, duration, hosts, keep=None,
            scenario='paper_tracking', sets=()) -> dict:
    """Run one demo and return its figures (``keep``: a directory that keeps its bag)."""
    kept = contextlib.nullcontext(keep and tempfile.mkdtemp(prefix='run_', dir=keep))
    with kept if keep else tempfile.TemporaryDirectory(prefix='eha_two_hosts_') as tmp:
        cmd = [*prefix, sys.executable, '-m', 'eha_control', 'demo', '--scenario',
               scenario, '--loop', mode, '--duration', f'{duration:g}',
               '--json', '--out', str(Path(tmp) / 'run'),
               *[a for kv in sets for a in ('--set', kv)]]
        if rig_prefix:
            cmd += ['--rig-prefix', ' '.join(rig_prefix)]
        before = hosts.counters('rig')
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        demo = subprocess.run(cmd, env=env, capture_output=True, text=True,
                              timeout=120 + 20 * duration)
        wall = time.perf_counter() - t0
        after = hosts.counters('rig')
        if demo.returncode != 0:
            return {'run': label, 'mode': mode, 'error': demo.stderr[-800:]}
        metrics = json.loads(demo.stdout)
        analyzed = subprocess.run([sys.executable, '-m', 'eha_control', 'analyze',
                                   metrics['bag'], '--json', '--no-plots'], env=env,
                                  capture_output=True, text=True, timeout=300)
        report = json.loads(analyzed.stdout)
    timing = report['timing']
    period, obs, rep = (timing['measurement_period'], timing['latency_observed'],
                        timing['latency_reported'])
    return {
        'run': label, 'mode': mode, 'wall': wall, 'load_1min': load,
        'finite': metrics['finite'], 'diverged': metrics['diverged'],
        'rms_e1_after_1s': metrics['rms_e1_after_1s'],
        # the demo's own count ends with the rig: its stop is a stale fault, no fault
        'faults': metrics['faults'], 'events': metrics['events'],
        'max_abs_e1_after_1s': metrics['max_abs_e1_after_1s'],
        'samples': period['samples'], 'missed': period['missed'],
        'missed_fraction': period['missed_fraction'], 'jitter_p99': period['jitter_p99'],
        'latency_observed_median': obs.get('median'), 'latency_observed_p99': obs.get('p99'),
        'latency_reported_median': rep.get('median'), 'latency_reported_p99': rep.get('p99'),
        'unanswered_fraction': timing['commands']['unanswered_fraction'],
        'veth_rig_rx': after['rx_packets'] - before['rx_packets'],
        'veth_rig_tx': after['tx_packets'] - before['tx_packets'],
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration', type=float, default=4.0)
    p.add_argument('--modes', default='realtime', help='comma-separated: realtime,lockstep')
    p.add_argument('--repeat', type=int, default=1)
    p.add_argument('--one-host', action='store_true', help='also the two one-host runs')
    p.add_argument('--json', action='store_true')
    p.add_argument('--keep', help='keep the runs (bags) in this directory')
    p.add_argument('--scenario', default='paper_tracking')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='a scenario override for eha demo (repeatable)')
    args = p.parse_args()
    base = {k: v for k, v in os.environ.items() if k not in DDS_VARIABLES}
    base['PYTHONPATH'] = str(ROOT) + os.pathsep + base.get('PYTHONPATH', '')
    udp = dict(base, FASTRTPS_DEFAULT_PROFILES_FILE=str(PROFILE))
    rows = []
    try:
        with TwoHosts() as hosts:
            for k in range(args.repeat):
                for mode in args.modes.split(','):
                    # inside the namespaces no other participant exists, any domain is
                    # private; in the machine's own namespace one as random as the tests'
                    udp['ROS_DOMAIN_ID'] = str(17 + k)
                    base['ROS_DOMAIN_ID'] = str((os.getpid() + k) % 60 + 40)
                    rows.append(one_run('two hosts (UDP over the veth)', mode,
                                        hosts.prefix('ctl'), hosts.prefix('rig'), udp,
                                        args.duration, hosts, args.keep, args.scenario,
                                        args.set))
                    if args.one_host:
                        same = (args.keep, args.scenario, args.set)
                        rows.append(one_run('one host, UDP over lo', mode, hosts.prefix('ctl'),
                                            None, udp, args.duration, hosts, *same))
                        rows.append(one_run('one host, default transports (shared memory)',
                                            mode, [], None, base, args.duration, hosts, *same))
            left = hosts
    except Refused as exc:
        print(f'bench_two_hosts: {exc}', file=sys.stderr)
        return 2
    assert not left.leftovers(), 'namespaces or links left behind'
    if args.json:
        print(json.dumps({'duration': args.duration, 'runs': rows}, indent=2))
        return 0
    for r in rows:
        if 'error' in r:
            print(f"{r['run']} ({r['mode']}): error {r['error']}")
            continue
        print(f"{r['run']}: {args.duration:g} s {r['mode']}, load {r['load_1min']:.1f}: "
              f"finite {r['finite']}, diverged {r['diverged']}, max / RMS e1 after 1 s "
              f"{1e3 * r['max_abs_e1_after_1s']:.3g} / {1e3 * r['rms_e1_after_1s']:.3g} mm, "
              f"{r['faults']} watchdog faults; "
              f"missed {r['missed']} ({100 * r['missed_fraction']:.1f} %), jitter p99 "
              f"{1e3 * r['jitter_p99']:.2f} ms; latency observed median "
              f"{1e3 * r['latency_observed_median']:.2f} ms, p99 "
              f"{1e3 * r['latency_observed_p99']:.1f} ms (controller's own "
              f"{1e3 * r['latency_reported_median']:.2f} / "
              f"{1e3 * r['latency_reported_p99']:.2f} ms); unanswered "
              f"{100 * r['unanswered_fraction']:.1f} %; veth rig side "
              f"{r['veth_rig_rx']} in / {r['veth_rig_tx']} out")
        for event in r['events']:
            print(f'    {event}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
