# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha tune --robust``: file + certificate, keeps the best, round-trips, refuses bad input."""

import json
import math
import os
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from eha_control.control.param_files import load_params_file
from eha_control.studies.robust_tuning import RobustObjective, sigma_box, tune_robust
from eha_control.studies.robustness import box_from_tree, load_box

SCENARIO = 'test_bench_tracking'
DURATION = 1.5
# a small box: three axes, their corners and two Monte Carlo variants
BOX = {'axes': {'k_q': {'keys': ['k_q'], 'range': [0.7, 1.3]},
                'friction': {'keys': ['coulomb', 'breakaway'], 'range': [0.5, 2.0]},
                'latency': {'delay_samples': [0, 2]}},
       'monte_carlo': {'samples': 2, 'seed': 0, 'duration': 10.0},
       'rigs': {'paper': {'scenario': 'paper_noise', 'target_rms_e1_after_1s': 1e-3,
                          'v_max': 1.0, 'references': {'sine': {}}}}}


def eha(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'eha_control', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def tuned(tmp_path_factory):
    d = tmp_path_factory.mktemp('robust')
    box = d / 'box.yaml'
    box.write_text(yaml.safe_dump(BOX))
    out = d / 'out' / 'tuned.yaml'
    proc = eha('tune', '--robust', '--controller', 'ftdotc', '--scenario', SCENARIO,
               '--box', box, '--budget', 4, '--duration', DURATION, '--workers', 1,
               '--search-latency', '--out', out, '--json')
    return proc, out, box


def test_writes_file_and_certificate(tuned):
    proc, out, _ = tuned
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc['files'] == [str(out), str(out.with_suffix('.md')), str(out.with_suffix('.png'))]
    assert out.with_suffix('.png').stat().st_size > 10_000
    md = out.with_suffix('.md').read_text()
    for label in ('ftdotc defaults', 'ftdotc tuned', 'pid defaults'):
        assert f'| {label} | 9 |' in md          # nominal, 6 corners, 2 Monte Carlo
    assert doc['candidates'] == 4
    # the optimiser keeps the best: never worse than the start on the tuning subset
    # (with a subset as large as the box, the choice over the box keeps it so)
    assert doc['tuned_cost'] <= doc['start_cost']
    records, objective = doc['records'], RobustObjective()
    assert (objective.cost(records['ftdotc tuned'])
            <= objective.cost(records['ftdotc defaults']))
    flat = load_params_file(out)
    assert flat['controller'] == 'ftdotc'
    assert all(flat[k] == v for k, v in doc['tuned'].items())
    assert flat['model.k_q'] > 0 and 'gains.tau' in flat     # model and every scaled gain
    assert isinstance(doc['tuned']['latency_samples'], int)  # searched with the gains


def test_file_round_trips_through_simulate(tuned):
    proc, out, _ = tuned
    doc = json.loads(proc.stdout)
    sim = eha('simulate', '--scenario', SCENARIO, '--params', out, '--set',
              f'duration={DURATION}', '--json')
    assert sim.returncode == 0, sim.stderr
    m = json.loads(sim.stdout)
    assert 'explicit (absolute) set' in sim.stderr
    md = out.with_suffix('.md').read_text()
    nominal = [line for line in md.splitlines() if line.startswith('| nominal |')]
    # the tuned set's nominal variant (the certificate's second table), in mm
    assert f'{1e3 * m["rms_e1_after_1s"]:.3f}' == nominal[1].split('|')[4].strip()
    assert doc['summary']['ftdotc tuned']['variants'] == 9


def test_refuses_an_existing_out(tuned):
    proc, out, box = tuned
    before = out.read_text()
    again = eha('tune', '--robust', '--controller', 'ftdotc', '--scenario', SCENARIO,
                '--box', box, '--budget', 2, '--duration', DURATION, '--workers', 1,
                '--out', out)
    assert again.returncode == 2
    assert 'exists' in again.stderr and str(out) in again.stderr
    assert out.read_text() == before


@pytest.mark.skipif(os.geteuid() == 0, reason='root writes anywhere')
def test_refuses_an_unwritable_out_before_any_run(tmp_path):
    ro = tmp_path / 'ro'
    ro.mkdir()
    ro.chmod(0o500)
    try:
        proc = eha('tune', '--robust', '--controller', 'ftdotc', '--scenario', SCENARIO,
                   '--out', ro / 'tuned.yaml')
    finally:
        ro.chmod(0o700)
    assert proc.returncode == 2
    assert 'not writable' in proc.stderr
    assert 'runs' not in proc.stderr            # no simulation was started


def test_refuses_an_out_under_a_file_before_any_run(tmp_path):
    (tmp_path / 'file').write_text('x')
    proc = eha('tune', '--robust', '--controller', 'ftdotc', '--scenario', SCENARIO,
               '--out', tmp_path / 'file' / 'tuned.yaml')
    assert proc.returncode == 2
    assert 'cannot create' in proc.stderr and 'runs' not in proc.stderr


@pytest.mark.parametrize('option,value', [('--max-u', '-1'), ('--max-tv', 'nan'),
                                          ('--max-tv', '0'), ('--max-u', 'inf')])
@pytest.mark.parametrize('robust', [True, False])
def test_refuses_bad_constraints(tmp_path, option, value, robust):
    proc = eha('tune', *(['--robust'] if robust else []), '--controller', 'ftdotc',
               '--scenario', SCENARIO, option, value, '--out', tmp_path / 't.yaml')
    assert proc.returncode == 2
    assert f'{option} {value}: must be a finite number > 0' in proc.stderr
    assert not (tmp_path / 't.yaml').exists()


@pytest.mark.parametrize('args,message', [
    (('--controller', 'pid'), '--robust tunes ftdotc only'),
    (('--quantile', '0.2'), '--quantile 0.2: must be in [0.5, 1]'),
    (('--budget', '1'), '--budget 1: --robust needs >= 2'),
    (('--duration', '1'), '--duration 1: must be > 1 s'),
])
def test_refuses_bad_robust_options(tmp_path, args, message):
    base = ['--controller', 'ftdotc']
    if '--controller' in args:
        base = []
    proc = eha('tune', '--robust', *base, *args, '--scenario', SCENARIO,
               '--out', tmp_path / 't.yaml')
    assert proc.returncode == 2
    assert message in proc.stderr


def test_robust_options_need_robust(tmp_path):
    proc = eha('tune', '--controller', 'ftdotc', '--box', 'x.yaml', '--out', tmp_path / 't.y')
    assert proc.returncode == 2 and '--box needs --robust' in proc.stderr


def test_objective_orders_divergence_then_worst_case():
    ok = {'diverged': False, 'u_max': 1.0, 'u_tv': 10.0}
    obj = RobustObjective(u_limit=15.0, tv_limit=100.0)
    a = [dict(ok, rms_e1_after_1s=1e-4), dict(ok, rms_e1_after_1s=5e-4)]
    b = [dict(ok, rms_e1_after_1s=2e-4), dict(ok, rms_e1_after_1s=3e-4)]
    assert obj.cost(a) == pytest.approx(0.5) and obj.cost(b) == pytest.approx(0.3)
    diverged = [dict(ok, rms_e1_after_1s=1e-5), {'diverged': True}]
    assert obj.cost(diverged) > obj.cost(a)
    over = [dict(ok, rms_e1_after_1s=1e-4, u_tv=200.0)]
    assert obj.cost(over) == pytest.approx(0.1 + 100.0)
    median = RobustObjective(quantile=0.5)
    assert median.cost(a) == pytest.approx(0.3)
    assert math.isfinite(obj.cost([{'invalid': True, 'diverged': True}]))


def test_same_result_in_process_and_on_a_cluster():
    from eha_control.studies.executor import Executor

    box = box_from_tree(BOX, 'test box')
    kw = dict(budget=2, box=box, samples=1, duration=DURATION)
    serial = tune_robust(SCENARIO, **kw)
    with Executor(workers=2) as ex:
        local = tune_robust(SCENARIO, executor=ex, **kw)
    assert serial.best == local.best and serial.subset == local.subset
    assert serial.records == local.records


def test_sigma_box_replaces_the_identified_axes():
    est = {'k_q_pos': {'value': 2.0, 'sigma': 0.02, 'identified': True},
           'k_q_neg': {'value': 2.0, 'sigma': 0.04, 'identified': True},
           'm': {'value': 100.0, 'sigma': 4.0, 'identified': True},
           'b': {'value': 800.0, 'sigma': 800.0, 'identified': False}}
    box = sigma_box(load_box(), {'estimates': est}, 3.0, 'model.json')
    axes = {a.name: a for a in box.axes}
    assert (axes['k_q'].low, axes['k_q'].high) == (0.94, 1.06)     # 3 x the larger 2 %
    assert (axes['m'].low, axes['m'].high) == (0.88, 1.12)
    assert (axes['b'].low, axes['b'].high) == (0.5, 3.0)            # not identified: the box's
    assert axes['latency'].latency and box.axes[-1].name == 'latency'
    with pytest.raises(ValueError, match='estimates'):
        sigma_box(load_box(), [], 3.0)


@pytest.mark.parametrize('rig', ['test_bench', 'press_heavy'])
def test_the_shipped_robust_sets_run_and_keep_the_nominal_targets(rig):
    # config/tuned/<rig>.yaml: eha tune --robust from the scaled defaults (certificate
    # docs/tuning/<rig>_robust.md); 4 s of the rig's own scenario, the nominal targets
    from eha_control.commands.simulate import params_overrides
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run

    path = Path(__file__).resolve().parents[2] / 'config' / 'tuned' / f'{rig}.yaml'
    scenario = f'{rig}_tracking'
    amplitude = load_scenario(scenario).controller_params['reference.amplitude']
    tuned = run(load_scenario(scenario, {**params_overrides(path), 'duration': 4.0}))[1]
    pid = run(load_scenario(scenario, {'duration': 4.0}), controller='pid')[1]
    assert not tuned['diverged']
    assert tuned['rms_e1_after_1s'] <= min(0.01 * amplitude, pid['rms_e1_after_1s'])
    assert tuned['u_tv'] * 10.0 / 4.0 <= 1500.0
    assert load_params_file(path)['limits.command_rate'] < 1000.0    # the scaled limit
