# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Linear filters with a repeated real pole, discretised exactly for every sample time.

Both filters integrate with the measured dt: a realtime loop's periods jitter
by microseconds, so every step has its own dt.  The discretisation is in closed
form (no matrix exponential, no cache to miss): about a microsecond per dt.
"""

import math
from typing import List, Sequence, Tuple

# A period within this of the last one reuses its coefficients: the difference of
# two float stamps k T and (k - 1) T is T only to a few ulps.
DT_TOLERANCE = 1e-12   # s


def decay_moments(w: float, h: float, n: int) -> List[float]:
    """
    Return I_k = integral over [0, h] of exp(-w tau) tau^k / k! d tau, for k = 0..n.

    Where w h < 1 as a power series (the closed form would cancel), else
    I_k = (1 - exp(-w h) sum_(j <= k) (w h)^j / j!) / w^(k + 1).
    """
    x = w * h
    out = []
    if x < 1.0:
        for k in range(n + 1):
            # h^(k+1)/k! sum_m (-x)^m / (m! (k + m + 1))
            total, term, m = 0.0, 1.0, 0
            while True:
                piece = term / (k + m + 1)
                total += piece
                if abs(piece) <= 1e-17 * abs(total) or m > 40:
                    break
                m += 1
                term *= -x / m
            out.append(total * h ** (k + 1) / math.factorial(k))
        return out
    e = math.exp(-x)
    partial, power = 0.0, 1.0
    for k in range(n + 1):
        partial += power           # sum_(j <= k) x^j / j!
        out.append((1.0 - e * partial) / w ** (k + 1))
        power *= x / (k + 1)
    return out


class HoldDiscretisation:
    """
    x' = A x + B u over one step, exact for a held or a linearly ramping u.

    A is the companion matrix of (s + w)^n and B = (0, .., 0, w^n): the filters
    here.  x_k = Ad x_(k-1) + Gamma u_(k-1) + Lambda (u_k - u_(k-1)).  Lambda = 0
    is the zero-order hold (right for the valve command, which is held); the
    full form is the first-order hold, right for sampled continuous signals (y,
    P_L, v_e), where holding the sample would skew the filter by half a period.

    In the time s = w t and the states D^-1 x, D = diag(1, w, .., w^(n-1)), the
    filter is the one of w = 1, whose N = A + I is nilpotent with entries of
    order one: exp(A s) = exp(-s) sum_(k < n) N^k s^k / k!, Gamma = sum_k N^k B I_k
    and Lambda = sum_k N^k B (I_k - (k + 1) I_(k+1) / x), x = w dt, with the
    moments I_k of ``decay_moments``; D scales the result back.
    """

    def __init__(self, omega: float, order: int):
        n = order
        self.omega, self.order = omega, n
        nil = [[1.0 if j == i + 1 or i == j else 0.0 for j in range(n)] for i in range(n)]
        nil[n - 1] = [-float(math.comb(n, k)) + (1.0 if k == n - 1 else 0.0) for k in range(n)]
        power = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
        self._powers: List[List[float]] = []     # N^k, row-major (w = 1)
        self._powers_b: List[List[float]] = []   # N^k B (w = 1)
        for _ in range(n):
            self._powers.append([power[i][j] for i in range(n) for j in range(n)])
            self._powers_b.append([power[i][n - 1] for i in range(n)])
            power = [[sum(power[i][m] * nil[m][j] for m in range(n)) for j in range(n)]
                     for i in range(n)]
        # D scales entry (i, j) of Ad by w^(i - j), entry i of Gamma and Lambda by w^i
        self._scale_ad = [omega ** (i - j) for i in range(n) for j in range(n)]
        self._scale_b = [omega ** i for i in range(n)]
        self._dt = float('nan')               # the last dt, and its coefficients
        self._c: Tuple[float, ...] = ()

    def coefficients(self, dt: float) -> Tuple[float, ...]:
        """Return Ad (row-major), Gamma and Lambda flat for the step dt, the last dt's reused."""
        if not abs(dt - self._dt) <= DT_TOLERANCE:
            ad, gamma, lam = self.discrete(dt)
            self._dt, self._c = dt, tuple(ad + gamma + lam)
        return self._c

    def discrete(self, dt: float) -> Tuple[List[float], List[float], List[float]]:
        """Return (Ad row-major, Gamma, Lambda) for the step dt > 0."""
        n, x = self.order, self.omega * dt
        moments = decay_moments(1.0, x, n)
        ad = [0.0] * (n * n)
        gamma = [0.0] * n
        lam = [0.0] * n
        scale = math.exp(-x)            # exp(-x) x^k / k!
        for k in range(n):
            p, pb = self._powers[k], self._powers_b[k]
            for i in range(n * n):
                ad[i] += scale * p[i]
            ramp = moments[k] - (k + 1) * moments[k + 1] / x
            for i in range(n):
                gamma[i] += pb[i] * moments[k]
                lam[i] += pb[i] * ramp
            scale *= x / (k + 1)
        return ([a * c for a, c in zip(ad, self._scale_ad)],
                [g * c for g, c in zip(gamma, self._scale_b)],
                [v * c for v, c in zip(lam, self._scale_b)])


class StateVariableFilter:
    """
    F(s) = w^3/(s+w)^3 on several inputs, discretised exactly for each dt.

    State per input: (F x, sF x, s^2 F x).  ``ramp[i]`` says whether input i is a
    sampled continuous signal (first-order hold) or a held command (zero-order
    hold).  The update is scalar arithmetic (compiled: control/compiled.py): for
    five 3-state filters far faster than numpy's per-call overhead.
    """

    def __init__(self, omega: float, ramp):
        self.omega = omega
        self.ramp = tuple(bool(r) for r in ramp)
        self.state = [[0.0, 0.0, 0.0] for _ in self.ramp]
        self.previous = [0.0] * len(self.ramp)
        self._hold = HoldDiscretisation(omega, 3)

    def prepare(self, dt: float) -> None:
        """Compute the discretisation for dt now, not on the first (timed) step."""
        self._hold.coefficients(dt)

    def reset(self, values) -> None:
        """Steady state at the given input values (all derivatives zero)."""
        self.state = [[float(v), 0.0, 0.0] for v in values]
        self.previous = [float(v) for v in values]

    def update(self, values: Sequence[float], dt: float) -> List[List[float]]:
        """
        Advance by dt to the new samples ``values``; returns the per-input states.

        For a held input, ``values`` carries the value held over the step just ended.
        """
        # x_new = Ad x + Gamma u0 + Lambda du
        a00, a01, a02, a10, a11, a12, a20, a21, a22, g0, g1, g2, l0, l1, l2 = \
            self._hold.coefficients(dt)
        new_state = []
        for i, value in enumerate(values):
            x0, x1, x2 = self.state[i]
            # a ramp starts at the previous sample; a held input is the value passed now
            if self.ramp[i]:
                u0 = self.previous[i]
                du = value - u0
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
        self.omega = omega
        self._hold = HoldDiscretisation(omega, 2)
        self.reset(0.0)

    def prepare(self, dt: float) -> None:
        """Compute the discretisation for dt now, not on the first (timed) step."""
        self._hold.coefficients(dt)

    def reset(self, value: float) -> None:
        """Rest at ``value``."""
        self.y, self.yd = float(value), 0.0
        self.input = float(value)

    def update(self, value: float, dt: float) -> Tuple[float, float, float]:
        """Advance by dt (previous input held), then return (y, y', y'') at the new input."""
        a00, a01, a10, a11, g0, g1, _, _ = self._hold.coefficients(dt)   # held: no Lambda
        y = a00 * self.y + a01 * self.yd + g0 * self.input
        yd = a10 * self.y + a11 * self.yd + g1 * self.input
        self.y, self.yd, self.input = y, yd, value
        w = self.omega
        return (y, yd, w * w * (value - y) - 2.0 * w * yd)
