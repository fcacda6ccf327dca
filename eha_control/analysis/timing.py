# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Numbers ``eha analyze`` computes from a run besides :func:`compute_metrics`.

Loop timing comes from stamps, never from the analysis machine's clock:

* ``steps``: the controller's steps (the ``~/state`` stamps) and the periods
  missed between them, by :func:`~eha_control.analysis.stats.missed_periods`
  (the definition ftdotc_node's exit line and loop statistics use) with the
  controller's nominal period (``rate_hz`` of the run's controller
  parameters, else the measurement's): from the first controlled step on,
  and not across a gap with an activation in it (a WAITING status on
  /diagnostics: a deactivate and activate; ftdotc_node's ``resume``).
* ``measurement_period``: differences of successive distinct ``piston``
  stamps; the nominal period is their median.  Jitter = |period - nominal|
  (median, p99, max, in s).  ``missed``: the rig's missed periods by the same
  definition, from the first controlled step on; ``missed_fraction`` = missed /
  expected samples.
* ``commands``: measurement stamps the controller answered (a valve command
  with that exact stamp); ``unanswered_fraction`` is the rest.
* ``latency_reported``: the controller's own measurement-to-publish latency
  (``ftdotc_node/state`` ``latency``).  ``latency_observed``: receive time of the
  first command of a stamp at the recorder minus the receive time of the
  piston message it answers (a later safe command with that stamp is no
  answer; one clock, so valid in sim time too); it includes transport twice.
* ``controller_period`` and ``compute_time`` from ``ftdotc_node/state``.
* ``recorder``: the recorder's counts and publication-sequence drops.
"""

import math
from typing import Dict, Optional

import numpy as np

from eha_control import contract
from eha_control.analysis.health import activation_times
from eha_control.analysis.stats import finite_rms, missed_periods, spread
from eha_control.bag.reader import Run
from eha_control.trajectory import Trajectory


# s: how much later than its first step's state a recorder may log an activation's
# status (8.5 ms measured on this loaded 2-core machine); the largest gap within
# it is the inactive one
ACTIVATION_TOLERANCE = 0.25


def loop_timing(run: Run) -> Dict[str, object]:
    """Compute the loop-timing section (see the module docstring)."""
    out: Dict[str, object] = {}
    piston = run.topic(contract.PISTON)
    stamps = np.unique(piston.stamp_ns)
    steps, steps_recv = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if run.has(contract.CONTROLLER_STATE):
        st = run.topic(contract.CONTROLLER_STATE)
        steps, first = np.unique(st.stamp_ns, return_index=True)
        steps_recv = np.maximum.accumulate(st.receive_ns[first])
    nominal = _measurement_period(out, stamps, steps)
    if len(steps):
        _steps(out, run, steps, steps_recv, nominal)
    if run.has(contract.VALVE_COMMAND):
        _commands(out, piston, run.topic(contract.VALVE_COMMAND), stamps)
    if run.has(contract.CONTROLLER_STATE):
        st = run.topic(contract.CONTROLLER_STATE)
        for key, name in (('latency', 'latency_reported'), ('period', 'controller_period'),
                          ('compute_time', 'compute_time')):
            vals = st.fields.get('position.' + key)
            if vals is not None:
                out[name] = spread(vals)
                out['_' + name] = vals
        out['_state_t'] = st.stamp_ns * 1e-9
    if run.recorder:
        drops = run.recorder.get('drops', {})
        out['recorder'] = {'drops': int(sum(drops.values())) if drops else 0,
                           'drops_by_topic': {k: v for k, v in drops.items() if v}}
    return out


def _measurement_period(out: Dict[str, object], stamps, steps) -> Optional[float]:
    """Add the rig's period, misses and jitter to ``out``; return the nominal period."""
    if len(stamps) <= 2:
        return None
    periods = np.diff(stamps) * 1e-9
    nominal = float(np.median(periods))
    # the rig's missed periods while controlled (a wait before the first step is none)
    ctl = stamps[stamps >= steps[0]] if len(steps) else stamps
    missed = int(np.sum(missed_periods(np.diff(ctl) * 1e-9, nominal))) if nominal else 0
    expected = max(len(ctl) - 1, 0) + missed
    jitter = np.abs(periods - nominal)
    out['measurement_period'] = {
        'nominal': nominal, 'rate_hz': 1.0 / nominal if nominal > 0 else None,
        'samples': int(len(stamps)), 'missed': missed,
        'missed_fraction': missed / expected if expected else 0.0,
        'jitter_median': float(np.median(jitter)),
        'jitter_p99': float(np.percentile(jitter, 99)),
        'jitter_max': float(np.max(jitter)),
    }
    out['_periods'] = periods
    out['_period_t'] = stamps[1:] * 1e-9          # when each period ended
    return nominal


def _steps(out: Dict[str, object], run: Run, steps, steps_recv, nominal) -> None:
    """Add the controller's steps and missed periods (from its first step) to ``out``."""
    rate = _rate_hz(run.metadata)
    dt = 1.0 / rate if rate else nominal
    gaps = missed_periods(np.diff(steps) * 1e-9, dt) if dt else np.zeros(len(steps) - 1)
    # the gap with an activation in it (the controller was inactive) misses none:
    # the largest near its status, which may be logged after the first step
    tol = ACTIVATION_TOLERANCE * 1e9
    for w in activation_times(run.diagnostics, run.namespace):
        lo = max(int(np.searchsorted(steps_recv, w - tol)) - 1, 0)
        hi = min(int(np.searchsorted(steps_recv, w + tol, side='right')), len(gaps))
        if lo < hi:
            gaps[lo + int(np.argmax(np.diff(steps[lo:hi + 1])))] = 0
    missed = int(np.sum(gaps))
    drops = (run.recorder or {}).get('drops') or {}
    out['steps'] = {
        'count': int(len(steps)), 'nominal': dt, 'missed': missed,
        'missed_fraction': missed / (len(steps) + missed),
        'first': int(steps[0]) * 1e-9, 'last': int(steps[-1]) * 1e-9,
        # steps the node took that the bag lacks: here they count as missed
        'dropped_by_recorder': int(drops.get(
            contract.topic(run.namespace, contract.CONTROLLER_STATE), 0)),
    }


def _commands(out: Dict[str, object], piston, cmd, stamps) -> None:
    """Add the commands' answered share and the observed latency to ``out``."""
    answered = np.isin(stamps, cmd.stamp_ns)
    first = int(cmd.stamp_ns.min())
    after = stamps >= first
    n_after = int(after.sum())
    out['_unanswered_t'] = stamps[after & ~answered] * 1e-9
    out['commands'] = {
        'count': int(len(cmd)), 'answered': int(answered.sum()),
        'unanswered_after_first': int(n_after - answered[after].sum()),
        'unanswered_fraction': float(1 - answered[after].mean()) if n_after else None,
    }
    # Observed latency: receive of the first command of a stamp - receive of
    # the measurement it answers (the exit's safe command repeats a stamp)
    p_order = np.argsort(piston.stamp_ns, kind='stable')
    ps, pr = piston.stamp_ns[p_order], piston.receive_ns[p_order]
    c_order = np.argsort(cmd.receive_ns, kind='stable')
    cs, first_of = np.unique(cmd.stamp_ns[c_order], return_index=True)
    cr = cmd.receive_ns[c_order][first_of]
    idx = np.searchsorted(ps, cs)
    ok = (idx < len(ps)) & (ps[np.minimum(idx, len(ps) - 1)] == cs)
    lat = (cr[ok] - pr[idx[ok]]) * 1e-9
    out['latency_observed'] = spread(lat)
    out['_latency_observed'] = lat
    out['_latency_observed_t'] = cs[ok] * 1e-9


def _rate_hz(meta: Dict) -> Optional[float]:
    """Return the controller's ``rate_hz`` from the run metadata (None if absent)."""
    for key in ('controller_params', 'params', 'controller'):
        params = meta.get(key)
        if isinstance(params, dict):
            rate = params.get('rate_hz')
            ok = isinstance(rate, (int, float)) and not isinstance(rate, bool)
            return float(rate) if ok and math.isfinite(rate) and rate > 0 else None
    return None


def observer_errors(traj: Trajectory) -> Dict[str, Dict[str, Optional[float]]]:
    """Return RMS / max estimation errors of d2, d3, d5 and v where truth exists."""
    out = {}
    t = traj['t']
    after = t >= t[0] + 1.0
    pairs = [(ch, ch + '_hat') for ch in ('d2', 'd3', 'd5')]
    if 'v_hat' in traj and 'd2' in traj:   # v is truth only when the bag has truth
        pairs.append(('v', 'v_hat'))
    for truth, est in pairs:
        if truth in traj and est in traj:
            err = traj[est] - traj[truth]
            fin = np.isfinite(err)
            peak = float(np.max(np.abs(traj[truth]))) if len(t) else math.nan
            out[truth] = {
                'rmse': finite_rms(err),
                'rmse_after_1s': finite_rms(err[after]),
                'max_abs_after_1s': (float(np.max(np.abs(err[fin & after])))
                                     if (fin & after).any() else None),
                'peak_truth': peak,
            }
    return out


def public(d: Dict[str, object]) -> Dict[str, object]:
    """Drop the ``_``-prefixed raw arrays (kept for plots) from a timing dict."""
    return {k: v for k, v in d.items() if not k.startswith('_')}
