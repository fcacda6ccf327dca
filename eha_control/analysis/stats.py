# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The statistics every report shares: RMS, spread, a rank percentile, missed periods.

One home so that a metric, a loop-timing figure and a benchmark say the same
thing by the same name.
"""

import math
from typing import Dict, Optional, Sequence

import numpy as np


def rms(x: np.ndarray) -> float:
    """Return the root mean square of ``x`` (NaN for no samples)."""
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def finite_rms(x: np.ndarray) -> Optional[float]:
    """Return the RMS of the finite samples of ``x`` (None if there are none)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return rms(x) if len(x) else None


def spread(x) -> Dict[str, float]:
    """Return n, median, p99 (linear interpolation), max and mean of the finite samples."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {'n': 0}
    return {'n': int(len(x)), 'median': float(np.median(x)),
            'p99': float(np.percentile(x, 99)), 'max': float(np.max(x)),
            'mean': float(np.mean(x))}


def mean_sd(x: np.ndarray) -> Dict[str, float]:
    """Return mean, (population) standard deviation, min and max of ``x``."""
    return {'mean': float(np.mean(x)), 'sd': float(np.std(x)),
            'min': float(np.min(x)), 'max': float(np.max(x))}


def rank_percentile(values: Sequence[float], q: float) -> float:
    """
    Return the nearest-rank ``q`` percentile of ``values`` (an element of them; NaN if none).

    A threshold check (eha check-driver) compares an observed sample, not an
    interpolation between two.
    """
    if not len(values):
        return math.nan
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(math.ceil(q / 100.0 * len(s))) - 1))]


def missed_periods(gap, period):
    """
    Return the periods missed in a gap between two successive controlled steps.

    The one definition the controller (nodes/loopstats.py, its exit line) and
    ``eha analyze`` (analysis/timing.py) share: a gap of g = gap / period
    nominal periods misses round(g) - 1 (halves up), none below g = 1.5.  Only
    gaps between steps count, so nothing before the first controlled step or
    after the last.  ``gap`` and ``period`` in one unit; scalars give a float,
    numpy arrays an array (sum it).
    """
    n = (gap / period + 0.5) // 1 - 1
    return (n + abs(n)) / 2          # max(n, 0), for a scalar or an array
