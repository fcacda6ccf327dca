# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Closed-loop acceptance: the paper's scenarios with FT-DOTC in output feedback.

Bounds (issue 2): on paper_tracking the position error stays inside +-5 mm from
0.5 s on with RMS <= 1 mm over [1 s, 10 s], and the velocity error inside
+-0.05 m/s from 1 s on; paper_noise within three times those bounds.
"""

import functools

import numpy as np
import pytest

from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run


@functools.lru_cache(maxsize=None)
def simulate(name, controller=None, **overrides):
    return run(load_scenario(name, overrides), controller=controller)


def tracking_errors(traj):
    t = traj['t']
    e1 = traj['y'] - traj['y_ref']
    e2 = traj['v'] - traj['v_ref']
    return (float(np.max(np.abs(e1[t >= 0.5]))),
            float(np.sqrt(np.mean(e1[t >= 1.0] ** 2))),
            float(np.max(np.abs(e2[t >= 1.0]))))


@pytest.mark.slow
@pytest.mark.parametrize('name, factor', [('paper_tracking', 1.0), ('paper_noise', 3.0)])
def test_ftdotc_output_feedback_meets_the_tracking_bounds(name, factor):
    traj, metrics = simulate(name)
    assert metrics['finite'] and metrics['mode'] == 'output_feedback'
    e1_max, e1_rms, e2_max = tracking_errors(traj)
    assert e1_max <= factor * 5e-3
    assert e1_rms <= factor * 1e-3
    assert e2_max <= factor * 0.05
    assert metrics['t_conv_e1'] < 0.5 and metrics['J'] < 0.1


@pytest.mark.slow
def test_metrics_json_agrees_with_the_trajectory():
    traj, metrics = simulate('paper_tracking')
    e1 = traj['y'] - traj['y_ref']
    e2 = traj['v'] - traj['v_ref']
    assert metrics['rms_e1'] == pytest.approx(np.sqrt(np.mean(e1 ** 2)))
    assert metrics['rms_e2'] == pytest.approx(np.sqrt(np.mean(e2 ** 2)))
    assert metrics['J'] == pytest.approx(np.hypot(metrics['rms_e1'], metrics['rms_e2']))
    assert metrics['u_tv'] == pytest.approx(np.sum(np.abs(np.diff(traj['u']))))


@pytest.mark.slow
def test_paper_observer_estimates_enter_and_stay_in_their_bands():
    traj, metrics = simulate('paper_observer')
    assert np.all(traj['u'] == pytest.approx(2.0 * np.sin(np.pi * traj['t'])))
    # Delta_5 (spool bias + disturbance) converges in finite time and stays
    assert metrics['t_conv_d5'] < 0.05
    # Delta_3 (the whole dead-zone effect here) never leaves 10 % of its peak
    assert metrics['t_conv_d3'] < 0.05
    # Delta_2 (friction) is tracked except at the friction reversals
    assert metrics['inband_d2'] > 0.95
    assert metrics['rmse_d2'] < 0.15 * metrics['band_d2'] / 0.1


@pytest.mark.slow
def test_full_state_mode_checks_law_and_observer_in_isolation():
    # the true states, and the truth about latency (the simulator has none): an
    # observer with exact derivatives books a wrongly assumed latency at once
    traj, metrics = simulate('paper_tracking', mode='full_state',
                             **{'controller.latency_samples': 0})
    assert metrics['mode'] == 'full_state'
    e1_max, e1_rms, e2_max = tracking_errors(traj)
    assert e1_max < 2e-3 and e1_rms < 5e-4 and e2_max < 0.05
    assert metrics['rmse_d2'] < 0.1


@pytest.mark.slow
def test_lemma1_with_known_bounds_tracks_to_its_bound():
    traj, metrics = simulate('paper_tracking', 'lemma1')
    e1_max, e1_rms, _ = tracking_errors(traj)
    assert metrics['finite'] and e1_max < 0.015 and e1_rms < 0.006
    assert np.all(traj['d2_hat'] == 0.0)     # no observer in Lemma 1


@pytest.mark.slow
def test_realistic_rig_tracks_within_the_valve_range():
    traj, metrics = simulate('realistic_tracking')
    assert metrics['finite'] and np.max(np.abs(traj['u'])) <= 10.0
    e1_max, e1_rms, _ = tracking_errors(traj)
    assert e1_max < 5e-3 and e1_rms < 1e-3


@pytest.mark.slow
def test_same_seed_same_trajectory_other_seed_other_noise():
    a, _ = simulate('paper_noise', duration=2.0)
    b, _ = run(load_scenario('paper_noise', {'duration': 2.0}))
    c, _ = simulate('paper_noise', duration=2.0, seed=7)
    for name in ('y', 'u', 'd2_hat', 'v_hat'):
        assert np.array_equal(a[name], b[name])
    assert not np.array_equal(a['u'], c['u'])


def test_saturation_keeps_the_command_in_range():
    traj, _ = simulate('realistic_tracking', duration=1.0)
    assert np.max(np.abs(traj['u'])) <= 10.0
    assert np.max(np.abs(traj['u_unsat'])) >= np.max(np.abs(traj['u']))


@pytest.mark.slow
def test_loop_latency_untold_diverges_default_holds_zero_to_four():
    """Latency: the controller told nothing diverges at 3 samples, the default holds 0-4 (10.1)."""
    _, untold = simulate('paper_noise', delay_samples=3, **{'controller.latency_samples': 0})
    assert untold['diverged']
    for delay in (0, 4):
        _, told = simulate('paper_noise', delay_samples=delay)
        assert not told['diverged'] and told['rms_e1_after_1s'] < 1e-3, (delay, told)
    with pytest.raises(ValueError, match='delay_samples = -1'):
        load_scenario('paper_tracking', {'delay_samples': -1})


def test_jitter_without_spread_is_a_fixed_delay_and_bad_jitter_is_refused():
    # every command 0.5 ms late: the valve takes it at the next period, one sample
    fixed = load_scenario('realistic_tracking', {'duration': 1.0, 'delay_samples': 1})
    late = load_scenario('realistic_tracking', {'duration': 1.0, 'jitter': {
        'typical': 0.5e-3, 'spread': 0.0, 'spike': 0.0, 'spike_every': 1.0}})
    (a, _), (b, _) = run(fixed), run(late)
    assert np.array_equal(a['u'], b['u']) and np.array_equal(a['y'], b['y'])
    spread = load_scenario('realistic_tracking', {'duration': 1.0, 'jitter': {
        'typical': 0.8e-3, 'spread': 0.2e-3, 'spike': 3e-3, 'spike_every': 0.1}})
    assert not np.array_equal(run(spread)[0]['y'], b['y'])
    with pytest.raises(ValueError, match='jitter.spread = -1'):
        load_scenario('paper_tracking', {'jitter': {'typical': 0.0, 'spread': -1,
                                                    'spike': 0.0, 'spike_every': 1.0}})
    with pytest.raises(ValueError, match='exactly the keys typical, spread, spike'):
        load_scenario('paper_tracking', {'jitter': {'typical': 1e-3}})
    with pytest.raises(ValueError, match='jitter and delay_samples'):
        load_scenario('paper_tracking', {'delay_samples': 1, 'jitter': {
            'typical': 0.0, 'spread': 0.0, 'spike': 0.0, 'spike_every': 1.0}})


OPEN_LOOP_20V = {'type': 'sine', 'amplitude': 20.0, 'omega': 3.141592653589793}


def test_an_open_loop_20v_command_reaches_the_realistic_valve_as_10v(capsys):
    from eha_control import cli
    import json
    assert cli.main(['simulate', '--scenario', 'realistic_tracking', '--set', 'duration=1.2',
                     '--set', 'open_loop.type=sine', '--set', 'open_loop.amplitude=20',
                     '--set', 'open_loop.omega=3.141592653589793', '--json']) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['u_max'] == 10.0
    assert metrics['diverged'] is False      # an open loop's saturation is the user's
    for delay in (0, 2):
        sc = load_scenario('realistic_tracking', {'duration': 1.2, 'open_loop': OPEN_LOOP_20V,
                                                  'delay_samples': delay})
        traj, _ = run(sc)
        assert np.max(np.abs(traj['u'])) == 10.0
        # the spool settles at k_e * 10 V + bias, not at k_e * 20 V
        va, pl = sc.rig.valve, sc.rig.plant
        assert np.max(traj['spool']) <= 1.01 * (pl.k_e * 10.0 + va.bias)
        assert np.max(traj['spool']) >= 0.9 * (pl.k_e * 10.0 + va.bias)


def test_a_delayed_command_is_clipped_and_arrives_late():
    base = {'duration': 0.5, 'open_loop': OPEN_LOOP_20V}
    now, _ = run(load_scenario('realistic_tracking', base))
    late, _ = run(load_scenario('realistic_tracking', {**base, 'delay_samples': 3}))
    assert np.array_equal(late['u'], now['u']) and np.max(np.abs(late['u'])) == 10.0
    # the valve got the same clipped commands, three periods later
    assert np.max(late['spool']) <= 1.01 * np.max(now['spool'])
    rise = [float(tr['t'][np.argmax(tr['spool'] > 4.0)]) for tr in (now, late)]
    assert rise[1] - rise[0] == pytest.approx(3e-3, abs=1e-3)


@pytest.mark.slow
def test_diverged_says_plainly_whether_a_closed_loop_failed():
    _, nominal = simulate('paper_tracking')
    assert nominal['diverged'] is False
    assert nominal['domain_events'] == 0 and nominal['sat_frac_after_1s'] == 0.0
    # an obviously broken gain (at its Nyquist bound): u at its range, P_L at the relief
    traj, broken = simulate('paper_tracking', duration=3.0, **{'controller.gains.a5': 3000.0})
    assert broken['finite'] is True                # finite alone would hide it
    assert broken['diverged'] is True
    assert broken['domain_events'] > 0
    # the supervisor stops it by a named limit, 0 V from then on (since the command
    # rate limit, P_L trips before the piston leaves the stroke window; the chatter
    # of a command mostly at its limit is named first)
    limits = ('outside the stroke window', 'load_pressure', 'chattering command')
    assert broken['faults'] >= 1 and any(limit in broken['events'][0] for limit in limits)
    P_s = load_scenario('paper_tracking').rig.plant.P_s
    # was 25-98 P_s; the paper rig's 1000 V range opens the valve 500x its rating,
    # so the relief valve needs some overpressure to pass that flow
    assert np.max(np.abs(traj['p_load'])) <= 1.25 * P_s


def test_model_error_reaches_the_true_rig_and_never_the_controller():
    nominal = load_scenario('realistic_tracking')
    sc = load_scenario('realistic_tracking', {
        'rig.model_error.deadzone': 1.5, 'rig.model_error.coulomb': 2.0,
        'rig.model_error.breakaway': 2.0, 'rig.model_error.bias': 0.5,
        'rig.model_error.noise': 2.0})
    assert sc.rig.valve.deadzone_pos == pytest.approx(1.5 * nominal.rig.valve.deadzone_pos)
    assert sc.rig.valve.deadzone_neg == pytest.approx(1.5 * nominal.rig.valve.deadzone_neg)
    assert sc.rig.friction.coulomb == pytest.approx(2.0 * nominal.rig.friction.coulomb)
    assert sc.rig.friction.breakaway == pytest.approx(2.0 * nominal.rig.friction.breakaway)
    assert sc.rig.valve.bias == pytest.approx(0.5 * nominal.rig.valve.bias)
    assert sc.rig.noise.sigma() == pytest.approx(
        tuple(2.0 * s for s in nominal.rig.noise.sigma()))
    assert sc.controller_params == nominal.controller_params
    assert (sc.controller_params['model.deadzone_pos'],
            sc.controller_params['model.deadzone_neg']) == (0.3, 0.25)
    with pytest.raises(ValueError, match=r'model_error.friction.*allowed keys: .*coulomb'):
        load_scenario('paper_tracking', {'rig.model_error.friction': 2.0})
    with pytest.raises(ValueError, match=r'model_error.deadzone = -0.5 must be finite and >= 0'):
        load_scenario('paper_tracking', {'rig.model_error.deadzone': -0.5})
