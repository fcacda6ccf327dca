# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Linear filters with exact zero-order-hold discretisation, cached by sample time.

Both filters integrate with the measured dt (ROS timers skip periods; the
discretisation is recomputed when dt changes and cached).
"""

from typing import Dict, Tuple

import numpy as np
from scipy.linalg import expm


class _HoldDiscretisation:
    """
    x' = A x + B u over one step, exact for a held or a linearly ramping u.

    x_k = Ad x_(k-1) + Gamma u_(k-1) + Lambda (u_k - u_(k-1)).  Lambda = 0 is the
    zero-order hold (right for the valve command, which is held); the full form is
    the first-order hold, right for sampled continuous signals (y, P_L, v_e),
    where holding the sample would skew the filter by half a period.
    """

    def __init__(self, a: np.ndarray, b: np.ndarray):
        self._a, self._b = a, b
        self._cache: Dict[float, Tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def discrete(self, dt: float):
        """Return (Ad^T, Gamma, Lambda) for the step dt (cached to 0.1 us)."""
        key = round(dt, 7)
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            n = len(self._b)
            mat = np.zeros((n + 2, n + 2))
            mat[:n, :n] = self._a * key
            mat[:n, n] = self._b * key
            mat[n, n + 1] = 1.0
            e = expm(mat)
            self._cache[key] = (e[:n, :n].T.copy(), e[:n, n].copy(), e[:n, n + 1].copy())
        return self._cache[key]


class StateVariableFilter:
    """
    F(s) = w^3/(s+w)^3 on several inputs, exact discretisation, cached by dt.

    State per input: (F x, sF x, s^2 F x).  ``ramp[i]`` says whether input i is a
    sampled continuous signal (first-order hold) or a held command (zero-order
    hold).  The update is plain scalar Python: for five 3-state filters that is
    several times faster than numpy's per-call overhead (it runs every sample).
    """

    def __init__(self, omega: float, ramp):
        self.omega = omega
        self.ramp = tuple(bool(r) for r in ramp)
        self.state = [[0.0, 0.0, 0.0] for _ in self.ramp]
        self.previous = [0.0] * len(self.ramp)
        w = omega
        self._hold = _HoldDiscretisation(
            np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-w ** 3, -3 * w * w, -3 * w]]),
            np.array([0.0, 0.0, w ** 3]))
        self._scalars: Dict[float, Tuple[float, ...]] = {}

    def _coefficients(self, dt: float):
        key = round(dt, 7)
        c = self._scalars.get(key)
        if c is None:
            if len(self._scalars) > 64:
                self._scalars.clear()
            ad_t, gamma, lam = self._hold.discrete(dt)
            a = ad_t.T   # x_new = a @ x + gamma u0 + lam du
            c = tuple(float(v) for v in (*a.ravel(), *gamma, *lam))
            self._scalars[key] = c
        return c

    def prepare(self, dt: float) -> None:
        """Compute the discretisation for dt now, not on the first (timed) step."""
        self._coefficients(dt)

    def reset(self, values) -> None:
        """Steady state at the given input values (all derivatives zero)."""
        self.state = [[float(v), 0.0, 0.0] for v in values]
        self.previous = [float(v) for v in values]

    def update(self, values, dt: float):
        """
        Advance by dt to the new samples ``values``; returns the per-input states.

        For a held input, ``values`` carries the value held over the step just ended.
        """
        a00, a01, a02, a10, a11, a12, a20, a21, a22, g0, g1, g2, l0, l1, l2 = \
            self._coefficients(dt)
        new_state = []
        for (x0, x1, x2), ramp, prev, value in zip(self.state, self.ramp, self.previous,
                                                   values):
            # a ramp starts at the previous sample; a held input is the value passed now
            if ramp:
                u0, du = prev, value - prev
            else:
                u0, du = value, 0.0
            new_state.append([a00 * x0 + a01 * x1 + a02 * x2 + g0 * u0 + l0 * du,
                              a10 * x0 + a11 * x1 + a12 * x2 + g1 * u0 + l1 * du,
                              a20 * x0 + a21 * x1 + a22 * x2 + g2 * u0 + l2 * du])
        self.state = new_state
        self.previous = list(values)
        return new_state


class CommandFilter:
    """
    Critically damped second-order filter giving a signal and two derivatives.

    The command filter of command-filtered backstepping (Farrell et al., IEEE TAC
    2009): its output and derivatives are bounded by the filter, whatever the
    input does, so a jump in the input never becomes an impulse in u.
    """

    def __init__(self, omega: float):
        w = omega
        self.omega = w
        self._hold = _HoldDiscretisation(np.array([[0.0, 1.0], [-w * w, -2.0 * w]]),
                                         np.array([0.0, w * w]))
        self._scalars: Dict[float, Tuple[float, ...]] = {}
        self.reset(0.0)

    def prepare(self, dt: float) -> None:
        """Compute the discretisation for dt now, not on the first (timed) step."""
        self._hold.discrete(dt)

    def reset(self, value: float) -> None:
        """Rest at ``value``."""
        self.y, self.yd = float(value), 0.0
        self.input = float(value)

    def update(self, value: float, dt: float) -> tuple:
        """Advance by dt (previous input held), then return (y, y', y'') at the new input."""
        key = round(dt, 7)
        c = self._scalars.get(key)
        if c is None:
            ad_t, gamma, _ = self._hold.discrete(dt)
            c = self._scalars[key] = tuple(float(v) for v in (*ad_t.T.ravel(), *gamma))
        a00, a01, a10, a11, g0, g1 = c
        y = a00 * self.y + a01 * self.yd + g0 * self.input
        yd = a10 * self.y + a11 * self.yd + g1 * self.input
        self.y, self.yd, self.input = y, yd, value
        w = self.omega
        return (y, yd, w * w * (value - y) - 2.0 * w * yd)
