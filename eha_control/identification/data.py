# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
What ``eha identify`` reads from a bag: the contract's y, P_L, v_e and u on one time base.

Only the contract's measurement and command topics are used (no ground
truth).  The stamps are checked, not trusted: non-monotonic stamps (in
receive order), repeated stamps and gaps are counted and reported, and the
data are split at every gap, so that no filter or derivative runs across one.
Samples the nominal model does not describe are excluded and counted by
segment: the command at the valve's range (saturated), |P_L| near P_s (the
relief), and the piston at the ends of its stroke.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from eha_control import contract
from eha_control.bag.reader import BagError, read_run, TopicData

GAP_FACTOR = 1.5          # a stamp step above 1.5 median periods is a gap
PRESSURE_MARGIN = 0.9     # |P_L| >= 0.9 P_s: the relief may be open
STROKE_MARGIN = 0.005     # m: within 5 mm of an end stop is the stroke end
MIN_SEGMENT = 200         # samples: a shorter gap-free piece is dropped (counted)


@dataclass
class Record:
    """One bag's signals on its measurement stamps, with what was found wrong."""

    path: Path
    t: np.ndarray               # s
    y: np.ndarray               # m
    p_load: np.ndarray          # Pa
    spool: np.ndarray           # v_e units
    u: np.ndarray               # V, the command in force at each sample
    pieces: List[Tuple[int, int]]          # gap-free [start, end) index ranges
    valid: np.ndarray           # bool: the sample may be fitted
    metadata: Dict = field(default_factory=dict)
    report: List[str] = field(default_factory=list)   # what was found, one line each
    excluded: Dict[str, Tuple[int, int]] = field(default_factory=dict)  # why: (segments, samples)
    damage: str = ''            # the bag's summary when it lost messages (truncated, not closed)

    @property
    def dt(self) -> float:
        """Return the median sample period (s)."""
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else math.nan


def _runs(mask: np.ndarray) -> int:
    """Return the number of contiguous runs of True in ``mask``."""
    m = np.concatenate(([False], mask.astype(bool), [False]))
    return int(np.count_nonzero(np.diff(m.astype(np.int8)) == 1))


def _stamp_problems(name: str, td: TopicData) -> List[str]:
    """Report stamps that go backwards or repeat, in receive order."""
    steps = np.diff(td.stamp_ns)
    out = []
    back, same = int(np.count_nonzero(steps < 0)), int(np.count_nonzero(steps == 0))
    if back:
        first = int(np.argmax(steps < 0)) + 1
        out.append(f'{td.topic}: {back} non-monotonic stamp(s) (first at message {first}, '
                   f'{td.stamp_ns[first] * 1e-9:.6f} s after {td.stamp_ns[first - 1] * 1e-9:.6f}'
                   ' s); ordered by stamp')
    if same:
        out.append(f'{td.topic}: {same} repeated stamp(s); the last received is used')
    return out


def _on_grid(td: TopicData, values: np.ndarray, grid: np.ndarray, exact: bool) -> np.ndarray:
    """Values of ``td`` at the grid stamps: exact stamp match, or the latest at or before."""
    order = np.argsort(td.stamp_ns, kind='stable')
    stamp, vals = td.stamp_ns[order], values[order]
    idx = np.searchsorted(stamp, grid, side='right') - 1
    out = vals[np.maximum(idx, 0)].astype(float)
    bad = idx < 0
    if exact:
        bad |= stamp[np.maximum(idx, 0)] != grid
    out[bad] = np.nan
    return out


def prior_from_metadata(metadata: Dict) -> Dict[str, float]:
    """Return the nominal model the run was told (``model.*`` of its parameters), if recorded."""
    params = metadata.get('controller_params') or {}
    return {k: float(v) for k, v in params.items() if k.startswith('model.')}


def load_record(path, u_max: Optional[float] = None,
                stroke: Optional[Tuple[float, float]] = None) -> Record:
    """
    Read one bag; check its stamps; mark what may be fitted.

    ``u_max`` is the valve's command range (default: the recorded ``u_max``
    parameter), ``stroke`` the end stops (default: the recorded rig's, if any).
    """
    run = read_run(path)
    report: List[str] = []
    t, grid, (y, p, ve, u) = _samples(run, path, report)
    incomplete = ~(np.isfinite(y) & np.isfinite(p) & np.isfinite(ve) & np.isfinite(u))
    if incomplete.any():
        report.append(f'{int(incomplete.sum())} sample(s) lack y, P_L or v_e of their stamp '
                      'or are not finite: the data are split there')
    pieces = _pieces(path, t, grid, incomplete, run.topic(contract.PISTON).topic, report)
    metadata = dict(run.metadata)
    limits = _recorded_limits(metadata, u_max, stroke, report)
    valid, excluded = _exclusions(y, p, u, incomplete, limits, report)
    return Record(Path(path), t, y, p, ve, u, pieces, valid, metadata, report, excluded,
                  run.info.summary() if run.info.damaged else '')


def _samples(run, path, report: List[str]):
    """Return (t, stamps, (y, P_L, v_e, u)) on the piston's stamps, first to last command."""
    need = (contract.PISTON, contract.LOAD_PRESSURE, contract.SPOOL, contract.VALVE_COMMAND)
    missing = [contract.topic(run.namespace, t) for t in need if not run.has(t)]
    if missing:
        raise BagError(f'{path}: no messages on {", ".join(missing)}: eha identify needs '
                       'y, P_L, v_e and u')
    piston, lp, sp, cmd = (run.topic(t) for t in need)
    for td in (piston, lp, sp, cmd):
        report.extend(_stamp_problems(td.topic, td))
    grid = np.unique(piston.stamp_ns)
    columns = (_on_grid(piston, piston.joint('piston'), grid, exact=True),
               _on_grid(lp, lp.fields['fluid_pressure'], grid, exact=True),
               _on_grid(sp, sp.joint('spool'), grid, exact=True),
               _on_grid(cmd, cmd.joint('valve', 'effort'), grid, exact=False))
    answered = np.isin(grid, cmd.stamp_ns)
    # the time base: from the first commanded sample to the last
    first = int(np.argmax(answered)) if answered.any() else len(grid)
    last = len(grid) - int(np.argmax(answered[::-1])) if answered.any() else 0
    sl = slice(first, last)
    if last - first < MIN_SEGMENT:
        raise BagError(f'{path}: {max(last - first, 0)} commanded samples; identification '
                       f'needs at least {MIN_SEGMENT}')
    unanswered = int(np.count_nonzero(~answered[sl]))
    if unanswered:
        report.append(f'{cmd.topic}: {unanswered} sample(s) without a command of their stamp '
                      '(the previous command is held)')
    return grid[sl] * 1e-9, grid[sl], tuple(c[sl] for c in columns)


def _pieces(path, t, grid, incomplete, topic: str, report: List[str]) -> List[Tuple[int, int]]:
    """Return the gap-free [start, end) pieces of complete samples, MIN_SEGMENT or longer."""
    dt_ns = np.diff(grid)
    period = float(np.median(dt_ns))
    gaps = np.flatnonzero(dt_ns > GAP_FACTOR * period)
    if len(gaps):
        worst = int(np.argmax(dt_ns[gaps]))
        report.append(f'{len(gaps)} gap(s) in the stamps of {topic} (longest '
                      f'{dt_ns[gaps][worst] * 1e-9:.4f} s at {t[gaps[worst]]:.4f} s, period '
                      f'{period * 1e-9:.4g} s): the data are split there')
    breaks = np.zeros(len(t), bool)
    breaks[gaps + 1] = True
    pieces, start, short = [], None, 0
    for k in range(len(t) + 1):
        end_here = k == len(t) or incomplete[k] or breaks[k]
        if start is not None and end_here:
            if k - start >= MIN_SEGMENT:
                pieces.append((start, k))
            else:
                short += 1
            start = None
        if k < len(t) and not incomplete[k] and start is None:
            start = k
    if short:
        report.append(f'{short} gap-free piece(s) shorter than {MIN_SEGMENT} samples dropped')
    if not pieces:
        raise BagError(f'{path}: no gap-free piece of {MIN_SEGMENT} samples or more')
    return pieces


def _recorded_limits(metadata: Dict, u_max: Optional[float],
                     stroke: Optional[Tuple[float, float]], report: List[str]):
    """Return (u_max, stroke, P_s): given, or from the run's parameters and rig."""
    params = metadata.get('controller_params') or {}
    if not isinstance(params, dict):
        report.append('run metadata controller_params is not a mapping: not used')
        params = {}
    if u_max is None:
        u_max = float(params.get('u_max', math.inf))
    rig = metadata.get('rig') or {}
    if not isinstance(rig, dict):
        # a rig's name (a recorder's own JSON may say so), not the rig tree eha demo stores
        report.append(f'run metadata rig is {type(rig).__name__} {rig!r:.40}, not a '
                      'rig tree: its stroke and P_s are not used')
        rig = {}
    if stroke is None and isinstance(rig.get('stroke'), dict):
        stroke = (float(rig['stroke']['y_min']), float(rig['stroke']['y_max']))
    plant = rig.get('plant') if isinstance(rig.get('plant'), dict) else {}
    return u_max, stroke, float(params.get('model.P_s', plant.get('P_s', math.inf)))


def _exclusions(y, p, u, incomplete, limits, report: List[str]):
    """Return (valid, excluded): samples saturated, at P_s or at a stroke end are not fitted."""
    u_max, stroke, p_s = limits
    valid = ~incomplete
    excluded = {}
    why = {'saturated': np.abs(np.nan_to_num(u)) >= u_max * (1.0 - 1e-9),
           'pressure at P_s': np.abs(np.nan_to_num(p)) >= PRESSURE_MARGIN * p_s}
    if stroke is not None:
        yy = np.nan_to_num(y)
        why['stroke end'] = (yy <= stroke[0] + STROKE_MARGIN) | (yy >= stroke[1] - STROKE_MARGIN)
    for name, mask in why.items():
        mask = mask & ~incomplete
        if mask.any():
            excluded[name] = (_runs(mask), int(mask.sum()))
            report.append(f'excluded {name}: {excluded[name][0]} segment(s), '
                          f'{excluded[name][1]} samples')
        valid &= ~mask
    return valid, excluded
