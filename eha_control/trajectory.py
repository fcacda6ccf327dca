# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A recorded or simulated run as equal-length columns, the one format metrics read.

The offline simulator fills it step by step; the bag reader builds it from the
contract topics.  Column names are the stable CSV header of ``trajectory.csv``.
"""

import csv
from pathlib import Path
from typing import Dict, Iterable, Optional

import numpy as np

# Columns every closed-loop trajectory has, then optional ones.
CORE_COLUMNS = ('t', 'y', 'y_ref', 'v', 'v_ref', 'p_load', 'spool', 'u')
OPTIONAL_COLUMNS = (
    'spool_rate', 'mu', 'v_hat', 'spool_rate_hat',
    'd2', 'd3', 'd5', 'd2_hat', 'd3_hat', 'd5_hat', 'u_unsat',
    'y_meas', 'p_load_meas', 'spool_meas',      # the offline loop: the sensors' values
    'v_diff', 'p_a', 'p_b', 'p_s',
)


class Trajectory:
    """
    Named columns of float64 samples, all of one length.

    ``info`` says where columns came from when that is not obvious (the bag
    reader: ``velocity``, the source of ``v``; ``p_load``, whether it was
    computed from P_A and P_B).
    """

    def __init__(self, columns: Dict[str, np.ndarray], info: Optional[Dict[str, str]] = None):
        lengths = {k: len(v) for k, v in columns.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f'trajectory columns differ in length: {lengths}')
        self.columns = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
        self.info: Dict[str, str] = dict(info or {})

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    @property
    def names(self) -> Iterable[str]:
        return tuple(self.columns)

    def write_csv(self, path: Path) -> None:
        """Write with a header row; column order: core first, then the rest."""
        order = [c for c in CORE_COLUMNS if c in self.columns]
        order += [c for c in self.columns if c not in order]
        data = np.column_stack([self.columns[c] for c in order])
        with open(path, 'w', newline='') as f:
            w = csv.writer(f)
            w.writerow(order)
            for row in data:
                w.writerow([repr(float(x)) for x in row])
