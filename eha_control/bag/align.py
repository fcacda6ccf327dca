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
Build a :class:`~eha_control.analysis.trajectory.Trajectory` from the contract topics of a run.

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

Columns: ``t, y, y_ref, v, v_ref, p_load, spool, u`` and, when recorded,
``mu, v_hat, spool_rate_hat, d2_hat, d3_hat, d5_hat, u_unsat`` (controller
state) and ``spool_rate, d2, d3, d5`` (sim truth).  ``v`` is the true velocity
from ``sim/truth`` if present, else the controller's ``v_hat``.
"""

from typing import Dict, Optional

import numpy as np

from eha_control import contract
from eha_control.bag.reader import BagError, read_run, Run, TopicData
from eha_control.analysis.trajectory import Trajectory

REQUIRED = (contract.PISTON, contract.LOAD_PRESSURE, contract.SPOOL,
            contract.VALVE_COMMAND, contract.CONTROLLER_STATE)
STATE_COLUMNS = ('mu', 'v_hat', 'spool_rate_hat', 'd2_hat', 'd3_hat', 'd5_hat', 'u_unsat')
TRUTH_COLUMNS = ('spool_rate', 'd2', 'd3', 'd5')


def missing_topics(run: Run) -> list:
    """Return the full names of required contract topics with no messages."""
    return [contract.topic(run.namespace, t) for t in REQUIRED if not run.has(t)]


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


def trajectory_from_run(run: Run) -> Trajectory:
    """Align a run's contract topics on the measurement stamps (see module doc)."""
    check_contract(run)
    piston = run.topic(contract.PISTON)
    grid = np.unique(piston.stamp_ns)
    cols: Dict[str, np.ndarray] = {}
    sources = {}

    def put(name: str, td: TopicData, values: Optional[np.ndarray]) -> None:
        if values is not None:
            cols[name] = zoh(td, values, grid)
            sources[name] = td

    put('y', piston, piston.joint('piston'))
    lp = run.topic(contract.LOAD_PRESSURE)
    put('p_load', lp, lp.fields.get('fluid_pressure'))
    sp = run.topic(contract.SPOOL)
    put('spool', sp, sp.joint('spool'))
    cmd = run.topic(contract.VALVE_COMMAND)
    put('u', cmd, cmd.joint('valve', 'effort'))
    st = run.topic(contract.CONTROLLER_STATE)
    for name in ('y_ref', 'v_ref') + STATE_COLUMNS:
        put(name, st, st.fields.get('position.' + name))
    for name in ('y_ref', 'v_ref'):
        if name not in cols:
            raise BagError(f'{run.path}: {st.topic} has no {name!r} field '
                           f'(fields: {sorted(st.fields)})')
    if run.has(contract.SIM_TRUTH):
        tr = run.topic(contract.SIM_TRUTH)
        put('v', tr, tr.fields.get('position.velocity'))
        for name in TRUTH_COLUMNS:
            put(name, tr, tr.fields.get('position.' + name))
    if 'v' not in cols:
        if 'v_hat' not in cols:
            raise BagError(f'{run.path}: no velocity: neither {contract.SIM_TRUTH} velocity '
                           f'nor {contract.CONTROLLER_STATE} v_hat')
        cols['v'] = cols['v_hat'].copy()
    start = max(_first_stamp(sources[c]) for c in ('y', 'p_load', 'spool', 'u', 'y_ref'))
    end = int(cmd.stamp_ns.max())
    keep = (grid >= start) & (grid <= end)
    if not keep.any():
        raise BagError(f'{run.path}: no measurement stamp is answered by a valve command')
    out = {'t': grid[keep] * 1e-9}
    out.update({k: v[keep] for k, v in cols.items()})
    return Trajectory(out)


def read_trajectory(path, progress=None) -> Trajectory:
    """Read a bag directory or ``.mcap`` file into a Trajectory (see module doc)."""
    return trajectory_from_run(read_run(path, progress=progress))
