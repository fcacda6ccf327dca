# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
eha identify and the identification experiment, on simulated rigs whose truth is known.

Each perturbed rig runs the ``identification`` scenario offline (noise on),
recorded as a real MCAP bag of the topic contract; ``eha identify`` reads
only y, P_L, v_e, u back from it.  The identified model then runs FT-DOTC.
"""

import dataclasses
import contextlib
import io
import json
import math

import numpy as np
import pytest

from eha_control.bag.synth import write_run_bag
from eha_control.cli import main
from eha_control.control.excitation import DONE, Excitation
from eha_control.control.param_files import load_params_file
from eha_control.control.params import DEFAULT_PARAMS, merged, ParameterError, typed, validate
from eha_control.identification.data import load_record
from eha_control.identification.model_file import MODEL_KEYS
from eha_control.options import params_overrides
from eha_sim.params import load_rig
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run

# two true rigs inside the robustness box (config/robustness.yaml), far from the
# nominal model in opposite directions
RIGS = {
    'heavy_soft': {'m': 1.2, 'beta_e': 0.8, 'k_q': 1.15, 'omega_v': 0.85, 'coulomb': 1.5,
                   'breakaway': 1.5, 'deadzone': 1.3, 'bias': 1.5},
    'light_stiff': {'m': 0.8, 'beta_e': 1.25, 'k_q': 0.85, 'omega_v': 1.2, 'coulomb': 0.7,
                    'breakaway': 0.7, 'deadzone': 0.7, 'bias': 0.5},
}
DURATION = 36.0          # s of identification experiment per rig: every level once
LOOSE = ('deadzone_pos', 'deadzone_neg', 'coulomb', 'breakaway', 'b')   # 15 %, else 5 %


def rig_overrides(errors):
    return {f'rig.model_error.{k}': v for k, v in errors.items()}


def truth(scenario):
    """Return the true rig's values under the names eha identify estimates."""
    p, v, f = scenario.rig.plant, scenario.rig.valve, scenario.rig.friction
    return {'m': p.m, 'beta_e': p.beta_e, 'k_e': p.k_e, 'omega_v': p.omega_v,
            'zeta_v': p.zeta_v, 'b': p.b, 'k_q_pos': p.k_q, 'k_q_neg': p.k_q,
            'deadzone_pos': v.deadzone_pos, 'deadzone_neg': v.deadzone_neg, 'bias': v.bias,
            'coulomb': f.coulomb, 'breakaway': f.breakaway}


def identify_cli(*args):
    """Run ``eha identify ... --json`` in this process; return (exit code, record)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(['identify', *map(str, args), '--json'])
    return rc, json.loads(out.getvalue()) if rc == 0 else None


def record_bag(tmp, name, overrides):
    scenario = load_scenario('identification', overrides)
    traj, _ = run(scenario)
    bag = tmp / name
    write_run_bag(traj, scenario, bag)
    return scenario, traj, bag


@pytest.fixture(scope='module', params=sorted(RIGS))
def identified(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(request.param)
    scenario, _, bag = record_bag(tmp, 'bag', {**rig_overrides(RIGS[request.param]),
                                               'duration': DURATION,
                                               'seed': 1 + sorted(RIGS).index(request.param)})
    rc, result = identify_cli(bag, '--out', tmp / 'model.yaml')
    assert rc == 0
    return request.param, scenario, tmp, result


def test_each_identified_parameter_is_within_its_tolerance(identified):
    name, scenario, _, result = identified
    true = truth(scenario)
    for key, e in result['estimates'].items():
        if not e['identified']:
            # only viscous friction may stay unresolved here: b v is at most 200 N
            # at these velocities, against 300-750 N of Coulomb friction
            assert key == 'b' and 'does not determine' in e['why'], (name, key, e)
            assert e['value'] == e['prior'] and e['sigma'] >= e['prior']
            continue
        tolerance = 0.15 if key in LOOSE else 0.05
        error = e['value'] / true[key] - 1.0
        assert abs(error) <= tolerance, (name, key, e['value'], true[key])
        assert 0.0 < e['sigma'] < abs(e['value']), (name, key, e)
    # the perturbed ones moved off the prior (the fit did something)
    for key in ('m', 'beta_e', 'k_q_pos', 'omega_v', 'deadzone_pos'):
        assert abs(result['estimates'][key]['value'] / result['estimates'][key]['prior']
                   - 1.0) > 0.1, (name, key)
    q = result['nrmse']
    assert q['free_run']['spool'] < 0.05 and q['free_run']['y'] < 0.05, q


def test_ftdotc_with_the_identified_model_tracks_as_with_the_true_one(identified):
    name, scenario, tmp, _ = identified
    rig = rig_overrides(RIGS[name])
    base = {**rig, 'duration': 4.0}
    true = truth(scenario)
    true_model = {f'controller.model.{k}': true[k] for k in
                  ('m', 'beta_e', 'k_e', 'omega_v', 'zeta_v', 'b', 'deadzone_pos',
                   'deadzone_neg')}
    true_model['controller.model.k_q'] = true['k_q_pos']
    _, with_true = run(load_scenario('realistic_tracking', {**base, **true_model}))
    _, with_identified = run(load_scenario(
        'realistic_tracking', {**params_overrides(tmp / 'model.yaml'), **base}))
    assert not with_true['diverged'] and not with_identified['diverged']
    ratio = with_identified['rms_e1_after_1s'] / with_true['rms_e1_after_1s']
    assert abs(ratio - 1.0) <= 0.2, (name, ratio)


def test_the_files_are_what_the_node_and_the_simulator_read(identified):
    _, scenario, tmp, result = identified
    params = load_params_file(tmp / 'model.yaml')
    assert {k for k in params if k.startswith('model.')} == {'model.' + k for k in MODEL_KEYS} \
        == {k for k in DEFAULT_PARAMS if k.startswith('model.')}
    # the plausible window is the recorded rig's stroke, not the defaults' +-2 m
    stroke = scenario.rig.stroke
    half = 0.5 * (stroke.y_max - stroke.y_min)
    assert set(params) - {'model.' + k for k in MODEL_KEYS} == {
        'limits.position_min', 'limits.position_max'}
    assert params['limits.position_min'] == pytest.approx(stroke.y_min - 0.05 * half)
    assert params['limits.position_max'] == pytest.approx(stroke.y_max + 0.05 * half)
    validate(merged(params))
    text = (tmp / 'model.yaml').read_text()
    assert 'bag' in text and '1-sigma' in text and 'NRMSE' in text
    k_q = [result['estimates'][k]['value'] for k in ('k_q_pos', 'k_q_neg')]
    assert params['model.k_q'] == pytest.approx(np.mean(k_q))
    rig = load_rig(str(tmp / 'model_rig.yaml'))
    assert rig.plant.m == pytest.approx(params['model.m'])
    assert rig.valve.bias == pytest.approx(result['estimates']['bias']['value'])
    assert rig.friction.coulomb == pytest.approx(result['estimates']['coulomb']['value'])
    assert rig.noise.sigma()[0] == pytest.approx(result['noise_sigma']['y'])
    assert json.loads((tmp / 'model.json').read_text())['estimates'] == result['estimates']
    assert (tmp / 'model.png').read_bytes()[:4] == b'\x89PNG'


def test_the_experiment_keeps_its_window_and_its_command_limit():
    scenario = load_scenario('identification', {
        'duration': 6.0, 'controller.identification.y_min': -0.01,
        'controller.identification.y_max': 0.01, 'controller.identification.u_limit': 3.0,
        'controller.identification.levels': [3.0, -3.0]})
    traj, _ = run(scenario)
    u, y = traj['u'], traj['y_meas']
    assert np.abs(u).max() <= 3.0 + 1e-12
    assert np.all(u[y > 0.01] <= 0.0) and np.all(u[y < -0.01] >= 0.0)
    assert np.abs(traj['y']).max() < 0.02         # the reference asks for 0.08 m
    assert np.abs(u).max() == pytest.approx(3.0)  # and the limit was reached
    for key, value, rule in (('identification.u_limit', 0.0, '> 0'),
                             ('identification.levels', [1.0, 12.0], 'u_limit'),
                             ('identification.y_max', -0.5, 'y_min')):
        with pytest.raises(ParameterError, match=rule):
            validate(merged({'controller': 'identification', key: value}))


def test_no_excitation_names_each_parameter_and_keeps_its_prior(tmp_path):
    _, _, bag = record_bag(tmp_path, 'still', {
        'duration': 3.0, 'controller.reference.type': 'zero',
        'controller.identification.dither_amplitude': 0.0,
        'controller.identification.levels': [0.0]})
    rc, result = identify_cli(bag, '--out', tmp_path / 'model.yaml')
    assert rc == 0
    est = result['estimates']
    # a spool at rest still gives its bias (v_e = k_e u + v_e0 with u ~ 0), fitted
    # with k_e, omega_v, zeta_v at their priors
    bias = est.pop('bias')
    assert bias['identified'] and 'k_e' in bias['source']
    assert bias['value'] == pytest.approx(0.05, rel=0.05)
    for key in est:
        assert not est[key]['identified'], key
        assert est[key]['value'] == est[key]['prior'] and est[key]['sigma'] > 0
    assert 'the excitation does not determine it' in est['omega_v']['why']
    assert 'spool open in the positive direction' in est['k_q_pos']['why']
    assert 'negative direction' in est['deadzone_neg']['why']
    assert 'piston moving' in est['m']['why']
    assert sum('not identified' in line for line in result['report']) == len(est)  # all but bias
    text = (tmp_path / 'model.yaml').read_text()
    assert text.count('NOT IDENTIFIED') == len(est)


def test_saturated_and_stroke_end_samples_are_excluded_and_counted(tmp_path):
    # two holds at the valve's +-10 V within 6 s (no dither: the loop stays below);
    # at 0.15 m/s a hold may end at the stroke window, where the loop pulls back
    # at the limit too (the same segment)
    _, _, bag = record_bag(tmp_path, 'saturated', {
        'duration': 6.0, 'controller.identification.dither_amplitude': 0.0,
        'controller.identification.u_limit': 10.0,
        'controller.identification.levels': [10.0, -10.0]})
    rec = load_record(bag)
    segments, samples = rec.excluded['saturated']
    # the runs at the limit in the recorded command (the rate limit may split a hold)
    at_limit = np.abs(rec.u) >= 10.0 * (1 - 1e-9)     # as eha identify counts it
    runs = int(np.count_nonzero(np.diff(at_limit.astype(int)) == 1) + at_limit[0])
    assert segments == runs >= 2 and samples == int(np.count_nonzero(at_limit)) > 801
    assert not rec.valid[at_limit].any()
    assert f'excluded saturated: {runs} segment(s), ' in '\n'.join(rec.report)
    # end stops at 0.05 m inside the reference's 0.08 m
    _, _, bag = record_bag(tmp_path, 'stroke', {'duration': 4.0, 'rig.stroke.y_max': 0.05})
    rec = load_record(bag)
    assert 'saturated' not in rec.excluded
    segments, samples = rec.excluded['stroke end']
    at_stop = rec.y >= 0.05 - 0.005
    assert segments >= 1 and samples == int(at_stop.sum()) > 100
    assert not rec.valid[at_stop].any() and rec.valid[~at_stop].mean() > 0.99


def _contract_bag(path, stamps_ns, traj):
    """Write a bag of the four contract topics, received in order, stamped as given."""
    from eha_control import contract
    from eha_control.bag.cdr import encode_fluid_pressure
    from eha_control.bag.synth import JointStateTemplate
    from eha_control.bag.writer import BagWriter

    piston, spool = JointStateTemplate(['piston']), JointStateTemplate(['spool'])
    valve = JointStateTemplate(['valve'], kind='effort')
    topics = (contract.PISTON, contract.LOAD_PRESSURE, contract.SPOOL, contract.VALVE_COMMAND)
    names = [contract.topic('/eha', n) for n in topics]
    with BagWriter(path) as w:
        for name, typ in zip(names, (contract.JOINT_STATE, contract.FLUID_PRESSURE,
                                     contract.JOINT_STATE, contract.JOINT_STATE)):
            w.add_topic(name, typ)
        for k, st in enumerate(stamps_ns):
            received = 1_000_000 * k + 50_000       # in order, whatever the stamps say
            w.write(names[0], received, piston.encode(st, (traj['y_meas'][k],)))
            w.write(names[1], received, encode_fluid_pressure(st, traj['p_load_meas'][k]))
            w.write(names[2], received, spool.encode(st, (traj['spool_meas'][k],)))
            w.write(names[3], received + 300_000, valve.encode(st, (traj['u'][k],)))


def test_stamps_that_go_backwards_and_gaps_are_reported_and_split(tmp_path):
    traj, _ = run(load_scenario('identification', {'duration': 2.0}))
    stamps = np.round(traj['t'] * 1e9).astype(np.int64)
    stamps[[700, 701]] = stamps[[701, 700]]                     # one stamp back
    stamps[1200:] += 50_000_000                                 # 50 ms lost
    _contract_bag(tmp_path / 'b', stamps, traj)
    rec = load_record(tmp_path / 'b')
    text = '\n'.join(rec.report)
    assert '/eha/piston: 1 non-monotonic stamp(s) (first at message 701' in text
    assert '/eha/valve_command: 1 non-monotonic stamp(s)' in text
    assert '1 gap(s) in the stamps of /eha/piston (longest 0.0510 s at 1.1990 s' in text
    assert [b - a for a, b in rec.pieces] == [1200, len(stamps) - 1200]
    assert np.all(np.diff(rec.t) > 0)
    # ordered by stamp: the swapped samples are back in place
    assert rec.y[700] == traj['y_meas'][701] and rec.y[701] == traj['y_meas'][700]


def test_plan_writes_the_experiment_for_ftdotc_node(tmp_path):
    assert main(['identify', '--plan', str(tmp_path / 'plan.yaml'),
                 '--set', 'controller.identification.u_limit=9.8']) == 0
    params = load_params_file(tmp_path / 'plan.yaml')
    assert params['controller'] == 'identification'
    assert params['identification.u_limit'] == 9.8
    validate(merged(params))
    assert math.isfinite(params['identification.y_max'])


def test_plan_derives_window_levels_and_duration_from_the_rigs_stroke_and_range(tmp_path):
    # the README's step 2 (u_limit 6 V) runs: the openings scale to the limit
    assert main(['identify', '--plan', str(tmp_path / 'u6.yaml'),
                 '--set', 'controller.identification.u_limit=6']) == 0
    six = load_params_file(tmp_path / 'u6.yaml')
    top = max(abs(x) for x in six['identification.levels'])
    assert top == pytest.approx(9.0 * 6 / 9.5, abs=1e-4)
    assert (six['limits.position_min'], six['limits.position_max']) == pytest.approx(
        (-0.315, 0.315))                              # realistic: +-0.3 m stops, not +-2 m
    # a rig of another scale: its stroke (+-50 mm) and command range set the plan
    assert main(['identify', '--plan', str(tmp_path / 'servo.yaml'), '--set', 'rig=servo_small',
                 '--set', 'controller.identification.period=2.5']) == 0
    p = load_params_file(tmp_path / 'servo.yaml')
    validate(merged(p))
    assert -0.05 < p['identification.y_min'] < p['identification.y_max'] < 0.05
    assert p['identification.y_max'] == pytest.approx(0.05 * 2 / 3)
    assert p['reference.amplitude'] < p['identification.y_max']
    assert max(abs(x) for x in p['identification.levels']) <= p['identification.u_limit'] <= 10
    assert p['identification.period'] == 2.5            # --set wins over the derivation
    text = (tmp_path / 'servo.yaml').read_text()
    assert '(derived from the rig\'s stroke and command range unless --set)' in text
    assert '(34 s)' in text                       # one period per opening and 4 s
    assert 'It ends by itself at 30 s' in text


@pytest.mark.parametrize('item, rule', [
    ('cycles=abc', "identification.cycles = 'abc' violates the rule: must be an integer"),
    ('period=abc', "identification.period = 'abc' violates the rule: must be a number"),
    ('period=.inf', 'identification.period = inf violates the rule: must be finite'),
])
def test_plan_refuses_a_value_that_is_not_a_number_naming_the_parameter(tmp_path, capsys, item,
                                                                        rule):
    # the plan's duration is derived from period and cycles: a bad value reached int()
    # or float() there and was refused without its name ("invalid literal for int()")
    plan = tmp_path / 'plan.yaml'
    assert main(['identify', '--plan', str(plan), '--set',
                 f'controller.identification.{item}']) == 2
    assert rule in capsys.readouterr().err and not plan.exists()


def test_plan_duration_follows_the_levels_given(tmp_path):
    # two openings of 3 s: the experiment ends at 6 s, the run 4 s later (was 12 openings')
    plan = tmp_path / 'two.yaml'
    assert main(['identify', '--plan', str(plan), '--set',
                 'controller.identification.levels=[2.0, -2.0]']) == 0
    text = plan.read_text()
    assert '(10 s)' in text and 'It ends by itself at 6 s' in text


def test_a_sign_the_model_contradicts_is_refused_before_any_fit(tmp_path, monkeypatch):
    from eha_control.identification import data
    from eha_control.identification.polarity import check_signs

    scenario, traj, bag = record_bag(tmp_path, 'bag', {'duration': 8.0})
    g = {k: np.asarray(traj[k]) for k in ('t', 'y_meas', 'p_load_meas', 'spool_meas', 'u')}
    good = check_signs(g['t'], g['y_meas'], g['p_load_meas'], g['spool_meas'], g['u'])
    assert not good.problems() and not good.unexcited()
    flipped = check_signs(g['t'], g['y_meas'], -g['p_load_meas'], g['spool_meas'], g['u'])
    assert len(flipped.problems()) == 1 and 'load pressure' in flipped.problems()[0]
    # a piston sensor mounted the other way: eha identify stops, naming it
    load = data.load_record
    monkeypatch.setattr(data, 'load_record', lambda path: dataclasses.replace(
        load(path), y=-load(path).y))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(['identify', str(bag), '--out', str(tmp_path / 'model.yaml')]) == 2
    assert 'the sign check refuses to identify' in err.getvalue()
    assert 'io.piston.scale' in err.getvalue() and not (tmp_path / 'model.yaml').exists()


def test_the_experiment_ends_by_itself_and_then_holds_the_piston():
    # two openings of 1 s periods: one pass (cycles = 1, the default) ends at 2 s
    sets = {'controller.identification.levels': [3.0, -3.0],
            'controller.identification.period': 1.0, 'controller.identification.hold': 0.3}
    g = load_scenario('identification', sets).controller_params
    ex = Excitation(typed(g).identification, 1.0)
    assert ex.end_time == pytest.approx(2.0)
    assert g['identification.cycles'] == 1
    traj, metrics = run(load_scenario('identification', {**sets, 'duration': 4.0}))
    t, u, y = traj['t'], traj['u'], traj['y']
    before, after = (t > 0.2) & (t < 1.9), t > 2.5
    tv = [np.abs(np.diff(u[k])).sum() / (t[k][-1] - t[k][0]) for k in (before, after)]
    assert tv[1] < 0.1 * tv[0]          # no dither after the end (V/s; the loop on noise)
    assert np.abs(u[after]).max() < 0.5           # no opening either: only the loop
    assert np.ptp(y[after]) < 2e-3                # and the piston stays where it was
    assert np.allclose(u[(t > 0.75) & (t < 0.95)], 3.0)    # the openings ran before it
    assert np.allclose(u[(t > 1.75) & (t < 1.95)], -3.0)
    # cycles = 0: the experiment never ends
    forever = Excitation(dataclasses.replace(ex.g, cycles=0), 1.0)
    assert forever.end_time == math.inf
    forever.reset(0.0)
    assert forever.compute(0.0, (0.0,) * 5, 100.0, 1e-3)[2] != DONE
    ex.reset(0.0)
    assert ex.compute(0.0, (0.0,) * 5, 2.0, 1e-3)[2] == DONE
