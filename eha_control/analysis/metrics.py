# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Performance metrics of a run, with stable JSON keys.

One implementation serves ``eha simulate``, ``eha demo`` and ``eha analyze``.
Errors are in SI units: e1 = y - y_ref (m), e2 = v - v_ref (m/s).  ``METRICS``
is the one table of keys, units and meanings every report prints from (and
docs/analysis.md shows, test_analyze checks that it is the same).
"""

import math
from typing import Any, Dict, Mapping, NamedTuple, Optional, Sequence

import numpy as np

from eha_control import tables
from eha_control.analysis.stats import rms
from eha_control.trajectory import Trajectory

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


class Metric(NamedTuple):
    """One metric: its JSON key, SI unit ('' for none), short heading and meaning."""

    key: str
    unit: str
    label: str
    description: str


_D_UNITS = (('d2', 'm/s^2'), ('d3', 'Pa/s'), ('d5', '1/s^2'))

METRICS = (
    Metric('J', '', 'J', "the paper's Table 2 index: the Euclidean norm of rms_e1 and rms_e2"),
    Metric('rms_e1', 'm', 'RMS e1', 'RMS of the position error e1 = y - y_ref'),
    Metric('rms_e1_after_1s', 'm', 'RMS e1 t>1s', 'RMS of e1 after the first second'),
    Metric('max_abs_e1_after_1s', 'm', 'max|e1| t>1s', 'largest |e1| after the first second'),
    Metric('rms_e2', 'm/s', 'RMS e2', 'RMS of the velocity error e2 = v - v_ref; v: the true '
           'velocity, or without truth the measured position differentiated (velocity_source)'),
    Metric('J_v_hat', '', 'J (v_hat)', "J with e2 from the controller's own estimate v_hat "
           '(eha analyze; flatters a run whose observer is wrong)'),
    Metric('rms_e2_v_hat', 'm/s', 'RMS e2 (v_hat)', 'RMS of v_hat - v_ref (eha analyze)'),
    Metric('t_conv_e1', 's', 't_conv e1',
           'time after which |e1| stays inside band_e1 (null: never)'),
    Metric('t_conv_e2', 's', 't_conv e2',
           'time after which |e2| stays inside band_e2 (null: never)'),
    Metric('u_rms', 'V', 'u_rms', 'RMS of the valve command u'),
    Metric('u_max', 'V', 'u_max', 'largest |u|'),
    Metric('u_tv', 'V', 'TV(u)', 'total variation of u: the sum of |u_k+1 - u_k|'),
) + tuple(m for ch, unit in _D_UNITS for m in (
    Metric(f'rmse_{ch}', unit, f'RMSE {ch}',
           f'RMS observer error {ch}_hat - {ch} (where the truth is known)'),
    Metric(f't_conv_{ch}', 's', f't_conv {ch}',
           f'time after which |{ch}_hat - {ch}| stays inside band_{ch} (null: never)'),
)) + (
    Metric('sat_frac_after_1s', '', 'sat. frac t>1s',
           "share of the samples after 1 s with |u| at the valve's limit (simulated rig)"),
    Metric('domain_events', '', 'domain events',
           'rig sub-steps at |P_L| >= P_s, where its relief valve opens (simulated rig)'),
    Metric('diverged', '', 'diverged', 'not finite, a domain event, more than 2 % saturated, '
           '|e1| > 0.1 m after 1 s, or the supervisor latched'),
    Metric('faults', '', 'faults', "the supervisor's entries from controlling into a fault"),
    Metric('latched', '', 'latched', 'the supervisor ended the run latched (0 V until reset)'),
    Metric('events', '', 'events', "the supervisor's changes of status, one line each"),
    Metric('duration', 's', 'duration', 'time from the first to the last sample'),
    Metric('samples', '', 'samples', 'number of samples'),
    Metric('finite', '', 'finite', 'every signal finite'),
    Metric('band_e1', 'm', 'band e1', 'the convergence band of e1 (5 mm)'),
    Metric('band_e2', 'm/s', 'band e2', 'the convergence band of e2 (0.05 m/s)'),
) + tuple(m for ch, unit in _D_UNITS for m in (
    Metric(f'band_{ch}', unit, f'band {ch}', f'the convergence band of {ch}: 10 % of max |{ch}|'),
    Metric(f't_enter_{ch}', 's', f't_enter {ch}',
           f'first time |{ch}_hat - {ch}| is inside band_{ch} (the paper\'s convergence time)'),
    Metric(f'inband_{ch}', '', f'inband {ch}',
           f'share of the samples inside band_{ch} from t_enter_{ch} on'),
))
METRIC = {m.key: m for m in METRICS}
# the per-run table of eha simulate, demo and analyze and of report.md: J to finite
SUMMARY = tuple(m.key for m in METRICS[:METRICS.index(METRIC['finite']) + 1])
_SCALE = {('m', 'mm'): 1e3}


def scale(key: str, unit: str) -> float:
    """Return the factor from ``key``'s SI unit to ``unit`` (1 for the SI unit itself)."""
    si = METRIC[key].unit
    return 1.0 if unit == si else _SCALE[(si, unit)]


def heading(key: str, unit: Optional[str] = None) -> str:
    """Return ``key``'s short heading with its unit: ``RMS e1 [mm]``, ``J``."""
    unit = METRIC[key].unit if unit is None else unit
    return f'{METRIC[key].label} [{unit}]' if unit else METRIC[key].label


def markdown_table(keys: Sequence[str] = tuple(METRIC)) -> str:
    """Return the table of ``keys`` (all) as Markdown: key, unit, meaning."""
    return tables.markdown_table(
        ('key', 'unit', 'meaning'),
        [(f'`{k}`', METRIC[k].unit or '-', METRIC[k].description.replace('|', '\\|'))
         for k in keys]) + '\n'


def summary_table(metrics: Mapping[str, Any]) -> str:
    """Return the summary metrics (eha simulate, demo, analyze) as an aligned table."""
    rows, lists = [], []
    for key in SUMMARY:
        if key not in metrics:
            continue
        v = metrics[key]
        if isinstance(v, list):       # the events: a line each, not a column's width
            lists += [f'  {key}: {item}' for item in v] or [f'  {key}: none']
            continue
        text = 'n/a (never)' if v is None else (f'{v:.6g}' if isinstance(v, float) else str(v))
        rows.append((key, text, METRIC[key].unit))
    table = tables.text_table(rows, align='<>', widths=(22, 14), gap=' ', indent='  ')
    return '\n'.join([table] + lists)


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


def v_hat_metrics(traj: Trajectory) -> Dict[str, object]:
    """Return ``J_v_hat`` and ``rms_e2_v_hat`` (e2 from the controller's v_hat), if it has one."""
    if 'v_hat' not in traj or 'v_ref' not in traj or 'y_ref' not in traj:
        return {}
    rms_e2 = rms(traj['v_hat'] - traj['v_ref'])
    return {'J_v_hat': _json_float(math.hypot(rms(traj['y'] - traj['y_ref']), rms_e2)),
            'rms_e2_v_hat': _json_float(rms_e2)}


def compute_metrics(traj: Trajectory, band_e1: float = BAND_E1,
                    band_e2: float = BAND_E2, u_limit: Optional[float] = None,
                    domain_events: Optional[int] = None,
                    closed_loop: bool = True) -> Dict[str, object]:
    """
    Compute the metric set of a trajectory (stable keys: ``METRICS``).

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
    m: Dict[str, Any] = {'duration': float(t[-1] - t[0]) if len(t) else 0.0,
                         'samples': len(t), 'finite': finite,
                         'band_e1': band_e1, 'band_e2': band_e2}
    _tracking(m, traj, band_e1, band_e2)
    sat = _command(m, traj, u_limit)
    if domain_events is not None:
        m['domain_events'] = int(domain_events)
    max_e1 = m.get('max_abs_e1_after_1s')
    m['diverged'] = bool(
        not finite or (domain_events is not None and domain_events > 0)
        or (closed_loop and sat is not None and sat > DIVERGED_SAT_FRACTION)
        or (closed_loop and max_e1 is not None and not max_e1 <= DIVERGED_E1_BOUND))
    for ch in ('d2', 'd3', 'd5'):
        if ch in traj and ch + '_hat' in traj:
            _observer(m, traj, ch)
    return {k: (_json_float(v) if isinstance(v, float) else v) for k, v in m.items()}


def _tracking(m: Dict[str, Any], traj: Trajectory, band_e1: float, band_e2: float) -> None:
    """Add the errors' RMS, bounds, convergence times and the paper's J to ``m``."""
    t = traj['t']
    if 'y_ref' in traj and 'y' in traj:
        e1 = traj['y'] - traj['y_ref']
        after = t >= t[0] + 1.0
        m['rms_e1'] = rms(e1)
        m['rms_e1_after_1s'] = rms(e1[after])
        m['max_abs_e1_after_1s'] = float(np.max(np.abs(e1[after]))) if after.any() else None
        m['t_conv_e1'] = convergence_time(t, e1, band_e1) - t[0]
    if 'v_ref' in traj and 'v' in traj:
        e2 = traj['v'] - traj['v_ref']
        m['rms_e2'] = rms(e2)
        m['t_conv_e2'] = convergence_time(t, e2, band_e2) - t[0]
        if 'rms_e1' in m:
            # The paper's Table 2 index: Euclidean norm of the two RMS errors
            # over the run (its numbers match this, not the infinity norm).
            m['J'] = math.hypot(m['rms_e1'], m['rms_e2'])


def _command(m: Dict[str, Any], traj: Trajectory, u_limit: Optional[float]) -> Optional[float]:
    """Add the command's RMS, peak, total variation and saturation; return the latter."""
    if 'u' not in traj:
        return None
    u, t = traj['u'], traj['t']
    m['u_rms'] = rms(u)
    m['u_max'] = float(np.max(np.abs(u))) if len(u) else None
    m['u_tv'] = float(np.sum(np.abs(np.diff(u))))
    if u_limit is None:
        return None
    after = t >= t[0] + 1.0
    sat = float(np.mean(np.abs(u[after]) >= SAT_LEVEL * u_limit)) if after.any() else 0.0
    m['sat_frac_after_1s'] = sat
    return sat


def _observer(m: Dict[str, Any], traj: Trajectory, ch: str) -> None:
    """Add one disturbance estimate's RMSE, band, convergence and in-band share."""
    t = traj['t']
    err = traj[ch + '_hat'] - traj[ch]
    band = BAND_D_FRACTION * float(np.max(np.abs(traj[ch])))
    m['rmse_' + ch] = rms(err)
    m['band_' + ch] = band
    m['t_conv_' + ch] = convergence_time(t, err, band) - t[0]
    # the paper's convergence times are first entries into the band
    t_in = first_entry_time(t, err, band)
    m['t_enter_' + ch] = t_in - t[0]
    after = t >= t_in
    m['inband_' + ch] = float(np.mean(np.abs(err[after]) <= band)) if after.any() else 0.0
