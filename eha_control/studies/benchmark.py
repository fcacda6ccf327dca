# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The software's own performance (``eha bench``), measured side by side in one run.

* Controller step: each controller closes the loop on ``paper_tracking`` once
  and its measurements are recorded; fresh controllers then replay their own
  recordings *interleaved* (one step of each in turn), so machine noise hits
  all of them alike.  Median / p99 / max of ``Controller.step`` and the ratio
  to FT-DOTC; FT-DOTC as a fraction of the 1 kHz period (target <= 3 %), with a
  cProfile of where its time goes.
* Simulator: ``paper_tracking`` (10 s, FT-DOTC) in-process, this build and
  the same sources interpreted side by side (target <= 0.05 s, 200x real
  time), split into controller and rig + supervisor + logging; a whole
  ``eha simulate`` process as a multiple of real time (target >= 20x) and its
  start-up alone.
* Batch: parameter variants (true mass 0.8 ... 1.2 x nominal) run one after
  another in this process, then on the studies' executor; runs per second and the
  speed-up.
* ROS loop: if ``eha demo`` exists, a short demo per loop (lockstep and
  realtime), its bag read back with ``eha_control.bag.read_run`` and
  ``eha_control.analysis.timing.loop_timing``; otherwise "not available".
"""

import cProfile
import dataclasses
import io
import json
import math
import os
from pathlib import Path
import platform
import pstats
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.analysis.stats import spread
from eha_control.control import compiled
from eha_control.control.spec import CONTROLLERS
from eha_control.studies.executor import Executor
from eha_control.tables import markdown_table

PERIOD_1KHZ = 1e-3
JITTER = 50e-6      # s, the stamps' jitter of the jittered FT-DOTC replay
JITTERED = 'ftdotc, stamps jittered 50 us'
TARGET_STEP_FRACTION = 0.03
TARGET_REALTIME = 20.0       # eha simulate, the whole process
TARGET_RUN_WALL = 0.05       # s per 10 s run in-process (200x real time)


def machine() -> Dict[str, object]:
    """Describe the machine: cores, CPU model, Python, platform."""
    cpu = 'unknown'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count()
    return {'nproc': cores, 'cpu': cpu, 'python': platform.python_version(),
            'implementation': platform.python_implementation(),
            'platform': platform.platform(), 'numpy': np.__version__,
            'hot_path': compiled.status()}


def record_measurements(controller: str, scenario: str = 'paper_tracking',
                        duration: float = 2.0) -> tuple:
    """Close the loop once; return (the scenario's controller params, measurements)."""
    from eha_control.control.controllers import make_controller
    from eha_control.control.params import settings_of
    from eha_sim.scenarios import load_scenario
    from eha_sim.rig import Rig

    sc = load_scenario(scenario, {'duration': duration, 'controller.controller': controller})
    ctrl = make_controller(settings_of(sc.controller_params))
    rig = Rig(sc.rig, seed=sc.seed, noise=sc.noise, nominal=ctrl.model)
    dt = 1.0 / sc.control_rate
    n = int(round(sc.duration * sc.control_rate)) + 1
    recorded = []
    for k in range(n):
        meas = rig.measure(full_state=False)
        if k == 0:
            ctrl.reset(meas)
        u = ctrl.step(meas)
        recorded.append(meas)
        if k < n - 1:
            rig.advance(u, dt)
    return sc.controller_params, recorded


def step_times(controllers: Sequence[str] = CONTROLLERS, duration: float = 2.0,
               repeats: int = 2) -> Dict[str, object]:
    """Replay recorded measurements through fresh controllers, interleaved; time each step."""
    from eha_control.control.controllers import make_controller
    from eha_control.control.params import settings_of

    recordings = {c: record_measurements(c, duration=duration) for c in controllers}
    if 'ftdotc' in recordings:
        # a realtime loop's stamps jitter, so every step has its own dt
        params, meas = recordings['ftdotc']
        rng = np.random.default_rng(0)
        recordings[JITTERED] = (params, [dataclasses.replace(
            m, t=m.t + (rng.normal(0.0, JITTER) if k else 0.0)) for k, m in enumerate(meas)])
    n = min(len(m) for _, m in recordings.values())
    times: Dict[str, List[int]] = {c: [] for c in recordings}
    perf = time.perf_counter_ns
    for _ in range(repeats):
        ctrls = {c: make_controller(settings_of(p)) for c, (p, _) in recordings.items()}
        for c, ctrl in ctrls.items():
            ctrl.reset(recordings[c][1][0])     # activation, outside the timed step
        for k in range(n):
            for c, ctrl in ctrls.items():
                meas = recordings[c][1][k]
                t0 = perf()
                ctrl.step(meas)
                times[c].append(perf() - t0)
    out = {c: spread(np.array(v, dtype=float) * 1e-9) for c, v in times.items()}
    ref = out.get('ftdotc')
    for c, s in out.items():
        if ref:
            s['median_ratio_to_ftdotc'] = s['median'] / ref['median']
            s['p99_ratio_to_ftdotc'] = s['p99'] / ref['p99']
        s['median_fraction_of_1khz'] = s['median'] / PERIOD_1KHZ
        s['p99_fraction_of_1khz'] = s['p99'] / PERIOD_1KHZ
    return {'steps_per_controller': n * repeats, 'controllers': out,
            'target_fraction_of_1khz': TARGET_STEP_FRACTION,
            'ftdotc_meets_target': (ref['p99'] / PERIOD_1KHZ <= TARGET_STEP_FRACTION
                                    if ref else None)}


def profile_step(controller: str = 'ftdotc', duration: float = 2.0,
                 top: int = 12) -> List[Dict[str, object]]:
    """
    Profile ``step`` (cProfile) replaying a recording: where the time goes.

    Empty when the hot path is compiled: cProfile sees one call per step.
    """
    from eha_control.control.controllers import make_controller
    from eha_control.control.params import settings_of

    if compiled.extensions():
        return []

    params, recording = record_measurements(controller, duration=duration)
    ctrl = make_controller(settings_of(params))
    ctrl.reset(recording[0])
    prof = cProfile.Profile()
    prof.enable()
    for meas in recording:
        ctrl.step(meas)
    prof.disable()
    st = pstats.Stats(prof, stream=io.StringIO())
    total = sum(v[2] for v in st.stats.values()) or 1.0
    rows = []
    for (path, line, func), (cc, nc, tt, ct, _) in st.stats.items():
        rows.append({'function': f'{Path(path).name}:{line}({func})', 'calls': int(nc),
                     'tottime_share': tt / total, 'cumtime_per_step': ct / len(recording)})
    rows.sort(key=lambda r: -r['tottime_share'])
    return rows[:top]


def simulator_speed(scenario: str = 'paper_tracking', controller: str = 'ftdotc',
                    duration: Optional[float] = None, repeats: int = 3) -> Dict[str, object]:
    """
    One scenario's run, compiled and interpreted side by side, and a whole ``eha simulate``.

    In-process: the best of ``repeats`` runs of this build (the hot path
    compiled or not, as installed) and one run of the same sources without
    their extensions in a subprocess (interpreted), so the ratio is measured in
    one go.  Whole process: ``eha simulate --json`` start to end, and the same
    for a 10 ms scenario (start-up: imports, configuration).  Results of the
    compiled and the interpreted run are compared to the bit.
    """
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run

    overrides: Dict[str, object] = {'controller.controller': controller}
    if duration is not None:
        overrides['duration'] = duration
    sc = load_scenario(scenario, overrides)
    walls, cpus, shares = [], [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        traj, metrics = run(sc)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        shares.append(float(np.sum(traj['compute_time'])) / walls[-1])
    best = int(np.argmin(walls))
    wall = walls[best]
    interpreted = _interpreted_run(scenario, overrides)
    sets = [f'--set={k}={v}' for k, v in overrides.items()]
    process = np.median([_process_time([*sets]) for _ in range(repeats)], axis=0)
    startup = np.median([_process_time([*sets, '--set=duration=0.01'])
                         for _ in range(repeats)], axis=0)
    return {'scenario': scenario, 'controller': controller, 'simulated': sc.duration,
            'hot_path': compiled.status(),
            'wall': wall, 'cpu': min(cpus), 'realtime_factor': sc.duration / wall,
            'controller_share': shares[best], 'rig_and_logging_share': 1 - shares[best],
            'interpreted_wall': interpreted['wall'], 'interpreted_cpu': interpreted['cpu'],
            'interpreted_realtime_factor': sc.duration / interpreted['wall'],
            'speedup_over_interpreted': interpreted['wall'] / wall,
            'identical_to_interpreted': interpreted['metrics'] == json.dumps(metrics,
                                                                             sort_keys=True),
            'process_wall': float(process[0]), 'process_cpu': float(process[1]),
            'process_realtime_factor': sc.duration / float(process[0]),
            'startup_wall': float(startup[0]), 'startup_cpu': float(startup[1]),
            'target_in_process_wall': TARGET_RUN_WALL * sc.duration / 10.0,
            'target_realtime_factor': TARGET_REALTIME,
            'meets_target': sc.duration / wall >= 10.0 / TARGET_RUN_WALL,
            'process_meets_target': sc.duration / float(process[0]) >= TARGET_REALTIME,
            # the same on CPU time: what an idle core gives (a shared machine's
            # wall clock reads 2-4x the CPU time)
            'meets_target_cpu': sc.duration / min(cpus) >= 10.0 / TARGET_RUN_WALL,
            'process_meets_target_cpu': sc.duration / float(process[1]) >= TARGET_REALTIME}


INTERPRETED_RUN = """
import json, sys, time
from eha_control.control import compiled
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run
assert not compiled.extensions(), compiled.status()
sc = load_scenario(sys.argv[1], json.loads(sys.argv[2]))
t0, c0 = time.perf_counter(), time.process_time()
traj, metrics = run(sc)
print(json.dumps({'wall': time.perf_counter() - t0, 'cpu': time.process_time() - c0,
                  'metrics': json.dumps(metrics, sort_keys=True)}))
"""


def _interpreted_run(scenario: str, overrides: Dict[str, object]) -> Dict[str, object]:
    """Run ``scenario`` from a copy of the sources without their compiled extensions."""
    from eha_control.resources import config_dir

    with tempfile.TemporaryDirectory(prefix='eha_bench_interpreted_') as tmp:
        for package in ('eha_control', 'eha_sim'):
            shutil.copytree(compiled.TOP / package, Path(tmp) / package,
                            ignore=shutil.ignore_patterns('*.so', '*.pyd', '__pycache__'))
        env = dict(os.environ, PYTHONPATH=tmp, EHA_CONFIG_DIR=str(config_dir()))
        done = subprocess.run([sys.executable, '-c', INTERPRETED_RUN, scenario,
                               json.dumps(overrides)], env=env, cwd=tmp, capture_output=True,
                              text=True, timeout=600, check=True)
    result: Dict[str, object] = json.loads(done.stdout)
    return result


def _process_time(args: Sequence[str]) -> Tuple[float, float]:
    """
    Return (wall, CPU) seconds of one ``eha simulate --json`` process.

    The CPU time (user + system) is what the process would take on an idle
    core: on a shared machine the wall time also counts the waits.
    """
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, '-m', 'eha_control', 'simulate', '--json', *args],
                   capture_output=True, check=True, timeout=600)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _variant_run(task: dict) -> float:
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run

    _, m = run(load_scenario(task['scenario'], task['overrides']))
    return m['J'] if m['J'] is not None else math.nan


def batch_throughput(n: int = 6, duration: float = 2.0, workers: Optional[int] = None,
                     scenario: str = 'paper_tracking') -> Dict[str, object]:
    """Parameter variants serially in this process, then on the studies' executor."""
    tasks = [{'scenario': scenario,
              'overrides': {'duration': duration, 'rig.model_error.m': float(f)}}
             for f in np.linspace(0.8, 1.2, n)]
    t0 = time.perf_counter()
    serial = [_variant_run(t) for t in tasks]
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    with Executor(workers=workers) as ex:        # its start-up counted, as a study's
        parallel = ex.map(_variant_run, tasks, name='bench')
        workers = ex.workers
    t_parallel = time.perf_counter() - t0
    same = all((a == b) or (math.isnan(a) and math.isnan(b)) for a, b in zip(serial, parallel))
    return {'variants': n, 'duration': duration, 'workers': workers,
            'serial_wall': t_serial, 'parallel_wall': t_parallel,
            'serial_runs_per_s': n / t_serial, 'parallel_runs_per_s': n / t_parallel,
            'speedup': t_serial / t_parallel,
            'parallel_simulated_s_per_wall_s': n * duration / t_parallel,
            'identical_results': same}


def ros_loop(duration: float = 3.0, loops: Sequence[str] = ('lockstep', 'realtime'),
             timeout: float = 180.0) -> Dict[str, object]:
    """Run a short ``eha demo`` per loop and read its bag; or say why not."""
    from eha_control.analysis.timing import loop_timing, public
    from eha_control.bag.reader import read_run

    out: Dict[str, object] = {'available': True, 'loops': {}}
    for loop in loops:
        with tempfile.TemporaryDirectory(prefix='eha_bench_') as tmp:
            cmd = [sys.executable, '-m', 'eha_control', 'demo', '--scenario', 'paper_tracking',
                   '--loop', loop, '--set', f'duration={duration:g}', '--out', tmp]
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True,
                                      timeout=timeout)
            except subprocess.TimeoutExpired:
                out['loops'][loop] = {'error': f'timed out after {timeout:g} s'}
                continue
            wall = time.perf_counter() - t0
            bags = sorted({p.parent for p in Path(tmp).rglob('*.mcap')})
            if proc.returncode != 0 or not bags:
                out['loops'][loop] = {'error': f'exit {proc.returncode}, {len(bags)} bag(s): '
                                      + (proc.stderr or proc.stdout)[-400:], 'command': cmd}
                continue
            timing = public(loop_timing(read_run(bags[-1])))
            out['loops'][loop] = {'command': cmd, 'wall': wall, 'simulated': duration,
                                  'speed': duration / wall, 'timing': timing}
    return out


def bench(quick: bool = False, ros: bool = True,
          progress=None) -> Dict[str, object]:
    """Run every measurement; ``quick`` shortens them (tests)."""
    say = progress or (lambda text: None)
    duration = 0.5 if quick else 2.0
    doc: Dict[str, object] = {'machine': machine(), 'quick': quick}
    say('controller step times (interleaved replay)')
    doc['step'] = step_times(duration=duration, repeats=1 if quick else 2)
    say('profile of the FT-DOTC step')
    doc['profile_ftdotc'] = profile_step(duration=duration)
    say('simulator speed on paper_tracking')
    doc['simulator'] = (simulator_speed() if not quick
                        else simulator_speed(duration=1.0, repeats=1))
    say('batch throughput of parameter variants')
    doc['batch'] = batch_throughput(n=4 if quick else 6, duration=0.5 if quick else 2.0)
    if ros:
        say('ROS loop (eha demo)')
        doc['ros'] = ros_loop()
    else:
        doc['ros'] = {'available': False, 'reason': 'skipped (--no-ros)'}
    return doc


def format_report(doc: Dict[str, object]) -> str:
    """Render the benchmark as Markdown."""
    m = doc['machine']
    lines = [f'Machine: {m["nproc"]} core(s), {m["cpu"]}, {m["implementation"]} {m["python"]}, '
             f'numpy {m["numpy"]}, {m["platform"]}', '',
             f'Controller hot path: {m.get("hot_path", "n/a")}.', '']
    st = doc['step']
    lines += [f'### Controller step (observer + law, one tick; {st["steps_per_controller"]} '
              'steps each, interleaved replay of recorded measurements)', '',
              markdown_table(('controller', 'median [us]', 'p99 [us]', 'max [us]',
                              'median / ftdotc', 'p99 / ftdotc', 'p99 / 1 kHz period'),
                             [(c, f'{1e6 * s["median"]:.1f}', f'{1e6 * s["p99"]:.1f}',
                               f'{1e6 * s["max"]:.0f}',
                               f'{s.get("median_ratio_to_ftdotc", math.nan):.2f}',
                               f'{s.get("p99_ratio_to_ftdotc", math.nan):.2f}',
                               f'{100 * s["p99_fraction_of_1khz"]:.2f} %')
                              for c, s in st['controllers'].items()])]
    f = st['controllers'].get('ftdotc')
    if f:
        verdict = 'meets' if st['ftdotc_meets_target'] else 'MISSES'
        lines += ['', f'FT-DOTC step: median {100 * f["median_fraction_of_1khz"]:.2f} %, '
                  f'p99 {100 * f["p99_fraction_of_1khz"]:.2f} % of a 1 kHz period: {verdict} '
                  f'the target (p99 <= {100 * TARGET_STEP_FRACTION:g} %).']
    lines += ['', '### Where the FT-DOTC step spends its time (cProfile, own time)', '']
    if not doc['profile_ftdotc']:
        lines.append('Compiled: cProfile sees one call per step. `EHA_COMPILE=0 bash '
                     'scripts/setup.sh`, then `eha bench`, shows the interpreted split.')
    else:
        lines.append(markdown_table(
            ('function', 'calls', 'share of time', 'cumulative per step [us]'),
            [(f'`{r["function"]}`', str(r['calls']), f'{100 * r["tottime_share"]:.1f} %',
              f'{1e6 * r["cumtime_per_step"]:.1f}') for r in doc['profile_ftdotc']]))
    sim = doc['simulator']
    run_target = 'met' if sim['meets_target'] else 'MISSED'
    process_target = 'met' if sim['process_meets_target'] else 'MISSED'
    lines += ['', '### Offline simulator', '',
              f'{sim["scenario"]} ({sim["controller"]}), {sim["simulated"]:g} s simulated, '
              'side by side (in-process: best of the runs; interpreted: the same sources '
              'without their extensions, in a subprocess):', '',
              markdown_table(('', 'wall [s]', 'CPU [s]', 'real time factor (wall)'), [
                  ('in-process, interpreted', f'{sim["interpreted_wall"]:.3f}',
                   f'{sim["interpreted_cpu"]:.3f}', f'{sim["interpreted_realtime_factor"]:.1f}x'),
                  ('in-process, this build', f'{sim["wall"]:.3f}', f'{sim["cpu"]:.3f}',
                   f'{sim["realtime_factor"]:.1f}x'),
                  ('`eha simulate --json`, whole process', f'{sim["process_wall"]:.3f}',
                   f'{sim["process_cpu"]:.3f}', f'{sim["process_realtime_factor"]:.1f}x'),
                  ('the same, 10 ms scenario (start-up)', f'{sim["startup_wall"]:.3f}',
                   f'{sim["startup_cpu"]:.3f}', '')]), '',
              f'This build / interpreted: **{sim["speedup_over_interpreted"]:.1f}x** faster; '
              f'identical results: {sim["identical_to_interpreted"]}. In-process target '
              f'<= {sim["target_in_process_wall"]:.3g} s: {run_target}; whole process >= '
              f'{TARGET_REALTIME:g}x: {process_target}. The controller is '
              f'{100 * sim["controller_share"]:.0f} % of the in-process wall time, the rig '
              f'(RK4 at 10 kHz), the supervisor and the logging '
              f'{100 * sim["rig_and_logging_share"]:.0f} %.',
              '', f'On CPU time (an idle core): in-process {sim["cpu"]:.3f} s, '
              f'{sim["simulated"] / sim["cpu"]:.0f}x real time (target '
              f'{"met" if sim.get("meets_target_cpu") else "MISSED"}); whole process '
              f'{sim["simulated"] / sim["process_cpu"]:.1f}x (target '
              f'{"met" if sim.get("process_meets_target_cpu") else "MISSED"}).']
    b = doc['batch']
    lines += ['', '### Batch of parameter variants', '',
              f'{b["variants"]} variants x {b["duration"]:g} s: serial {b["serial_wall"]:.2f} s '
              f'({b["serial_runs_per_s"]:.2f} runs/s), {b["workers"]} workers '
              f'{b["parallel_wall"]:.2f} s ({b["parallel_runs_per_s"]:.2f} runs/s): speed-up '
              f'**{b["speedup"]:.2f}x**, {b["parallel_simulated_s_per_wall_s"]:.1f} simulated s '
              f'per wall s; identical results: {b["identical_results"]}.']
    ros = doc['ros']
    lines += ['', '### ROS loop', '']
    if not ros.get('available'):
        lines.append(f'Not available: {ros.get("reason")}.')
    else:
        for loop, r in ros['loops'].items():
            if 'error' in r:
                lines.append(f'- {loop}: failed: {r["error"]}')
                continue
            t = r['timing']
            mp = t.get('measurement_period', {})
            lat = t.get('latency_observed', {})
            lines.append(
                f'- {loop}: {r["simulated"]:g} s in {r["wall"]:.1f} s ({r["speed"]:.2f}x, '
                f'including start-up); jitter median {1e6 * mp.get("jitter_median", math.nan):.0f}'
                f' us, p99 {1e6 * mp.get("jitter_p99", math.nan):.0f} us; missed periods '
                f'{mp.get("missed", "n/a")} ({100 * mp.get("missed_fraction", math.nan):.2f} %); '
                f'latency median {1e6 * lat.get("median", math.nan):.0f} us, '
                f'p99 {1e6 * lat.get("p99", math.nan):.0f} us.')
    return '\n'.join(lines)
