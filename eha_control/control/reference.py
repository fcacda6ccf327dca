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
Reference trajectories y_d(t) with derivatives up to the fifth.

The law uses y_d .. y_d^(5): Phi_2 contains y_d'' and y_d' (through R = y_d'' +
(b/m) y_d'), and u needs the third derivative of Phi_2.  Every reference here is
therefore C^5: sines, sums of sines, and steps smoothed by a degree-11
polynomial whose first five derivatives vanish at both ends.
"""

from dataclasses import dataclass
import math
from typing import Mapping, Sequence, Tuple, Union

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
        out = [self.offset, 0.0, 0.0, 0.0, 0.0, 0.0]
        for a, w, p in zip(self.amplitudes, self.omegas, self.phases):
            s, c = math.sin(w * t + p), math.cos(w * t + p)
            # d^k/dt^k sin = sin, cos, -sin, -cos, sin, cos (times w^k)
            cyc = (s, c, -s, -c)
            wk = a
            for k in range(ORDER + 1):
                out[k] += wk * cyc[k % 4]
                wk *= w
        return tuple(out)


def _smoothstep_coefficients(n: int = ORDER) -> np.ndarray:
    """Coefficients of S(x) on [0,1] with S(0)=0, S(1)=1, S^(k)(0)=S^(k)(1)=0, k<=n."""
    # S(x) = x^(n+1) sum_{k=0}^{n} C(n+k, k) C(2n+1, n-k) (-x)^k
    c = np.zeros(2 * n + 2)
    for k in range(n + 1):
        c[n + 1 + k] = math.comb(n + k, k) * math.comb(2 * n + 1, n - k) * (-1) ** k
    return c[::-1]   # numpy poly1d order (highest first)


_SMOOTH = np.poly1d(_smoothstep_coefficients())
_SMOOTH_DERIVS = [_SMOOTH.deriv(k) for k in range(ORDER + 1)]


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
        return tuple((lo if k == 0 else 0.0) + span * _SMOOTH_DERIVS[k](frac)
                     / self.transition ** k for k in range(ORDER + 1))


def make_reference(ref: Union[spec.Reference, Mapping]) -> Reference:
    """Build the reference from its typed group (or flat ``reference.*`` parameters)."""
    if isinstance(ref, Mapping):      # the flat form, over the defaults, validated
        from eha_control.control.params import merged, typed, validate
        ref = typed(validate(merged(ref))).reference
    if ref.type == 'sine':
        return MultiSine([ref.amplitude], [ref.omega], [ref.phase], ref.offset)
    if ref.type == 'multisine':
        return MultiSine(list(ref.amplitudes), list(ref.omegas), list(ref.phases), ref.offset)
    if ref.type == 'steps':
        return SmoothSteps(list(ref.levels), ref.period, ref.transition)
    if ref.type == 'zero':
        return MultiSine([], [], [], ref.offset)
    raise ValueError(f"reference.type = {ref.type!r} must be one of {REFERENCE_TYPES}")
