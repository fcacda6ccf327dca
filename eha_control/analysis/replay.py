# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Re-run the controller's observer offline on a recorded run (``eha replay-observer``).

Not to be confused with ``nodes/replay_node.py``, which republishes a bag on ROS
topics.

The recorded measurements (piston, load pressure, spool at each measurement
stamp) and the recorded valve commands drive ``make_controller(params)``
exactly as the node drove it: one ``step`` per measurement stamp the node
answered (a valve command with that stamp; a command stamped with no
measurement stamp, such as a safe command on exit, answers none), in stamp order, the first one
starting the observer (as ``step`` after construction does), and
``command_applied(u_recorded)`` after each step so the observer integrates
the command the valve really got.  ``params`` are the bag's stored controller
parameters (``controller_params`` in the run metadata) with overrides on top;
the controller defaults to ``ftdotc`` so a baseline run can be given an FTDO.
"""

from typing import Callable, Dict, Optional

import numpy as np

from eha_control import contract
from eha_control.analysis.stats import finite_rms
from eha_control.bag.align import check_contract, zoh
from eha_control.bag.reader import BagError, Run

ESTIMATES = ('d2_hat', 'd3_hat', 'd5_hat', 'v_hat', 'spool_rate_hat')
TRUTH_OF = {'d2_hat': 'd2', 'd3_hat': 'd3', 'd5_hat': 'd5', 'v_hat': 'velocity',
            'spool_rate_hat': 'spool_rate'}


def replay_params(run: Run, overrides: Optional[Dict] = None) -> Dict[str, object]:
    """Return the parameters of the re-run: stored controller params + overrides."""
    from eha_control.analysis.report import controller_params
    params = dict(controller_params(run.metadata) or {})
    params.setdefault('controller', 'ftdotc')
    params.update(overrides or {})
    return params


def replay(run: Run, params: Dict[str, object],
           progress: Optional[Callable[[int, int], None]] = None) -> Dict[str, object]:
    """Re-run; return stamps, re-run ("replayed") and recorded estimates, truth, comparisons."""
    from eha_control.control.controllers import make_controller
    from eha_control.control.params import settings_of
    from eha_control.control.signals import Measurement

    check_contract(run)
    settings = settings_of(params)
    ctrl = make_controller(settings)
    if settings.control.mode == 'full_state':
        raise BagError('replay needs mode=output_feedback: a full_state controller '
                       'needs the true velocity and derivatives, which a bag does not hold')
    piston = run.topic(contract.PISTON)
    cmd = run.topic(contract.VALVE_COMMAND)
    # the stamps the node answered: command stamps that are measurement stamps
    # (a safe command answers no set: in lockstep it is stamped 1 ns after the
    # newest set, and bags recorded before that carry the wall clock)
    stamps = np.unique(cmd.stamp_ns)
    grid = np.intersect1d(stamps, np.unique(piston.stamp_ns))
    notes = []
    if len(piston):
        lo, hi = int(np.min(piston.stamp_ns)), int(np.max(piston.stamp_ns))
        outside = int(np.sum((stamps < lo) | (stamps > hi + 1)))
        if outside:
            notes.append(f'ignored {outside} valve command(s) stamped outside the measurement '
                         f'time range [{lo * 1e-9:.9f}, {hi * 1e-9:.9f}] s')
    y = zoh(piston, piston.joint('piston'), grid)
    lp = run.topic(contract.LOAD_PRESSURE)
    p = zoh(lp, lp.fields['fluid_pressure'], grid)
    sp = run.topic(contract.SPOOL)
    s = zoh(sp, sp.joint('spool'), grid)
    u = zoh(cmd, cmd.joint('valve', 'effort'), grid)
    keep = np.isfinite(y) & np.isfinite(p) & np.isfinite(s)
    grid, y, p, s, u = grid[keep], y[keep], p[keep], s[keep], u[keep]
    n = len(grid)
    out = {name: np.full(n, np.nan) for name in ESTIMATES}
    t = grid * 1e-9
    for k in range(n):
        ctrl.step(Measurement(t=float(t[k]), y=float(y[k]), p_load=float(p[k]),
                              spool=float(s[k])))
        ctrl.command_applied(float(u[k]))
        inter = ctrl.internals()
        for name in ESTIMATES:
            out[name][k] = inter.get(name, np.nan)
        if progress and k % 2000 == 0:
            progress(k, n)
    st = run.topic(contract.CONTROLLER_STATE)
    recorded = {}
    for name in ESTIMATES:
        v = st.fields.get('position.' + name)
        if v is not None:
            recorded[name] = zoh(st, v, grid)
    truth = {}
    if run.has(contract.SIM_TRUTH):
        tr = run.topic(contract.SIM_TRUTH)
        for name, tname in TRUTH_OF.items():
            v = tr.fields.get('position.' + tname)
            if v is not None:
                truth[name] = zoh(tr, v, grid)
    return {'t': t, 'replayed': out, 'recorded': recorded, 'truth': truth,
            'summary': summarize(out, recorded, truth), 'params': params, 'notes': notes}


def summarize(replayed, recorded, truth) -> Dict[str, Dict[str, Optional[float]]]:
    """Per estimate: RMS/max of replay - recorded, and RMSE of both against truth."""
    out = {}
    for name, rep in replayed.items():
        row: Dict[str, Optional[float]] = {'rms_replayed': finite_rms(rep)}
        if name in recorded:
            diff = rep - recorded[name]
            fin = np.isfinite(diff)
            row['rms_recorded'] = finite_rms(recorded[name])
            row['rms_diff_vs_recorded'] = finite_rms(diff)
            row['max_abs_diff_vs_recorded'] = float(np.max(np.abs(diff[fin]))) if fin.any() \
                else None
        if name in truth:
            row['rmse_replayed_vs_truth'] = finite_rms(rep - truth[name])
            if name in recorded:
                row['rmse_recorded_vs_truth'] = finite_rms(recorded[name] - truth[name])
        out[name] = row
    return out


def plot_replay(res: Dict[str, object], out, title: str):
    """Plot replayed vs recorded vs true d2, d3, d5 estimates; return the PNG path."""
    from eha_control.analysis.plots import _line, _plt, _save
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    t = res['t'] - res['t'][0]
    units = {'d2_hat': 'm/s^2', 'd3_hat': 'Pa/s', 'd5_hat': '1/s^2'}
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for a, (name, unit) in zip(axes, units.items()):
        if name in res['truth']:
            _line(a, t, res['truth'][name], color='black', lw=1.2, label='truth')
        if name in res['recorded']:
            _line(a, t, res['recorded'][name], color='tab:blue', lw=1.0, label='recorded')
        _line(a, t, res['replayed'][name], color='tab:red', lw=0.9, ls='--', label='replayed')
        a.set(ylabel=f'{name[:2]} [{unit}]')
        a.grid(True, alpha=0.3)
        a.legend(loc='upper right')
    axes[0].set_title(f'{title}: observer replayed offline vs recorded')
    axes[-1].set_xlabel('time [s]')
    return _save(fig, out / 'replay_observer.png')
