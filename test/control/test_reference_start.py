# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Start-up, run-time setpoints and limits (issue 12, items 1-3), offline.

The start blend and the setpoint pre-filter are checked as functions (C^5,
limits, window), then in the closed loop of the offline simulator, the same
supervisor and Controller.step that ftdotc_node runs.
"""

import math

import numpy as np
import pytest

from eha_control.control.controllers import make_controller
from eha_control.control.params import merged, ParameterError, settings_of, validate
from eha_control.control.reference import MultiSine, SetpointFilter, StartBlend
from eha_control.control.signals import Measurement
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run

LIMITS = (0.1, 1.0, 10.0)       # m/s, m/s^2, m/s^3: the defaults


def jets(ref, ts):
    return np.array([ref.jet(t) for t in ts])


def assert_derivatives_agree(ref, ts, h=1e-6):
    """Each returned derivative is the difference quotient of the one below it."""
    for t in ts:
        lo, hi = np.array(ref.jet(t - h)), np.array(ref.jet(t + h))
        mid = np.array(ref.jet(t))
        for k in range(5):
            scale = max(1.0, abs(mid[k + 1]))
            assert (hi[k] - lo[k]) / (2 * h) == pytest.approx(mid[k + 1], abs=2e-3 * scale), (t, k)


def test_the_blend_starts_at_rest_at_the_piston_and_ends_on_the_trajectory():
    sine = MultiSine([0.05], [1.0], [0.0])
    blend = StartBlend(sine, -0.05, 0.2, 1.0, LIMITS)
    assert blend.jet(0.2) == (-0.05, 0.0, 0.0, 0.0, 0.0, 0.0)
    end = 0.2 + blend.duration
    # C^5 at the end: every derivative meets the trajectory's
    assert np.allclose(blend.jet(end - 1e-9), sine.jet(end - 1e-9), rtol=1e-6, atol=1e-6)
    assert blend.jet(end + 0.1) == sine.jet(end + 0.1)
    assert_derivatives_agree(blend, np.linspace(0.25, end - 0.05, 7))
    # the blend moves at most the limits faster than the trajectory itself
    ts = np.linspace(0.2, end, 4001)
    own = np.max(np.abs(jets(sine, ts)[:, 1:4]), axis=0)
    assert np.all(np.max(np.abs(jets(blend, ts)[:, 1:4]), axis=0) <= np.array(LIMITS) + own)


def test_the_limits_lengthen_the_blend():
    sine = MultiSine([1.0], [1.0], [0.0])
    short = StartBlend(sine, -0.05, 0.0, 1.0, (10.0, 100.0, 1000.0))
    slow = StartBlend(sine, -0.05, 0.0, 1.0, LIMITS)
    assert short.duration < slow.duration
    assert slow.duration >= 2.7 * 1.0 / LIMITS[0]   # a 1 m catch-up at 0.1 m/s


def test_the_default_holds_the_position_measured_at_activation():
    ctrl = make_controller(settings_of())
    ctrl.reset(Measurement(t=3.0, y=0.0321, p_load=0.0, spool=0.0))
    assert ctrl.reference.jet(0.0) == ctrl.reference.jet(10.0) == (0.0321,) + (0.0,) * 5


def test_a_restart_starts_the_reference_again_where_the_piston_is():
    ctrl = make_controller(settings_of({'reference.type': 'sine', 'reference.amplitude': 0.05}))
    ctrl.reset(Measurement(t=0.0, y=0.0, p_load=0.0, spool=0.0))
    ctrl.reset(Measurement(t=5.0, y=0.01, p_load=0.0, spool=0.0), keep_time_origin=True)
    assert ctrl.t0 == 0.0 and ctrl.reference.jet(5.0) == (0.01,) + (0.0,) * 5


def _start(start, duration=1.0):
    sc = load_scenario('paper_tracking', {'duration': duration, 'initial_position': -0.05,
                                          'controller.reference.start': start})
    traj, m = run(sc)
    return np.max(np.abs(traj['u'])), np.max(np.abs(traj['v'])), m


def test_from_50_mm_off_the_blend_does_not_jump_the_paper_start_does():
    u_blend, v_blend, m_blend = _start('blend')
    u_now, v_now, _ = _start('immediate')
    assert not m_blend['diverged'] and m_blend['faults'] == 0
    assert u_blend < 0.01 * u_now and v_blend < 0.01 * v_now


def test_setpoints_are_filtered_within_the_limits_and_the_window():
    rng = np.random.default_rng(3)
    for _ in range(10):
        f = SetpointFilter(0.0, 0.0, LIMITS, (-0.2, 0.2))
        times = np.sort(rng.uniform(0.0, 4.0, 4))
        for t in times:
            f.retarget(t, rng.uniform(-0.3, 0.3))
        ts = np.linspace(0.0, f.end + 0.5, 6001)
        j = jets(f, ts)
        # sampled between the check's grid points: within 0.5 %
        assert np.all(np.max(np.abs(j[:, 1:4]), axis=0) <= 1.005 * np.array(LIMITS))
        assert j[:, 0].min() >= -0.2 - 1e-5 and j[:, 0].max() <= 0.2 + 1e-5
        assert j[-1, 0] == f.target and np.all(j[-1, 1:] == 0.0)
        for t in times:                  # C^5 through each new setpoint (the sixth jumps)
            before, after = np.array(f.jet(t - 1e-11)), np.array(f.jet(t + 1e-11))
            assert np.allclose(before, after, rtol=1e-6, atol=1e-5), (before, after)
        assert_derivatives_agree(f, times[:2] + 0.1)


def test_a_setpoint_outside_the_soft_window_is_clamped():
    ctrl = make_controller(settings_of({'reference.source': 'topic', 'limits.position_max': 0.3,
                                        'limits.stroke_margin': 0.02}))
    warning = ctrl.setpoint(5.0)
    assert warning == ('setpoint 5.0 m clamped to 0.28 m: outside the soft stroke window '
                       '[-1.98, 0.28] m (limits.position_min/max less limits.stroke_margin)')
    ctrl.step(Measurement(t=0.0, y=0.0, p_load=0.0, spool=0.0))
    assert ctrl.reference.target == pytest.approx(0.28)
    assert ctrl.setpoint(0.1) == ''


def test_a_setpoint_flood_costs_one_retarget_per_interval():
    """1000 setpoints, one per 1 kHz step: the filter takes one every RETARGET_INTERVAL."""
    from eha_control.control.controllers import RETARGET_INTERVAL
    ctrl = make_controller(settings_of({'reference.source': 'topic'}))
    for k in range(1000):
        ctrl.setpoint(0.001 * (k % 7))
        ctrl.step(Measurement(t=k * 1e-3, y=0.0, p_load=0.0, spool=0.0))
    active = len(ctrl.reference.steps)
    assert 0 < active <= 1.0 / RETARGET_INTERVAL + 1, active
    for k in range(1000, 1000 + int(RETARGET_INTERVAL * 1e3) + 1):
        ctrl.step(Measurement(t=k * 1e-3, y=0.0, p_load=0.0, spool=0.0))
    assert ctrl.reference.target == ctrl.target            # the newest one won


def test_a_setpoint_needs_the_topic_source_and_a_finite_value():
    with pytest.raises(ValueError, match="setpoint 0.1 refused: reference.source is 'trajectory'"):
        make_controller(settings_of()).setpoint(0.1)
    with pytest.raises(ValueError, match='setpoint nan refused: must be finite'):
        make_controller(settings_of({'reference.source': 'topic'})).setpoint(math.nan)
    with pytest.raises(ValueError, match='setpoints need controller.reference.source: topic'):
        load_scenario('paper_tracking', {'setpoints': [[0.5, 0.05]]})


def test_a_trajectory_outside_the_soft_window_is_refused_at_configure():
    with pytest.raises(ParameterError, match=r"reference.type = 'sine'.*stays inside the soft "
                       r'stroke window \[-0.49, 0.49\] m .*sine trajectory spans \[-1, 1\] m'):
        validate(merged({'reference.type': 'sine', 'limits.position_min': -0.5,
                         'limits.position_max': 0.5}))
    # the same window holds a setpoint source or the default hold
    validate(merged({'reference.source': 'topic', 'limits.position_min': -0.5,
                     'limits.position_max': 0.5}))


def _step(rate):
    sc = load_scenario('paper_tracking', {
        'duration': 3.0, 'controller.u_max': 10.0, 'controller.reference.source': 'topic',
        'setpoints': [[0.5, 0.05]], 'controller.limits.command_rate': rate})
    traj, m = run(sc)
    return traj, m


def test_a_step_setpoint_is_tracked_without_overshoot_within_the_command_rate():
    rate = 100.0            # u_max per second: 1000 V/s, below what the step asks for
    traj, m = _step(rate)
    t, u, y = (np.asarray(traj[k]) for k in ('t', 'u', 'y'))
    assert not m['diverged'] and m['faults'] == 0
    assert y.max() - 0.05 < 1e-3                     # overshoot below 1 mm (2 % of the step)
    assert abs(y[-1] - 0.05) < 1e-3
    du = np.abs(np.diff(u)) / np.diff(t)
    assert du.max() <= rate * 10.0 * (1 + 1e-9)
    unlimited, _ = _step(1000.0)
    assert np.max(np.abs(np.diff(unlimited['u']))) / 1e-3 > rate * 10.0   # it did bind
