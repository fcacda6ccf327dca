# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Each baseline tracks paper_tracking to a stated bound; saturation with anti-windup.

So that a broken baseline cannot make FT-DOTC look good: measured values
(10 s, output feedback, default gains) are in docs/baselines.md; the bounds
below leave a margin of about 1.5x on them.
"""

import functools

import numpy as np
import pytest

from eha_control.studies.compare_controllers import run_case
from eha_control.studies.executor import Executor
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run

# controller: (RMS e1 t > 1 s [m], max|e1| t > 1 s [m], max|u| [V]);
# measured 0.76 / 1.94 mm / 9.0 V (ofcdr), 0.18 / 1.57 mm / 8.9 V (eso),
# 1.58 / 6.52 mm / 8.7 V (pid), 3.92 / 9.11 mm / 14.3 V (lemma1)
BOUNDS = {
    'ofcdr': (1.2e-3, 3.0e-3, 12.0),
    'eso': (0.35e-3, 2.5e-3, 12.0),
    'pid': (2.5e-3, 9.0e-3, 12.0),
    'lemma1': (6.0e-3, 14.0e-3, 20.0),
}


@pytest.fixture(scope='module')
def baseline_metrics():
    names = sorted(BOUNDS)
    cases = [{'scenario': 'paper_tracking', 'overrides': {}, 'controller': c} for c in names]
    with Executor(workers=2) as ex:
        return {r['controller']: r['metrics'] for r in ex.map(run_case, cases)}


@pytest.mark.parametrize('controller', sorted(BOUNDS))
def test_baseline_tracks_paper_tracking(baseline_metrics, controller):
    m = baseline_metrics[controller]
    rms_bound, max_bound, u_bound = BOUNDS[controller]
    assert m['controller'] == controller
    assert m['finite'] is True
    assert m['rms_e1_after_1s'] < rms_bound
    assert m['max_abs_e1_after_1s'] < max_bound
    assert m['u_max'] < u_bound
    # the start transient (y_d'(0) = 1 m/s, piston at rest) is shared by all
    assert m['J'] < 0.06
    assert m['rms_e2'] < 0.06


def test_baselines_are_distinct_controllers(baseline_metrics):
    # a registry that silently maps every name to one controller would pass the
    # bounds above; the baselines measurably differ
    values = {round(m['rms_e1_after_1s'], 7) for m in baseline_metrics.values()}
    assert len(values) == len(baseline_metrics)


@functools.lru_cache(maxsize=None)
def _saturated_run(antiwindup):
    # realistic rig, +-10 V valve; 0.15 sin t m asks for more flow than the valve
    # gives near the zero crossings, so the command saturates
    sc = load_scenario('realistic_tracking', {
        'duration': 5.0, 'controller.reference.amplitude': 0.15,
        'controller.gains.antiwindup': antiwindup})
    return sc, run(sc, controller='ftdotc')


def test_saturation_keeps_u_in_range_and_the_loop_stable():
    sc, (traj, m) = _saturated_run(100.0)
    assert sc.controller_params['u_max'] == 10.0
    u, u_unsat = traj['u'], traj['u_unsat']
    assert m['finite'] is True
    assert np.max(np.abs(u)) <= 10.0 + 1e-12
    # the limit is really active (measured: 9.6 % of the samples), so the test
    # exercises the anti-windup path
    saturated = np.mean(np.abs(u_unsat) > 10.0)
    assert saturated > 0.02
    # no wind-up: the unsaturated command stays near the range (measured 12 V)
    assert np.max(np.abs(u_unsat)) < 30.0
    # bounded error (measured RMS 4.6 mm, max 11.6 mm for t > 1 s) and the
    # observer's estimates stay finite
    assert m['rms_e1_after_1s'] < 10e-3
    assert m['max_abs_e1_after_1s'] < 25e-3
    e1_last = (traj['y'] - traj['y_ref'])[traj['t'] > 4.0]
    assert np.max(np.abs(e1_last)) < 25e-3
    for ch in ('d2_hat', 'd3_hat', 'd5_hat', 'v_hat'):
        assert np.all(np.isfinite(traj[ch]))


def test_antiwindup_state_changes_the_saturated_response():
    # the auxiliary system is wired in: on and off give different commands
    _, (on, _) = _saturated_run(100.0)
    _, (off, _) = _saturated_run(0.0)
    assert np.max(np.abs(on['u'] - off['u'])) > 0.01
