# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Time jets: a signal and its first three time derivatives, (f, f', f'', f''').

The backstepping law needs dPhi_2/dt .. d^3Phi_2/dt^3 (Phi_4 contains dPhi_3/dt,
which contains dPhi_2/dt, and u contains dPhi_4/dt).  Instead of expanding
those by hand, every intermediate quantity of the law is carried as a jet and
combined with the Leibniz and Faa di Bruno rules below: the derivatives are
exact along the model that generated the state jets.  Entries that would need
the (not yet known) valve command are NaN; the rules never let an entry of
order n depend on entries above n, so a NaN can only appear where it is unused.

Jets are plain 4-tuples of floats: this module is on the controller's hot path,
compiled by mypyc where the build can (setup.py), so every function is typed.
"""

import math
from typing import Final, Tuple

from eha_control.control.signals import TANH

Jet = Tuple[float, float, float, float]

NAN: Final = float('nan')


def const(c: float) -> Jet:
    """Return the jet of a constant."""
    return (c, 0.0, 0.0, 0.0)


def add(a: Jet, b: Jet) -> Jet:
    """Return a + b."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3])


def sub(a: Jet, b: Jet) -> Jet:
    """Return a - b."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3])


def scale(c: float, a: Jet) -> Jet:
    """Return c * a for a constant c."""
    return (c * a[0], c * a[1], c * a[2], c * a[3])


def axpy(a: Jet, c: float, b: Jet) -> Jet:
    """Return a + c * b: sums of scaled jets chain it, left to right."""
    return (a[0] + c * b[0], a[1] + c * b[1], a[2] + c * b[2], a[3] + c * b[3])


def mul(a: Jet, b: Jet) -> Jet:
    """Return a * b (Leibniz rule)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0,
            a1 * b0 + a0 * b1,
            a2 * b0 + 2.0 * a1 * b1 + a0 * b2,
            a3 * b0 + 3.0 * (a2 * b1 + a1 * b2) + a0 * b3)


def compose(f: Jet, a: Jet) -> Jet:
    """Return g(a(t)) given f = (g, g', g'', g''') evaluated at a[0] (Faa di Bruno)."""
    _, a1, a2, a3 = a
    return (f[0],
            f[1] * a1,
            f[2] * a1 * a1 + f[1] * a2,
            f[3] * a1 * a1 * a1 + 3.0 * f[2] * a1 * a2 + f[1] * a3)


def reciprocal(a: Jet) -> Jet:
    """Return 1 / a."""
    r = 1.0 / a[0]
    return compose((r, -r * r, 2.0 * math.pow(r, 3.0), -6.0 * math.pow(r, 4.0)), a)


def div(a: Jet, b: Jet) -> Jet:
    """Return a / b."""
    return mul(a, reciprocal(b))


def tanh(a: Jet) -> Jet:
    """Return the jet of the hyperbolic tangent: the smooth sign used for sgn()."""
    t = TANH(a[0])
    d = 1.0 - t * t
    return compose((t, d, -2.0 * t * d, d * (6.0 * t * t - 2.0)), a)


def shift(a: Jet) -> Jet:
    """Return the jet of da/dt; its third derivative is unknown (NaN)."""
    return (a[1], a[2], a[3], NAN)
