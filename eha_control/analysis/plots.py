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
PNG plots of a run with matplotlib's Agg backend (no display needed).

Every figure has a title, labelled axes with units and a legend.  Long runs
are drawn from a min/max envelope (``decimate``) so a 10-minute 1 kHz bag
plots as fast as a short one and keeps its peaks.
"""

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.analysis.trajectory import Trajectory

MAX_POINTS = 4000
DPI = 100


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS
             ) -> Tuple[np.ndarray, np.ndarray]:
    """Return a min/max envelope of (t, y) with at most ~``max_points`` points."""
    n = len(t)
    if n <= max_points:
        return t, y
    per = -(-n // (max_points // 2))          # samples per bin, rounded up
    bins = -(-n // per)
    pad = bins * per - n                      # repeat the last sample: min/max unchanged
    yb = np.concatenate([y, np.repeat(y[-1:], pad)]).reshape(bins, per)
    tb = np.concatenate([t, np.repeat(t[-1:], pad)]).reshape(bins, per)
    lo = np.argmin(np.where(np.isnan(yb), np.inf, yb), axis=1)
    hi = np.argmax(np.where(np.isnan(yb), -np.inf, yb), axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(bins)
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return tt, yy


def _rel_t(traj: Trajectory) -> np.ndarray:
    t = traj['t']
    return t - t[0] if len(t) else t


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return path


def _line(ax, t, y, **kw):
    tt, yy = decimate(t, y)
    ax.plot(tt, yy, **kw)


def plot_run(traj: Trajectory, out: Path, title: str,
             periods: Optional[np.ndarray] = None,
             controller_period: Optional[np.ndarray] = None) -> List[Path]:
    """Write the six standard plots of one run into ``out``; return their paths."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    t = _rel_t(traj)
    paths = []

    fig, ax = plt.subplots(figsize=(9, 4))
    _line(ax, t, traj['y_ref'] * 1e3, label='reference y_ref', color='tab:orange', lw=1.5)
    _line(ax, t, traj['y'] * 1e3, label='position y', color='tab:blue', lw=1.0)
    ax.set(title=f'{title}: piston position and reference', xlabel='time [s]',
           ylabel='position [mm]')
    ax.legend(loc='upper right')
    ax.grid(True, alpha=0.3)
    paths.append(_save(fig, out / 'position.png'))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    _line(a1, t, (traj['y'] - traj['y_ref']) * 1e3, color='tab:red', lw=1.0,
          label='e1 = y - y_ref')
    a1.set(title=f'{title}: tracking errors', ylabel='e1 [mm]')
    _line(a2, t, (traj['v'] - traj['v_ref']) * 1e3, color='tab:purple', lw=1.0,
          label='e2 = v - v_ref')
    a2.set(xlabel='time [s]', ylabel='e2 [mm/s]')
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(loc='upper right')
    paths.append(_save(fig, out / 'errors.png'))

    fig, ax = plt.subplots(figsize=(9, 4))
    if 'u_unsat' in traj:
        _line(ax, t, traj['u_unsat'], color='tab:gray', lw=0.8, label='u before saturation')
    _line(ax, t, traj['u'], color='tab:green', lw=1.0, label='valve command u')
    ax.set(title=f'{title}: valve command', xlabel='time [s]', ylabel='command [V]')
    ax.legend(loc='upper right')
    ax.grid(True, alpha=0.3)
    paths.append(_save(fig, out / 'command.png'))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    _line(a1, t, traj['p_load'] * 1e-6, color='tab:brown', lw=1.0, label='P_L = P_A - P_B')
    a1.set(title=f'{title}: load pressure and spool', ylabel='load pressure [MPa]')
    _line(a2, t, traj['spool'], color='tab:cyan', lw=1.0, label='spool v_e')
    a2.set(xlabel='time [s]', ylabel='spool [v_e units]')
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(loc='upper right')
    paths.append(_save(fig, out / 'pressure_spool.png'))

    chans = [('d2', 'm/s^2'), ('d3', 'Pa/s'), ('d5', '1/s^2')]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    has_truth = any(c in traj for c, _ in chans)
    for a, (c, unit) in zip(axes, chans):
        if c in traj:
            _line(a, t, traj[c], color='black', lw=1.2, label=f'true {c}')
        if c + '_hat' in traj:
            _line(a, t, traj[c + '_hat'], color='tab:red', lw=0.9, ls='--',
                  label=f'estimate {c}_hat')
        a.set(ylabel=f'{c} [{unit}]')
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc='upper right')
    axes[0].set_title(f'{title}: observer estimates ' + (
        'against truth' if has_truth else '(no ground truth in this bag)'))
    axes[-1].set_xlabel('time [s]')
    paths.append(_save(fig, out / 'observer.png'))

    fig, ax = plt.subplots(figsize=(9, 4))
    if periods is not None and len(periods):
        ax.hist(periods * 1e3, bins=80, color='tab:blue', alpha=0.7,
                label='measurement stamp period')
    if controller_period is not None and len(controller_period):
        cp = controller_period[np.isfinite(controller_period)]
        ax.hist(cp * 1e3, bins=80, color='tab:orange', alpha=0.6,
                label='controller measured dt')
    ax.set_yscale('log')
    ax.set(title=f'{title}: loop periods', xlabel='period [ms]', ylabel='count')
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc='upper right')
    ax.grid(True, alpha=0.3)
    paths.append(_save(fig, out / 'loop_periods.png'))
    return paths


def plot_compare(runs: Sequence[Tuple[str, Trajectory]], out: Path) -> List[Path]:
    """Overlay several runs: position error, velocity error, command, d2 estimate."""
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    specs = [
        ('compare_e1.png', 'position error e1', 'e1 [mm]',
         lambda tr: (tr['y'] - tr['y_ref']) * 1e3),
        ('compare_e2.png', 'velocity error e2', 'e2 [mm/s]',
         lambda tr: (tr['v'] - tr['v_ref']) * 1e3),
        ('compare_u.png', 'valve command', 'u [V]', lambda tr: tr['u']),
    ]
    for name, what, ylabel, fn in specs:
        fig, ax = plt.subplots(figsize=(9, 4))
        for label, tr in runs:
            _line(ax, _rel_t(tr), fn(tr), lw=1.0, label=label)
        ax.set(title=f'Comparison: {what}', xlabel='time [s]', ylabel=ylabel)
        ax.legend(loc='upper right', fontsize='small')
        ax.grid(True, alpha=0.3)
        paths.append(_save(fig, out / name))
    return paths


def image_stats(path: Path) -> Dict[str, float]:
    """Return simple pixel statistics of a PNG (used by tests to reject blank plots)."""
    plt = _plt()
    img = plt.imread(str(path))
    rgb = img[..., :3]
    gray = rgb.mean(axis=2)
    return {'height': float(img.shape[0]), 'width': float(img.shape[1]),
            'std': float(gray.std()), 'non_white_fraction': float(np.mean(gray < 0.95)),
            'colours': float(len(np.unique((rgb * 255).astype(np.uint8).reshape(-1, 3),
                                           axis=0)))}
