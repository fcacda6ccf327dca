# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha demo``: the closed loop over real ROS 2 topics, recorded, with its metrics.

Starts recorder_node, ftdotc_node and sim_node as three processes (each with a
parameter file written from the scenario), runs the loop, stops them with
SIGINT (SIGKILL after a timeout), reads the bag back and prints the metrics
(the keys of ``eha simulate --json``) and the bag's path.  ``--rig-prefix CMD``
starts sim_node under a command that execs it (``ip netns exec rig``: the rig
in another network namespace, docs/topic-contract.md "Across two hosts").

Stopped with SIGTERM or SIGHUP (or Ctrl-C), it stops its nodes as at the end
of a run: SIGINT to the rig, the controller and the recorder, in that order (so
the recorder closes the bag), waits for each (SIGKILL after a timeout), says
where the bag is and exits with 128 + the signal number.

``--record off`` runs the controller and the rig without the recorder (the
A/B of "the recorder never disturbs the loop"): no bag; the loop's figures
are the controller's own (``ftdotc_node: loop statistics`` at its exit,
nodes/loopstats.py), printed under ``loop`` with the tracking figures it saw.
With the recorder they are printed too (``loop``), next to the bag's metrics,
so both arms of the A/B are measured the same way.

A node that dies before it is stopped (the recorder on a full disk, say) stops
the run early: the others are stopped as above (the controller commands 0 V on
its way out), one line ``eha demo: error: <node> exited with <code> ...: <its
error>`` names it, and the exit code is 1.  The recorder closes the bag with
what it recorded before the fault; the line says where it is.
"""

import argparse
import dataclasses
import json
import os
from pathlib import Path
import random
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from typing import Optional

import yaml

from eha_control import contract
from eha_control.analysis.metrics import summary_table
from eha_control.control.params import CONTROLLERS, nest
from eha_control.errors import UsageError
from eha_control.options import params_overrides, parse_sets


def _params_file(path: Path, node: str, params: dict) -> Path:
    path.write_text(yaml.safe_dump({'/**/' + node: {'ros__parameters': nest(params)}},
                                   sort_keys=False))
    return path


class Process:
    """A node process with its log file; stopped by PID."""

    def __init__(self, name: str, module: str, params: Path, out: Path, env: dict,
                 prefix=(), namespace: str = contract.DEFAULT_NAMESPACE):
        self.name = name
        self.log_path = out / f'{name}.log'
        self.log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, '-m', module, '--ros-args', '-r', f'__ns:={namespace}',
             '--params-file', str(params)],
            stdout=self.log, stderr=subprocess.STDOUT, env=env)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL if it does not exit within timeout."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        return self.proc.returncode

    def tail(self, n: int = 5) -> str:
        """Return the last lines of the log."""
        return ''.join(self.log_path.read_text().splitlines(keepends=True)[-n:])


class Stopped(Exception):
    """SIGTERM or SIGHUP arrived: stop the nodes and exit."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_stopped(signum, _frame):
    raise Stopped(signum)


STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
# the realtime.* parameters each --realtime option turns on (off: the spec's "off" value)
REALTIME = {'fifo': ('realtime.policy', 'fifo', 'other'),
            'cpus': ('realtime.cpus', None, ''),
            'mlock': ('realtime.lock_memory', True, False),
            'gc': ('realtime.gc', 'freeze', 'default')}


def _realtime_options(text: str) -> tuple:
    """Parse --realtime: all, none or a comma-separated subset of REALTIME."""
    if text in ('all', 'none'):
        return tuple(REALTIME) if text == 'all' else ()
    chosen = tuple(t.strip() for t in text.split(',') if t.strip())
    bad = [t for t in chosen if t not in REALTIME]
    if bad:
        raise argparse.ArgumentTypeError(
            f'{",".join(bad)} is not a realtime option (all, none, {", ".join(REALTIME)})')
    return chosen


def _realtime_params(chosen: tuple, cpu: int) -> dict:
    """Return the realtime.* parameters of one loop node; ``cpu`` is its core when pinned."""
    out = {}
    for option, (name, on, off) in REALTIME.items():
        out[name] = (str(cpu) if on is None else on) if option in chosen else off
    return out


LOOPS = ('lockstep', 'realtime')


def register(sub) -> None:
    """Add the ``demo`` sub-command."""
    p = sub.add_parser('demo', help='closed loop over ROS 2 topics, recorded to MCAP')
    p.add_argument('--scenario', default='paper_tracking')
    p.add_argument('--duration', type=float, help='seconds of rig time (default: scenario)')
    p.add_argument('--loop', choices=LOOPS, default='lockstep',
                   help='lockstep (sim time, deterministic) or realtime (wall clock)')
    p.add_argument('--controller', choices=CONTROLLERS, help='override the controller')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE')
    p.add_argument('--params', type=Path, metavar='FILE',
                   help='a ftdotc_node parameter file (eha identify, eha tune) over the '
                        'scenario controller\'s parameters (--set overrides it)')
    p.add_argument('--realtime', default='all', type=_realtime_options, metavar='OPTIONS',
                   help='realtime options of the controller and rig loops: all (default), '
                        'none, or a comma-separated subset of ' + ', '.join(REALTIME))
    p.add_argument('--record', choices=('on', 'off'), default='on',
                   help='off: no recorder, no bag; the loop figures are the controller\'s own')
    p.add_argument('--out', type=Path, help='run directory (default: runs/<scenario>-<time>)')
    p.add_argument('--json', action='store_true', help='print one JSON object on stdout')
    p.add_argument('--namespace', default=contract.DEFAULT_NAMESPACE, type=_namespace,
                   help='ROS namespace of the three nodes and so of the contract topics '
                        '(default %(default)s; two rigs side by side need two)')
    p.add_argument('--rig-prefix', metavar='CMD', default='',
                   help="start sim_node under this command, which must exec it "
                        "(e.g. 'ip netns exec rig', 'taskset -c 1')")
    p.set_defaults(func=run)


def _namespace(text: str) -> str:
    """Return an absolute ROS namespace, or refuse it naming the rule."""
    if not re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', text):
        raise argparse.ArgumentTypeError(f'{text!r} must be an absolute ROS namespace such as '
                                         '/rig3 (letters, digits, _; no trailing /)')
    return text


def run(args) -> int:
    """Run the three nodes, then analyse the bag."""
    scenario = _scenario(args)
    try:
        rig_prefix = shlex.split(args.rig_prefix)
    except ValueError as exc:
        raise UsageError(f'--rig-prefix {args.rig_prefix!r}: {exc}') from None
    if rig_prefix and shutil.which(rig_prefix[0]) is None:
        raise UsageError(f'--rig-prefix: {rig_prefix[0]!r} not found')
    out = args.out or Path('runs') / f'{scenario.name}-{time.strftime("%Y%m%d-%H%M%S")}'
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    if bag.exists():
        raise UsageError(f'{bag} exists; choose another --out')
    controller = dict(scenario.controller_params)
    if args.controller:
        controller['controller'] = args.controller
    env = dict(os.environ)
    chosen = 'ROS_DOMAIN_ID' in env
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 101)))
    busy = _nodes_in(int(env['ROS_DOMAIN_ID']), args.namespace)
    while busy and not chosen:            # a domain of its own: draw another one
        env['ROS_DOMAIN_ID'] = str(random.randint(1, 101))
        busy = _nodes_in(int(env['ROS_DOMAIN_ID']), args.namespace)
    if busy:
        raise UsageError(f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]} is busy: {", ".join(busy)} '
                         f'already run in {args.namespace} (another eha demo or a rig); choose '
                         'another ROS_DOMAIN_ID or --namespace')
    # the nodes do scalar work; a BLAS thread pool per process only steals the cores
    env.setdefault('OPENBLAS_NUM_THREADS', '1')
    record = args.record == 'on'
    files = _node_files(out, bag, scenario, controller, args.loop, args.realtime, record)
    say = (lambda *a: print(*a, file=sys.stderr, flush=True))
    say(f'eha demo: {scenario.name}, {args.loop} loop, {scenario.duration:g} s, '
        f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]}, run directory {out}'
        + ('' if record else ', not recorded'))
    rc = _run_nodes(files, out, bag, env, scenario.duration, args.loop == 'lockstep', say,
                    rig_prefix, args.namespace)
    if rc is not None:
        return rc
    if record:
        metrics = _metrics(bag, out, scenario, controller, args.loop)
    else:
        metrics = _unrecorded_metrics(out, scenario, controller, args.loop)
    metrics['loop'] = loop_statistics(out / 'ftdotc_node.log', out / 'sim_node.log')
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')
    if args.json:
        print(json.dumps(metrics))
    else:
        print(f'scenario {scenario.name}, controller {metrics["controller"]}, {args.loop} loop '
              f'over ROS 2 topics, ' + (f'{metrics["duration"]:.3f} s recorded' if record
                                        else 'not recorded'))
        print(summary_table(metrics))
        print(format_loop(metrics['loop']))
        if record:
            print(f'bag: {bag}')
            print(f'next: eha analyze {bag}')
    return 0 if metrics['finite'] else 1


def _nodes_in(domain: int, namespace: str, discovery: float = 1.5) -> list:
    """Return the contract's nodes already running in ``namespace`` of the domain."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = rclpy.create_node('eha_demo_probe', context=context)
        time.sleep(discovery)
        names = {contract.CONTROLLER_NODE, 'sim_node', 'recorder_node'}
        found = sorted(f'{ns.rstrip("/")}/{name}'
                       for name, ns in node.get_node_names_and_namespaces()
                       if name in names and ns.rstrip('/') == namespace.rstrip('/'))
        node.destroy_node()
        return found
    finally:
        context.try_shutdown()


def _scenario(args):
    """Load the scenario; every refusal comes before a node starts or a directory is made."""
    from eha_sim.scenarios import check_duration, load_scenario

    # (a bad --controller or --loop is argparse's: one line, exit 2)
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise UsageError(f'--out {args.out}: exists and is not a directory')
    scenario = load_scenario(args.scenario, {**params_overrides(args.params),
                                             **parse_sets(args.set)})
    if args.duration is not None:     # --duration 0 used to mean "the scenario's"
        try:
            duration = check_duration(args.duration, scenario.control_rate)
        except ValueError as exc:
            raise UsageError(f'--duration: {exc}') from None
        scenario = dataclasses.replace(scenario, duration=duration)
    if scenario.open_loop is not None:
        raise UsageError(f'scenario {scenario.name} is open loop; eha demo runs closed loops')
    if scenario.setpoints:
        raise UsageError(f'scenario {scenario.name} has setpoints: eha demo does not publish '
                         'them; run it offline (eha simulate) or publish to '
                         '/eha/ftdotc_node/reference yourself')
    if scenario.jitter is not None or scenario.stalls is not None:
        raise UsageError(f'scenario {scenario.name} has jitter or stalls: models of a realtime '
                         'loop for eha simulate; eha demo --loop realtime has the real ones')
    if scenario.delay_samples and args.loop != 'lockstep':
        raise UsageError(f'delay_samples = {scenario.delay_samples} needs --loop lockstep '
                         '(a realtime loop over ROS has its own latency)')
    return scenario


def _node_files(out: Path, bag: Path, scenario, controller: dict, loop: str,
                realtime: tuple = tuple(REALTIME), record: bool = True) -> dict:
    """Write the nodes' parameter files (the recorder's if ``record``); return them by node."""
    from eha_control import __version__

    # pinned: the controller on the last core, the rig on the first
    cpus = sorted(os.sched_getaffinity(0))
    metadata = {'scenario': scenario.name, 'loop': loop, 'seed': scenario.seed,
                'noise': scenario.noise, 'duration': scenario.duration,
                'rig': scenario.rig.source, 'controller_params': controller,
                'package': {'name': 'eha_control', 'version': __version__}}
    files = {
        'ftdotc_node': _params_file(out / 'ftdotc_node.yaml', 'ftdotc_node', {
            **controller, 'loop': loop, 'autostart': True,
            **_realtime_params(realtime, cpus[-1])}),
        'sim_node': _params_file(out / 'sim_node.yaml', 'sim_node', {
            'rig': str(scenario.rig_file), 'rig_overrides': json.dumps(scenario.rig_overrides),
            'seed': scenario.seed, 'noise': scenario.noise, 'loop': loop,
            'rate_hz': scenario.control_rate, 'duration': scenario.duration,
            'delay_samples': scenario.delay_samples,
            'initial_position': float(scenario.initial_position),
            # Delta's truth against the controller's nominal model, as eha simulate
            'nominal_model': json.dumps({k: v for k, v in controller.items()
                                         if k.startswith('model.')}),
            'wait_for_subscribers': 2 if record else 1,     # the controller, the recorder
            **_realtime_params(realtime, cpus[0])}),
    }
    if record:
        files['recorder'] = _params_file(out / 'recorder.yaml', 'recorder_node', {
            'bag': str(bag), 'metadata_json': json.dumps(metadata)})
    return files


def _run_nodes(files: dict, out: Path, bag: Path, env: dict, duration: float,
               lockstep: bool, say, rig_prefix=(), namespace=contract.DEFAULT_NAMESPACE):
    """Start recorder (if in ``files``), controller and rig; follow; None when it ended well."""
    procs = []
    previous = {sig: signal.signal(sig, _raise_stopped) for sig in STOP_SIGNALS}
    try:
        recorders = []
        if 'recorder' in files:
            recorders.append(Process('recorder', 'eha_control.nodes.recorder_node',
                                     files['recorder'], out, env, namespace=namespace))
            procs.extend(recorders)
            _wait_for(recorders[0], 'recording', 20.0)
        ctl = Process('ftdotc_node', 'eha_control.nodes.ftdotc_node', files['ftdotc_node'],
                      out, env, namespace=namespace)
        procs.append(ctl)
        _wait_for(ctl, 'active', 20.0)
        # the recorder hears the controller before the rig starts: no unrecorded start
        for rec in recorders:
            for topic in (contract.VALVE_COMMAND, contract.CONTROLLER_STATE):
                _wait_for(rec, f'matched {contract.topic(namespace, topic)}', 20.0)
        sim = Process('sim_node', 'eha_control.nodes.sim_node', files['sim_node'], out, env,
                      prefix=rig_prefix, namespace=namespace)
        procs.append(sim)
        _follow(sim, duration, lockstep, say, watch=(*recorders, ctl))
        sim.stop()
        time.sleep(0.5)   # the last commands reach the recorder
        _check_alive(*recorders, ctl)
        ctl.stop()
        time.sleep(0.3)
        _check_alive(*recorders)
        for rec in recorders:
            rc = rec.stop()
            if rc != 0:
                raise NodeFailed(rec, rc)
    except Stopped as exc:
        _stop_all(procs)
        say(f'eha demo: stopped by {exc}; the nodes were stopped, the bag (if any) is {bag}')
        return 128 + exc.signum
    except NodeFailed as exc:
        _stop_all(procs)
        rig_t = _rig_time(out / 'sim_node.log')
        when = '' if rig_t is None else f' at {rig_t:g} s of rig time'
        saved = (f'; bag: {bag}' if (bag / 'metadata.yaml').is_file()
                 and str(bag) not in str(exc) else '')
        say(f'eha demo: error: {exc}; the run was stopped{when} (the other nodes were '
            f'stopped, the controller commanding 0 V){saved}')
        return 1
    finally:
        _stop_all(procs)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return None


def _metrics(bag: Path, out: Path, scenario, controller: dict, loop: str) -> dict:
    """Return the run's metrics from its bag, with the supervisor's record (as simulate)."""
    from eha_control.analysis.health import supervision
    from eha_control.analysis.metrics import compute_metrics
    from eha_control.bag import read_run, trajectory_from_run

    recorded = read_run(bag)
    domain_events = _domain_events(out / 'sim_node.log')
    metrics = compute_metrics(trajectory_from_run(recorded), u_limit=scenario.rig.valve.u_max,
                              domain_events=domain_events)
    # until the rig's last sample: it ends the run, the controller's stale fault follows
    rig_end = int(recorded.topic('piston').receive_ns.max())
    metrics.update(supervision(recorded.diagnostics, until_ns=rig_end,
                               namespace=recorded.namespace))
    if metrics['latched']:
        metrics['diverged'] = True       # as eha simulate says it
    metrics.update({'controller': controller['controller'], 'scenario': scenario.name,
                    'mode': controller['mode'], 'loop': loop, 'bag': str(bag),
                    'domain_events': domain_events})
    return metrics


def loop_statistics(ctl_log: Path, sim_log: Optional[Path] = None) -> Optional[dict]:
    """
    Return the controller's own loop figures from its exit line (None if absent).

    With ``sim_log``, also the rig's: ``rig_missed`` periods its realtime loop
    skipped and ``rig_missed_fraction`` (what a bag shows as piston stamp gaps).
    """
    from eha_control.nodes.loopstats import LOOP_STATS_PREFIX
    if not ctl_log.is_file():
        return None
    stats = None
    for line in reversed(ctl_log.read_text(errors='replace').splitlines()):
        if line.startswith(LOOP_STATS_PREFIX):
            try:
                stats = json.loads(line[len(LOOP_STATS_PREFIX):])
            except json.JSONDecodeError:
                return None
            break
    if stats is not None and sim_log is not None:
        stats.update(_rig_missed(sim_log))
    return stats


def _rig_missed(sim_log: Path) -> dict:
    """Return sim_node's steps and skipped periods from its closing line ({} if absent)."""
    if not sim_log.is_file():
        return {}
    for line in reversed(sim_log.read_text(errors='replace').splitlines()):
        if 'stopped at' in line and line.endswith(' missed periods'):
            try:
                steps = int(line.split(' after ', 1)[1].split(' steps', 1)[0])
                missed = int(line.rsplit(', ', 1)[1].split()[0])
            except (IndexError, ValueError):
                return {}
            total = steps + missed
            return {'rig_steps': steps, 'rig_missed': missed,
                    'rig_missed_fraction': missed / total if total else 0.0}
    return {}


def _unrecorded_metrics(out: Path, scenario, controller: dict, loop: str) -> dict:
    """Return a run's figures without a bag: the controller's view (nodes/loopstats.py)."""
    from eha_control.analysis.metrics import DIVERGED_E1_BOUND, DIVERGED_SAT_FRACTION
    stats = loop_statistics(out / 'ftdotc_node.log', out / 'sim_node.log')
    if stats is None:
        raise UsageError(f'{out / "ftdotc_node.log"}: no loop statistics line; '
                         'the controller did not exit cleanly')
    events = _domain_events(out / 'sim_node.log')
    e1, sat = stats['max_abs_e1_after_1s'], stats['sat_frac_after_1s']
    diverged = (not stats['finite'] or bool(events)
                or (e1 is not None and e1 > DIVERGED_E1_BOUND)
                or (sat is not None and sat > DIVERGED_SAT_FRACTION))
    return {'controller': controller['controller'], 'scenario': scenario.name,
            'mode': controller['mode'], 'loop': loop, 'bag': None,
            'duration': stats['duration'], 'samples': stats['steps'],
            'max_abs_e1_after_1s': e1, 'rms_e1_after_1s': stats['rms_e1_after_1s'],
            'sat_frac_after_1s': sat, 'finite': stats['finite'], 'domain_events': events,
            'faults': stats['faults'], 'diverged': diverged}


def format_loop(stats: Optional[dict]) -> str:
    """Return the controller's own loop figures as two lines."""
    if not stats:
        return 'loop (controller): no statistics (the controller did not exit cleanly)'

    def ms(v):
        return 'n/a' if v is None else f'{1e3 * v:.2f}'
    missed = 100 * stats['missed_fraction']
    rig = ('' if 'rig_missed_fraction' not in stats else
           f' (rig: {100 * stats["rig_missed_fraction"]:.2f} %)')
    return (f'loop (controller): {stats["steps"]} steps, missed {missed:.2f} %{rig}, latency '
            f'median / p99 / max {ms(stats["latency_median"])} / {ms(stats["latency_p99"])} / '
            f'{ms(stats["latency_max"])} ms, dt max {ms(stats["period_max"])} ms\n'
            f'  max / RMS |e1| after 1 s (controller) {ms(stats["max_abs_e1_after_1s"])} / '
            f'{ms(stats["rms_e1_after_1s"])} mm, faults {stats["faults"]}')


class NodeFailed(Exception):
    """A node exited on its own (or failed to start): one line naming it and why."""

    def __init__(self, proc: 'Process', rc: int, what: str = 'exited'):
        super().__init__(f'{proc.name} {what} with {rc}: {_last_error(proc)}')
        self.proc = proc


def _last_error(proc: 'Process') -> str:
    """Return the node's last ERROR log line without its prefix (else its last line)."""
    lines = [ln for ln in proc.log_path.read_text(errors='replace').splitlines() if ln.strip()]
    errors = [ln for ln in lines if '[ERROR]' in ln]
    line = (errors or lines or ['(no output)'])[-1]
    return line.split(']: ', 1)[1] if ']: ' in line else line


def _check_alive(*procs) -> None:
    for p in procs:
        rc = p.proc.poll()
        if rc is not None:
            raise NodeFailed(p, rc)


def _rig_time(sim_log: Path):
    """Return the rig time of sim_node's last progress line (None if none)."""
    if not sim_log.is_file():
        return None
    for line in reversed(sim_log.read_text(errors='replace').splitlines()):
        if 't = ' in line:
            try:
                return float(line.split('t = ')[1].split()[0])
            except (IndexError, ValueError):
                return None
    return None


def _stop_all(procs) -> None:
    """
    Stop the rig first, then the controller, the recorder last (it closes the bag).

    Never interrupted.  The controller outlives the rig by a watchdog period or
    more, so it commands 0 V at every period until it stops (its stale fault
    after the rig's end is not counted: see ``supervision(until_ns)``).
    """
    for sig in STOP_SIGNALS:       # a second SIGTERM must not cut the stopping short
        signal.signal(sig, signal.SIG_IGN)
    for p in reversed(procs):
        p.stop(timeout=5.0)


def _domain_events(sim_log: Path):
    """Return the rig's |P_L| = P_s count from sim_node's closing line (None if absent)."""
    for line in reversed(sim_log.read_text(errors='replace').splitlines()):
        if 'domain events' in line and 'stopped at' in line:
            try:
                return int(line.rsplit(' domain events', 1)[0].rsplit(' ', 1)[1])
            except (IndexError, ValueError):
                return None
    return None


def _wait_for(proc: Process, text: str, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.proc.poll() is not None:
            raise NodeFailed(proc, proc.proc.returncode)
        if text in proc.log_path.read_text():
            return
        time.sleep(0.1)
    raise RuntimeError(f'{proc.name} did not report {text!r} within {timeout} s:\n{proc.tail()}')


def _follow(sim: Process, duration: float, lockstep: bool, say, watch=()) -> None:
    """
    Show progress from the sim's log until it finishes.

    In both modes the rig stops itself at ``duration`` of rig time, which in
    realtime mode starts only once its subscribers are matched.  A node of
    ``watch`` that exits meanwhile raises :class:`NodeFailed`.
    """
    start = time.monotonic()
    shown = -1.0
    while sim.proc.poll() is None:
        _check_alive(*watch)
        lines = [ln for ln in sim.log_path.read_text().splitlines() if 't = ' in ln]
        t = float(lines[-1].split('t = ')[1].split()[0]) if lines else 0.0
        if sys.stderr.isatty() and t != shown:
            bar = '#' * int(30 * min(t / duration, 1.0))
            print(f'\r[{bar:<30}] {t:6.2f} / {duration:g} s', end='', file=sys.stderr,
                  flush=True)
            shown = t
        if time.monotonic() - start > 20 * duration + 60:
            raise RuntimeError(f'sim_node did not finish:\n{sim.tail()}')
        time.sleep(0.2)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    say(f'eha demo: rig finished after {time.monotonic() - start:.1f} s wall time')
