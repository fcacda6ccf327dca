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

from eha_control.analysis.trajectory import Trajectory

# Bands that define the convergence times t_conv_e1, t_conv_e2 (stated in the
# JSON output too, so a number is never read without its band).
BAND_E1 = 5e-3    # m
BAND_E2 = 0.05    # m/s
# A closed loop has diverged when |e1| after 1 s exceeds this bound (m): 100
# times the paper rig's worst nominal |e1| and twice the realistic rig's
# reference amplitude, so no run that tracks at all comes near it.
DIVERGED_E1_BOUND = 0.1
# ... or when its command sits at the valve's limit (|u| >= SAT_LEVEL * u_max)
# for more than this fraction of the samples after 1 s.
SAT_LEVEL = 0.999
DIVERGED_SAT_FRACTION = 0.02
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
                    band_e2: float = BAND_E2, u_limit: Optional[float] = None,
                    domain_events: Optional[int] = None,
                    closed_loop: bool = True) -> Dict[str, object]:
    """
    Compute the metric set of a trajectory (keys are stable; see the README).

    ``u_limit`` is the valve's command range (V): with it ``sat_frac_after_1s``
    is the fraction of samples after 1 s with |u| >= SAT_LEVEL * u_limit
    (the key is absent without it).  ``domain_events`` is the rig's count of
    samples with |P_L| >= P_s (reported as given, absent if unknown).  ``diverged`` says
    plainly whether a run failed: not finite, any domain event, saturated more
    than DIVERGED_SAT_FRACTION of the time after 1 s, or max |e1| after 1 s
    above DIVERGED_E1_BOUND; the last two only for a closed loop (an open-loop
    run's command and error are not the controller's).  Criteria whose input
    is unknown (no ``u_limit``, no ``domain_events``) do not count.
    """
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
    sat = None
    if 'u' in traj and u_limit is not None:
        after = t >= t[0] + 1.0
        sat = (float(np.mean(np.abs(traj['u'][after]) >= SAT_LEVEL * u_limit))
               if after.any() else 0.0)
        m['sat_frac_after_1s'] = sat
    if domain_events is not None:
        m['domain_events'] = int(domain_events)
    max_e1 = m.get('max_abs_e1_after_1s')
    m['diverged'] = bool(
        not finite or (domain_events is not None and domain_events > 0)
        or (closed_loop and sat is not None and sat > DIVERGED_SAT_FRACTION)
        or (closed_loop and max_e1 is not None and not max_e1 <= DIVERGED_E1_BOUND))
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
