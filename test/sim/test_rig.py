# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The rig model: integrator accuracy, physical sanity, sensors, guards."""

import math

import numpy as np
import pytest

from eha_sim.params import load_rig
from eha_sim.rig import friction_force, Rig

SMOOTH = {  # no kinks: friction, dead zone, bias and disturbances off
    'friction.coulomb': 0.0, 'friction.breakaway': 0.0,
    'valve.deadzone_pos': 0.0, 'valve.deadzone_neg': 0.0, 'valve.bias': 0.0,
    'disturbance.eta_y.amplitude': 0.0, 'disturbance.eta_p_load.amplitude': 0.0,
    'disturbance.eta_spool.amplitude': 0.0,
}


def run_rig(rate_hz, duration=0.05, u=1.0):
    # a constant load (eta_y = -50 m/s^2) keeps P_L in (0, P_s): no |P_L| kink
    rig = Rig(load_rig('paper', {**SMOOTH, 'integrator.rate_hz': rate_hz,
                                 'disturbance.eta_y': {'amplitude': -50.0, 'omega': 0.0,
                                                       'phase': math.pi / 2}}),
              noise=False)
    rig.x = [0.0, 0.2, 2.5e6, 0.5, 0.0]
    steps = int(round(duration / 1e-3))
    for _ in range(steps):
        rig.advance(u, 1e-3)
    return np.array(rig.x)


def test_rk4_converges_with_fourth_order():
    ref = run_rig(128000.0)
    errors = [np.max(np.abs((run_rig(r) - ref) / np.array([1e-3, 1e-2, 1e5, 1e-2, 1.0])))
              for r in (4000.0, 8000.0, 16000.0)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert all(3.5 < p < 4.6 for p in orders), (errors, orders)


def test_at_rest_with_zero_command_and_no_bias_the_piston_stays_put():
    rig = Rig(load_rig('paper', SMOOTH), noise=False)
    for _ in range(1000):
        rig.advance(0.0, 1e-3)
    assert rig.state == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_constant_opening_moves_the_piston_at_the_orifice_flow():
    params = load_rig('paper', {'disturbance.eta_y.amplitude': 0.0,
                                'disturbance.eta_p_load.amplitude': 0.0,
                                'disturbance.eta_spool.amplitude': 0.0})
    rig = Rig(params, noise=False)
    u = 2.0
    for _ in range(1500):
        rig.advance(u, 1e-3)
    y, v, pL, ve, vd = rig.state
    pl, va = params.plant, params.valve
    assert ve == pytest.approx(pl.k_e * u + va.bias, rel=1e-6)       # valve at steady state
    flow = pl.k_q * (ve - va.deadzone_pos) * math.sqrt(pl.P_s - abs(pL))
    assert v == pytest.approx(flow / pl.A_p, rel=1e-4)               # Q = A_P dy/dt
    # and the load pressure balances viscous and Coulomb friction
    fr = params.friction
    friction = friction_force(v, fr.coulomb, fr.breakaway, fr.v_stribeck, fr.v_smooth)
    assert pL * pl.A_p == pytest.approx(pl.b * v + friction, rel=1e-3)


def test_noise_is_seeded_band_limited_and_has_the_stated_power():
    params = load_rig('paper')
    a, b, c = Rig(params, seed=3), Rig(params, seed=3), Rig(params, seed=4)
    ys = {id(r): [] for r in (a, b, c)}
    for _ in range(4000):
        for r in (a, b, c):
            ys[id(r)].append(r.measure().y - r.state[0])
            r.advance(0.0, 2.5e-4)    # four measurements per noise sample
    ya, yb, yc = (np.array(ys[id(r)]) for r in (a, b, c))
    assert np.array_equal(ya, yb)
    assert not np.array_equal(ya, yc)
    held = ya.reshape(-1, 4)
    assert np.allclose(held, held[:, :1])                          # held for sample_time
    sigma = math.sqrt(params.noise.power_y / params.noise.sample_time)
    assert np.std(held[:, 0]) == pytest.approx(sigma, rel=0.1)


def test_unsafe_commands_are_refused_or_clipped_with_a_message():
    rig = Rig(load_rig('realistic'))
    value, warning = rig.sanitize_command(float('nan'))
    assert value == 0.0 and 'not finite' in warning
    value, warning = rig.sanitize_command(25.0)
    assert value == 10.0 and '25' in warning
    assert rig.sanitize_command(3.0) == (3.0, None)
    with pytest.raises(ValueError, match='nan'):
        rig.advance(float('nan'), 1e-3)


def test_orifice_root_is_guarded_and_domain_exits_are_counted():
    rig = Rig(load_rig('paper', SMOOTH), noise=False)
    rig.x = [0.0, 4.0, 0.0, 0.0, 0.0]   # piston driven into a closed valve at 4 m/s
    peak = 0.0
    for _ in range(50):
        rig.advance(0.0, 1e-3)
        peak = max(peak, abs(rig.state[2]))
    assert all(math.isfinite(v) for v in rig.state)
    assert rig.domain_events > 0
    # the relief valve, not the oil, takes the piston's flow beyond P_s
    assert peak <= 1.05 * rig.params.plant.P_s


def test_a_violent_open_loop_keeps_the_load_pressure_physical():
    # u = 20 sin 20t on the paper rig drove |P_L| to 3.7 P_s before the relief model
    params = load_rig('paper')
    rig = Rig(params, noise=False)
    peak = 0.0
    for _ in range(3000):
        rig.advance(20.0 * math.sin(20.0 * rig.t), 1e-3)
        peak = max(peak, abs(rig.state[2]))
    assert rig.domain_events > 0
    assert peak <= 1.05 * params.plant.P_s, peak / params.plant.P_s


def test_the_relief_is_integrated_without_chattering():
    # the stiff relief is resolved: 10 kHz and 80 kHz agree, no sample-to-sample zigzag
    def trace(rate_hz):
        rig = Rig(load_rig('paper', {'integrator.rate_hz': rate_hz}), noise=False)
        out = []
        for _ in range(1000):
            rig.advance(20.0 * math.sin(20.0 * rig.t), 1e-3)
            out.append(rig.state[2])
        return np.array(out) / rig.params.plant.P_s

    def turns_beyond_ps(p):
        turns = np.diff(np.sign(np.diff(p))) != 0
        return np.count_nonzero(turns[np.abs(p[1:-1]) > 1.0])

    coarse, fine = trace(10000.0), trace(80000.0)
    assert np.count_nonzero(np.abs(coarse) > 1.0) > 50
    assert np.max(np.abs(coarse - fine)) < 0.02
    # every turn of P_L beyond P_s is the plant's, none the integrator's
    assert abs(turns_beyond_ps(coarse) - turns_beyond_ps(fine)) <= 2


def test_end_stops_hold_the_piston_in_its_stroke():
    rig = Rig(load_rig('realistic'), noise=False)
    for _ in range(4000):
        rig.advance(10.0, 1e-3)     # full opening for 4 s: would travel > 0.5 m
    assert 0.29 < rig.state[0] < 0.32


def test_invalid_rig_parameters_are_refused_by_name():
    with pytest.raises(ValueError, match='plant.m = -1.0'):
        load_rig('paper', {'plant.m': -1.0})
    with pytest.raises(ValueError, match='unknown plant parameters'):
        load_rig('paper', {'model_error': {'mass': 1.2}})
    with pytest.raises(ValueError, match=r"model_error.mass.*allowed keys: .*\bm\b.*deadzone"):
        load_rig('paper', {'model_error': {'mass': 1.2}})


@pytest.mark.parametrize('key, value, rule', [
    ('m', 0.0, '> 0'), ('k_q', -1.2, '> 0'), ('beta_e', float('inf'), '> 0'),
    ('coulomb', -0.5, '>= 0'), ('breakaway', float('nan'), '>= 0'),
    ('deadzone', -1.0, '>= 0'), ('bias', -2.0, '>= 0'), ('noise', float('inf'), '>= 0'),
])
def test_bad_model_error_multipliers_are_refused_with_key_value_and_rule(key, value, rule):
    with pytest.raises(ValueError, match=f'model_error.{key} = {value}.*{rule}'):
        load_rig('paper', {'model_error': {key: value}})


def test_model_error_perturbs_the_true_rig_only():
    base = load_rig('realistic')
    p = load_rig('realistic', {'model_error': {
        'deadzone': 1.5, 'coulomb': 2.0, 'breakaway': 0.5, 'bias': 0.0, 'noise': 2.0,
        'm': 1.3}})
    assert p.valve.deadzone_pos == pytest.approx(1.5 * base.valve.deadzone_pos)
    assert p.valve.deadzone_neg == pytest.approx(1.5 * base.valve.deadzone_neg)
    assert p.friction.coulomb == pytest.approx(2.0 * base.friction.coulomb)
    assert p.friction.breakaway == pytest.approx(0.5 * base.friction.breakaway)
    assert p.valve.bias == 0.0 and base.valve.bias > 0.0
    assert p.noise.sigma() == pytest.approx(tuple(2.0 * s for s in base.noise.sigma()))
    assert p.plant.m == pytest.approx(1.3 * base.plant.m)
    assert p.nominal == base.nominal          # the controller's model never sees it
    assert (p.nominal.deadzone_pos, p.nominal.deadzone_neg) == (0.3, 0.25)


def test_model_error_noise_doubles_the_measured_noise():
    def measured_std(factor):
        rig = Rig(load_rig('paper', {'model_error': {'noise': factor}}), seed=5)
        err = []
        for _ in range(2000):
            m = rig.measure()
            err.append((m.y - rig.state[0], m.p_load - rig.state[2]))
            rig.advance(0.0, 1e-3)
        return np.std(np.array(err), axis=0)

    assert measured_std(2.0) == pytest.approx(2.0 * measured_std(1.0), rel=1e-9)


def test_model_error_deadzone_widens_the_true_valve_only():
    # a spool at 0.4 passes flow through the 0.3 dead zone, none through 0.45
    def flow_after(factor):
        rig = Rig(load_rig('paper', {**SMOOTH, 'valve.deadzone_pos': 0.3,
                                     'model_error': {'deadzone': factor}}), noise=False)
        rig.x = [0.0, 0.0, 0.0, 0.4, 0.0]
        return rig.derivatives(0.0, rig.x, 0.4 / rig.params.plant.k_e)[2]

    assert flow_after(1.0) > 0.0
    assert flow_after(1.5) == 0.0


def test_a_relief_too_stiff_to_integrate_is_refused_in_one_line():
    """relief.k_r = 4.6e16 asked Rig.advance for 1e24 fine steps: a run that never ended."""
    from eha_sim.scenarios import load_scenario
    with pytest.raises(ValueError) as refused:
        load_scenario('paper_tracking', {'rig.relief.k_r': 4.580975677497922e+16})
    text = str(refused.value)
    assert '\n' not in text and 'relief.k_r = 4.58098e+16 needs 2.29e+24 fine steps' in text
    assert 'at most 10000' in text
    load_scenario('paper_tracking', {'rig.relief.k_r': 1.0e-6})      # 100 fine steps: taken
