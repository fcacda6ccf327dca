# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The controller's own loop figures (nodes/loopstats.py) against ``eha analyze``'s.

A trajectory with samples taken out (single misses and runs of them) is
written as a bag; analysis/timing.py and metrics.py count its missed periods
and e1 from the bag, LoopStats from the same steps fed one at a time: the
counts and the tracking figures must agree, the latency quantiles within one
histogram bin of the nearest-rank percentile.  Missed periods have one
definition (analysis.stats.missed_periods), counted from the first
controlled step: the node's exit line, its loop statistics and the analysis
of its ``~/state`` stamps give the same number.
"""

import math

import numpy as np
import pytest

from eha_control.analysis.metrics import compute_metrics
from eha_control.analysis import stats as stats_module, timing as timing_module
from eha_control.analysis.stats import missed_periods, rank_percentile
from eha_control.analysis.timing import loop_timing
from eha_control.bag import read_run, trajectory_from_run
from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
from eha_control.nodes.loopstats import LATENCY_BIN, LATENCY_BINS, LoopStats
from eha_control.trajectory import Trajectory


def _with_gaps(seed: int) -> Trajectory:
    traj = synthetic_trajectory(duration=3.0, seed=seed)
    rng = np.random.default_rng(seed)
    keep = np.ones(len(traj), dtype=bool)
    keep[rng.choice(np.arange(5, len(traj) - 5), 40, replace=False)] = False   # single misses
    for start in rng.choice(np.arange(100, len(traj) - 100), 4, replace=False):
        keep[start:start + rng.integers(2, 30)] = False                      # runs of them
    return Trajectory({k: traj[k][keep] for k in traj.names})


@pytest.mark.parametrize('seed', [1, 2])
def test_missed_periods_and_e1_agree_with_the_bag_analysis(tmp_path, seed):
    traj = _with_gaps(seed)
    write_trajectory_bag(traj, tmp_path / 'bag')
    run = read_run(tmp_path / 'bag')
    timing = loop_timing(run)
    u_max = 3.0                             # the sine's peaks count as saturated
    metrics = compute_metrics(trajectory_from_run(run), u_limit=u_max)

    stats = LoopStats(1e-3, u_max=u_max)
    stamps = np.round(traj['t'] * 1e9).astype(np.int64)
    e1 = traj['y'] - traj['y_ref']
    for k in range(len(traj)):
        stats.step(int(stamps[k]), 250e-6, 1e-3, float(e1[k]), float(traj['u'][k]))
    got = stats.summary()
    assert timing['measurement_period']['missed'] > 40          # the gaps are there
    assert got['missed'] == timing['measurement_period']['missed']
    assert got['missed_fraction'] == pytest.approx(
        timing['measurement_period']['missed_fraction'], rel=1e-3)
    assert got['steps'] == len(traj)
    assert timing['steps']['missed'] == got['missed'] and timing['steps']['count'] == len(traj)
    assert got['max_abs_e1_after_1s'] == pytest.approx(metrics['max_abs_e1_after_1s'],
                                                       rel=1e-12)
    assert got['rms_e1_after_1s'] == pytest.approx(metrics['rms_e1_after_1s'], rel=1e-9)
    assert metrics['sat_frac_after_1s'] > 0
    assert got['sat_frac_after_1s'] == pytest.approx(metrics['sat_frac_after_1s'], abs=1e-12)
    assert got['finite'] is True


def test_latency_quantiles_within_one_bin_and_max_exact():
    rng = np.random.default_rng(7)
    lat = rng.lognormal(math.log(0.8e-3), 0.4, 20000)
    lat[123] = 0.25                       # beyond the histogram: the last bin, max exact
    stats = LoopStats(1e-3, u_max=10.0)
    for k, v in enumerate(lat):
        stats.step(k * 1_000_000, float(v), 1e-3 + float(v) * 1e-3, 0.0, 0.0)
    got = stats.summary()
    for q, key in ((50, 'latency_median'), (99, 'latency_p99')):
        exact = rank_percentile(list(lat), q)
        assert exact <= got[key] <= exact + LATENCY_BIN, (key, exact, got[key])
    assert got['latency_max'] == lat.max() and got['latency_min'] == lat.min()
    assert got['period_max'] == pytest.approx(1e-3 + lat.max() * 1e-3)
    assert stats.hist[LATENCY_BINS - 1] >= 1
    assert got['missed'] == 0


def test_non_finite_step_is_reported_and_bad_period_refused():
    stats = LoopStats(1e-3, u_max=10.0)
    stats.step(0, 1e-4, 1e-3, 0.0, 0.0)
    stats.step(1_000_000, math.nan, 1e-3, math.nan, 0.0)
    got = stats.summary()
    assert got['finite'] is False and got['latency_max'] == 1e-4
    with pytest.raises(ValueError, match='dt_nominal'):
        LoopStats(0.0, u_max=10.0)


@pytest.mark.parametrize('gap, missed', [(0.2, 0), (1.0, 0), (1.49, 0), (1.5, 1), (2.0, 1),
                                         (2.49, 1), (2.5, 2), (3.0, 2), (10.0, 9)])
def test_missed_periods_definition(gap, missed):
    assert missed_periods(gap * 1e6, 1e6) == missed
    assert list(missed_periods(np.array([gap, 1.0]), 1.0)) == [missed, 0]


def test_one_definition_for_node_exit_line_and_analysis():
    from eha_control.nodes import loopstats
    assert loopstats.missed_periods is stats_module.missed_periods
    assert timing_module.missed_periods is stats_module.missed_periods
    stats = LoopStats(1e-3, u_max=10.0)
    assert stats.exit_line() == 'ftdotc_node: stopped after 0 steps, 0 missed periods'
    for k in (0, 1, 4, 5):           # 1 -> 4: three periods, two missed
        stats.step(500_000_000 + k * 1_000_000, 1e-4, 1e-3, 0.0, 0.0)
    assert stats.exit_line() == 'ftdotc_node: stopped after 4 steps, 2 missed periods'
    assert stats.summary()['missed'] == 2


def test_an_activation_resumes_the_count_without_the_inactive_gap():
    stats = LoopStats(1e-3, u_max=10.0)
    stats.resume()                           # activated, never stepped: still a summary
    assert stats.summary()['steps'] == 0
    stats.step(0, 1e-4, 1e-3, 0.0, 0.0)
    stats.resume()                           # deactivated after one step, no step since
    assert stats.summary()['duration'] == 0.0
    stats = LoopStats(1e-3, u_max=10.0)
    for ms in (0, 1, 2):
        stats.step(ms * 1_000_000, 1e-4, 1e-3, 0.0, 0.0)
    stats.resume()                           # deactivated, activated again
    for ms in (500, 501, 504):               # 501 -> 504: two missed
        stats.step(ms * 1_000_000, 1e-4, 1e-3, 0.0, 0.0)
    got = stats.summary()
    assert (got['steps'], got['missed']) == (6, 2)
    assert got['duration'] == pytest.approx(0.504)      # from the first step of the run


def test_missed_periods_count_from_the_first_controlled_step(tmp_path):
    traj = _with_gaps(3)
    first = 600                        # the controller answers from this sample on
    write_trajectory_bag(traj, tmp_path / 'bag', drop_commands=range(first))
    timing = loop_timing(read_run(tmp_path / 'bag'))
    stats = LoopStats(1e-3, u_max=10.0)
    stamps = np.round(traj['t'] * 1e9).astype(np.int64)
    for k in range(first, len(traj)):
        stats.step(int(stamps[k]), 250e-6, 1e-3, 0.0, 0.0)
    got = stats.summary()
    before = int(np.sum(missed_periods(np.diff(stamps[:first + 1]), 1e6)))
    assert before > 0                                   # gaps before the first step ...
    assert timing['steps']['missed'] == got['missed']   # ... count in neither
    assert timing['measurement_period']['missed'] == got['missed']
    assert timing['steps']['count'] == got['steps'] == len(traj) - first
