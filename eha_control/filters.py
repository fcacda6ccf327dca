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
        self._cache = {}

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
    hold).
    """

    def __init__(self, omega: float, ramp):
        self.omega = omega
        self.ramp = np.asarray(ramp, dtype=float)
        self.state = np.zeros((len(self.ramp), 3))
        self.previous = np.zeros(len(self.ramp))
        w = omega
        self._hold = _HoldDiscretisation(
            np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-w ** 3, -3 * w * w, -3 * w]]),
            np.array([0.0, 0.0, w ** 3]))

    def prepare(self, dt: float) -> None:
        """Compute the discretisation for dt now, not on the first (timed) step."""
        self._hold.discrete(dt)

    def reset(self, values) -> None:
        """Steady state at the given input values (all derivatives zero)."""
        self.state[:] = 0.0
        self.state[:, 0] = values
        self.previous = np.asarray(values, dtype=float).copy()

    def update(self, values, dt: float) -> np.ndarray:
        """
        Advance by dt to the new samples ``values``; returns the (n_inputs, 3) state.

        For a held input, ``values`` carries the value held over the step just ended.
        """
        ad_t, gamma, lam = self._hold.discrete(dt)
        values = np.asarray(values, dtype=float)
        # a ramp starts at the previous sample; a held input is the value passed now
        start = np.where(self.ramp > 0.0, self.previous, values)
        self.state = (self.state @ ad_t + np.multiply.outer(start, gamma)
                      + np.multiply.outer(self.ramp * (values - self.previous), lam))
        self.previous = values
        return self.state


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
        self.reset(0.0)

    def prepare(self, dt: float) -> None:
        """Compute the discretisation for dt now, not on the first (timed) step."""
        self._hold.discrete(dt)

    def reset(self, value: float) -> None:
        """Rest at ``value``."""
        self.state = np.array([value, 0.0])
        self.input = value

    def update(self, value: float, dt: float) -> tuple:
        """Advance by dt (previous input held), then return (y, y', y'') at the new input."""
        ad_t, gamma, _ = self._hold.discrete(dt)
        self.state = self.state @ ad_t + gamma * self.input
        self.input = value
        y, yd = float(self.state[0]), float(self.state[1])
        w = self.omega
        return (y, yd, w * w * (value - y) - 2.0 * w * yd)
