# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The FTDO (16)-(17) and the filters that feed it."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from eha_control.control.filters import CommandFilter, HoldDiscretisation, StateVariableFilter
from eha_control.control.observer import FtdoChannel, FtdoChannelGains, sig


def test_sig_is_the_real_odd_root():
    assert sig(-8.0, 1.0 / 3.0) == pytest.approx(-2.0)
    assert sig(32.0, 3.0 / 5.0) == pytest.approx(8.0)
    assert sig(0.0, 0.6) == 0.0


def run_channel(d_of_t, gains, t_end=1.0, dt=1e-3):
    """Channel x' = -x + d(t) with exact chi, chi' (the full-state front end)."""
    ch = FtdoChannel(gains, 3.0 / 5.0)
    x = 0.0
    ch.reset(x)
    ts = np.arange(0.0, t_end, dt)
    err = []
    for t in ts:
        phi = -x
        chi_dot = phi + d_of_t(t)
        dhat = ch.update(x, chi_dot, phi, dt)
        err.append(dhat - d_of_t(t))
        x += dt * chi_dot      # exact for the test: the channel state follows Euler
    return ts, np.array(err)


def test_ftdo_reaches_a_constant_disturbance_in_finite_time():
    ts, err = run_channel(lambda t: 5.0, FtdoChannelGains(beta=20.0, lam=50.0, kappa=0.0))
    inside = np.abs(err) < 1e-9
    first = np.argmax(inside)
    assert inside[first:].all()                 # enters and stays: finite time
    # the sign-type update moves at most dt * alpha(|s|) per step
    assert 0.02 < ts[first] < 0.2


def test_ftdo_tracks_a_varying_disturbance_within_its_rate_bound():
    ts, err = run_channel(lambda t: 2.0 * math.sin(6.0 * t),
                          FtdoChannelGains(beta=20.0, lam=300.0, kappa=300.0))
    assert np.max(np.abs(err[ts > 0.2])) < 0.05 * 2.0


def test_a_slower_gain_converges_later():
    slow = run_channel(lambda t: 5.0, FtdoChannelGains(beta=20.0, lam=10.0, kappa=0.0))[1]
    fast = run_channel(lambda t: 5.0, FtdoChannelGains(beta=20.0, lam=50.0, kappa=0.0))[1]
    assert np.argmax(np.abs(slow) < 1e-6) > np.argmax(np.abs(fast) < 1e-6)


def test_state_variable_filter_gives_exact_derivatives_of_a_ramp_and_a_parabola():
    svf = StateVariableFilter(200.0, ramp=(True, True))
    svf.reset([0.0, 0.0])
    dt = 1e-3
    for k in range(1, 400):
        t = k * dt
        state = svf.update([3.0 * t, t * t], dt)
    # F(0) = 1: after the transient, sF[3t] = 3 and s^2F[t^2] = 2 (FOH is exact on ramps)
    assert state[0][1] == pytest.approx(3.0, rel=1e-9)
    assert state[0][2] == pytest.approx(0.0, abs=1e-8)
    assert state[1][2] == pytest.approx(2.0, rel=1e-4)


def test_held_inputs_use_the_value_of_the_step_just_ended():
    svf = StateVariableFilter(50.0, ramp=(False,))
    svf.reset([0.0])
    for _ in range(2000):
        state = svf.update([1.0], 1e-3)
    assert state[0][0] == pytest.approx(1.0, rel=1e-9)


def test_command_filter_settles_and_its_derivatives_are_consistent():
    cf = CommandFilter(300.0)
    cf.reset(0.0)
    out = [cf.update(0.6, 1e-4) for _ in range(1000)]
    y = np.array([o[0] for o in out])
    yd = np.array([o[1] for o in out])
    assert y[-1] == pytest.approx(0.6, rel=1e-6)
    assert np.all(np.diff(y) >= -1e-12)           # critically damped: no overshoot
    assert np.allclose(np.gradient(y, 1e-4)[5:-5], yd[5:-5], rtol=0.02, atol=1e-3)


@pytest.mark.parametrize('order', [2, 3])
def test_the_closed_form_discretisation_equals_the_matrix_exponential(order):
    # every dt a realtime loop can measure: jittered periods, a missed one, a stall
    for w in (30.0, 300.0, 3000.0):
        hold = HoldDiscretisation(w, order)
        a = np.zeros((order, order))
        a[:-1, 1:] = np.eye(order - 1)
        a[-1] = [-math.comb(order, k) * w ** (order - k) for k in range(order)]
        for dt in (1e-6, 1e-4, 9.73e-4, 1e-3, 1.0371e-3, 2e-3, 2e-2):
            m = np.zeros((order + 2, order + 2))
            m[:order, :order] = a * dt
            m[order - 1, order] = w ** order * dt
            m[order, order + 1] = 1.0
            e = expm(m)
            ad, gamma, lam = (np.array(v) for v in hold.discrete(dt))
            # each state in its own units; scipy and the closed form agree to ~1e-12
            d = np.array([w ** i for i in range(order)])
            assert np.allclose(ad.reshape(order, order) * np.outer(1 / d, d),
                               e[:order, :order] * np.outer(1 / d, d), rtol=0, atol=1e-11)
            assert np.allclose(gamma / d, e[:order, order] / d, rtol=0, atol=1e-11)
            assert np.allclose(lam / d, e[:order, order + 1] / d, rtol=0, atol=1e-11)
