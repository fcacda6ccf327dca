# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The nominal EHA model (2) that the observer and the control law are built on.

x1 = y, x2 = dy/dt, x3 = P_L, x4 = v_e, x5 = dv_e/dt.  The nominal model keeps
the linear valve k_q x4 and drops friction, dead zone, bias and disturbances:
those are the lumped Delta_2, Delta_3, Delta_5 that the FTDO estimates.
"""

from dataclasses import dataclass, fields
import math
from typing import Any, Final, Iterable, Tuple

from eha_control.control.fields import above, at_least, param

State = Tuple[float, float, float, float, float]    # x1 .. x5

# Where the orifice term sqrt(P_s - |P_L|) is evaluated, |P_L| is capped at
# (1 - H_FLOOR_FRACTION) * P_s: the law divides by it (24), and a zero there
# would command an infinite spool opening.
H_FLOOR_FRACTION: Final = 0.01


def reduce_frozen(obj: Any) -> Tuple[Any, Tuple[Any, ...]]:
    """
    Pickle and copy a frozen dataclass through its constructor (its ``__reduce__``).

    Compiled by mypyc, a frozen dataclass refuses the field-by-field restore
    that copy and pickle use by default.
    """
    return (type(obj), tuple(getattr(obj, f.name) for f in fields(obj)))


def dead_zone(x: float, pos: float, neg: float) -> float:
    """
    Return the spool opening past an overlap: x - pos above pos, x + neg below -neg, else 0.

    The one dead-zone formula: the rig's true valve (eha_sim/rig.py) and the
    nominal model's overlap (``NominalModel.opening``) both use it.
    """
    if x > pos:
        return x - pos
    if x < -neg:
        return x + neg
    return 0.0


@dataclass(frozen=True)
class NominalModel:
    """The nominal model (2) the observer and the law use, SI units."""

    m: float = param(440.0, 'kg', 'moving mass', above(0.0))
    A_p: float = param(0.01, 'm^2', 'piston area', above(0.0))
    V0: float = param(0.004, 'm^3', 'chamber volume at centre', above(0.0))
    beta_e: float = param(1.0e9, 'Pa', "effective bulk modulus (the paper's rho)", above(0.0))
    k_e: float = param(0.49, '', 'valve input gain (v_e per V)', above(0.0))
    omega_v: float = param(152.0, 'rad/s', 'valve natural frequency', above(0.0))
    zeta_v: float = param(0.92, '', 'valve damping ratio', above(0.0))
    P_s: float = param(1.0e7, 'Pa', 'supply pressure', above(0.0))
    b: float = param(2000.0, 'N s/m', 'viscous friction', above(0.0))
    k_q: float = param(1.0e-6, 'm^3/(s V sqrt(Pa))', 'valve flow gain', above(0.0))
    # the valve's overlap (v_e units); 0 is the paper's linear valve (2)
    deadzone_pos: float = param(0.3, 'v_e', "nominal valve overlap, opening side (0: the paper's "
                                'linear valve)', at_least(0.0, 'dead zone width must be >= 0'))
    deadzone_neg: float = param(0.3, 'v_e', 'nominal valve overlap, closing side',
                                at_least(0.0, 'dead zone width must be >= 0'))

    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]:
        return reduce_frozen(self)

    def opening(self, x4: float) -> float:
        """
        Effective spool opening: x4 outside the nominal dead zone, 0 inside.

        With zero dead zone this is x4 itself and (2) is the paper's; a lab that
        knows its valve's overlap puts it here and the FTDO is left with the
        mismatch only (see docs/derivation.md, "Dead zone").
        """
        return dead_zone(x4, self.deadzone_pos, self.deadzone_neg)

    def opening_slope(self, x4: float) -> float:
        """Return d opening / d x4 (0 inside the dead zone, 1 outside)."""
        return 1.0 if (x4 > self.deadzone_pos or x4 < -self.deadzone_neg) else 0.0

    @property
    def k_v(self) -> float:
        """2 rho A_P / V0: pressure rate per unit piston velocity."""
        return 2.0 * self.beta_e * self.A_p / self.V0

    @property
    def c_g(self) -> float:
        """2 rho k_q / V0: the valve gain of (2) without the orifice root."""
        return 2.0 * self.beta_e * self.k_q / self.V0

    def orifice_root(self, p_load: float) -> float:
        """sqrt(P_s - |P_L|), guarded away from zero (see H_FLOOR_FRACTION)."""
        return math.sqrt(max(self.P_s - abs(p_load), H_FLOOR_FRACTION * self.P_s))

    def f2(self, x2: float, x3: float) -> float:
        """Nominal dx2/dt of (2) without Delta_2."""
        return (-self.b * x2 + self.A_p * x3) / self.m

    def f3(self, x2: float, x3: float, x4: float) -> float:
        """Nominal dx3/dt of (2) without Delta_3."""
        return -self.k_v * x2 + self.c_g * self.orifice_root(x3) * self.opening(x4)

    def f5(self, x4: float, x5: float, u: float) -> float:
        """Nominal dx5/dt of (2) without Delta_5."""
        w2 = self.omega_v * self.omega_v
        return -w2 * x4 - 2.0 * self.zeta_v * self.omega_v * x5 + self.k_e * w2 * u

    def rate(self, x: State, u: float, dhat: Tuple[float, float, float]) -> State:
        """Return dx/dt = f(x, u) + Delta_hat of (2), Delta_hat = (Delta_2, Delta_3, Delta_5)."""
        return (x[1], self.f2(x[1], x[2]) + dhat[0], self.f3(x[1], x[2], x[3]) + dhat[1],
                x[4], self.f5(x[3], x[4], u) + dhat[2])


def predict(model: NominalModel, x: State, dhat: Tuple[float, float, float],
            commands: Iterable[float], dt: float) -> State:
    """
    Return the state after the held ``commands`` (one per period dt).

    Integrates the nominal model (2) with Delta_hat held, dx/dt = f(x, u) + Delta_hat,
    one classical RK4 step per period (the hydraulic mode, about 340 rad/s, is
    resolved to 1e-4 of its amplitude per step at 1 kHz).
    """
    h2 = 0.5 * dt
    for u in commands:
        a = model.rate(x, u, dhat)
        b = model.rate(_moved(x, h2, a), u, dhat)
        c = model.rate(_moved(x, h2, b), u, dhat)
        d = model.rate(_moved(x, dt, c), u, dhat)
        x = (x[0] + dt / 6.0 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
             x[1] + dt / 6.0 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
             x[2] + dt / 6.0 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
             x[3] + dt / 6.0 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]),
             x[4] + dt / 6.0 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]))
    return x


def _moved(x: State, h: float, rate: State) -> State:
    """Return x + h rate."""
    return (x[0] + h * rate[0], x[1] + h * rate[1], x[2] + h * rate[2], x[3] + h * rate[3],
            x[4] + h * rate[4])
