# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""Time-jet arithmetic, the transformation mu(t) and the references, against calculus."""

import math

import numpy as np
import pytest

from eha_control.control import jets as J
from eha_control.control.reference import make_reference, MultiSine, SmoothSteps
from eha_control.control.transformation import Transformation


def poly_jet(c, t):
    """Jet of the polynomial sum c_k t^k at t (exact derivatives)."""
    p = np.polynomial.Polynomial(c)
    return tuple(float(p.deriv(k)(t)) if k else float(p(t)) for k in range(4))


@pytest.mark.parametrize('t', [-0.7, 0.3, 1.9])
def test_jet_rules_match_symbolic_derivatives(t):
    a = poly_jet([0.4, -1.0, 0.5, 0.3, -0.2], t)
    b = poly_jet([1.5, 0.2, -0.3, 0.1], t)
    pa = np.polynomial.Polynomial([0.4, -1.0, 0.5, 0.3, -0.2])
    pb = np.polynomial.Polynomial([1.5, 0.2, -0.3, 0.1])
    prod = pa * pb
    assert np.allclose(J.mul(a, b), [prod.deriv(k)(t) if k else prod(t) for k in range(4)])
    # quotient and tanh against a 5-point finite difference of their values
    h = 1e-3

    def fd(f):
        v = [f(t + k * h) for k in (-2, -1, 0, 1, 2)]
        return (v[2], (v[0] - 8 * v[1] + 8 * v[3] - v[4]) / (12 * h),
                (-v[0] + 16 * v[1] - 30 * v[2] + 16 * v[3] - v[4]) / (12 * h * h),
                (-v[0] + 2 * v[1] - 2 * v[3] + v[4]) / (2 * h ** 3))
    assert np.allclose(J.div(a, b), fd(lambda s: pa(s) / pb(s)), rtol=1e-4, atol=1e-5)
    assert np.allclose(J.tanh(a), fd(lambda s: math.tanh(pa(s))), rtol=1e-4, atol=1e-5)


def test_shift_marks_the_unknown_derivative():
    s = J.shift((1.0, 2.0, 3.0, 4.0))
    assert s[:3] == (2.0, 3.0, 4.0) and math.isnan(s[3])
    # an unknown third derivative never leaks into lower orders
    assert all(math.isfinite(v) for v in J.mul(s, (1.0, 1.0, 1.0, 1.0))[:3])


def test_mu_matches_equation_4_and_is_capped_by_34():
    tr = Transformation(tau=0.05, delta_t=0.15)
    assert tr.mu(0.0) == pytest.approx(1.0)
    for t in (0.0, 0.05, 0.1, 0.149):
        mu, d1, d2, _ = tr.jet(t)
        e = math.exp(-t / 0.05)
        assert mu == pytest.approx((1 + e) / (2 * e))          # (4) with "t" = tau
        assert 1 / (2 * 0.05) <= d1 / mu < 1 / 0.05             # mu'/mu bounds
        h = 1e-6
        assert d1 == pytest.approx((tr.mu(t + h) - tr.mu(t - h)) / (2 * h), rel=1e-5) \
            if t > h else True
    assert tr.jet(0.2) == (tr.mu_max, 0.0, 0.0, 0.0)
    assert tr.mu_max == pytest.approx((math.exp(3.0) + 1) / 2)
    with pytest.raises(ValueError, match='tau'):
        Transformation(tau=0.0, delta_t=1.0)
    with pytest.raises(ValueError, match='overflow'):
        Transformation(tau=0.001, delta_t=1.0)


@pytest.mark.parametrize('ref', [
    MultiSine([1.0], [1.0], [0.0]),
    MultiSine([0.5, 0.2], [1.0, 3.0], [0.1, 0.0], offset=0.1),
    SmoothSteps([0.0, 0.05, -0.05], period=1.0, transition=0.4),
])
def test_reference_derivatives_are_consistent(ref):
    h = 1e-5
    for t in (0.13, 0.37, 1.21, 1.3):
        j = ref.jet(t)
        jp, jm = ref.jet(t + h), ref.jet(t - h)
        for k in range(5):
            assert j[k + 1] == pytest.approx((jp[k] - jm[k]) / (2 * h), rel=1e-4, abs=1e-5)


def test_smooth_steps_hold_levels_and_are_c5_at_the_joins():
    ref = SmoothSteps([0.0, 0.05, -0.05], period=1.0, transition=0.4)
    assert ref.jet(0.7)[0] == pytest.approx(0.05)
    assert ref.jet(5.0)[0] == pytest.approx(-0.05)
    # derivative k vanishes like delta^(6-k) next to a joint
    for joint in (0.0, 0.4, 1.0, 1.4):
        for side in (joint - 1e-9, joint + 1e-9):
            jet = ref.jet(side)
            assert max(abs(v) for v in jet[1:5]) < 1e-6
            assert abs(jet[5]) < 0.1


def test_make_reference_refuses_an_unknown_type():
    with pytest.raises(ValueError, match="reference.type = 'square'"):
        make_reference({'reference.type': 'square'})
