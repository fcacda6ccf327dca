# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Property-based fuzzing (hypothesis): what an attacker or a careless user feeds in.

* Every controller ``make_controller`` builds, fed measurements with random
  finite and non-finite values, stamps that advance by random steps around
  the nominal period (sometimes by seconds), and restarts: nothing escapes
  ``reset``/``step`` (``reset`` refuses an unsound measurement with its
  documented ValueError), and every command is finite and within +-u_max.
* Parameter sets with random values inside and outside the rules: accepted
  (and then the controller steps), or a ParameterError naming the key, the
  value and the rule; never another exception.
* ``eha simulate --set KEY=VALUE`` overrides with random keys and values:
  a scenario, or a one-line UsageError / ValueError; never another exception.

``derandomize=True``: the examples are a function of the test, so CI runs
the same ones every time; ``deadline=None``: nothing depends on the
machine's speed.  hypothesis is a test-only dependency (requirements-dev.txt).
"""

import dataclasses
import math
import re

from hypothesis import assume, event, given, HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.strategies import composite
import pytest

from eha_control.control.controllers import make_controller
from eha_control.control.params import CONTROLLERS, DEFAULT_PARAMS, ParameterError, settings_of
from eha_control.control.signals import Measurement
from eha_control.errors import UsageError

FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])
NAN, INF = math.nan, math.inf

# -- (a) controllers under random measurements and stamps -----------------------

# every controller type, and ftdotc with each latency the predictor handles here
CASES = ([('ftdotc', 'output_feedback', lat) for lat in range(4)]
         + [('ftdotc', 'full_state', 0), ('lemma1', 'output_feedback', 0),
            ('lemma1', 'full_state', 0)]
         + [(name, 'output_feedback', 0) for name in CONTROLLERS
            if name not in ('ftdotc', 'lemma1')])
assert {c[0] for c in CASES} == set(CONTROLLERS)

EXTREMES = st.sampled_from([NAN, INF, -INF, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300,
                            1e30, -1e30])


def value(scale: float):
    """Return a strategy: mostly plausible values of ``scale``, sometimes anything."""
    return st.one_of(st.floats(-scale, scale), st.floats(-scale, scale),
                     st.floats(-scale, scale), EXTREMES,
                     st.floats(allow_nan=True, allow_infinity=True))


def period_step(nominal: float):
    """
    Return a strategy for the step to the next stamp: jitter, sometimes large.

    Mostly from a fixed set of jittered periods: the observers discretise
    exactly for each new dt (scipy expm, about 10 ms) and cache it, so a
    continuum of periods would spend the time budget on expm, not on examples.
    """
    jitter = st.sampled_from([nominal * f for f in (1.0, 1.0, 1.0, 0.5, 0.9, 0.999, 1.001,
                                                    1.1, 1.5, 2.0, 3.0)])
    return st.one_of(jitter, jitter, jitter, jitter, jitter, jitter, jitter, jitter,
                     st.floats(1e-9, 0.1 * nominal), st.floats(2.0 * nominal, 0.2),
                     st.floats(0.2, 30.0))


@composite
def measurement_runs(draw, full_state: bool, nominal: float = 1e-3):
    """Return (first sound measurement, [(action, measurement), ...])."""
    t = draw(st.floats(0.0, 1e5))
    first = Measurement(t, draw(st.floats(-1.0, 1.0)), draw(st.floats(-1e7, 1e7)),
                        draw(st.floats(-1.0, 1.0)))
    if full_state:
        for name in ('velocity', 'spool_rate', 'accel', 'p_load_rate', 'spool_accel'):
            setattr(first, name, draw(st.floats(-10.0, 10.0)))
    steps = []
    for _ in range(draw(st.integers(1, 30))):
        t += draw(period_step(nominal))
        m = Measurement(t, draw(value(1.5)), draw(value(2e7)), draw(value(2.0)))
        if full_state:
            for name, scale in (('velocity', 2.0), ('spool_rate', 50.0), ('accel', 50.0),
                                ('p_load_rate', 1e9), ('spool_accel', 1e4)):
                setattr(m, name, draw(value(scale)))
        steps.append((draw(st.sampled_from(['step'] * 9 + ['reset'])), m))
    return first, steps


def _check_command(u, u_max, where):
    assert isinstance(u, float), (where, u)
    assert math.isfinite(u) and abs(u) <= u_max, (where, u)


@pytest.mark.parametrize('name,mode,latency', CASES,
                         ids=[f'{n}-{m}-lat{lat}' for n, m, lat in CASES])
def test_controller_steps_any_measurement_to_a_bounded_command(name, mode, latency):
    full_state = mode == 'full_state'

    @settings(FUZZ, max_examples=40)
    @given(measurement_runs(full_state=full_state), st.sampled_from([10.0, 10.0, 1.0, 1000.0]))
    def run(data, u_max):
        first, steps = data
        c = make_controller(settings_of({'controller': name, 'mode': mode,
                                         'latency_samples': latency, 'u_max': u_max}))
        c.reset(first)
        _check_command(c.step(first), u_max, 'first step')
        for i, (action, meas) in enumerate(steps):
            if action == 'reset':
                if meas.is_sound() and (meas.has_full_state() or not full_state):
                    c.reset(meas, keep_time_origin=True)
                else:        # the documented refusals, nothing else
                    with pytest.raises(ValueError, match='unsound measurement|full_state mode'):
                        c.reset(meas, keep_time_origin=True)
            u = c.step(meas)
            _check_command(u, u_max, (i, meas))
            assert isinstance(c.internals(), dict)
    run()


@settings(FUZZ, max_examples=60)
@given(st.sampled_from(CASES), value(1.5), value(2e7), value(2.0), st.floats(0.0, 1e5))
def test_a_fresh_controller_steps_any_first_measurement(case, y, p_load, spool, t):
    """step() before any reset resets from the measurement: an unsound one gives 0 V."""
    name, mode, latency = case
    c = make_controller(settings_of({'controller': name, 'mode': mode,
                                     'latency_samples': latency}))
    meas = Measurement(t, y, p_load, spool)
    if mode == 'full_state':
        assume(meas.is_sound() is False)      # a sound one needs the full state too
    _check_command(c.step(meas), c.u_max, meas)


# -- (b) parameter sets inside and outside the rules ------------------------------

NUMERIC_KEYS = sorted(k for k, v in DEFAULT_PARAMS.items()
                      if isinstance(v, (int, float)) and not isinstance(v, bool))
OTHER_KEYS = sorted(set(DEFAULT_PARAMS) - set(NUMERIC_KEYS))
CHOICES = ['ftdotc', 'lemma1', 'ofcdr', 'eso', 'pid', 'output_feedback', 'full_state',
           'compensation', 'literal', 'sine', 'multisine', 'trapezoid', 'steps', '']


@composite
def param_value(draw, key):
    default = DEFAULT_PARAMS.get(key, 1.0)
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        near = abs(float(default)) or 1.0
        return draw(st.one_of(
            st.just(default), st.floats(-10 * near, 10 * near), st.floats(0.0, 2 * near),
            st.integers(-5, 25), EXTREMES, st.booleans(), st.text(max_size=5),
            st.none(), st.lists(st.floats(-1, 1), max_size=3)))
    return draw(st.one_of(
        st.just(default), st.sampled_from(CHOICES), st.text(max_size=8),
        st.lists(st.one_of(st.floats(allow_nan=True), st.integers(), st.text(max_size=2)),
                 max_size=5),
        st.floats(allow_nan=True), st.integers(), st.booleans(), st.none()))


@composite
def param_sets(draw):
    keys = draw(st.lists(st.sampled_from(NUMERIC_KEYS + OTHER_KEYS + ['gains.a9', 'nosuch']),
                         min_size=1, max_size=4, unique=True))
    return {k: draw(param_value(k)) for k in keys}


@settings(FUZZ, max_examples=600)
@given(param_sets())
def test_parameter_sets_are_accepted_or_refused_by_name_and_rule(overrides):
    try:
        c = make_controller(settings_of(overrides))
    except ParameterError as exc:
        text = str(exc)
        assert '\n' not in text
        assert text == f'parameter {exc.name} = {exc.value!r} violates the rule: {exc.rule}'
        assert exc.name in DEFAULT_PARAMS or exc.name in overrides, exc.name
        assert exc.rule.strip(), text
        # a rule that ties keys together may blame the partner of the key given
        # (a1 > 1/tau when tau changed): then the rule names a key that was given
        words = set(re.findall(r'[A-Za-z_][A-Za-z_0-9]*', exc.rule))
        assert exc.name in overrides or any(k.split('.')[-1] in words for k in overrides) \
            or {'b', 'm'} & words or 'rate_hz' in words, (overrides, text)
        event('refused')
        return
    event('accepted')
    # accepted: a controller that steps on sound measurements at the nominal period
    dt = c.dt_nominal
    c.reset(Measurement(0.0, 0.0, 0.0, 0.0))
    for k in range(1, 6):
        _check_command(c.step(Measurement(k * dt, 0.001 * k, 1e5, 0.0)), c.u_max, overrides)


# -- (c) --set overrides on scenarios ---------------------------------------------

SCENARIO_KEYS = ['duration', 'control_rate', 'seed', 'noise', 'mode', 'delay_samples',
                 'description', 'rig', 'controller', 'rig_overrides', 'open_loop',
                 'open_loop.amplitude', 'open_loop.omega', 'open_loop.type',
                 'rig.plant.m', 'rig.plant.k_q', 'rig.friction', 'rig.friction.coulomb',
                 'rig.valve.u_max', 'rig.valve.bias', 'rig.noise.power.y', 'rig.noise',
                 'rig.integrator.rate_hz', 'rig.stroke', 'rig.stroke.y_max', 'rig.relief.k_r',
                 'rig.model_error.m', 'rig.model_error.coulomb', 'rig.model_error.nosuch',
                 'rig.disturbance.eta_y.amplitude', 'rig_overrides.friction.coulomb',
                 'controller.gains', 'controller.reference.type', 'rig.plant', 'rig.valve']
SCENARIO_KEYS += ['controller.' + k for k in ('gains.a1', 'gains.tau', 'observer.p',
                                              'latency_samples', 'controller', 'u_max',
                                              'reference.amplitudes', 'rate_hz')]
YAML_VALUES = ['1', '0', '-1', '0.5', '1e9', '1e-9', '.inf', '-.inf', '.nan', 'true', 'false',
               'null', '~', '', '"x"', 'paper', 'realistic', 'nosuch', '[1, 2]', '[]', '{}',
               '{a: 1}', '{coulomb: 1}', '[1', '{a', ': -', '- 1', '*x', '&a 1', '!!python/x 1',
               "'", '"', '%', '@', '`', '|', '>', '1:2', '0x10', '1_000', 'sine', 'ftdotc',
               'full_state', '3600', '7200', '0.001', '0.002', '1e400', 'NaN', 'Infinity']


@composite
def set_items(draw):
    items = []
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(SCENARIO_KEYS)) if draw(st.integers(0, 7)) else \
            draw(st.text(max_size=12))
        if draw(st.integers(0, 9)) == 0:      # a typo
            i = draw(st.integers(0, max(0, len(key) - 1)))
            key = key[:i] + draw(st.text(min_size=0, max_size=2)) + key[i + 1:]
        val = draw(st.one_of(
            st.sampled_from(YAML_VALUES), st.sampled_from(YAML_VALUES),
            st.floats(allow_nan=True, allow_infinity=True).map(repr),
            st.floats(0.0, 100.0).map(repr), st.integers(-10, 5000).map(str),
            st.text(max_size=10)))
        items.append(draw(st.sampled_from([f'{key}={val}'] * 19 + [key])))
    return items


@settings(FUZZ, max_examples=800)
@given(set_items(), st.sampled_from(['paper_tracking', 'realistic_tracking', 'paper_observer']))
def test_set_overrides_give_a_scenario_or_one_line(items, scenario):
    from eha_control.options import parse_sets
    from eha_sim.rig import Rig, RigDiverged
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run as simulate
    assume(all('\x00' not in i for i in items))      # not a command-line string
    try:
        sc = load_scenario(scenario, parse_sets(items))
    except (UsageError, ValueError) as exc:
        text = str(exc)
        assert text.strip() and '\n' not in text, (items, text)
        event(f'refused ({type(exc).__name__})')
        return
    event('accepted')
    # accepted: it builds a controller and a rig that measures (soundly), and a
    # few periods of the closed loop run (unless the rig's integrator or the
    # latency make even that long: neither has an upper bound)
    c = make_controller(settings_of(sc.controller_params))
    rig = Rig(sc.rig, seed=sc.seed, noise=sc.noise, nominal=c.model)
    assert rig.measure(full_state=sc.controller_params['mode'] == 'full_state').is_sound()
    if sc.rig.integrator_rate_hz <= 1e5 and sc.delay_samples <= 1000:
        try:
            _, metrics = simulate(dataclasses.replace(sc, duration=3.0 / sc.control_rate))
        except RigDiverged as exc:     # a plant too stiff for its integrator (m = 1 g):
            assert '\n' not in str(exc)   # eha simulate says so in one line, exit 1
            event('rig diverged')
            return
        assert metrics['samples'] == 4
