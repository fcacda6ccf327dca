# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Reference trajectories y_d(t) with derivatives up to the fifth.

The law uses y_d .. y_d^(5): Phi_2 contains y_d'' and y_d' (through R = y_d'' +
(b/m) y_d'), and u needs the third derivative of Phi_2.  Every reference here is
therefore C^5: sines, sums of sines, and steps smoothed by a degree-11
polynomial whose first five derivatives vanish at both ends.
"""

from dataclasses import dataclass
import math
from typing import Final, Mapping, Sequence, Tuple, Union

import numpy as np

from eha_control.control import spec
from eha_control.control.spec import REFERENCE_TYPES

ORDER = 5   # highest derivative a reference provides


class Reference:
    """Base class: ``jet(t)`` returns (y_d, y_d', ..., y_d^(5))."""

    def jet(self, t: float) -> Tuple[float, ...]:
        raise NotImplementedError


@dataclass(frozen=True)
class MultiSine(Reference):
    """offset + sum_k amplitude_k sin(omega_k t + phase_k)."""

    amplitudes: Sequence[float]
    omegas: Sequence[float]
    phases: Sequence[float]
    offset: float = 0.0

    def jet(self, t: float) -> Tuple[float, ...]:
        # unrolled in C doubles (a list and a cycle tuple were boxed floats, and
        # two calls a step with a latency predictor: a tenth of the step)
        o0, o1, o2, o3, o4, o5 = self.offset, 0.0, 0.0, 0.0, 0.0, 0.0
        amplitudes, omegas, phases = self.amplitudes, self.omegas, self.phases
        for i in range(min(len(amplitudes), len(omegas), len(phases))):
            w, p = omegas[i], phases[i]
            s, c = math.sin(w * t + p), math.cos(w * t + p)
            # d^k/dt^k sin = sin, cos, -sin, -cos, sin, cos (times w^k)
            wk = amplitudes[i]
            o0 += wk * s
            wk *= w
            o1 += wk * c
            wk *= w
            o2 += wk * -s
            wk *= w
            o3 += wk * -c
            wk *= w
            o4 += wk * s
            wk *= w
            o5 += wk * c
        return (o0, o1, o2, o3, o4, o5)


def _smoothstep_coefficients(n: int = ORDER) -> np.ndarray:
    """Coefficients of S(x) on [0,1] with S(0)=0, S(1)=1, S^(k)(0)=S^(k)(1)=0, k<=n."""
    # S(x) = x^(n+1) sum_{k=0}^{n} C(n+k, k) C(2n+1, n-k) (-x)^k
    c = np.zeros(2 * n + 2)
    for k in range(n + 1):
        c[n + 1 + k] = math.comb(n + k, k) * math.comb(2 * n + 1, n - k) * (-1) ** k
    return c[::-1]   # numpy poly1d order (highest first)


_SMOOTH = np.poly1d(_smoothstep_coefficients())
_SMOOTH_DERIVS = [_SMOOTH.deriv(k) for k in range(ORDER + 1)]
# their coefficients as floats, for the per-step jets: a poly1d call costs
# microseconds of numpy overhead on a scalar (a steps reference: 4x a run's CPU)
_SMOOTH_COEFFS: Final[Tuple[Tuple[float, ...], ...]] = tuple(
    tuple(float(c) for c in d.coeffs) for d in _SMOOTH_DERIVS)


def smooth(k: int, x: float) -> float:
    """Return S^(k)(x) for a float: numpy.polyval's Horner arithmetic, to the bit."""
    y = 0.0
    for c in _SMOOTH_COEFFS[k]:
        y = y * x + c
    return y


@dataclass(frozen=True)
class SmoothSteps(Reference):
    """Steps through ``levels`` every ``period`` s, each a C^5 transition of ``transition`` s."""

    levels: Sequence[float]
    period: float
    transition: float

    def jet(self, t: float) -> Tuple[float, ...]:
        if t <= 0.0 or len(self.levels) < 2:
            return (float(self.levels[0]),) + (0.0,) * ORDER
        i = min(int(t // self.period), len(self.levels) - 2)
        frac = (t - i * self.period) / self.transition
        lo, hi = self.levels[i], self.levels[i + 1]
        if t >= (len(self.levels) - 1) * self.period or frac >= 1.0:
            level = hi if frac >= 1.0 or t >= (len(self.levels) - 1) * self.period else lo
            return (float(level),) + (0.0,) * ORDER
        span = hi - lo
        return tuple((lo if k == 0 else 0.0) + span * smooth(k, frac)
                     / self.transition ** k for k in range(ORDER + 1))


def make_reference(ref: Union[spec.Reference, Mapping]) -> Reference:
    """Build the reference from its typed group (or flat ``reference.*`` parameters)."""
    if isinstance(ref, Mapping):      # the flat form, over the defaults, validated
        from eha_control.control.params import settings_of
        ref = settings_of(ref).reference
    if ref.type == 'sine':
        return MultiSine([ref.amplitude], [ref.omega], [ref.phase], ref.offset)
    if ref.type == 'multisine':
        return MultiSine(list(ref.amplitudes), list(ref.omegas), list(ref.phases), ref.offset)
    if ref.type == 'steps':
        return SmoothSteps(list(ref.levels), ref.period, ref.transition)
    if ref.type == 'zero':
        return MultiSine([], [], [], ref.offset)
    if ref.type == 'hold':
        return Hold(ref.offset)      # until the controller starts: the piston's position then
    raise ValueError(f"reference.type = {ref.type!r} must be one of {REFERENCE_TYPES}")


# the peaks |S^(k)| on [0, 1], k = 0..ORDER: a transition of span D and duration
# T moves at most SMOOTH_PEAK[k] D / T^k in its k-th derivative
SMOOTH_PEAK = tuple(float(np.max(np.abs(_SMOOTH_DERIVS[k](np.linspace(0.0, 1.0, 20001)))))
                    for k in range(ORDER + 1))
LIMITED = 3          # the derivatives with a limit: velocity, acceleration, jerk


@dataclass(frozen=True)
class Hold(Reference):
    """A constant position: the piston's at activation (``reference.type: hold``)."""

    position: float = 0.0

    def jet(self, t: float) -> Tuple[float, ...]:
        return (self.position,) + (0.0,) * ORDER


def limits_of(ref: spec.Reference) -> Tuple[float, ...]:
    """Return the limits on |y_d'|, |y_d''|, |y_d'''| of a blend or a setpoint move."""
    return (ref.max_velocity, ref.max_acceleration, ref.max_jerk)


class StartBlend(Reference):
    """
    y_d = y0 + S(tau) (r(t) - y0) with tau = (t - t_start) / T: from y0 at rest onto r(t).

    S is the degree-11 smoothstep, so every derivative up to the fifth is zero
    at t_start and continuous at t_start + T (C^5, as the law needs); the
    derivatives follow by Leibniz.  T is ``duration`` or longer: long enough
    that the catch-up part, y_d^(k) - S r^(k), stays within ``limits`` (it is
    what the blend adds to the trajectory's own motion).
    """

    def __init__(self, trajectory: Reference, y0: float, t_start: float, duration: float,
                 limits: Sequence[float]):
        self.trajectory, self.y0, self.t_start = trajectory, float(y0), float(t_start)
        self.duration = blend_duration(trajectory, self.y0, self.t_start, duration, limits)

    def jet(self, t: float) -> Tuple[float, ...]:
        r = self.trajectory.jet(t)
        tau = (t - self.t_start) / self.duration
        if tau >= 1.0:
            return r
        if tau <= 0.0:
            return (self.y0,) + (0.0,) * ORDER
        g = (r[0] - self.y0,) + tuple(r[1:])
        s = [smooth(j, tau) / self.duration ** j for j in range(ORDER + 1)]
        out = [sum(math.comb(k, j) * s[j] * g[k - j] for j in range(k + 1))
               for k in range(ORDER + 1)]
        out[0] += self.y0
        return tuple(out)


def blend_duration(trajectory: Reference, y0: float, t_start: float, duration: float,
                   limits: Sequence[float], grid: int = 400) -> float:
    """
    Return the shortest T >= duration whose catch-up part stays within ``limits``.

    The catch-up part of derivative k is sum_{j>=1} C(k,j) S^(j) g^(k-j) / T^j
    (g = r - y0); each term is kept within limit_k / k, with the peaks of g and
    its derivatives over the blend sampled on ``grid`` points.  The peaks grow
    with T, bounded for every reference type here, so the iteration settles.
    """
    T = duration
    for _ in range(50):
        jets = np.array([trajectory.jet(t_start + T * i / grid) for i in range(grid + 1)])
        peaks = np.max(np.abs(jets), axis=0)
        peaks[0] = np.max(np.abs(jets[:, 0] - y0))
        need = T
        for k, limit in enumerate(limits, start=1):
            for j in range(1, k + 1):
                term = math.comb(k, j) * SMOOTH_PEAK[j] * peaks[k - j]
                need = max(need, (k * term / limit) ** (1.0 / j))
        if need <= T * (1.0 + 1e-9):
            return T
        T = need
    return T


class SetpointFilter(Reference):
    """
    The pre-filter of run-time setpoints: y_d and five derivatives, C^5, limited.

    y_d = y0 + sum_i (target_i - target_(i-1)) S((t - t_i) / T_i): each new
    target adds a degree-11 smoothstep of its difference to the previous
    target, so y_d stays C^5 through any setpoint sequence and ends at rest on
    the last one.  From rest T_i is the smoothstep's own at the limits; over a
    running step it is the shortest (within 10 %) for which the sum,
    sampled over the new step, keeps velocity, acceleration and jerk within
    ``limits`` and y_d inside ``window``; targets are clamped into ``window``
    (the soft stroke window).
    """

    def __init__(self, y0: float, t_start: float, limits: Sequence[float],
                 window: Tuple[float, float] = (-math.inf, math.inf)):
        self.limits = tuple(float(v) for v in limits)
        self.window = window
        self.base = self.target = float(y0)     # base: the sum of the steps that ended
        self.steps: list = []                   # (t_i, T_i, span_i), the active ones
        self.t_start = float(t_start)
        self._rest, self._end = (self.target,) + (0.0,) * ORDER, self.t_start

    def clamp(self, target: float) -> float:
        """Return ``target`` inside the window."""
        lo, hi = self.window
        return min(max(float(target), lo), hi)

    @property
    def end(self) -> float:
        """Return the time the last step ends (the reference then rests on target)."""
        return max((t + T for t, T, _ in self.steps), default=self.t_start)

    def retarget(self, t: float, target: float) -> None:
        """Move to ``target`` (clamped), starting at ``t``."""
        target = self.clamp(target)
        span = target - self.target
        if span == 0.0:
            return
        for step in [s for s in self.steps if s[0] + s[1] <= t]:
            self.steps.remove(step)          # ended: part of the base
            self.base += step[2]
        if not self.steps:
            self.base = self.target          # exactly, not a sum of spans
        T = max(_rest_to_rest(abs(span), self.limits), 1e-3)

        def excess(T: float) -> float:
            return self._excess(t, (t, T, span), max(self.end, t + T))
        # from rest the smoothstep at its limits is exact, and monotone between two
        # points of the window: no search (a step test costs microseconds, not ms)
        if self.steps and excess(T) > 1e-6:
            # longer steps add less to the sum: double until it fits, then bisect
            # (in log T) to within 10 %; about 15 evaluations, a few ms
            lo, hi = T, 2.0 * T
            for _ in range(20):
                if excess(hi) <= 1e-6:
                    break
                lo, hi = hi, 2.0 * hi
            while hi > 1.1 * lo:
                mid = math.sqrt(lo * hi)
                lo, hi = (lo, mid) if excess(mid) <= 1e-6 else (mid, hi)
            T = hi
        self.steps.append((float(t), T, span))
        self.target = target
        self._rest = (target,) + (0.0,) * ORDER
        self._end = self.end

    def _excess(self, t0: float, step, t1: float, grid: int = 200) -> float:
        """Return by how much (relative) the sum with ``step`` exceeds a limit on [t0, t1]."""
        ts = np.linspace(t0, t1, grid + 1)
        jets = np.zeros((LIMITED + 1, ts.size))
        for ti, T, span in self.steps + [step]:
            tau = np.clip((ts - ti) / T, 0.0, 1.0)
            for k in range(LIMITED + 1):
                jets[k] += span * _SMOOTH_DERIVS[k](tau) / T ** k
        jets[0] += self.base
        lo, hi = self.window
        over = [np.max(np.abs(jets[k])) / limit - 1.0
                for k, limit in enumerate(self.limits, start=1)]
        over.append(max(lo - np.min(jets[0]), np.max(jets[0]) - hi) / abs(step[2]))
        return float(max(over))

    def jet(self, t: float) -> Tuple[float, ...]:
        if t >= self._end:
            return self._rest
        out = [self.base] + [0.0] * ORDER
        for ti, T, span in self.steps:
            tau = (t - ti) / T
            if tau >= 1.0:
                out[0] += span
            elif tau > 0.0:
                for k in range(ORDER + 1):
                    out[k] += span * smooth(k, tau) / T ** k
        return tuple(out)


def _rest_to_rest(span: float, limits: Sequence[float]) -> float:
    """Return the duration of a smoothstep over ``span`` at its limits (0 for no span)."""
    return max([(SMOOTH_PEAK[k] * span / limit) ** (1.0 / k)
                for k, limit in enumerate(limits, start=1)] + [0.0])


def start_reference(trajectory: Reference, ref: spec.Reference, y0: float,
                    t_start: float, restart: bool = False) -> Reference:
    """
    Return the reference a controller follows from ``t_start`` on, the piston at ``y0``.

    hold: y0.  start immediate: the trajectory as it is, at the first start
    only.  start blend, and every ``restart`` (after a fault, a re-activation):
    the trajectory reached from y0 at rest (StartBlend).  Measured on the paper
    rig: restarted after a driver stopped for 150-400 ms, the trajectory in
    absolute time diverged, the blend holds 60 mm (docs/robustness.md).
    """
    if isinstance(trajectory, Hold) or ref.type == 'hold':
        return Hold(float(y0))
    if ref.start == 'immediate' and not restart:
        return trajectory
    return StartBlend(trajectory, y0, t_start, ref.blend_time, limits_of(ref))
