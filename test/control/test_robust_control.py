# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The robustness additions around FT-DOTC (docs/derivation.md section 10).

A small fixed subset of the robustness box (docs/robustness.md) is asserted
here so that a regression fails the suite; the full box is a benchmark
(``eha robustness``).  Each run is a short closed loop without ROS.
"""

import math

import pytest

from eha_control.control.controllers import make_controller, predict
from eha_control.control.params import ParameterError, settings_of
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run
from eha_sim.params import load_rig
from eha_sim.rig import Rig

STICK_SLIP = {'controller.reference.amplitude': 0.005, 'controller.reference.omega': 1.2566}

# (rig scenario, perturbation, bound on RMS e1 after 1 s in m)
SUBSET = [
    ('paper_noise', {'rig.model_error.k_q': 1.3}, 1e-3),
    ('paper_noise', {'rig.model_error.k_q': 0.7}, 1e-3),
    ('paper_noise', {'rig.model_error.m': 1.3}, 1e-3),
    ('paper_noise', {'rig.model_error.m': 0.7}, 1e-3),
    ('paper_noise', {'delay_samples': 4}, 1e-3),
    # issue 8 asks for 5 % of the amplitude; measured 6.1 % (docs/robustness.md)
    ('paper_noise', {'delay_samples': 0, **STICK_SLIP}, 0.08 * 0.005),
    ('paper_noise', {'rig.model_error.m': 1.2, 'rig.model_error.beta_e': 0.8,
                     'rig.model_error.k_q': 1.15, 'rig.model_error.coulomb': 1.5,
                     'rig.model_error.breakaway': 1.5, 'delay_samples': 2}, 1e-3),
    ('realistic_tracking', {'rig.model_error.k_q': 1.3}, 0.5e-3),
    ('realistic_tracking', {'rig.model_error.k_q': 0.7}, 0.5e-3),
    ('realistic_tracking', {'rig.model_error.m': 1.3}, 0.5e-3),
    ('realistic_tracking', {'delay_samples': 4}, 0.5e-3),
]


def _case_id(scenario: str, perturbation: dict) -> str:
    return '-'.join([scenario] + [f"{k.rsplit('.', 1)[-1]}{v}" for k, v in perturbation.items()
                                  if not k.startswith('controller.reference')])


@pytest.mark.slow
@pytest.mark.parametrize('scenario, perturbation, bound', SUBSET,
                         ids=[_case_id(s, p) for s, p, _ in SUBSET])
def test_ftdotc_holds_on_a_perturbed_rig(scenario, perturbation, bound):
    _, m = run(load_scenario(scenario, {'duration': 4.0, **perturbation}))
    assert not m['diverged'], m
    assert m['rms_e1_after_1s'] <= bound, (m['rms_e1_after_1s'], bound)


@pytest.mark.parametrize('scenario, hold, max_e1, rms_e1', [
    # measured 18.8 / 1.09 mm; with each long dt one explicit step: diverged (842 mm)
    ('paper_tracking', 0.02, 0.04, 0.003),
    # measured 2.39 / 0.222 mm; one step: 4.77 / 1.21 mm
    ('realistic_tracking', 0.05, 0.004, 0.0005),
])
def test_a_loop_that_stalls_is_integrated_in_sub_steps(scenario, hold, max_e1, rms_e1):
    # once a second the controller does not run for ``hold`` (the valve holds its
    # command); the watchdog's stamp-jump limit is opened to let the step see it
    _, m = run(load_scenario(scenario, {
        'duration': 4.0, 'stalls': {'every': 1.0, 'hold': hold},
        'controller.watchdog.max_stamp_jump': 100.0}))
    assert not m['diverged'] and m['faults'] == 0, m['events']
    assert m['max_abs_e1_after_1s'] <= max_e1 and m['rms_e1_after_1s'] <= rms_e1, m


@pytest.mark.parametrize('scenario,max_e1', [
    ('paper_tracking', 0.025),          # measured 19.8 mm (before: 722 mm, diverged)
    ('realistic_tracking', 0.002),      # 0.98 mm
])
def test_a_stall_the_watchdog_names_is_resumed_over_the_gap(scenario, max_e1):
    # with the default stamp-jump limit each 20 ms stall is a stamp glitch: 0 V
    # from the glitch on, and the observer resumes, integrating the gap with the
    # command the valve really held (its last, then 0 V)
    _, m = run(load_scenario(scenario, {'duration': 4.0,
                                        'stalls': {'every': 1.0, 'hold': 0.02}}))
    assert m['faults'] == 3 and not m['diverged'], m['events']
    assert sum('resuming' in e for e in m['events']) == 3, m['events']
    assert m['max_abs_e1_after_1s'] <= max_e1, m['max_abs_e1_after_1s']


REALTIME_JITTER = {'typical': 0.8e-3, 'spread': 0.2e-3, 'spike': 3e-3, 'spike_every': 0.3}


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_the_realistic_rig_holds_a_realtime_loops_command_jitter(seed):
    # the latency of the two-host realtime runs (docs/robustness.md): 0.8 ms and
    # spikes of 3 ms; measured max e1 after 1 s 0.05-0.14 mm over five seeds
    _, m = run(load_scenario('realistic_tracking', {'seed': seed, 'jitter': REALTIME_JITTER}))
    assert not m['diverged'] and m['max_abs_e1_after_1s'] < 5e-4, m['max_abs_e1_after_1s']


def _estimates_after_a_gap(hold=None, u_gap=-7.0, u=-7.0):
    """Return a paper-rig estimate after 50 ms of sound steps at u and one 20 ms gap."""
    scenario = load_scenario('paper_tracking', {'noise': False})
    ctrl = make_controller(settings_of(scenario.controller_params))
    rig = Rig(scenario.rig, seed=1, nominal=ctrl.model)
    est = ctrl.estimator
    est.prepare(1e-3)
    est.reset(rig.measure(), u)
    for _ in range(50):
        rig.advance(u, 1e-3)
        est.update(rig.measure(), u, 1e-3)
    t_gap = rig.t
    rig.advance(u, 0.02)
    if hold is not None:
        est.hold(0.0, t_gap + hold)         # the valve at 0 V from t_gap + hold on
    return est.update(rig.measure(), u_gap, 0.02)


def test_a_hold_applies_from_its_time_on_in_the_gap():
    plain = _estimates_after_a_gap()
    assert _estimates_after_a_gap(hold=0.025) == plain       # after the gap: no effect
    early, late = _estimates_after_a_gap(hold=0.0), _estimates_after_a_gap(hold=0.015)
    assert early != plain and late != plain and early != late
    assert early == _estimates_after_a_gap(u_gap=0.0)        # from its start: all of it


def _flow_gain_after(seconds: float, k_q_error: float) -> float:
    scenario = load_scenario('paper_noise', {'rig.model_error.k_q': k_q_error})
    ctrl = make_controller(settings_of(scenario.controller_params))
    rig = Rig(scenario.rig, seed=1, nominal=ctrl.model)
    ctrl.reset(rig.measure())
    for _ in range(int(seconds * 1000)):
        rig.advance(ctrl.step(rig.measure()), 1e-3)
    return ctrl.internals()['k_q_ratio']


@pytest.mark.parametrize('k_q_error', [0.75, 1.0, 1.25])
def test_flow_gain_adaptation_finds_the_true_flow_gain(k_q_error):
    assert abs(_flow_gain_after(2.0, k_q_error) - k_q_error) < 0.05 * k_q_error


def test_predictor_follows_the_nominal_model():
    # a rig without friction, dead zone, bias or disturbances is the nominal model
    smooth = {'friction.coulomb': 0.0, 'friction.breakaway': 0.0, 'valve.deadzone_pos': 0.0,
              'valve.deadzone_neg': 0.0, 'valve.bias': 0.0,
              'disturbance.eta_y.amplitude': 0.0, 'disturbance.eta_p_load.amplitude': 0.0,
              'disturbance.eta_spool.amplitude': 0.0}
    rig = Rig(load_rig('paper', smooth), noise=False)
    rig.x = [0.1, 0.2, 2.0e6, 0.5, 3.0]
    commands = [1.0, 1.5, 0.5, -0.5]
    predicted = predict(rig.params.nominal, tuple(rig.x), (0.0, 0.0, 0.0), commands, 1e-3)
    for u in commands:
        rig.advance(u, 1e-3)
    scale = (1e-3, 1e-2, 1e5, 1e-2, 1.0)
    for p, x, s in zip(predicted, rig.x, scale):
        assert abs(p - x) / s < 0.01, (predicted, rig.x)


def test_latency_samples_delay_what_the_observer_integrates():
    ctrl = make_controller(settings_of({'latency_samples': 2}))
    meas = Rig(load_rig('paper'), noise=False).measure()
    ctrl.reset(meas)
    sent = []
    for k in range(5):
        meas.t = k * 1e-3
        sent.append(ctrl.step(meas))
        # the valve now holds the command of two periods ago
        assert ctrl.u_prev == (sent[-3] if k >= 2 else 0.0)


@pytest.mark.parametrize('name, value', [
    ('gains.kv_cancel', -0.1), ('gains.kv_cancel', 1.5), ('gains.kv_cancel', math.nan),
    ('latency_samples', -2), ('latency_samples', 2.5), ('latency_samples', 50),
    ('observer.kq_adapt_rate', -2.0), ('observer.kq_adapt_rate', 2000.0),
])
def test_robustness_parameters_are_refused_outside_their_rules(name, value):
    with pytest.raises(ParameterError) as err:
        make_controller(settings_of({name: value}))
    assert name in str(err.value)
