# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Build a :class:`~eha_control.trajectory.Trajectory` from the contract topics of a run.

Alignment (the same rule for every column):

* The time base is the set of distinct ``header.stamp`` values of
  ``<ns>/piston`` (the measurement stamps), in seconds as recorded: ``t`` of a
  lockstep bag is sim time, of a realtime bag the driver's clock.
* Every other signal is taken at each base stamp as its latest sample whose
  *stamp* is <= that stamp (zero-order hold on stamps, never on receive time).
  For the contract this is an exact match: the driver stamps piston, pressure
  and spool with the same sample time, and the controller stamps its command
  and state with the stamp of the measurement they answer.  A command missing
  for a sample (a missed period) is held from the previous one, which is what
  the valve applies.  Among equal stamps the last received wins.
* The result is trimmed to the base stamps from the first at which every
  required signal exists to the last commanded one (``u`` answers it).

Columns: ``t, y, y_ref, v, v_ref, p_load, spool, u, v_diff`` and, when
recorded, ``mu, v_hat, spool_rate_hat, d2_hat, d3_hat, d5_hat, u_unsat``
(controller state), ``spool_rate, d2, d3, d5`` (sim truth) and ``p_a, p_b,
p_s`` (the optional chamber and supply pressures).

Velocity, honestly: ``v`` is the true velocity from ``sim/truth`` if the bag
has it; otherwise it is ``v_diff``, the measured position differentiated
offline by a zero-phase Savitzky-Golay filter (:func:`velocity_from_position`:
cubic, an 11 ms window), never the controller's own estimate ``v_hat`` (which
would make e2 and J describe the observer).  ``Trajectory.info['velocity']``
names the source.

Pressure: ``p_load`` is ``load_pressure``; a bag with only ``pressure_a`` and
``pressure_b`` gets P_L = P_A - area_ratio * P_B (``info['p_load']`` says so).
"""

import math
from typing import Dict, Optional

import numpy as np

from eha_control import contract
from eha_control.bag.reader import BagError, read_run, Run, TopicData
from eha_control.trajectory import Trajectory

REQUIRED = (contract.PISTON, contract.LOAD_PRESSURE, contract.SPOOL,
            contract.VALVE_COMMAND, contract.CONTROLLER_STATE)
# the differentiator of the measured position (no ground truth): zero phase
# (a symmetric window, applied offline), cubic so a 1 m/s start transient is
# not smeared; 11 ms keeps its error near 0.4 mm/s RMS over a paper_tracking
# run and 0.01 mm/s after 0.5 s (position-differentiation noise grows as the
# window shrinks)
DIFF_WINDOW = 0.011     # s
DIFF_ORDER = 3
STATE_COLUMNS = ('mu', 'v_hat', 'spool_rate_hat', 'd2_hat', 'd3_hat', 'd5_hat', 'u_unsat')
TRUTH_COLUMNS = ('spool_rate', 'd2', 'd3', 'd5')


def missing_topics(run: Run) -> list:
    """Return the full names of required contract topics with no messages."""
    chambers = run.has(contract.PRESSURE_A) and run.has(contract.PRESSURE_B)
    return [contract.topic(run.namespace, t) for t in REQUIRED if not run.has(t)
            and not (t == contract.LOAD_PRESSURE and chambers)]


def velocity_from_position(t: np.ndarray, y: np.ndarray, window: float = DIFF_WINDOW,
                           order: int = DIFF_ORDER) -> np.ndarray:
    """
    Return dy/dt by a Savitzky-Golay filter (zero phase; see DIFF_WINDOW).

    The window is ``window`` s at the median sample period, rounded to an odd
    count of at least ``order + 2`` samples; a run shorter than that is
    differentiated by central differences.
    """
    if len(t) < 2:
        return np.zeros(len(t))
    dt = float(np.median(np.diff(t)))
    n = max(order + 2, int(round(window / dt)) if dt > 0 else 0)
    n += 1 - n % 2
    if len(t) < n:
        return np.gradient(y, t)
    # imported here: the recorder imports this package and must start fast
    from scipy.signal import savgol_filter
    return savgol_filter(y, n, order, deriv=1, delta=dt, mode='interp')


def differentiator_label(t: np.ndarray) -> str:
    """Say how ``v_diff`` is made, with its window at this run's rate."""
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    n = max(DIFF_ORDER + 2, int(round(DIFF_WINDOW / dt)) if dt > 0 else 0)
    n += 1 - n % 2
    return (f'measured position differentiated offline (Savitzky-Golay, zero phase, '
            f'order {DIFF_ORDER}, {n} samples = {n * dt * 1e3:.3g} ms)')


def check_contract(run: Run) -> None:
    """Raise :class:`BagError` naming the missing contract topics, if any."""
    missing = missing_topics(run)
    if missing:
        have = ', '.join(f'{t} ({len(td)})' for t, td in sorted(run.topics.items())) or 'none'
        raise BagError(f'{run.path}: bag lacks contract topic(s) {", ".join(missing)}; '
                       f'topics in the bag: {have}')


def zoh(td: TopicData, values: np.ndarray, grid_ns: np.ndarray) -> np.ndarray:
    """Latest value of ``values`` (aligned with ``td``) at or before each grid stamp."""
    stamp = td.stamp_ns
    if len(stamp) > 1 and np.any(np.diff(stamp) < 0):
        order = np.argsort(stamp, kind='stable')
        stamp, values = stamp[order], values[order]
    idx = np.searchsorted(stamp, grid_ns, side='right') - 1
    out = values[np.maximum(idx, 0)].astype(float)
    out[idx < 0] = np.nan
    return out


def _first_stamp(td: TopicData, mask: Optional[np.ndarray] = None) -> int:
    s = td.stamp_ns if mask is None else td.stamp_ns[mask]
    return int(s.min()) if len(s) else np.iinfo(np.int64).max


class _Columns:
    """The aligned columns as they are put, each with the topic it came from."""

    def __init__(self, grid: np.ndarray):
        self.grid = grid
        self.cols: Dict[str, np.ndarray] = {}
        self.sources: Dict[str, TopicData] = {}

    def put(self, name: str, td: TopicData, values: Optional[np.ndarray]) -> None:
        if values is not None:
            self.cols[name] = zoh(td, values, self.grid)
            self.sources[name] = td


def trajectory_from_run(run: Run, area_ratio: Optional[float] = None) -> Trajectory:
    """
    Align a run's contract topics on the measurement stamps (see module doc).

    ``area_ratio`` (A_B / A_A): for P_L from P_A and P_B; default the run
    metadata's ``area_ratio``, else ``contract.AREA_RATIO``.
    """
    area_ratio = _area_ratio(run, area_ratio)
    check_contract(run)
    piston = run.topic(contract.PISTON)
    c = _Columns(np.unique(piston.stamp_ns))
    c.put('y', piston, piston.joint('piston'))
    info = _pressures(run, c, area_ratio)
    sp = run.topic(contract.SPOOL)
    c.put('spool', sp, sp.joint('spool'))
    cmd = run.topic(contract.VALVE_COMMAND)
    c.put('u', cmd, cmd.joint('valve', 'effort'))
    _state_and_truth(run, c)
    info['velocity'] = _velocity(run, c)
    grid, cols = c.grid, c.cols
    start = max(_first_stamp(c.sources[n]) for n in ('y', 'p_load', 'spool', 'u', 'y_ref'))
    end = int(cmd.stamp_ns.max())
    keep = (grid >= start) & (grid <= end)
    if not keep.any():
        raise BagError(f'{run.path}: no measurement stamp is answered by a valve command')
    out = {'t': grid[keep] * 1e-9}
    out.update({k: v[keep] for k, v in cols.items()})
    return Trajectory(out, info)


def _area_ratio(run: Run, area_ratio: Optional[float]) -> float:
    """Return A_B / A_A: given, or the run metadata's, or the contract's; refuse a bad one."""
    if area_ratio is None:
        area_ratio = run.metadata.get('area_ratio', contract.AREA_RATIO)
    if isinstance(area_ratio, bool) or not isinstance(area_ratio, (int, float)) or not (
            math.isfinite(area_ratio) and area_ratio > 0):
        raise BagError(f'area_ratio {area_ratio!r}: must be a number > 0 (A_B / A_A)')
    return area_ratio


def _pressures(run: Run, c: _Columns, area_ratio: float) -> Dict[str, str]:
    """Put the chamber pressures and P_L (measured, or P_A - ratio P_B); return the info."""
    info = {}
    for name, col in contract.OPTIONAL_PRESSURES:
        if run.has(name):
            td = run.topic(name)
            c.put(col, td, td.fields.get('fluid_pressure'))
    if run.has(contract.LOAD_PRESSURE):
        lp = run.topic(contract.LOAD_PRESSURE)
        c.put('p_load', lp, lp.fields.get('fluid_pressure'))
        info['p_load'] = f'{lp.topic} (P_L as the driver measured it)'
    else:
        c.cols['p_load'] = c.cols['p_a'] - area_ratio * c.cols['p_b']
        c.sources['p_load'] = max((c.sources['p_a'], c.sources['p_b']), key=_first_stamp)
        info['p_load'] = f'P_A - {area_ratio:g} P_B (no load_pressure in the bag)'
    info['area_ratio'] = f'{area_ratio:g}'
    return info


def _state_and_truth(run: Run, c: _Columns) -> None:
    """Put the controller's state (the reference is required) and the simulator's truth."""
    st = run.topic(contract.CONTROLLER_STATE)
    for name in ('y_ref', 'v_ref') + STATE_COLUMNS:
        c.put(name, st, st.fields.get('position.' + name))
    for name in ('y_ref', 'v_ref'):
        if name not in c.cols:
            raise BagError(f'{run.path}: {st.topic} has no {name!r} field '
                           f'(fields: {sorted(st.fields)})')
    if run.has(contract.SIM_TRUTH):
        tr = run.topic(contract.SIM_TRUTH)
        c.put('v', tr, tr.fields.get('position.velocity'))
        for name in TRUTH_COLUMNS:
            c.put(name, tr, tr.fields.get('position.' + name))


def _velocity(run: Run, c: _Columns) -> str:
    """Put v_diff (and v, where no truth gives it); return where v comes from."""
    t_all = c.grid * 1e-9
    ok = np.isfinite(c.cols['y'])
    v_diff = np.full(len(c.grid), np.nan)
    if ok.any():
        v_diff[ok] = velocity_from_position(t_all[ok], c.cols['y'][ok])
    c.cols['v_diff'] = v_diff
    if 'v' in c.cols:
        return f'true velocity ({contract.topic(run.namespace, contract.SIM_TRUTH)})'
    c.cols['v'] = v_diff.copy()
    return differentiator_label(t_all[ok])


def read_trajectory(path, progress=None, area_ratio: Optional[float] = None) -> Trajectory:
    """Read a bag directory or ``.mcap`` file into a Trajectory (see module doc)."""
    return trajectory_from_run(read_run(path, progress=progress), area_ratio=area_ratio)
