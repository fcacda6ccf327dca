# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The parameter spec: one list of controllers, typed groups, live gain changes."""

import dataclasses
import math

import pytest

from eha_control.control import fields, spec
from eha_control.control.controllers import chain_gains, CONTROLLER_TYPES, make_controller
from eha_control.control.law import BacksteppingLaw, ChainGains
from eha_control.control.model import NominalModel
from eha_control.control.params import (ALL_SPEC, CONTROLLERS, DEFAULT_PARAMS, flat, merged,
                                        NODE_PARAMS, ParameterError, review, settings_of, SPEC,
                                        typed, validate)
from eha_control.control.scaling import resolve
from eha_control.studies import benchmark, compare_controllers as comparison, tuning
from eha_sim.params import load_rig
from eha_sim.rig import Rig


def test_one_list_of_controllers():
    assert CONTROLLERS == tuple(spec.REGISTRY) == benchmark.CONTROLLERS
    assert comparison.DEFAULT_CONTROLLERS == spec.TRACKING_CONTROLLERS == tuple(
        n for n in CONTROLLERS if not spec.REGISTRY[n].experiment)
    assert tuple(CONTROLLER_TYPES) == tuple(tuning.SPACES) == CONTROLLERS
    for name, kind in spec.REGISTRY.items():
        for gain in kind.tuning:            # every tuned gain has a search range
            assert gain in SPEC and SPEC[gain].search == tuning.RANGES[gain], (name, gain)
        assert set(kind.groups) <= {f.name for f in dataclasses.fields(spec.Params)}


def test_every_parameter_is_described_and_its_ros_range_is_never_stricter():
    for name, e in ALL_SPEC.items():
        assert e.description and e.change in (fields.LIVE, fields.CONFIGURE, fields.START), name
        for rule in e.rules:
            if rule.uses:
                continue            # a rule between values is never a ROS range
            # a ROS range refuses outside [low, high]: the rule must refuse there too
            for outside in (rule.low - 1e-9 * max(1.0, abs(rule.low)),
                            rule.high + 1e-9 * max(1.0, abs(rule.high))):
                if math.isfinite(outside):
                    assert not rule.check(outside, DEFAULT_PARAMS), (name, outside)
    assert set(DEFAULT_PARAMS).isdisjoint(NODE_PARAMS)
    assert {k for k in DEFAULT_PARAMS if k.startswith(('watchdog.', 'limits.'))} == {
        'watchdog.stale_timeout', 'watchdog.reset_after', 'watchdog.max_stamp_jump',
        'watchdog.latch_faults', 'watchdog.latch_window', 'limits.position_min',
        'limits.position_max', 'limits.pressure_trip', 'limits.spool_margin',
        'limits.stroke_margin', 'limits.command_rate'}


def test_typed_groups_round_trip_and_model_is_the_nominal_model():
    settings = typed(DEFAULT_PARAMS)
    # typed derives the scaled defaults: on the default (paper) model, its tuned set
    assert flat(settings) == resolve(DEFAULT_PARAMS)
    assert typed(flat(settings)) == settings
    assert settings.gains.a1 == pytest.approx(21.0)
    assert settings.reference.amplitudes == (0.5, 0.25)
    assert settings.watchdog.stale_timeout == 0.05 and settings.limits.pressure_trip == 1.2
    # one class per concept: the groups are the types the core runs with
    assert type(settings.model) is NominalModel and type(settings.gains) is ChainGains
    assert typed({**DEFAULT_PARAMS, 'u_max': 7}).control.u_max == 7.0   # an int is a float
    assert flat(make_controller(settings).settings) == resolve(DEFAULT_PARAMS)


@pytest.mark.parametrize('name, nearest', [
    ('gains.a10', 'gains.a1'), ('observer.lamda2', 'observer.lambda2'),
    ('watchdog.stale', 'watchdog.stale_timeout'), ('limits.spool', 'limits.spool_margin')])
def test_an_unknown_name_is_refused_naming_the_nearest(name, nearest):
    with pytest.raises(ParameterError, match=f'unknown parameter name \\(did you mean '
                                             f'{nearest}\\?\\)'):
        merged({name: 1.0})


def test_a_node_setting_is_not_a_controller_parameter():
    with pytest.raises(ParameterError, match='a setting of the ftdotc_node process'):
        merged({'loop': 'lockstep'})


@pytest.mark.parametrize('name, value, reason', [
    ('gains.a1', 0.1, 'gains.a1 = 0.1 violates the rule: a1 > 1/tau = 20 (36)'),
    ('gains.a3', 10.0, 'a3 > 1/tau = 20 when the hydraulic coupling is kept'),
    ('gains.a1', 'thirty', "gains.a1 = 'thirty' violates the rule: must be a number"),
    ('rate_hz', -5.0, 'rate_hz = -5.0 violates the rule: must be > 0'),
    ('rate_hz', 500.0, 'rate_hz: needs reconfigure'),
    ('latency_samples', 2, 'latency_samples: needs reconfigure'),
    ('controller', 'pid', 'controller: needs reconfigure'),
    ('gains.tau', 0.06, 'gains.tau: needs reconfigure'),
    ('autostart', False, 'autostart: needs a restart of ftdotc_node'),
    # red team: live gains without upper bounds chattered at +-u_max
    ('gains.a1', 2100.0, 'gains.a1 = 2100.0 violates the rule: must be <= 2 omega_h'),
    ('gains.theta5', 1e12, 'must be <= 10 omega_v^2 k_e u_max'),
    ('gains.a5', 5000.0, 'must be <= pi rate_hz, the Nyquist rate = 3141.59'),
    ('bounds.k3', 1e15, 'must be <= 10 (2 beta_e k_q sqrt(P_s) / V0) k_e u_max'),
    ('gains.a1', 25.0, None), ('pid.ki', 50.0, None), ('gains.kv_cancel', 1.0, None),
])
def test_a_configured_node_takes_live_gains_and_refuses_the_rest(name, value, reason):
    current = {**DEFAULT_PARAMS, **NODE_PARAMS}
    got = review(current, {name: value}, configured=True)
    assert (got is None) if reason is None else (reason in got), got


def test_before_configure_any_single_valid_value_is_taken():
    current = {**DEFAULT_PARAMS, **NODE_PARAMS}
    assert review(current, {'rate_hz': 500.0}, configured=False) is None
    assert review(current, {'gains.a1': 0.1}, configured=False) is None   # configure checks
    assert 'must be > 0' in review(current, {'rate_hz': -5.0}, configured=False)


def _running(controller='ftdotc', steps=300, **overrides):
    """Close the loop on the paper rig for ``steps`` samples; return controller, rig, params."""
    # the paper's reference (the default holds the position: nothing would move)
    params = {'controller': controller, 'reference.type': 'sine', 'reference.start': 'immediate',
              **overrides}
    ctrl = make_controller(settings_of(params))
    rig = Rig(load_rig('paper'), noise=False, nominal=ctrl.model)
    for k in range(steps):
        meas = rig.measure()
        if k == 0:
            ctrl.reset(meas)
        rig.advance(ctrl.step(meas), 1e-3)
    return ctrl, rig, params


def _close(ctrl, rig, steps):
    u = []
    for _ in range(steps):
        u.append(ctrl.step(rig.measure()))
        rig.advance(u[-1], 1e-3)
    return u


def test_a_live_gain_change_keeps_every_state():
    # twins: the run is deterministic (a compiled controller does not copy)
    ctrl, rig, params = _running()
    same_ctrl, same_rig, _ = _running()
    ctrl.retune(typed(merged(params)))          # the same gains: nothing may be reset
    assert _close(ctrl, rig, 200) == _close(same_ctrl, same_rig, 200)


@pytest.mark.parametrize('controller, change', [
    ('ftdotc', {'gains.a1': 30.0}), ('ftdotc', {'gains.a5': 300.0, 'gains.theta5': 12.0}),
    ('lemma1', {'bounds.k5': 2000.0}), ('eso', {'gains.kv_cancel': 0.5})])
def test_a_live_gain_change_acts_as_the_new_gain_on_the_same_state(controller, change):
    ctrl, rig, params = _running(controller)
    new = typed(merged({**params, **change}))
    # the reference: the same controller state (its deterministic twin), with a
    # law built with the new gains
    ref = _running(controller)[0]
    law = BacksteppingLaw(ref.law.model, chain_gains(new))
    law.dz_filter = ref.law.dz_filter
    ref.law = law
    ctrl.retune(new)
    meas = rig.measure()
    assert ctrl.step(meas) == ref.step(meas)
    assert ctrl.internals() == {**ref.internals(), 'compute_time': ctrl.internals()[
        'compute_time']}


def test_a_live_gain_change_is_bumpless_in_closed_loop():
    ctrl, rig, params = _running(steps=2000)
    unchanged_ctrl, unchanged_rig, _ = _running(steps=2000)
    ctrl.retune(typed(merged({**params, 'gains.a1': 25.0})))
    u, u0 = _close(ctrl, rig, 1000), _close(unchanged_ctrl, unchanged_rig, 1000)
    # the command moves by what the new gain implies (0.7 mV here), not by a restart
    assert abs(u[0] - u0[0]) < 0.01 and max(abs(a - b) for a, b in zip(u, u0)) < 0.05
    assert all(math.isfinite(v) for v in u)


def test_pid_retune_keeps_its_integral():
    ctrl, rig, params = _running('pid')
    integral = ctrl.law.integral
    ctrl.retune(typed(merged({**params, 'pid.ki': 50.0})))
    assert ctrl.law.integral == integral and ctrl.law.ki == pytest.approx(ctrl.law.kp / 25 * 50)


def test_retune_refuses_what_needs_a_reconfigure():
    ctrl, _, params = _running(steps=5)
    with pytest.raises(ParameterError, match='observer.beta2 = 20.0 violates the rule: needs'):
        ctrl.retune(typed(merged({**params, 'observer.beta2': 20.0})))


# what is not a gain: exponents, times, filter constants, a share bounded by its range
NOT_GAINS = {'observer.p', 'observer.q', 'gains.tau', 'gains.delta_t', 'pid.tf',
             'gains.kv_cancel'}
GAIN_GROUPS = ('gains.', 'observer.', 'bounds.', 'ofcdr.', 'eso.', 'pid.')


@pytest.mark.parametrize('name', sorted(n for n in ALL_SPEC if n.startswith(GAIN_GROUPS)
                                        and n not in NOT_GAINS))
def test_every_gain_has_an_upper_bound_refused_with_its_rule(name):
    with pytest.raises(ParameterError, match=f'parameter {name} = 1e[+]?300 violates the rule: '
                       r'.*(must be <=|<=|< 1|below)'):
        validate(merged({name: 1.0e300}))
    assert ALL_SPEC[name].kind is float
