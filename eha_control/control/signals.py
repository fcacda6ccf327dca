# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""What a driver measures at one sample time, in SI units."""

from dataclasses import dataclass
import math
from typing import Callable, Final, List, Tuple

NAN = float('nan')
# mypyc compiles math.isinf, isnan, pow and copysign to C but calls isfinite and
# tanh through the module, boxed: these are the hot path's (a module-level Final
# is a C global; the Python call of tanh remains, the attribute lookup goes)
TANH: Final[Callable[[float], float]] = math.tanh


def finite(x: float) -> bool:
    """Return True unless x is infinite or NaN (math.isfinite, in two C tests)."""
    return not (math.isinf(x) or math.isnan(x))


@dataclass
class Measurement:
    """
    One sample of the measured outputs x1 = y, x3 = P_L, x4 = v_e.

    The full-state fields are NaN on a real rig; the simulator fills them in
    ``full_state`` mode, where the observer is given the true states and their
    derivatives (as in the paper's proofs).
    """

    t: float            # s, sample time
    y: float            # m, piston position
    p_load: float       # Pa, P_L = P_A - P_B
    spool: float        # v_e units (the model's spool displacement signal)
    velocity: float = NAN       # x2, m/s       (full state only)
    spool_rate: float = NAN     # x5, 1/s       (full state only)
    accel: float = NAN          # dx2/dt, m/s^2 (full state only)
    p_load_rate: float = NAN    # dx3/dt, Pa/s  (full state only)
    spool_accel: float = NAN    # dx5/dt, 1/s^2 (full state only)

    def is_sound(self) -> bool:
        """Return True when the measured outputs and the stamp are finite."""
        return all(math.isfinite(v) for v in (self.t, self.y, self.p_load, self.spool))

    def has_full_state(self) -> bool:
        """Return True when the full-state fields are all finite."""
        return all(math.isfinite(v) for v in (
            self.velocity, self.spool_rate, self.accel, self.p_load_rate, self.spool_accel))


def first_order_hold(previous: Tuple[float, float, float], meas: Measurement, n: int,
                     at: float = 1.0) -> List[Tuple[float, float, float]]:
    """
    Return (y, P_L, v_e) at (j + at) / n of the way from ``previous`` to ``meas``, j < n.

    The measured outputs are samples of continuous signals, so an estimator that
    integrates in n sub-steps between two samples interpolates them linearly
    (first-order hold): ``at=1`` gives each sub-step's end, ``at=0.5`` its middle.
    """
    y0, p0, v0 = previous
    dy, dp, dv = meas.y - y0, meas.p_load - p0, meas.spool - v0
    out = []
    for j in range(n):
        frac = (j + at) / n
        out.append((y0 + frac * dy, p0 + frac * dp, v0 + frac * dv))
    return out


class ValveHold:
    """
    A fault's safe value, told between two estimator updates, held from a time on.

    Until then the valve held the commands as sent (a stall before the fault
    left it at its last command).  ``hold`` keeps the earliest time (the
    fault's first safe command); ``take`` hands (time, value) to the coming
    update and forgets them; ``command_at`` reads the command of one sub-step.
    """

    def __init__(self) -> None:
        self.t = math.inf
        self.u = 0.0

    def hold(self, u: float, t: float) -> None:
        """Hear that the valve holds u from time t on."""
        self.t = min(self.t, t)
        self.u = u

    def clear(self) -> None:
        """Forget a hold (a reset)."""
        self.t = math.inf

    def take(self) -> Tuple[float, float]:
        """Return (time, value) of the hold for the coming update and forget it."""
        t, self.t = self.t, math.inf
        return t, self.u


def command_at(mid: float, u_prev: float, held: Tuple[float, float]) -> float:
    """Return the command over the sub-step with midpoint ``mid`` (u_prev before the hold)."""
    return u_prev if mid < held[0] else held[1]
