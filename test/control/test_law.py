# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The backstepping chain: its Phi_i derivatives are exact along the model.

The law computes dPhi_2/dt, dPhi_3/dt and dPhi_4/dt with time jets along
dx/dt = f(x) + Delta_hat.  Here a trajectory of exactly that model is
integrated finely and the Phi_i it produces are differentiated numerically.
"""

import math

import numpy as np
import pytest

from eha_control.control.controllers import make_controller
from eha_control.control.params import DEFAULT_PARAMS, settings_of

# a constant load Delta_2 < 0 keeps P_L positive: h(x3) = sqrt(P_s - |x3|) has a kink at 0
DHAT = (-50.0, 2.0e6, 100.0)


def nominal_trajectory(ctrl, x0, t0, t1, dt):
    """RK4 of (2) with constant Delta_hat and a smooth valve command."""
    m = ctrl.model

    def f(t, x):
        u = 3.0 + math.sin(5.0 * t)
        return np.array([x[1], m.f2(x[1], x[2]) + DHAT[0], m.f3(x[1], x[2], x[3]) + DHAT[1],
                         x[4], m.f5(x[3], x[4], u) + DHAT[2]])
    ts = np.arange(t0, t1 + dt / 2, dt)
    xs = np.empty((len(ts), 5))
    x = np.array(x0, float)
    for i, t in enumerate(ts):
        xs[i] = x
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ts, xs


@pytest.mark.parametrize('form', ['compensation', 'literal'])
def test_phi_derivatives_match_numerical_derivatives(form):
    params = dict(DEFAULT_PARAMS, **{'model.deadzone_pos': 0.0, 'model.deadzone_neg': 0.0,
                                     'robust_form': form})
    ctrl = make_controller(settings_of(params))
    ts, xs = nominal_trajectory(ctrl, [0.01, 0.2, 2.2e6, 0.3, 0.0], 0.02, 0.12, 1e-5)
    phis = {k: [] for k in ('phi2', 'phi3', 'phi4', 'dphi2', 'dphi3', 'dphi4')}
    for t, x in zip(ts, xs):
        ctrl.law.compute(tuple(map(float, x)), DHAT, ctrl.transformation.jet(t),
                         ctrl.reference.jet(t), 1e-3)
        for k in phis:
            phis[k].append(ctrl.law.last[k])
    step = 3                                    # h = 3e-5 s
    idx = np.arange(2 * step, len(ts) - 2 * step, 500)
    for i in (2, 3, 4):
        p = np.array(phis[f'phi{i}'])
        d = np.array(phis[f'dphi{i}'])
        h = step * 1e-5
        numeric = (p[idx - 2 * step] - 8 * p[idx - step] + 8 * p[idx + step]
                   - p[idx + 2 * step]) / (12 * h)
        scale = np.max(np.abs(d))
        assert scale > 0
        err = np.abs(numeric - d[idx])
        # the 5-point difference has truncation error where a smooth sign is steep
        assert np.max(err) < 1e-4 * scale, (i, numeric, d[idx])
        assert np.median(err) < 1e-6 * scale, (i, numeric, d[idx])


def test_the_mu_transformation_is_exercised():
    ctrl = make_controller(settings_of())
    mu = [ctrl.transformation.jet(t)[1] for t in (0.02, 0.12)]
    assert mu[0] > 0 and mu[1] > mu[0]      # mu still grows in the tested window
