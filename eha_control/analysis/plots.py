# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
PNG plots of a run with matplotlib's Agg backend (no display needed).

Every figure has a title (what it shows, then the run: scenario, controller,
loop, date), labelled axes with units and a legend.  The panels draw on one
axis each, so the per-signal figures and the one-page dashboard share them.
Long runs are drawn from a min/max envelope (``decimate``) so a 10-minute
1 kHz bag plots as fast as a short one and keeps its peaks.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from eha_control.analysis.stats import missed_periods
from eha_control.trajectory import Trajectory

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
    # a NaN (a break in the line) stays one, in its place between the two
    gap = np.isnan(yb)
    nan_at = np.where(gap.any(axis=1), np.argmax(gap, axis=1), -1)       # -1: none
    idx = np.column_stack([first, second, nan_at])
    idx = np.take_along_axis(idx, np.argsort(np.where(idx < 0, per, idx), axis=1,
                                             kind='stable'), axis=1)
    keep = idx >= 0
    idx = np.where(keep, idx, 0)
    return tb[rows[:, None], idx][keep], yb[rows[:, None], idx][keep]


def _rel_t(traj: Trajectory) -> np.ndarray:
    t = traj['t']
    return t - t[0] if len(t) else t


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return path


def _line(ax, t, y, **kw):
    tt, yy = decimate(t, y)
    ax.plot(tt, yy, **kw)


@dataclass
class PlotContext:
    """
    What the plots know about a run besides its columns.

    ``title``: scenario, controller, loop and date (:func:`run_title`);
    ``u_max``: the command range (V); ``k_e`` and ``deadzone`` (closing,
    opening side, v_e units): the nominal valve, for the spool overlay;
    ``timing``: :func:`eha_control.analysis.timing.loop_timing` with its arrays;
    ``velocity``: where ``v`` came from.
    """

    title: str = ''
    u_max: Optional[float] = None
    k_e: Optional[float] = None
    deadzone: Optional[Tuple[float, float]] = None
    band_e1: float = 5e-3
    band_e2: float = 0.05
    velocity: str = ''
    timing: Dict = field(default_factory=dict)
    metrics: Dict = field(default_factory=dict)
    zoom: float = 0.3       # s: the start, which dominates J


def run_title(meta: Dict, name: str = '', start_ns: Optional[int] = None) -> str:
    """Return 'scenario | controller | loop | date' from the run metadata (what is known)."""
    params = meta.get('controller_params') or meta.get('params') or {}
    ctrl = params.get('controller') if isinstance(params, dict) else None
    ctrl = ctrl or (meta.get('controller') if isinstance(meta.get('controller'), str) else None)
    mode = params.get('mode') if isinstance(params, dict) else None
    rate = params.get('rate_hz') if isinstance(params, dict) else None
    rec = meta.get('recorder') if isinstance(meta.get('recorder'), dict) else {}
    start_ns = rec.get('started_unix_ns', start_ns)
    parts = [str(meta['scenario']) if meta.get('scenario') else '',
             str(ctrl) + (f' ({mode.replace("_", " ")})' if mode else '') if ctrl else '',
             (f'{meta["loop"]} loop' if meta.get('loop') else '')
             + (f' {float(rate):g} Hz' if rate else ''),
             _date(start_ns)]
    parts = [p.strip() for p in parts if p and p.strip()]
    if name and (not parts or name != parts[0]):
        parts.append(f'bag {name}')
    return ' | '.join(parts) or 'run'


def _date(ns) -> str:
    # a lockstep bag's log times are sim time near 0: no calendar date then
    if not isinstance(ns, (int, float)) or ns < 1e17:
        return ''
    import datetime
    return datetime.datetime.fromtimestamp(ns * 1e-9, datetime.timezone.utc).strftime(
        '%Y-%m-%d %H:%M UTC')


def context_from_run(run, traj: Trajectory, timing: Dict, metrics: Dict) -> PlotContext:
    """Build the plot context of a bag's run (limits from its controller parameters)."""
    meta = run.metadata
    params = meta.get('controller_params') or meta.get('params') or {}
    params = params if isinstance(params, dict) else {}

    def num(key):
        v = params.get(key)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    dz = (num('model.deadzone_neg'), num('model.deadzone_pos'))
    start = None
    bm = run.bag_metadata or {}
    st = (bm.get('rosbag2_bagfile_information') or {}).get('starting_time') or {}
    start = st.get('nanoseconds_since_epoch')
    return PlotContext(
        title=run_title(meta, Path(run.path).name if run.path else '', start),
        u_max=num('u_max'), k_e=num('model.k_e'),
        deadzone=dz if None not in dz else None,
        band_e1=metrics.get('band_e1') or 5e-3, band_e2=metrics.get('band_e2') or 0.05,
        velocity=traj.info.get('velocity', ''), timing=timing, metrics=metrics)


def _finish(fig, ctx: PlotContext, what: str) -> None:
    fig.suptitle(f'{what}\n{ctx.title}', fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))


def _band(ax, half: float, label: str, scale: float = 1.0) -> None:
    ax.axhspan(-half * scale, half * scale, color='tab:green', alpha=0.12, lw=0, label=label)


def _robust_ylim(ax, *series, pad: float = 0.15) -> None:
    """Limit an axis to the given data (a transient outside it is clipped on purpose)."""
    vals = np.concatenate([np.asarray(s)[np.isfinite(s)] for s in series if len(s)])
    if not len(vals):
        return
    lo, hi = float(vals.min()), float(vals.max())
    span = hi - lo or max(abs(hi), 1e-12)
    ax.set_ylim(lo - pad * span, hi + pad * span)


def _e1_e2(traj: Trajectory):
    return (traj['y'] - traj['y_ref']) * 1e3, (traj['v'] - traj['v_ref']) * 1e3


# -- the panels; each draws on one axis, so the dashboard reuses them ------------------

def panel_position(ax, t, traj, ctx, zoom=None):
    sel = slice(None) if zoom is None else t <= zoom
    _line(ax, t[sel], traj['y_ref'][sel] * 1e3, label='reference y_ref', color='tab:orange',
          lw=1.6)
    _line(ax, t[sel], traj['y'][sel] * 1e3, label='position y (measured)', color='tab:blue',
          lw=1.0)
    ax.set(ylabel='position [mm]')
    ax.legend(loc='upper right', fontsize='small')


def panel_velocity(ax, t, traj, ctx, zoom=None):
    sel = slice(None) if zoom is None else t <= zoom
    _line(ax, t[sel], traj['v_ref'][sel] * 1e3, label='reference v_ref', color='tab:orange',
          lw=1.6)
    src = 'true v' if ctx.velocity.startswith('true') else 'v from position (S-G)'
    _line(ax, t[sel], traj['v'][sel] * 1e3, label=src, color='tab:blue', lw=1.0)
    if 'v_hat' in traj:
        _line(ax, t[sel], traj['v_hat'][sel] * 1e3, label='v_hat (observer)', color='tab:red',
              lw=0.8, ls='--')
    ax.set(ylabel='velocity [mm/s]')
    ax.legend(loc='upper right', fontsize='small')


def _panel_error(ax, t, err, band, band_label, name, label, color, unit, ctx, zoom):
    """Draw one tracking error with its convergence band and t_conv (mm or mm/s)."""
    sel = slice(None) if zoom is None else t <= zoom
    _band(ax, band, band_label, 1e3)
    _line(ax, t[sel], err[sel], color=color, lw=1.0, label=label)
    tc = ctx.metrics.get(f't_conv_{name}')
    if tc is not None and (zoom is None or tc <= zoom):
        ax.axvline(tc, color='k', lw=0.8, ls=':', label=f't_conv {name} = {tc:.3g} s')
    ax.set(ylabel=f'{name} [{unit}]')
    ax.legend(loc='upper right', fontsize='small')


def panel_e1(ax, t, traj, ctx, zoom=None):
    _panel_error(ax, t, _e1_e2(traj)[0], ctx.band_e1,
                 f'±{ctx.band_e1 * 1e3:g} mm band (t_conv)', 'e1', 'e1 = y - y_ref',
                 'tab:red', 'mm', ctx, zoom)


def panel_e2(ax, t, traj, ctx, zoom=None):
    _panel_error(ax, t, _e1_e2(traj)[1], ctx.band_e2, f'±{ctx.band_e2 * 1e3:g} mm/s band',
                 'e2', 'e2 = v - v_ref', 'tab:purple', 'mm/s', ctx, zoom)


def panel_command(ax, t, traj, ctx, zoom=None):
    sel = slice(None) if zoom is None else t <= zoom
    if 'u_unsat' in traj and np.any(np.abs(traj['u_unsat'] - traj['u']) > 1e-9):
        _line(ax, t[sel], traj['u_unsat'][sel], color='tab:gray', lw=0.8,
              label='u before saturation')
    _line(ax, t[sel], traj['u'][sel], color='tab:green', lw=1.0, label='valve command u')
    if ctx.u_max is not None:
        peak = np.nanmax(np.abs(traj['u'][sel])) if len(traj['u'][sel]) else 0.0
        if peak >= 0.3 * ctx.u_max:
            for sgn in (1, -1):
                ax.axhline(sgn * ctx.u_max, color='tab:red', lw=1.0, ls='--',
                           label=f'±u_max = {ctx.u_max:g} V' if sgn > 0 else None)
        else:   # the limits far away: say so rather than flatten u
            ax.text(0.01, 0.03, f'±u_max = ±{ctx.u_max:g} V: outside this range',
                    transform=ax.transAxes, fontsize='small', color='tab:red')
    ax.set(ylabel='command u [V]')
    ax.legend(loc='upper right', fontsize='small')


def panel_spool(ax, t, traj, ctx, zoom=None):
    """Spool v_e against the command scaled to spool units (k_e u), with the dead zone."""
    sel = slice(None) if zoom is None else t <= zoom
    if ctx.deadzone is not None:
        neg, pos = ctx.deadzone
        ax.axhspan(-neg, pos, color='tab:olive', alpha=0.18, lw=0,
                   label=f'dead zone [-{neg:g}, {pos:g}] (nominal)')
    if ctx.k_e is not None:
        _line(ax, t[sel], ctx.k_e * traj['u'][sel], color='tab:green', lw=1.0,
              label=f'k_e u (command, k_e = {ctx.k_e:g})')
    _line(ax, t[sel], traj['spool'][sel], color='tab:cyan', lw=1.0, label='spool v_e (measured)')
    ax.set(ylabel='spool [v_e units]')
    ax.legend(loc='upper right', fontsize='small')


def panel_pressures(ax, t, traj, ctx, zoom=None, load=True, chambers=True):
    sel = slice(None) if zoom is None else t <= zoom
    for col, label, colour in (('p_s', 'P_s supply', 'black'), ('p_a', 'P_A', 'tab:blue'),
                               ('p_b', 'P_B', 'tab:orange')):
        if col in traj and chambers:
            _line(ax, t[sel], traj[col][sel] * 1e-6, color=colour, lw=1.0, label=label)
    if load:
        _line(ax, t[sel], traj['p_load'][sel] * 1e-6, color='tab:brown', lw=1.2,
              label='P_L (load, differential)')
    ax.axhline(0.0, color='k', lw=0.5)
    ax.set(ylabel='pressure [MPa]')
    ax.legend(loc='upper right', fontsize='small')


# (channel, unit shown, factor from SI): d3 in MPa/s reads without an offset exponent
_CHANNELS = (('d2', 'm/s²', 1.0), ('d3', 'MPa/s', 1e-6), ('d5', '1/s²', 1.0))


def panel_observer(ax, t, traj, ctx, ch, unit, scale=1.0, after=None):
    """One disturbance and its estimate; ``after``: from then on, on a robust scale."""
    sel = np.ones(len(t), bool) if after is None else t >= after
    shown = []
    if ch in traj:
        _line(ax, t[sel], traj[ch][sel] * scale, color='black', lw=1.2, label=f'true {ch}')
        shown.append(traj[ch][sel] * scale)
    if ch + '_hat' in traj:
        _line(ax, t[sel], traj[ch + '_hat'][sel] * scale, color='tab:red', lw=0.9, ls='--',
              label=f'estimate {ch}_hat')
        shown.append(traj[ch + '_hat'][sel] * scale)
    if after is not None and shown:
        # percentiles: a friction reversal's spike would set the scale otherwise
        vals = np.concatenate(shown)
        vals = vals[np.isfinite(vals)]
        if len(vals):
            lo, hi = np.percentile(vals, [1, 99])
            span = (hi - lo) or max(abs(hi), 1e-12)
            ax.set_ylim(lo - 0.3 * span, hi + 0.3 * span)
    ax.set(ylabel=f'{ch} [{unit}]')
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc='upper right', fontsize='small')


PAUSE = 50                 # periods without a step: no line is drawn across them
PERIOD_SPAN = (2.5, 6.0)   # the period axis: 0 to 2.5 nominal at least, 6 at most
CLIP_QUANTILE = 99.9       # of the periods, the axis's top within PERIOD_SPAN


def _plain_axis(ax, log: bool = False) -> None:
    """Tick labels as plain numbers (no offset such as '1e-12+1', no 10^k on a log axis)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter, ScalarFormatter
    if log:
        plain = FuncFormatter(lambda v, _: f'{v:g}')
        lo, hi = ax.get_ylim()
        ax.yaxis.set_major_formatter(plain)
        # under two decades the majors are too few: label the minor 2 and 5 too
        two_five = FuncFormatter(lambda v, _: f'{v:g}' if v > 0 and round(
            v / 10 ** np.floor(np.log10(v))) in (2, 5) else '')
        ax.yaxis.set_minor_formatter(two_five if hi < 100 * lo else NullFormatter())
    else:
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        ax.yaxis.set_major_formatter(fmt)


def _broken(t, v, gap: float):
    """Insert NaN where t jumps by more than ``gap``: no line drawn across a pause."""
    if len(t) < 2:
        return t, v
    cut = np.nonzero(np.diff(t) > gap)[0] + 1
    return (np.insert(np.asarray(t, dtype=float), cut, np.nan),
            np.insert(np.asarray(v, dtype=float), cut, np.nan))


def _clipped(ax, t, v, top, colour, what):
    """Mark the values above ``top`` on the axis's top edge; the legend names the largest."""
    over = v > top
    if over.any():
        ax.plot(t[over], np.full(int(over.sum()), top), '^', color=colour, ms=5, clip_on=False,
                label=f'{what} above {top:.3g} ms: {int(over.sum())} on the edge, '
                      f'max {np.max(v[over]):.3g} ms')


def _legend(ax, outside: bool) -> None:
    if outside:     # beside the axis: the panel's data stays uncovered
        ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize='small',
                  borderaxespad=0.0)
    else:
        ax.legend(loc='upper left', fontsize='x-small', framealpha=0.6)


def panel_period(ax, ctx, t0, legend_outside=False):
    """Stamp periods in ms on an axis around the nominal; long gaps marked on its edge."""
    tm = ctx.timing
    per, pt = tm.get('_periods'), tm.get('_period_t')
    if per is None or pt is None or not len(per):
        ax.text(0.5, 0.5, 'no loop timing', ha='center', transform=ax.transAxes)
        return
    nominal = float(np.median(per)) * 1e3
    per_ms, t = per * 1e3, pt - t0
    lo, hi = PERIOD_SPAN
    top = float(np.clip(1.15 * np.percentile(per_ms, CLIP_QUANTILE), lo * nominal,
                        hi * nominal))
    cp, ct = tm.get('_controller_period'), tm.get('_state_t')
    if cp is not None and ct is not None and len(cp) == len(ct):
        ok = np.isfinite(cp)
        _line(ax, *_broken(ct[ok] - t0, np.minimum(cp[ok] * 1e3, top), PAUSE * nominal * 1e-3),
              color='tab:orange', lw=0.6, alpha=0.6, label='controller measured dt')
        _clipped(ax, ct[ok] - t0, cp[ok] * 1e3, top, 'tab:orange', 'controller dt')
    _line(ax, t, np.minimum(per_ms, top), color='tab:blue', lw=0.7,
          label='measurement stamp period')
    miss = per_ms >= 1.5 * nominal
    if miss.any():
        lost = int(np.sum(missed_periods(per_ms[miss], nominal)))
        inside = miss & (per_ms <= top)
        ax.plot(t[inside], per_ms[inside], 'x', color='tab:red', ms=6,
                label=f'{int(miss.sum())} gaps, {lost} missed periods (rig)')
        _clipped(ax, t, per_ms, top, 'tab:red', 'gaps')
    steps = tm.get('steps')
    if steps:
        ax.plot([], [], ' ', label=f'controller: {steps["missed"]} missed periods in '
                                   f'{steps["count"]} steps')
    un = tm.get('_unanswered_t')
    if un is not None and len(un):
        ax.plot(un - t0, np.full(len(un), nominal), '|', color='tab:red', ms=14, mew=1.5,
                label=f'no command for a measurement ({len(un)})')
    ax.axhline(nominal, color='k', lw=0.6, ls=':', label=f'nominal {nominal:.4g} ms')
    ax.set_ylim(0.0, top * 1.04)
    _plain_axis(ax)
    ax.set(ylabel='period [ms]')
    _legend(ax, legend_outside)


def panel_latency(ax, ctx, t0, legend_outside=False):
    """Latencies in ms on a log axis (median and p99 visible, a spike not stretching it)."""
    tm = ctx.timing
    drawn, lows, highs = False, [], []
    for key, tkey, label, colour in (     # the controller's own latency drawn last, on top
            ('_latency_observed', '_latency_observed_t', 'latency (recorder: receive to\n'
             'receive)', 'tab:gray'),
            ('_compute_time', '_state_t', 'compute time of a step', 'tab:green'),
            ('_latency_reported', '_state_t', 'latency (controller: measurement\nto publish)',
             'tab:purple')):
        v, tv = tm.get(key), tm.get(tkey)
        if v is None or tv is None or len(v) != len(tv) or not len(v):
            continue
        ok = np.isfinite(v) & (v > 0)        # a log axis: a 0 (or clock-skewed) value is off it
        if not ok.any():
            continue
        ms, tt = v[ok] * 1e3, tv[ok] - t0
        med, p99 = np.median(ms), np.percentile(ms, 99)
        k = int(np.argmax(ms))
        pause = PAUSE * float(np.median(np.diff(tt))) if len(tt) > 1 else np.inf
        _line(ax, *_broken(tt, ms, pause), color=colour, lw=0.5,
              alpha=0.55 if colour == 'tab:gray' else 0.8,
              label=f'{label}: median {med:.3g}, p99 {p99:.3g}, max {ms[k]:.3g} ms')
        for q, ls in ((med, '--'), (p99, ':')):
            ax.axhline(q, color=colour, lw=1.2, ls=ls)
        if ms[k] > p99:
            ax.plot(tt[k], ms[k], 'v', color=colour, ms=7, mec='k', mew=0.5)   # the max
        lows.append(np.percentile(ms, 0.1))
        highs.append(ms[k])
        drawn = True
    if not drawn:
        ax.text(0.5, 0.5, 'no latency recorded', ha='center', transform=ax.transAxes)
        return
    ax.set_yscale('log')
    ax.set_ylim(min(lows) / 2, max(highs) * 3)
    _plain_axis(ax, log=True)
    ax.plot([], [], 'k--', lw=1.0, label='median (dashed), p99 (dotted),\nmax (triangle)')
    ax.set(ylabel='time [ms] (log scale)')
    _legend(ax, legend_outside)


def _grid(axes):
    for a in np.ravel(axes):
        a.grid(True, alpha=0.3)


def plot_run(traj: Trajectory, out: Path, ctx: Optional[PlotContext] = None) -> List[Path]:
    """Write the plots of one run and its dashboard into ``out``; return their paths."""
    plt = _plt()
    ctx = ctx or PlotContext()
    out.mkdir(parents=True, exist_ok=True)
    t = _rel_t(traj)
    paths = []
    for name, figure in (('position', _position_figure), ('errors', _errors_figure),
                         ('command', _command_figure), ('pressures', _pressures_figure),
                         ('observer', _observer_figure), ('timing', _timing_figure),
                         ('start', _start_figure)):
        fig = figure(plt, t, traj, ctx)
        paths.append(_save(fig, out / f'{name}.png'))
    paths.append(plot_dashboard(traj, out / 'dashboard.png', ctx))
    return paths


def _after_start(t) -> float:
    """Return the time after which the steady tracking shows (the start's scale hides it)."""
    return min(1.0, 0.2 * float(t[-1])) if len(t) else 0.0


def _position_figure(plt, t, traj, ctx):
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    panel_position(a1, t, traj, ctx)
    panel_velocity(a2, t, traj, ctx)
    a2.set_xlabel('time [s]')
    _grid((a1, a2))
    _finish(fig, ctx, f'Position and velocity against the reference (v: {ctx.velocity})'
            if ctx.velocity else 'Position and velocity against the reference')
    return fig


def _errors_figure(plt, t, traj, ctx):
    fig, axes = plt.subplots(2, 2, figsize=(13, 6.5), sharex='col',
                             gridspec_kw={'width_ratios': [3, 2]})
    panel_e1(axes[0, 0], t, traj, ctx)
    panel_e2(axes[1, 0], t, traj, ctx)
    after = _after_start(t)
    sel = t >= after
    e1, e2 = _e1_e2(traj)
    for a, e, label, colour in ((axes[0, 1], e1, 'e1 [mm]', 'tab:red'),
                                (axes[1, 1], e2, 'e2 [mm/s]', 'tab:purple')):
        _line(a, t[sel], e[sel], color=colour, lw=0.9)
        a.axhline(0.0, color='k', lw=0.5)
        a.set(ylabel=label)
    axes[0, 0].set_title('whole run, with the convergence bands', fontsize='medium')
    axes[0, 1].set_title(f'after t = {after:g} s (own scale)', fontsize='medium')
    for a in axes[-1]:
        a.set_xlabel('time [s]')
    _grid(axes)
    _finish(fig, ctx, 'Tracking errors')
    return fig


def _command_figure(plt, t, traj, ctx):
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    panel_command(a1, t, traj, ctx)
    panel_spool(a2, t, traj, ctx)
    a2.set_xlabel('time [s]')
    _grid((a1, a2))
    _finish(fig, ctx, 'Valve command and spool response')
    return fig


def _pressures_figure(plt, t, traj, ctx):
    if any(c in traj for c in ('p_a', 'p_b', 'p_s')):
        # absolute chamber pressures on their own axis: P_L is small beside P_s
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
        panel_pressures(a1, t, traj, ctx, load=False)
        a1.set_title('chamber and supply pressures (absolute)', fontsize='medium')
        panel_pressures(a2, t, traj, ctx, chambers=False)
        a2.set_title(f'load pressure: {traj.info.get("p_load", "P_L")}', fontsize='medium')
        a2.set_xlabel('time [s]')
        _grid((a1, a2))
    else:
        fig, ax = plt.subplots(figsize=(10, 4.2))
        panel_pressures(ax, t, traj, ctx)
        ax.set_xlabel('time [s]')
        _grid(ax)
    _finish(fig, ctx, 'Pressures')
    return fig


def _observer_figure(plt, t, traj, ctx):
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex='col')
    after = _after_start(t)
    for row, (ch, unit, scale) in enumerate(_CHANNELS):
        panel_observer(axes[row, 0], t, traj, ctx, ch, unit, scale)
        panel_observer(axes[row, 1], t, traj, ctx, ch, unit, scale, after=after)
    has_truth = any(c in traj for c, _, _ in _CHANNELS)
    axes[0, 0].set_title('whole run')
    axes[0, 1].set_title(f'after the start transient (t ≥ {after:g} s; 1-99 % scale, '
                         'spikes clipped)', fontsize='medium')
    for a in axes[-1]:
        a.set_xlabel('time [s]')
    _grid(axes)
    _finish(fig, ctx, 'Observer estimates ' + (
        'against truth' if has_truth else '(no ground truth in this bag)'))
    return fig


def _timing_figure(plt, t, traj, ctx):
    t0 = float(traj['t'][0]) if len(traj) else 0.0
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(13, 7.5), sharex=True)
    panel_period(a1, ctx, t0, legend_outside=True)
    panel_latency(a2, ctx, t0, legend_outside=True)
    a2.set_xlabel('time [s]')
    _grid((a1, a2))
    _finish(fig, ctx, 'Loop timing over the run (misses marked)')
    return fig


def _start_figure(plt, t, traj, ctx):
    zoom = min(ctx.zoom, float(t[-1])) if len(t) else ctx.zoom
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    panel_position(axes[0, 0], t, traj, ctx, zoom=zoom)
    panel_velocity(axes[0, 1], t, traj, ctx, zoom=zoom)
    panel_e1(axes[1, 0], t, traj, ctx, zoom=zoom)
    panel_command(axes[1, 1], t, traj, ctx, zoom=zoom)
    for a in axes[-1]:
        a.set_xlabel('time [s]')
    _grid(axes)
    _finish(fig, ctx, f'The start (first {zoom:g} s, which dominates J)')
    return fig


def _summary_text(ctx: PlotContext) -> str:
    m = ctx.metrics

    def f(key, scale=1.0, unit='', digits=3):
        v = m.get(key)
        return 'n/a' if v is None else f'{v * scale:.{digits}g}{unit}'
    lines = [f'J = {f("J", digits=4)}' + (f'   (with v_hat: {f("J_v_hat", digits=4)})'
                                          if m.get('J_v_hat') is not None else ''),
             f'RMS e1 = {f("rms_e1", 1e3, " mm")}, after 1 s {f("rms_e1_after_1s", 1e3, " mm")}',
             f'max|e1| after 1 s = {f("max_abs_e1_after_1s", 1e3, " mm")}',
             f'RMS e2 = {f("rms_e2", 1e3, " mm/s")}',
             f't_conv e1 / e2 = {f("t_conv_e1", unit=" s")} / {f("t_conv_e2", unit=" s")}',
             f'u_max = {f("u_max", unit=" V")}, TV(u) = {f("u_tv", unit=" V", digits=4)}']
    mp = (ctx.timing.get('measurement_period') or {}) if ctx.timing else {}
    if mp:
        st = ctx.timing.get('steps') or {}
        ctl = (f', controller {st["missed"]} missed periods in {st["count"]} steps'
               if st else '')
        lines.append(f'loop {mp["rate_hz"]:.1f} Hz, rig missed {100 * mp["missed_fraction"]:.3g} %'
                     f'{ctl}, jitter p99 {mp["jitter_p99"] * 1e3:.3g} ms')
    if ctx.velocity:
        lines.append('v: ' + ('true velocity (sim)' if ctx.velocity.startswith('true')
                              else 'measured position, S-G differentiated'))
    return '\n'.join(lines)


def plot_dashboard(traj: Trajectory, path: Path, ctx: Optional[PlotContext] = None) -> Path:
    """One page: tracking, errors, command and spool, pressures, observer, timing, numbers."""
    plt = _plt()
    ctx = ctx or PlotContext()
    t = _rel_t(traj)
    t0 = float(traj['t'][0]) if len(traj) else 0.0
    fig, axes = plt.subplots(5, 2, figsize=(16, 17), sharex=True)
    panel_position(axes[0, 0], t, traj, ctx)
    panel_velocity(axes[0, 1], t, traj, ctx)
    panel_e1(axes[1, 0], t, traj, ctx)
    panel_e2(axes[1, 1], t, traj, ctx)
    panel_command(axes[2, 0], t, traj, ctx)
    panel_spool(axes[2, 1], t, traj, ctx)
    panel_pressures(axes[3, 0], t, traj, ctx)
    after = min(1.0, 0.2 * float(t[-1])) if len(t) else 0.0
    panel_observer(axes[3, 1], t, traj, ctx, 'd2', 'm/s²', after=after)
    axes[3, 1].set_title(f'observer d2 after t = {after:g} s (1-99 % scale)', fontsize='medium')
    panel_period(axes[4, 0], ctx, t0)
    panel_latency(axes[4, 1], ctx, t0)
    for a in axes[-1]:
        a.set_xlabel('time [s]')
        a.xaxis.set_tick_params(labelbottom=True)
    _grid(axes)
    fig.suptitle(f'Run dashboard\n{ctx.title}', fontsize=13)
    lines = _summary_text(ctx).split('\n')
    half = (len(lines) + 1) // 2
    fig.text(0.5, 0.006, '   ·   '.join(lines[:half]) + '\n' + '   ·   '.join(lines[half:]),
             ha='center', va='bottom', fontsize=10,
             bbox=dict(boxstyle='round', facecolor='whitesmoke', edgecolor='gray'))
    fig.tight_layout(rect=(0, 0.035, 1, 0.97))
    return _save(fig, path)


def plot_compare(runs: Sequence[Tuple[str, Trajectory]], out: Path,
                 ctx: Optional[PlotContext] = None) -> List[Path]:
    """Overlay several runs on the same axes: one figure per signal and one overview."""
    plt = _plt()
    ctx = ctx or PlotContext()
    out.mkdir(parents=True, exist_ok=True)
    specs = [
        ('compare_e1.png', 'position error e1', 'e1 [mm]',
         lambda tr: (tr['y'] - tr['y_ref']) * 1e3, ctx.band_e1 * 1e3),
        ('compare_e2.png', 'velocity error e2', 'e2 [mm/s]',
         lambda tr: (tr['v'] - tr['v_ref']) * 1e3, ctx.band_e2 * 1e3),
        ('compare_u.png', 'valve command', 'u [V]', lambda tr: tr['u'], None),
    ]
    paths = []
    for name, what, ylabel, fn, band in specs:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 4.5),
                                     gridspec_kw={'width_ratios': [2, 1]})
        for label, tr in runs:
            tt = _rel_t(tr)
            _line(a1, tt, fn(tr), lw=1.0, label=label)
            sel = tt <= ctx.zoom
            a2.plot(tt[sel], fn(tr)[sel], lw=1.0)
        for a in (a1, a2):
            if band is not None:
                a.axhspan(-band, band, color='tab:green', alpha=0.12, lw=0)
            a.grid(True, alpha=0.3)
            a.set(xlabel='time [s]', ylabel=ylabel)
        a1.set_title('whole run' + (' (green: the convergence band)' if band else ''))
        a2.set_title(f'first {ctx.zoom:g} s')
        a1.legend(loc='upper right', fontsize='small')
        fig.suptitle(f'Comparison: {what}', fontsize=11)
        fig.tight_layout(rect=(0, 0, 1, 0.95))
        paths.append(_save(fig, out / name))
    fig, axes = plt.subplots(2, 2, figsize=(14, 8), sharex=True)
    for k, (label, tr) in enumerate(runs):
        tt = _rel_t(tr)
        colour = f'C{k % 10}'
        _line(axes[0, 0], tt, tr['y'] * 1e3, lw=1.0, color=colour, label=label)
        _line(axes[0, 0], tt, tr['y_ref'] * 1e3, lw=1.0, color=colour, ls=':')
        _line(axes[0, 1], tt, (tr['y'] - tr['y_ref']) * 1e3, lw=1.0, color=colour)
        _line(axes[1, 0], tt, (tr['v'] - tr['v_ref']) * 1e3, lw=1.0, color=colour)
        _line(axes[1, 1], tt, tr['u'], lw=1.0, color=colour)
    axes[0, 0].set_title('position (dotted: each run\'s reference)', fontsize='medium')
    for a, yl in zip(np.ravel(axes), ('position [mm]', 'e1 [mm]', 'e2 [mm/s]', 'u [V]')):
        a.set_ylabel(yl)
        a.grid(True, alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel('time [s]')
    axes[0, 0].legend(loc='upper right', fontsize='small')
    fig.suptitle('Comparison of runs (same axes)', fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    paths.append(_save(fig, out / 'compare_overview.png'))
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
