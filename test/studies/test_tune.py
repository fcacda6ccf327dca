# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""``eha tune``: improves a poor gain set; its file loads; rules (36) are hard constraints."""

import json
import subprocess
import sys

import numpy as np
import pytest

from eha_control.commands.compare_controllers import load_gains
from eha_control.control.controllers import make_controller, PidController
from eha_control.control.param_files import load_params_file
from eha_control.control.params import merged, ParameterError, settings_of, validate
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run
from eha_control.studies.tuning import (bounds_for, COST_INVALID, evaluate, Objective,
                                        planned_evaluations, SPACES)

POOR = {'pid.kp': 3.0, 'pid.ki': 0.5, 'pid.kd': 0.001}


@pytest.fixture(scope='module')
def tuned(tmp_path_factory):
    path = tmp_path_factory.mktemp('tune') / 'pid.yaml'
    sets = []
    for k, v in POOR.items():
        sets += ['--set', f'controller.{k}={v}']
    proc = subprocess.run(
        [sys.executable, '-m', 'eha_control', 'tune', '--controller', 'pid',
         '--scenario', 'paper_tracking', '--budget', '6', '--set', 'duration=2',
         *sets, '--workers', '2', '--out', str(path), '--json'],
        capture_output=True, text=True, timeout=180)
    return proc, path


def test_tune_improves_a_poor_gain_set(tuned):
    proc, _ = tuned
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc['evaluations'] == planned_evaluations('pid', 6) == 5
    assert doc['before']['gains'] == POOR
    before, after = doc['before'], doc['after']
    # measured: cost 31 -> 1.5, RMS e1 (t > 1 s) 31 mm -> under 1 mm
    assert after['cost'] < 0.5 * before['cost']
    assert after['metrics']['rms_e1_after_1s'] < 0.5 * before['metrics']['rms_e1_after_1s']
    # within the effort constraint
    assert after['metrics']['u_max'] <= 15.0 and after['metrics']['u_tv'] <= 300.0
    assert 'tune pid' in proc.stderr          # progress


def test_tuned_file_loads_and_reproduces(tuned):
    proc, path = tuned
    doc = json.loads(proc.stdout)
    text = path.read_text()
    assert text.startswith('# Copyright 2026 The eha_control authors')
    flat = load_params_file(path)
    assert flat['controller'] == 'pid'
    assert {k: flat[k] for k in SPACES['pid']} == doc['after']['gains']
    ctrl = make_controller(settings_of(flat))                 # what ftdotc_node does with the file
    assert isinstance(ctrl, PidController)
    gains = load_gains([path])                   # what compare-controllers --gains does
    assert gains == {'pid': {'controller.' + k: v for k, v in doc['after']['gains'].items()}}
    # the file holds exactly the gains that were measured
    _, m = run(load_scenario('paper_tracking', {'duration': 2.0, **gains['pid']}),
               controller='pid')
    assert m['J'] == pytest.approx(doc['after']['metrics']['J'], rel=1e-12)


@pytest.mark.parametrize('controller', sorted(SPACES))
def test_search_box_respects_rules_36(controller):
    params = load_scenario('paper_tracking').controller_params
    box = bounds_for(controller, params)
    rng = np.random.default_rng(3)
    corners = [[lo for lo, _ in box], [hi for _, hi in box]]
    samples = corners + [[float(np.exp(rng.uniform(np.log(lo), np.log(hi)))) for lo, hi in box]
                         for _ in range(30)]
    for x in samples:
        validate(merged({**params, 'controller': controller,
                         **dict(zip(SPACES[controller], x))}))


def test_rule_36_violation_is_infeasible_not_simulated():
    result = evaluate({'controller': 'ftdotc', 'scenario': 'paper_tracking',
                       'objective': Objective(), 'overrides': {'duration': 0.5},
                       'gains': {'gains.a1': 10.0}})     # a1 > 1/tau = 20 is broken
    assert result['cost'] == COST_INVALID
    assert result['metrics'] is None and 'gains.a1' in result['error']
    with pytest.raises(ParameterError):
        make_controller(settings_of({'gains.a1': 10.0}))


def test_effort_constraint_is_a_penalty():
    obj = Objective(u_limit=15.0, tv_limit=300.0)
    ok = {'finite': True, 'rms_e1_after_1s': 1e-4, 'J': 0.05, 'u_max': 9.0, 'u_tv': 100.0}
    cost, terms = obj.cost(ok)
    assert cost == pytest.approx(0.1 + 0.5) and terms['effort_excess'] == 0.0
    loud = dict(ok, u_max=30.0, u_tv=600.0)      # twice both limits
    assert obj.cost(loud)[0] == pytest.approx(0.6 + 100.0 * 2.0)
    assert obj.cost(dict(ok, finite=False))[0] > cost
