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
Performance metrics of a run, with stable JSON keys.

One implementation serves ``eha simulate``, ``eha demo`` and ``eha analyze``.
Errors are in SI units: e1 = y - y_ref (m), e2 = v - v_ref (m/s).
"""

import math
from typing import Dict, Optional

import numpy as np

from eha_control.trajectory import Trajectory

# Bands that define the convergence times t_conv_e1, t_conv_e2 (stated in the
# JSON output too, so a number is never read without its band).
BAND_E1 = 5e-3    # m
BAND_E2 = 0.05    # m/s
# An observer estimate has converged when |d_hat - d| stays below this fraction
# of the channel's peak |d| over the run.
BAND_D_FRACTION = 0.1


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float('nan')


def convergence_time(t: np.ndarray, err: np.ndarray, band: float) -> float:
    """
    Return the first time after which |err| stays inside ``band`` to the end.

    ``inf`` if the last sample is outside the band (never converged), ``t[0]`` if
    every sample is inside.
    """
    outside = np.flatnonzero(~(np.abs(err) <= band))
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(t) - 1:
        return math.inf
    return float(t[last + 1])


def first_entry_time(t: np.ndarray, err: np.ndarray, band: float) -> float:
    """Return the first time |err| is inside ``band`` (inf if never)."""
    inside = np.flatnonzero(np.abs(err) <= band)
    return float(t[inside[0]]) if len(inside) else math.inf


def _json_float(x: float) -> Optional[float]:
    return None if not math.isfinite(x) else float(x)


def compute_metrics(traj: Trajectory, band_e1: float = BAND_E1,
                    band_e2: float = BAND_E2) -> Dict[str, object]:
    """Compute the metric set of a trajectory (keys are stable; see the README)."""
    t = traj['t']
    finite = all(bool(np.all(np.isfinite(traj[c]))) for c in traj.names)
    m: Dict[str, object] = {'duration': float(t[-1] - t[0]) if len(t) else 0.0,
                            'samples': len(t), 'finite': finite,
                            'band_e1': band_e1, 'band_e2': band_e2}
    if 'y_ref' in traj and 'y' in traj:
        e1 = traj['y'] - traj['y_ref']
        after = t >= t[0] + 1.0
        m['rms_e1'] = _rms(e1)
        m['rms_e1_after_1s'] = _rms(e1[after])
        m['max_abs_e1_after_1s'] = float(np.max(np.abs(e1[after]))) if after.any() else None
        m['t_conv_e1'] = convergence_time(t, e1, band_e1) - t[0]
    if 'v_ref' in traj and 'v' in traj:
        e2 = traj['v'] - traj['v_ref']
        m['rms_e2'] = _rms(e2)
        m['t_conv_e2'] = convergence_time(t, e2, band_e2) - t[0]
        if 'rms_e1' in m:
            # The paper's Table 2 index: Euclidean norm of the two RMS errors
            # over the run (its numbers match this, not the infinity norm).
            m['J'] = math.hypot(m['rms_e1'], m['rms_e2'])
    if 'u' in traj:
        u = traj['u']
        m['u_rms'] = _rms(u)
        m['u_max'] = float(np.max(np.abs(u))) if len(u) else None
        m['u_tv'] = float(np.sum(np.abs(np.diff(u))))
    for ch in ('d2', 'd3', 'd5'):
        if ch in traj and ch + '_hat' in traj:
            err = traj[ch + '_hat'] - traj[ch]
            band = BAND_D_FRACTION * float(np.max(np.abs(traj[ch])))
            m['rmse_' + ch] = _rms(err)
            m['band_' + ch] = band
            m['t_conv_' + ch] = convergence_time(t, err, band) - t[0]
            # the paper's convergence times are first entries into the band
            t_in = first_entry_time(t, err, band)
            m['t_enter_' + ch] = t_in - t[0]
            after = t >= t_in
            m['inband_' + ch] = (float(np.mean(np.abs(err[after]) <= band))
                                 if after.any() else 0.0)
    return {k: (_json_float(v) if isinstance(v, float) else v) for k, v in m.items()}
