# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The polarity and sign check of a rig's recorded excitation, before any fit.

The model (2) fixes three signs: +u opens the spool positively (k_e > 0),
a positive opening extends the piston (flow into chamber A), and the load
pressure P_L = p_A - p_B pushes the way the piston moves against friction
and damping.  On a slow excitation each shows as a positive correlation:
v_e with u, dy/dt with v_e, P_L with dy/dt.  A negative one is a sign
inverted somewhere between the rig and the controller (a scale's sign, a
swapped port or sensor), which no fit can repair.
"""

from dataclasses import dataclass
from typing import List

import numpy as np

# below this |correlation| a channel was not excited enough to tell its sign
MIN_CORRELATION = 0.2
SMOOTH = 0.01       # s: the moving average under the piston's velocity


@dataclass(frozen=True)
class SignCheck:
    """The three correlations of the model's signs, and what they say."""

    spool_vs_command: float
    piston_vs_spool: float
    pressure_vs_piston: float

    def problems(self) -> List[str]:
        """Return one line per sign the recording contradicts (empty: every sign holds)."""
        out = []
        if self.spool_vs_command < -MIN_CORRELATION:
            out.append(f'the spool moves against the command (corr(v_e, u) = '
                       f'{self.spool_vs_command:.2f} < 0): the valve command or the spool '
                       'sensor is inverted (io.command.scale, io.spool.scale)')
        if self.piston_vs_spool < -MIN_CORRELATION:
            out.append(f'the piston moves against the spool opening (corr(dy/dt, v_e) = '
                       f'{self.piston_vs_spool:.2f} < 0): the position sensor is inverted '
                       '(io.piston.scale) or the valve ports A and B are swapped')
        if self.pressure_vs_piston < -MIN_CORRELATION:
            out.append(f'the load pressure has the wrong sign (corr(P_L, dy/dt) = '
                       f'{self.pressure_vs_piston:.2f} < 0): P_L is p_A - p_B with +u '
                       'extending the piston (io.p_load.scale)')
        return out

    def unexcited(self) -> List[str]:
        """Return the signs the recording cannot tell (too little motion)."""
        pairs = (('v_e and u', self.spool_vs_command), ('dy/dt and v_e', self.piston_vs_spool),
                 ('P_L and dy/dt', self.pressure_vs_piston))
        return [f'{name} (|corr| = {abs(c):.2f} < {MIN_CORRELATION})' for name, c in pairs
                if not abs(c) >= MIN_CORRELATION]


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    norm = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    return float(np.dot(a, b) / norm) if norm > 0.0 else 0.0


def check_signs(t: np.ndarray, y: np.ndarray, p_load: np.ndarray, spool: np.ndarray,
                u: np.ndarray) -> SignCheck:
    """Return the sign check of one gap-free recording (seconds, m, Pa, v_e, V)."""
    if len(t) < 3:
        raise ValueError(f'the sign check needs at least 3 samples, got {len(t)}')
    dt = float(np.median(np.diff(t)))
    width = max(1, int(round(SMOOTH / dt)))
    kernel = np.ones(width) / width
    v = np.convolve(np.gradient(y, t), kernel, mode='same')
    return SignCheck(_corr(spool, u), _corr(v, spool), _corr(p_load, v))
