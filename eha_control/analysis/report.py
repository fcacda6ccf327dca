# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Analyse one bag: metrics, loop timing, observer errors, plots and ``report.md``.

:func:`analyze_bag` is what ``eha analyze`` runs; ``eha compare`` and the
benchmark call it too.  Metrics are exactly :func:`eha_control.analysis.metrics.compute_metrics`
of the trajectory :func:`eha_control.bag.trajectory_from_run` builds.
"""

import json
import os
from pathlib import Path
import time
from typing import Dict, Optional

import numpy as np

from eha_control import contract
from eha_control.analysis import timing
from eha_control.bag import read_run, trajectory_from_run
from eha_control.analysis.health import record, supervision
from eha_control.analysis.metrics import compute_metrics, METRIC, SUMMARY, v_hat_metrics
from eha_control.tables import markdown_table, text_table


PRESSURE_NAMES = {'p_load': 'P_L', 'p_a': 'P_A', 'p_b': 'P_B', 'p_s': 'P_s'}


def _fmt(v) -> str:
    if v is None:
        return 'n/a'
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return f'{v:.6g}'
    return str(v)


def analyze_bag(path, out: Optional[Path] = None, plots: bool = True,
                progress=None, area_ratio: Optional[float] = None) -> Dict[str, object]:
    """Analyse a bag; write plots and report.md into ``out`` when given."""
    t0 = time.perf_counter()
    run = read_run(path, progress=progress)
    t_read = time.perf_counter() - t0
    traj = trajectory_from_run(run, area_ratio=area_ratio)
    metrics = compute_metrics(traj)
    loop = timing.loop_timing(run)
    obs = timing.observer_errors(traj)
    result: Dict[str, object] = dict(metrics)
    result.update(v_hat_metrics(traj))
    result['velocity_source'] = traj.info.get('velocity')
    result['p_load_source'] = traj.info.get('p_load')
    result['pressures'] = pressure_summary(traj)
    result['controller'] = _controller_name(run.metadata)
    result['supervision'] = supervisor_record(run)
    result['timing'] = timing.public(loop)
    result['observer'] = obs
    info = run.info
    result['bag'] = {
        'path': str(Path(path)), 'messages': info.message_count, 'chunks': info.chunks,
        'bytes': info.file_bytes, 'closed': info.closed, 'truncated': info.truncated,
        'lost_bytes': info.lost_bytes, 'lost_messages_estimate': info.lost_messages_estimate,
        'counts': info.counts, 'summary': info.summary(), 'namespace': run.namespace,
        'read_seconds': t_read, 'kind': info.kind, 'reader': info.reader,
    }
    result['parameters'] = run.metadata
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        pngs = []
        if plots:
            from eha_control.analysis.plots import context_from_run, plot_run
            pngs = plot_run(traj, out, context_from_run(run, traj, loop, result))
        result['plots'] = [str(p) for p in pngs]
        report = out / 'report.md'
        report.write_text(render_report(result, pngs, out))
        result['report'] = str(report)
        (out / 'analysis.json').write_text(json.dumps(result, indent=2, default=str) + '\n')
    result['bag']['analyze_seconds'] = time.perf_counter() - t0
    return result


def supervisor_record(run) -> Dict[str, object]:
    """
    Return the supervisor's record of a bag: ``supervision`` keys, counts and ``record``.

    ``record``: its changes of status, latches and observer restarts, each
    with ``t``, s from the first measurement stamp (the plots' time axis): the
    stamp of the last piston message received before the diagnostics message.
    What follows the last measurement is listed, not counted (as ``eha demo``).
    """
    piston = run.topic(contract.PISTON) if run.has(contract.PISTON) else None
    end = int(piston.receive_ns.max()) if piston is not None and len(piston) else None
    # counted until the rig's last sample, as eha demo counts them
    sup = supervision(run.diagnostics, until_ns=end, namespace=run.namespace)
    rec = record(run.diagnostics, namespace=run.namespace, end_ns=end)
    entries = rec['entries']
    if entries and piston is not None and len(piston):
        order = np.argsort(piston.receive_ns, kind='stable')
        recv, stamp = piston.receive_ns[order], piston.stamp_ns[order]
        s0, r0 = int(stamp.min()), int(recv[0])
        for e in entries:
            i = int(np.searchsorted(recv, e['t_ns'], side='right')) - 1
            # before the first measurement: the receive clock's own offset
            e['t'] = ((int(stamp[i]) - s0) if i >= 0 else (e['t_ns'] - r0)) * 1e-9
    sup.update(latches=rec['latches'], restarts=rec['restarts'],
               record=[{k: e[k] for k in ('t', 'level', 'what', 'kind', 'message')}
                       for e in entries])
    return sup


def supervisor_lines(sup: Dict, limit: Optional[int] = None) -> list:
    """Return the record as text lines: the counts, then one line per entry (``limit``)."""
    restarts = sup.get('restarts')
    rec = sup.get('record') or []
    head = (f'supervisor: {sup["faults"]} faults (entries from controlling), '
            f'{sup.get("latches", 0)} latches, '
            f'{"n/a (not in this bag)" if restarts is None else restarts} observer restarts'
            f'{", ended LATCHED" if sup["latched"] else ""}'
            f'{"" if rec else "; no /diagnostics from the controller in this bag"}')
    lines = [head]
    shown = rec if limit is None or len(rec) <= limit else rec[:limit]
    if shown:
        lines += text_table([(f'{e["t"]:.3f} s', e['level'], e['what'], e['message'])
                             for e in shown], align='>', widths=(12, 5, 9)).split('\n')
    if len(shown) < len(rec):
        lines.append(f'  ... {len(rec) - len(shown)} more in report.md and analysis.json')
    return lines


def pressure_summary(traj) -> Dict[str, Dict[str, float]]:
    """Return min, max and mean of each pressure column the run has (Pa)."""
    out = {}
    for col in ('p_load', 'p_a', 'p_b', 'p_s'):
        if col in traj and len(traj):
            v = traj[col][np.isfinite(traj[col])]
            if len(v):
                out[col] = {'min': float(v.min()), 'max': float(v.max()),
                            'mean': float(v.mean())}
    return out


def _controller_name(meta: Dict) -> Optional[str]:
    params = controller_params(meta)
    if params and 'controller' in params:
        return str(params['controller'])
    c = meta.get('controller')
    return c if isinstance(c, str) else None


def controller_params(meta: Dict) -> Optional[Dict]:
    """
    Return the flat controller parameter dict stored with a run, if any.

    Looked up under ``controller_params``, then ``params``, then a dict-valued
    ``controller`` key of the run metadata.
    """
    for key in ('controller_params', 'params', 'controller'):
        v = meta.get(key)
        if isinstance(v, dict):
            return v
    return None


def _supervisor_section(sup: Dict) -> list:
    restarts = sup.get('restarts')
    lines = ['## Supervisor', '',
             f'- Faults (entries from controlling into a fault): **{sup["faults"]}**',
             f'- Latches: {sup.get("latches", 0)}; the run ended '
             + ('**LATCHED**' if sup['latched'] else 'not latched'),
             '- Observer restarts (after the first start): '
             + ('not reported by the controller that made this bag'
                if restarts is None else str(restarts)), '']
    rec = sup.get('record') or []
    if not rec:
        return lines + ['No /diagnostics from the controller in this bag.', '']
    lines += ['Times in s from the first measurement stamp (the plots\' time axis).', '',
              markdown_table(('t [s]', 'level', 'what', 'message'),
                             [(f'{e["t"]:.3f}', e['level'], e['what'],
                               str(e['message']).replace('|', '\\|')) for e in rec])]
    return lines + ['']


def render_report(result: Dict, pngs, out: Path) -> str:
    """Return the Markdown report of one analysed run."""
    b = result['bag']
    lines = [f'# Run report: `{Path(b["path"]).name}`', '',
             f'- Bag: `{b["path"]}` ({b["bytes"] / 1e6:.2f} MB, namespace `{b["namespace"]}`)',
             f'- Read: {b["summary"]}',
             f'- Controller: {result.get("controller") or "unknown"}', '']
    if b['truncated'] or not b['closed']:
        lines += ['> **Warning:** the bag was not closed properly; see "Read" above.', '']
    lines += _supervisor_section(result['supervision'])
    lines += ['## Metrics', '', markdown_table(('metric', 'value', 'unit'), [
        (key, _fmt(result[key]), METRIC[key].unit) for key in SUMMARY if key in result])]
    lines += ['', f'Bands: e1 {result.get("band_e1")} m, e2 {result.get("band_e2")} m/s.', '']
    lines += ['**Which velocity:** `rms_e2`, `t_conv_e2` and `J` use e2 = v - v_ref with v = '
              f'{result.get("velocity_source") or "unknown"}.']
    if result.get('J_v_hat') is not None:
        lines += [f'`J_v_hat` = {_fmt(result["J_v_hat"])} and `rms_e2_v_hat` = '
                  f'{_fmt(result["rms_e2_v_hat"])} m/s use the controller\'s own estimate '
                  'v_hat instead: they say how the run looked to the observer, not how the '
                  'piston moved.']
    lines += ['']
    if result.get('pressures'):
        lines += ['## Pressures', '', f'P_L: {result.get("p_load_source")}.', '',
                  markdown_table(('signal', 'min [MPa]', 'mean [MPa]', 'max [MPa]'), [
                      (PRESSURE_NAMES[col], f'{v["min"] * 1e-6:.4g}', f'{v["mean"] * 1e-6:.4g}',
                       f'{v["max"] * 1e-6:.4g}') for col, v in result['pressures'].items()]),
                  '']
    timing = [(f'{sect}.{k}', _fmt(json.dumps(v) if isinstance(v, dict) else v))
              for sect, vals in result['timing'].items() if isinstance(vals, dict)
              for k, v in vals.items()]
    lines += ['## Loop timing', '', markdown_table(('quantity', 'value'), timing),
              '', 'Periods, jitter and latencies in seconds.', '']
    if result['observer']:
        lines += ['## Observer estimation error (against ground truth)', '',
                  markdown_table(
                      ('signal', 'RMSE', 'RMSE after 1 s', 'max abs after 1 s', 'peak true value'),
                      [(ch, _fmt(v['rmse']), _fmt(v['rmse_after_1s']), _fmt(v['max_abs_after_1s']),
                        _fmt(v['peak_truth'])) for ch, v in result['observer'].items()]),
                  '']
    else:
        lines += ['## Observer estimation error', '',
                  'No ground truth in this bag (a real rig): the disturbance estimates cannot be '
                  'checked against truth, and the velocity is the measured position '
                  'differentiated (see "Which velocity" above), not v_hat.', '']
    if pngs:
        lines += ['## Plots', '']
        for p in pngs:
            rel = os.path.relpath(p, out)
            lines += [f'![{Path(p).stem}]({rel})', '']
    lines += ['## Run parameters (from the bag metadata)', '', '```json',
              json.dumps(result['parameters'], indent=2, sort_keys=True, default=str), '```', '']
    return '\n'.join(lines)
