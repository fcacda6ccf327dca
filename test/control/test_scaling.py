# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""Scaled defaults (control/scaling.py, docs/derivation.md 11) and the built-in rigs."""

import math
from pathlib import Path

import pytest

from eha_control.control import fields, scaling
from eha_control.control.controllers import make_controller
from eha_control.control.param_files import load_params_file
from eha_control.control.params import (DEFAULT_PARAMS, flat, ParameterError, settings_of,
                                        validate)
from eha_control.studies.robustness import builtin_rigs
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run

CONFIG = Path(__file__).resolve().parents[2] / 'config'
NEW_RIGS = ('servo_small', 'test_bench', 'press_heavy', 'low_pressure')


def _scenario_of(rig: str) -> str:
    return {'paper': 'paper_noise', 'realistic': 'realistic_tracking'}.get(rig, f'{rig}_tracking')


def test_the_paper_rig_keeps_its_hand_searched_set_and_rules_36():
    derived = validate(dict(DEFAULT_PARAMS))          # the default model is the paper rig's
    tuned = load_params_file(CONFIG / 'tuned' / 'paper.yaml')
    for name in scaling.SCALED:
        if name != 'limits.command_rate':    # not a gain of that set: it ran unlimited
            assert derived[name] == pytest.approx(tuned[name], rel=1e-9), name
    # the command's rate limit: RATE_SHARE u_max/s per rad/s of the valve (152 rad/s)
    assert derived['limits.command_rate'] == pytest.approx(30.4)
    assert validate({**DEFAULT_PARAMS, 'controller': 'identification'})[
        'limits.command_rate'] == scaling.RATE_UNLIMITED      # the dither is not limited
    g = {k[len('gains.'):]: v for k, v in derived.items() if k.startswith('gains.')}
    b_m = derived['model.b'] / derived['model.m']
    assert g['a1'] > 1.0 / g['tau'] and g['a2'] > 1.0 / g['tau'] - b_m   # (36)
    assert g['a3'] > 1.0 / g['tau']          # kv_cancel < 1 (derivation 10.2)
    assert all(g[k] > 0.0 for k in ('a1', 'a2', 'a3', 'a4', 'a5', 'theta2', 'theta3', 'theta5'))


@pytest.mark.parametrize('rig', builtin_rigs())
def test_every_built_in_rigs_scaled_set_obeys_every_rule(rig):
    params = load_scenario(_scenario_of(rig)).controller_params
    assert all(params[n] == fields.FROM_MODEL for n in scaling.SCALED)
    derived = validate(dict(params))           # raises ParameterError on a broken rule
    assert not scaling.from_model(derived)
    assert derived['gains.a1'] * derived['gains.tau'] == pytest.approx(1.05)
    nyquist = math.pi * derived['rate_hz']
    assert all(derived[f'observer.{w}'] < nyquist
               for w in ('filter_omega', 'omega_pos', 'omega_spool'))


# the power of the time scale s each scaled parameter carries, from its unit
# (docs/derivation.md 11): a rig whose every frequency is s times the paper's
# (masses / s^2, k_q and the rate x s, b / s) gets every gain scaled by s^k
_TIME_POWER = {
    'gains.tau': -1, 'gains.delta_t': -1, 'gains.theta2': 2, 'gains.theta3': 1,
    'gains.theta5': 2, 'gains.phi2': 1, 'gains.phi3': 0, 'gains.phi5': 1, 'gains.c23': -2,
    'gains.c34': 0, 'gains.c45': 2, 'gains.dz_width': 0, 'latency_samples': 0,
    'observer.beta2': 2 - 0.6, 'observer.beta3': 1, 'observer.beta5': 2 - 0.6,
    'observer.lambda2': 2, 'observer.lambda3': 1.5, 'observer.lambda5': 2,
}


@pytest.mark.parametrize('s', [0.5, 2.0, 3.7])
def test_a_rig_faster_by_a_similarity_transform_scales_every_gain_by_its_unit(s):
    base = dict(DEFAULT_PARAMS)
    fast = {**base, 'model.m': base['model.m'] / s ** 2,
            'model.omega_v': base['model.omega_v'] * s, 'model.k_q': base['model.k_q'] * s,
            'model.b': base['model.b'] / s, 'rate_hz': base['rate_hz'] * s}
    slow, quick = scaling.resolve(base), scaling.resolve(fast)
    for name in scaling.SCALED:
        k = _TIME_POWER.get(name, 1)            # every other one is a rate (1/s)
        assert quick[name] == pytest.approx(slow[name] * s ** k, rel=1e-9), name


def test_pressure_noise_above_the_budget_slows_the_velocity_stage_in_proportion():
    params = load_scenario('realistic_tracking').controller_params
    one = scaling.resolve(params)
    two = scaling.resolve({**params, 'sensors.sigma_p_load': 2.0 * params['sensors.sigma_p_load']})
    assert scaling.scales(params).noise > 1.0
    assert two['gains.a2'] == pytest.approx(max(one['gains.a2'] / 2.0, 2.0 * one['gains.a1']))
    assert two['gains.a5'] == pytest.approx(one['gains.a5'] / math.sqrt(2.0))
    assert two['gains.a1'] == one['gains.a1']           # the outer loop is not noise-limited


def test_explicit_gains_override_one_by_one_and_the_set_is_named():
    params = {**DEFAULT_PARAMS, 'gains.a2': 41.8}
    derived = flat(make_controller(settings_of(params)).settings)
    assert derived['gains.a2'] == 41.8
    assert derived['gains.a4'] == pytest.approx(23.0)
    assert 'except 1 explicit: gains.a2' in scaling.describe(params)
    assert 'scaled defaults from the model' in scaling.describe(DEFAULT_PARAMS)
    tuned = {**DEFAULT_PARAMS, **load_params_file(CONFIG / 'tuned' / 'realistic.yaml')}
    assert scaling.describe(tuned).startswith('gains: explicit (absolute) set')


@pytest.mark.parametrize('name, value, rule', [
    ('gains.a2', -0.5, 'a2 > 0 (36)'),                  # only -1 asks for the model
    ('latency_samples', -2, '0 <= latency_samples <= 20'),
    ('sensors.sigma_p_load', 0.0, 'must be > 0'),
])
def test_a_negative_value_other_than_from_model_is_refused(name, value, rule):
    with pytest.raises(ParameterError) as info:
        make_controller(settings_of({**DEFAULT_PARAMS, name: value}))
    assert info.value.name == name and rule in str(info.value)


def test_the_latency_predictor_looks_no_further_than_the_rig_allows():
    assert validate(dict(DEFAULT_PARAMS))['latency_samples'] == 3
    servo = load_scenario('servo_small_tracking').controller_params
    assert scaling.resolve(servo)['latency_samples'] == 1        # 950 rad/s valve at 1 kHz
    assert scaling.resolve({**servo, 'rate_hz': 4000.0})['latency_samples'] == 3


def test_the_new_rigs_span_the_issues_ranges():
    rigs = [load_scenario(_scenario_of(r)).rig.nominal for r in builtin_rigs()]

    def span(values):
        return max(values) / min(values)
    assert len(NEW_RIGS) >= 4 and set(NEW_RIGS) <= set(builtin_rigs())
    assert span([m.m for m in rigs]) >= 10.0
    assert span([math.sqrt(2 * m.beta_e * m.A_p ** 2 / (m.V0 * m.m)) for m in rigs]) >= 5.0
    assert span([m.omega_v for m in rigs]) >= 3.0
    assert span([m.P_s for m in rigs]) >= 2.0
    # valve flow at full opening (10 V) and no load
    assert span([m.k_q * m.k_e * 10.0 * math.sqrt(m.P_s) for m in rigs]) >= 10.0


def _metrics(scenario: str, controller: str, duration: float) -> dict:
    sc = load_scenario(scenario, {'duration': duration})
    return run(sc, controller=controller)[1]


@pytest.mark.slow
@pytest.mark.parametrize('rig', builtin_rigs())
def test_every_built_in_rig_tracks_with_the_scaled_defaults_and_beats_pid(rig):
    # 4 s of each rig's tracking scenario (noise on where the rig has it); the 10 s
    # numbers are in docs/derivation.md 11
    scenario = {'paper': 'paper_tracking'}.get(rig, _scenario_of(rig))
    amplitude = load_scenario(scenario).controller_params['reference.amplitude']
    ft, pid = _metrics(scenario, 'ftdotc', 4.0), _metrics(scenario, 'pid', 4.0)
    assert not ft['diverged'] and ft['finite']
    assert ft['rms_e1_after_1s'] <= 0.01 * amplitude
    assert ft['u_tv'] * 10.0 / 4.0 <= 1500.0             # V per 10 s
    assert ft['rms_e1_after_1s'] <= pid['rms_e1_after_1s']


def test_the_command_rate_limit_holds_test_bench_where_one_spike_threw_it_off():
    # a combined box variant (Monte Carlo mc015 of the tuning box, rounded): latency
    # 4 samples, k_q x1.25, friction x1.1, dead zone x1.3, noise x1.7.  Unlimited, single
    # saturated samples at the reversals throw the piston mm off; at the scaled limit
    # (0.2 omega_vc = 61 u_max/s) it tracks within 2 % of the 30 mm amplitude
    errors = {'m': 0.79, 'beta_e': 0.94, 'k_q': 1.25, 'omega_v': 0.73, 'b': 2.56,
              'coulomb': 1.12, 'breakaway': 1.12, 'deadzone': 1.33, 'bias': 0.02,
              'noise': 1.73}
    base = {**{f'rig.model_error.{k}': v for k, v in errors.items()},
            'delay_samples': 4, 'duration': 6.0}
    limited = run(load_scenario('test_bench_tracking', base))[1]
    unlimited = run(load_scenario('test_bench_tracking', {
        **base, 'controller.limits.command_rate': scaling.RATE_UNLIMITED}))[1]
    assert validate(dict(load_scenario('test_bench_tracking').controller_params))[
        'limits.command_rate'] == pytest.approx(0.2 * 304.0)
    assert not limited['diverged'] and limited['rms_e1_after_1s'] < 0.6e-3
    assert unlimited['rms_e1_after_1s'] > 4.0 * limited['rms_e1_after_1s']
