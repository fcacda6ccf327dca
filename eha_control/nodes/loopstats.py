# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The controller's own record of its loop, without a bag (``eha demo --record off``).

ftdotc_node feeds every step it takes to a :class:`LoopStats` and prints the
summary as one line at exit (``ftdotc_node: loop statistics {json}``).  The
quantities are those ``eha analyze`` computes from ``ftdotc_node/state`` in a
bag, seen from the controller:

* ``missed``, ``missed_fraction``: the periods missed between successive
  steps (:func:`eha_control.analysis.stats.missed_periods`, the definition
  ``eha analyze`` applies to the ``~/state`` stamps of a bag), so from the
  first controlled step on: a set the controller never stepped on counts, a
  wait before the first step, after the last or while inactive (``resume``
  at each activation) does not;
* ``latency``: the controller's measurement-to-publish latency (the
  ``latency`` field), median and p99 from a histogram of LATENCY_BIN, max exact;
* ``period_max``: the largest measured stamp interval (``period``), i.e. dt;
* ``max_abs_e1_after_1s``, ``rms_e1_after_1s``: e1 = y - y_ref at the steps
  from 1 s after the first one; ``sat_frac_after_1s`` (|u| >= SAT_LEVEL u_max);
* ``faults``: the supervisor's entries into a fault up to the last step (a
  stale fault after the rig stopped is the end of the run, not a fault in it).

Fixed memory and a few arithmetic operations per step: a node that runs for
hours keeps a 10,000-bin histogram, not a sample list.
"""

import math
from typing import Dict, Optional

from eha_control.analysis.metrics import SAT_LEVEL
from eha_control.analysis.stats import missed_periods

LOOP_STATS_PREFIX = 'ftdotc_node: loop statistics '   # + the JSON of summary(), at exit
LATENCY_BIN = 10e-6          # s: the resolution of median and p99
LATENCY_BINS = 10000         # up to 100 ms; anything later in the last bin (max is exact)
E1_AFTER_NS = 1_000_000_000  # "after 1 s", as the metrics


class LoopStats:
    """Counters and a latency histogram, fed one step at a time."""

    def __init__(self, dt_nominal: float, u_max: float):
        if not dt_nominal > 0:
            raise ValueError(f'dt_nominal {dt_nominal!r}: must be > 0')
        self.dt_ns = dt_nominal * 1e9
        self.u_sat = SAT_LEVEL * u_max
        self.hist = [0] * LATENCY_BINS
        self.steps = 0
        self.first_ns: Optional[int] = None
        self.last_ns: Optional[int] = None
        self.prev_ns: Optional[int] = None    # the last step of this activation
        self.missed = 0
        self.lat_max = -math.inf
        self.lat_min = math.inf
        self.period_max = 0.0
        self.e1_n = 0
        self.e1_sq = 0.0
        self.e1_max = 0.0
        self.saturated = 0
        self.finite = True
        self.faults = 0

    def step(self, stamp_ns: int, latency: float, period: float, e1: float, u: float,
             faults: int = 0) -> None:
        """Record one step: its measurement stamp, latency and dt (s), e1 (m), u (V)."""
        self.steps += 1
        self.faults = faults
        if self.first_ns is None:
            self.first_ns = stamp_ns
        if self.prev_ns is not None:
            self.missed += int(missed_periods(stamp_ns - self.prev_ns, self.dt_ns))
        self.last_ns = self.prev_ns = stamp_ns
        if latency == latency:                      # not NaN
            i = int(latency / LATENCY_BIN) if latency > 0 else 0
            self.hist[i if i < LATENCY_BINS else LATENCY_BINS - 1] += 1
            if latency > self.lat_max:
                self.lat_max = latency
            if latency < self.lat_min:
                self.lat_min = latency
        if period > self.period_max:
            self.period_max = period
        if not (math.isfinite(e1) and math.isfinite(u)):
            self.finite = False
        elif stamp_ns - self.first_ns >= E1_AFTER_NS:
            self.e1_n += 1
            self.e1_sq += e1 * e1
            if abs(e1) > self.e1_max:
                self.e1_max = abs(e1)
            if abs(u) >= self.u_sat:
                self.saturated += 1

    def resume(self) -> None:
        """Start a new activation: the gap to its first step is no missed period."""
        self.prev_ns = None

    def exit_line(self) -> str:
        """Return the node's closing line: steps and missed periods (this definition)."""
        return f'ftdotc_node: stopped after {self.steps} steps, {self.missed} missed periods'

    def quantile(self, q: float) -> Optional[float]:
        """Return the q-quantile of the latency (upper edge of its bin), None if none."""
        total = sum(self.hist)
        if not total:
            return None
        rank, seen = q * total, 0
        for i, n in enumerate(self.hist):
            seen += n
            if seen >= rank and n:
                return min((i + 1) * LATENCY_BIN, self.lat_max)
        return self.lat_max

    def summary(self) -> Dict[str, object]:
        """Return the figures of the module docstring (SI units) as a JSON-able dict."""
        expected = self.steps + self.missed
        has_lat = self.lat_max > -math.inf
        return {
            'steps': self.steps, 'missed': self.missed,
            'missed_fraction': self.missed / expected if expected else 0.0,
            'latency_median': self.quantile(0.5), 'latency_p99': self.quantile(0.99),
            'latency_max': self.lat_max if has_lat else None,
            'latency_min': self.lat_min if has_lat else None,
            'latency_bin': LATENCY_BIN, 'period_max': self.period_max,
            'duration': (self.last_ns - self.first_ns) * 1e-9 if self.steps else 0.0,
            'max_abs_e1_after_1s': self.e1_max if self.e1_n else None,
            'rms_e1_after_1s': math.sqrt(self.e1_sq / self.e1_n) if self.e1_n else None,
            'sat_frac_after_1s': self.saturated / self.e1_n if self.e1_n else None,
            'finite': self.finite, 'faults': self.faults,
        }
