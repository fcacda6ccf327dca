# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha analyze`` / ``compare`` / ``replay-observer`` on bags of known content.

The simulated bag is the offline closed loop (``eha_sim.simulate.run`` of
``paper_tracking``, 2 s) written as the contract topics.  Tolerance for the
metrics: relative 1e-9 (t passes through integer nanoseconds; all values are
float64 through CDR).
"""

import io
import json
import math
import os
from pathlib import Path
import re

import numpy as np
import pytest

from eha_control import cli
from eha_control.analysis.plots import image_stats
from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
from eha_control.control.params import DEFAULT_PARAMS
from eha_control.progress import Progress
from eha_control.analysis.metrics import compute_metrics, markdown_table, METRIC

SIM_EXTRA = ('controller', 'scenario', 'mode', 'domain_events', 'sat_frac_after_1s',
             'faults', 'latched', 'events')   # the supervisor's: analyze has them in 'supervision'


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    from eha_sim.scenarios import load_scenario
    from eha_sim.simulate import run
    sc = load_scenario('paper_tracking', {'duration': 2.0})
    traj, metrics = run(sc)
    bag = tmp_path_factory.mktemp('sim') / 'paper_tracking'
    write_trajectory_bag(traj, bag, metadata={
        'controller_params': sc.controller_params, 'scenario': sc.name})
    return bag, traj, metrics


def _cli_json(capsys, *argv):
    assert cli.main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_analyze_metrics_equal_simulation(sim_bag, tmp_path, capsys):
    """
    Same metrics as the simulation that produced the bag.

    The simulator's time accumulates float error (1.9999999999998 s after 2000
    steps) while a bag stores integer ns, so a metric with a time threshold
    (``*_after_1s``, ``t_conv_*``) can count one boundary sample differently:
    exact (1e-9) against the source trajectory with t rounded to ns, and
    within one sample in 1000 (1e-3) against the raw simulation metrics.
    """
    from eha_control.trajectory import Trajectory
    bag, traj, sim_metrics = sim_bag
    res = _cli_json(capsys, 'analyze', str(bag), '--out', str(tmp_path), '--json')
    expected = {k: v for k, v in sim_metrics.items() if k not in SIM_EXTRA}
    assert expected == {k: v for k, v in compute_metrics(traj).items()}
    cols = dict(traj.columns)
    cols['t'] = np.round(cols['t'] * 1e9) * 1e-9
    exact = compute_metrics(Trajectory(cols))
    for k, v in expected.items():
        if isinstance(v, float):
            assert math.isclose(res[k], exact[k], rel_tol=1e-9, abs_tol=1e-12), (k, res[k])
            tol = 1e-3 if ('after_1s' in k or k.startswith('t_conv')) else 1e-9
            assert math.isclose(res[k], v, rel_tol=tol, abs_tol=2e-3 if k.startswith(
                't_conv') else 1e-12), (k, res[k], v)
        else:
            assert res[k] == v, k
    assert res['controller'] == 'ftdotc'
    mp = res['timing']['measurement_period']
    assert mp['rate_hz'] == pytest.approx(1000.0) and mp['missed'] == 0
    assert res['timing']['commands']['unanswered_after_first'] == 0
    assert res['timing']['latency_observed']['median'] == pytest.approx(250e-6)
    assert res['observer']['d2']['rmse'] == pytest.approx(sim_metrics['rmse_d2'])


def test_analyze_plots_are_real_images(sim_bag, tmp_path, capsys):
    bag, _, _ = sim_bag
    res = _cli_json(capsys, 'analyze', str(bag), '--out', str(tmp_path), '--json')
    names = sorted(os.path.basename(p) for p in res['plots'])
    assert names == ['command.png', 'dashboard.png', 'errors.png', 'observer.png',
                     'position.png', 'pressures.png', 'start.png', 'timing.png']
    digests = set()
    for p in res['plots']:
        st = image_stats(p)
        assert st['width'] >= 800 and st['height'] >= 350, (p, st)
        assert st['std'] > 0.05, (p, st)                    # not a blank canvas
        assert 0.02 < st['non_white_fraction'] < 0.9, (p, st)
        assert st['colours'] > 30, (p, st)                  # lines, text, antialiasing
        digests.add(hash(open(p, 'rb').read()))
    assert len(digests) == len(names)
    report = (tmp_path / 'report.md').read_text()
    for n in names:
        assert f']({n})' in report
    assert '| J |' in report and f'"gains.a1": {DEFAULT_PARAMS["gains.a1"]}' in report
    assert '## Loop timing' in report and 'measurement_period.jitter_p99' in report


def test_analyze_default_out_and_text_output(tmp_path, capsys):
    bag = tmp_path / 'run7'
    write_trajectory_bag(synthetic_trajectory(1.5, seed=7), bag)
    assert cli.main(['analyze', str(bag), '--no-plots']) == 0
    out = capsys.readouterr().out
    assert 'J ' in out and 'loop: 1000.0 Hz' in out
    assert (tmp_path / 'run7_analysis' / 'report.md').is_file()


def test_analyze_truncated_bag_warns(tmp_path, capsys):
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(2.0, seed=8), bag)
    data = next(bag.glob('*.mcap')).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * 0.6)])
    res = _cli_json(capsys, 'analyze', str(cut), '--out', str(tmp_path / 'o'), '--json',
                    '--no-plots')
    err = capsys.readouterr().err
    assert res['bag']['truncated'] and res['bag']['lost_bytes'] > 0
    assert 'TRUNCATED' in res['bag']['summary']
    assert 1.0 < res['duration'] < 1.4
    assert 'bag was not closed' in (tmp_path / 'o' / 'report.md').read_text()
    del err


def test_analyze_error_messages(tmp_path, capsys):
    assert cli.main(['analyze', str(tmp_path / 'nope')]) == 2
    assert 'no such file or directory' in capsys.readouterr().err
    (tmp_path / 'notabag').mkdir()
    (tmp_path / 'notabag' / 'readme.txt').write_text('x')
    assert cli.main(['analyze', str(tmp_path / 'notabag')]) == 2
    assert 'not a bag' in capsys.readouterr().err
    bag = tmp_path / 'partial'
    write_trajectory_bag(synthetic_trajectory(0.2), bag, truth=False)
    from eha_control.bag import BagWriter, read_run
    run = read_run(bag)
    thin = tmp_path / 'thin'
    with BagWriter(thin) as w:
        td = run.topics['/eha/piston']
        from eha_control.bag import cdr
        w.add_topic('/eha/piston', cdr.JOINT_STATE)
        for s, y in zip(td.stamp_ns, td.joint('piston')):
            w.write('/eha/piston', int(s), cdr.encode_joint_state(int(s), ['piston'], [y]))
    assert cli.main(['analyze', str(thin)]) == 2
    err = capsys.readouterr().err
    assert 'lacks contract topic(s) /eha/load_pressure, /eha/spool, /eha/valve_command, ' \
           '/eha/ftdotc_node/state' in err


def test_progress_draws_when_slow(monkeypatch):
    monkeypatch.setenv('EHA_PROGRESS', '1')
    s = io.StringIO()
    bar = Progress('reading x', unit='MB', scale=1e-6, delay=0.0, stream=s)
    bar(5e6, 10e6)
    bar(10e6, 10e6)
    bar.close()
    assert '50.0 % (5/10 MB)' in s.getvalue() and '100.0 %' in s.getvalue()
    assert s.getvalue().endswith('\n')
    quiet = io.StringIO()
    bar = Progress('reading x', delay=60.0, stream=quiet)
    bar(5, 10)
    assert quiet.getvalue() == ''


def test_progress_logs_tenths_when_not_a_terminal(monkeypatch):
    monkeypatch.delenv('EHA_PROGRESS', raising=False)
    s = io.StringIO()
    bar = Progress('runs', 20, log=True, stream=s)
    for done in range(21):
        bar(done)
    lines = s.getvalue().splitlines()
    assert len(lines) == 11 and lines[-1].startswith('runs [' + '#' * 30 + '] 100.0 % (20/20)')
    silent = io.StringIO()
    bar = Progress('runs', 20, stream=silent)
    bar(10)
    assert silent.getvalue() == ''


def test_one_metric_table_for_every_report_and_the_docs(sim_bag):
    """Every key a run reports or a table prints is in METRICS; docs/analysis.md shows it."""
    from eha_control.commands import compare
    from eha_control.studies import compare_controllers, robustness, tuning
    _, traj, metrics = sim_bag
    run_labels = {'controller', 'scenario', 'mode'}
    assert set(metrics) - run_labels <= set(METRIC)
    assert set(compute_metrics(traj, u_limit=10.0, domain_events=0)) <= set(METRIC)
    printed = (set(compare.COLUMNS) | {k for k, _, _ in compare_controllers.COLUMNS}
               | {k for k, _ in tuning.REPORT_KEYS} | set(robustness.RECORD_KEYS))
    assert printed <= set(METRIC)
    root = Path(__file__).resolve().parents[2]
    assert markdown_table() in (root / 'docs' / 'analysis.md').read_text(), (
        'docs/analysis.md: the metrics table is stale; paste analysis.metrics.markdown_table()')
    results = (root / 'docs' / 'results.md').read_text()
    named = results[results.index('Metrics (stable JSON keys'):results.index('## Results')]
    assert set(re.findall(r'`([A-Za-z0-9_]+)`', named)) <= set(METRIC)


def test_compare_orders_runs_by_J(tmp_path, capsys):
    runs = tmp_path / 'runs'
    runs.mkdir()
    for name, scale in (('a_worst', 3.0), ('b_best', 0.5), ('c_mid', 1.5)):
        write_trajectory_bag(synthetic_trajectory(1.5, seed=1, error_scale=scale),
                             runs / name, metadata={'controller_params': {
                                 'controller': 'ftdotc' if scale < 2 else 'lemma1'}})
    out = tmp_path / 'cmp'
    res = _cli_json(capsys, 'compare', str(runs), '--out', str(out), '--json')
    order = [r['run'] for r in res['runs']]
    assert order == ['b_best', 'c_mid', 'a_worst']
    js = [r['J'] for r in res['runs']]
    assert js == sorted(js)
    assert res['runs'][2]['controller'] == 'lemma1'
    md = (out / 'compare.md').read_text()
    assert md.index('b_best') < md.index('c_mid') < md.index('a_worst')
    assert json.loads((out / 'compare.json').read_text())['runs'][0]['run'] == 'b_best'
    for png in ('compare_e1.png', 'compare_e2.png', 'compare_u.png', 'compare_overview.png'):
        st = image_stats(out / png)
        assert st['std'] > 0.05 and st['colours'] > 30


def test_compare_rejects_non_bags(tmp_path, capsys):
    (tmp_path / 'empty').mkdir()
    assert cli.main(['compare', str(tmp_path / 'empty'), '--out', str(tmp_path / 'o')]) == 2
    assert 'neither a bag nor a directory containing bags' in capsys.readouterr().err


def test_replay_reproduces_recorded_estimates(sim_bag, tmp_path, capsys):
    bag, traj, _ = sim_bag
    doc = _cli_json(capsys, 'replay-observer', str(bag), '--out', str(tmp_path), '--json')
    assert doc['samples'] == len(traj)
    for name, row in doc['estimates'].items():
        scale = max(1.0, row['rms_recorded'])
        assert row['max_abs_diff_vs_recorded'] <= 1e-9 * scale, (name, row)
        assert row['rmse_replayed_vs_truth'] == pytest.approx(
            row['rmse_recorded_vs_truth'], rel=1e-9)
    assert image_stats(tmp_path / 'replay_observer.png')['std'] > 0.05


def test_replay_with_other_gains_differs(sim_bag, capsys):
    bag, _, _ = sim_bag
    doc = _cli_json(capsys, 'replay-observer', str(bag), '--set', 'observer.beta2=5',
                    '--json')
    row = doc['estimates']['d2_hat']
    assert row['rms_diff_vs_recorded'] > 1e-3 * row['rms_recorded']
    assert doc['overrides'] == {'observer.beta2': 5}


def test_replay_bad_parameter_is_an_error(sim_bag, capsys):
    bag, _, _ = sim_bag
    assert cli.main(['replay-observer', str(bag), '--set', 'observer.beta2=-2']) == 2
    assert 'observer.beta2' in capsys.readouterr().err


def test_decimation_keeps_extremes():
    from eha_control.analysis.plots import decimate
    t = np.arange(100_003.0)
    y = np.sin(t / 1000.0)
    y[77_777] = 5.0
    tt, yy = decimate(t, y)
    assert len(tt) <= 4100 and yy.max() == 5.0 and tt[-1] == t[-1]


def test_decimation_keeps_a_pause_a_break_in_the_line():
    from eha_control.analysis.plots import _broken, decimate
    t = np.r_[np.arange(0.0, 4.5, 1e-3), np.arange(6.1, 10.0, 1e-3)]   # inactive 4.5-6.1 s
    tt, yy = decimate(*_broken(t, np.sin(t), 0.05))
    gap = np.nonzero(np.isnan(yy))[0]
    assert len(gap) == 1 and tt[gap[0] - 1] < 4.5 and tt[gap[0] + 1] >= 6.1
    assert np.all(np.diff(tt[np.isfinite(yy)]) >= 0) and len(tt) <= 4100


def _sim_without_truth(sim_bag, tmp_path, v_hat_bias=0.0, **kw):
    """Write the simulated run as a real rig's bag: no sim/truth; v_hat biased if asked."""
    from eha_control.trajectory import Trajectory
    _, traj, _ = sim_bag
    cols = dict(traj.columns)
    cols['v_hat'] = cols['v_hat'] + v_hat_bias
    bag = tmp_path / 'rig'
    write_trajectory_bag(Trajectory(cols), bag, truth=False, **kw)
    return bag, Trajectory(cols)


def test_without_truth_velocity_is_the_measured_position_differentiated(
        sim_bag, tmp_path, capsys):
    """No sim/truth: J from the differentiated position, J_v_hat beside it, both labelled."""
    from eha_control.analysis.stats import rms
    bag, traj = _sim_without_truth(sim_bag, tmp_path, v_hat_bias=0.05)
    res = _cli_json(capsys, 'analyze', str(bag), '--out', str(tmp_path / 'o'), '--json',
                    '--no-plots')
    truth = compute_metrics(traj)       # the source run: v is the true velocity
    assert 'Savitzky-Golay' in res['velocity_source'] and 'zero phase' in res[
        'velocity_source']
    # the differentiator is within 1 % of the truth; the biased observer is not
    assert res['rms_e2'] == pytest.approx(truth['rms_e2'], rel=0.01)
    assert res['J'] == pytest.approx(truth['J'], rel=0.01)
    assert res['rms_e2_v_hat'] == pytest.approx(rms(traj['v_hat'] - traj['v_ref']), rel=1e-9)
    assert abs(res['J_v_hat'] - truth['J']) > 0.1 * truth['J']
    report = (tmp_path / 'o' / 'report.md').read_text()
    assert 'Which velocity' in report and 'Savitzky-Golay' in report
    assert '`J_v_hat`' in report and 'No ground truth in this bag' in report
    # with truth the source says so
    res = _cli_json(capsys, 'analyze', str(sim_bag[0]), '--out', str(tmp_path / 't'),
                    '--json', '--no-plots')
    assert res['velocity_source'] == 'true velocity (/eha/sim/truth)'


def test_chamber_pressures_give_the_load_pressure(sim_bag, tmp_path, capsys):
    """P_A, P_B, P_s recorded, no load_pressure: P_L = P_A - ratio * P_B, analysed, plotted."""
    from eha_control.bag import read_trajectory
    from eha_control.trajectory import Trajectory
    _, traj, _ = sim_bag
    cols = dict(traj.columns)
    ratio = 0.5          # a single-rod cylinder, A_B = A_A / 2
    cols['p_b'] = np.full(len(traj), 3e6)
    cols['p_a'] = cols['p_load'] + ratio * cols['p_b']
    cols['p_s'] = np.full(len(traj), 10e6)
    bag = tmp_path / 'chambers'
    write_trajectory_bag(Trajectory(cols), bag, load_pressure=False,
                         metadata={'area_ratio': ratio})
    back = read_trajectory(bag)
    np.testing.assert_allclose(back['p_load'], traj['p_load'], rtol=0, atol=1e-6)
    assert 'P_A - 0.5 P_B' in back.info['p_load']
    wrong = read_trajectory(bag, area_ratio=1.0)
    assert np.max(np.abs(wrong['p_load'] - traj['p_load'])) == pytest.approx(1.5e6)
    res = _cli_json(capsys, 'analyze', str(bag), '--out', str(tmp_path / 'o'), '--json')
    assert res['pressures']['p_s']['mean'] == pytest.approx(10e6)
    assert res['J'] == pytest.approx(compute_metrics(traj)['J'], rel=1e-9)
    assert 'P_A - 0.5 P_B' in (tmp_path / 'o' / 'report.md').read_text()
    assert image_stats(tmp_path / 'o' / 'pressures.png')['height'] >= 600   # two panels
    assert cli.main(['analyze', str(bag), '--area-ratio', '-1', '--no-plots']) == 2
    assert 'area_ratio -1.0: must be a number > 0' in capsys.readouterr().err


def test_plot_titles_and_limits_come_from_the_run(sim_bag):
    """Titles: scenario, controller, loop, date; u_max, k_e, dead zone from its parameters."""
    from eha_control.analysis import timing
    from eha_control.analysis.plots import context_from_run, run_title
    from eha_control.bag import read_run, trajectory_from_run
    bag, _, _ = sim_bag
    run = read_run(bag)
    traj = trajectory_from_run(run)
    ctx = context_from_run(run, traj, timing.loop_timing(run), compute_metrics(traj))
    params = run.metadata['controller_params']
    assert ctx.title.startswith('paper_tracking | ftdotc (output feedback)')
    assert ctx.u_max == params['u_max'] and ctx.k_e == params['model.k_e']
    assert ctx.deadzone == (params['model.deadzone_neg'], params['model.deadzone_pos'])
    assert ctx.velocity == 'true velocity (/eha/sim/truth)'
    title = run_title({'scenario': 's', 'loop': 'realtime',
                       'controller_params': {'controller': 'pid', 'rate_hz': 500.0},
                       'recorder': {'started_unix_ns': 1_797_300_000_000_000_000}}, 'b1')
    assert title == 's | pid | realtime loop 500 Hz | 2026-12-15 02:00 UTC | bag b1'
    assert run_title({}, 'b2') == 'bag b2'


def test_foxglove_index_table_is_the_contract():
    """docs/analysis.md's ftdotc_node/state index table lists CONTROLLER_STATE_FIELDS in order."""
    from eha_control import contract
    doc = (Path(__file__).resolve().parents[2] / 'docs' / 'analysis.md').read_text()
    table = doc[doc.index('| index | field | unit |'):]
    rows = re.findall(r'^\| (\d+) \| (\w+) \|', table.split('\n\n')[0], re.M)
    assert [(int(i), f) for i, f in rows] == list(enumerate(contract.CONTROLLER_STATE_FIELDS))


# -- the supervisor's record: report.md and the console --------------------------------
SCRIPT = {   # second of the run -> (level, fault, message, restarts, faults) on /diagnostics
    0: (1, 'WAITING', 'waiting for measurements', 0, 0),
    # a fault at the first steps: the node's OK never went out, its own count says 1
    1: (2, 'STALE', 'watchdog: stale measurements: newest set is 51.0 ms old', 1, 1),
    2: (0, 'NONE', 'controlling', 2, 1),                   # the observer restarted
    3: (2, 'LATCHED', 'watchdog: latched after 5 faults within 10 s', 2, 2),
    4: (2, 'LATCHED', 'watchdog: latched after 5 faults within 10 s', 2, 2),   # periodic
    5: (2, 'LATCHED', 'watchdog: latched after 5 faults within 10 s', 2, 2),
}


def _status(stamp_ns: int, level: int, fault: str, message: str, restarts: int, faults: int,
            counts: bool = True) -> bytes:
    from eha_control.bag.writer import typestore
    ts = typestore()
    t = ts.types
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    values = [('steps', 0), ('missed_periods', 0), ('fault', fault)]
    if counts:                                  # a controller before they were reported: none
        values += [('faults', faults), ('restarts', restarts)]
    status = t['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name='eha_control: /eha/ftdotc_node', message=message,
        hardware_id='eha',
        values=[t['diagnostic_msgs/msg/KeyValue'](key=k, value=str(v)) for k, v in values])
    msg = t['diagnostic_msgs/msg/DiagnosticArray'](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec), frame_id=''),
        status=[status])
    return bytes(ts.serialize_cdr(msg, 'diagnostic_msgs/msg/DiagnosticArray'))


def _scripted_bag(bag, script, duration, drop_commands=()):
    """Write a synthetic bag whose /diagnostics (its 1 Hz slot) says what ``script`` says."""
    from eha_control.bag import synth
    mp = pytest.MonkeyPatch()
    mp.setattr(synth, '_diagnostic', lambda stamp_ns, level, message: _status(
        stamp_ns, *script[int(round(stamp_ns * 1e-9))]))
    try:
        write_trajectory_bag(synthetic_trajectory(duration, seed=3), bag,
                             drop_commands=drop_commands)
    finally:
        mp.undo()
    return bag


@pytest.fixture(scope='module')
def fault_bag(tmp_path_factory):
    """Write a 6 s bag whose controller reports the SCRIPT."""
    return _scripted_bag(tmp_path_factory.mktemp('faults') / 'faults', SCRIPT, 6.0)


def test_an_inactive_gap_is_no_missed_period_for_the_node_nor_the_analysis(tmp_path):
    """Inactive from 0.3 s; activated at 1 s (WAITING, with the first step); a gap at 2.5 s."""
    from eha_control.analysis.timing import loop_timing
    from eha_control.bag import read_run
    from eha_control.nodes.loopstats import LoopStats
    script = {0: (0, 'NONE', 'controlling', 1, 0),
              1: (1, 'WAITING', 'waiting for measurements', 1, 0),
              2: (0, 'NONE', 'controlling', 2, 0), 3: (0, 'NONE', 'controlling', 2, 0)}
    inactive, stall = range(300, 1000), range(2500, 2600)
    bag = _scripted_bag(tmp_path / 'bag', script, 3.5, [*inactive, *stall])
    steps = loop_timing(read_run(bag))['steps']
    stats = LoopStats(1e-3, u_max=10.0)
    n = len(synthetic_trajectory(3.5, seed=3))
    for k in range(n):
        if k == inactive[-1] + 1:
            stats.resume()                   # what ftdotc_node does at activation
        if k not in inactive and k not in stall:
            stats.step(k * 1_000_000, 1e-4, 1e-3, 0.0, 0.0)
    assert steps['missed'] == stats.summary()['missed'] == len(stall)
    assert steps['count'] == stats.steps == n - len(inactive) - len(stall)


def test_report_and_console_show_the_supervisor_record(fault_bag, tmp_path, capsys):
    assert cli.main(['analyze', str(fault_bag), '--out', str(tmp_path), '--no-plots']) == 0
    out = capsys.readouterr().out
    assert ('supervisor: 2 faults (entries from controlling), 1 latches, 1 observer restarts, '
            'ended LATCHED') in out
    lines = [ln.split() for ln in out.splitlines()]
    assert ['1.000', 's', 'error', 'fault', 'watchdog:', 'stale'] in [ln[:6] for ln in lines]
    assert ['2.000', 's', 'ok', 'restart'] in [ln[:4] for ln in lines]
    assert ['3.000', 's', 'error', 'latch'] in [ln[:4] for ln in lines]
    report = (tmp_path / 'report.md').read_text()
    assert '## Supervisor' in report and 'the run ended **LATCHED**' in report
    assert '(entries from controlling into a fault): **2**' in report
    assert '| 1.000 | error | fault | watchdog: stale measurements' in report
    assert '| 2.000 | ok | restart | observer restarted |' in report
    assert report.count('| latch |') == 1                  # the periodic repeats are not listed
    sup = json.loads((tmp_path / 'analysis.json').read_text())['supervision']
    assert (sup['faults'], sup['latches'], sup['restarts'], sup['latched']) == (2, 1, 1, True)
    assert [e['what'] for e in sup['record']] == ['status', 'fault', 'status', 'restart',
                                                  'latch']


def test_record_counts_what_the_controller_counted_until_the_end():
    from eha_control.analysis.health import record
    diags = [(int(k * 1e9), _status(int(k * 1e9), *SCRIPT[k])) for k in (0, 1, 2, 3)]
    full = record(diags)
    assert (full['faults'], full['restarts'], full['latches']) == (2, 1, 1)
    cut = record(diags, end_ns=int(1.5e9))          # what follows the rig's end: listed only
    assert (cut['faults'], cut['restarts'], cut['latched']) == (1, 0, False)
    assert [e['what'] for e in cut['entries']] == ['status', 'fault', 'after end', 'after end']
    # a controller that did not report its counts: faults are the transitions from OK
    legacy = record([(t, _status(t, *SCRIPT[k], counts=False))
                     for k, t in ((k, int(k * 1e9)) for k in (0, 1, 2, 3))])
    assert (legacy['faults'], legacy['restarts']) == (1, None)
    assert record([])['restarts'] is None and record([])['entries'] == []


def test_timing_panels_readable_with_float_noise_and_a_spike():
    """Period in ms around the nominal, no offset label; latency log-scaled, spike marked."""
    from eha_control.analysis.plots import _plt, panel_latency, panel_period, PlotContext
    plt = _plt()
    rng = np.random.default_rng(4)
    n = 5000
    periods = 1e-3 + rng.normal(0, 1e-15, n)           # float noise around 1 ms
    periods[1234] = 48e-3                               # one stall ...
    periods[2345] = 3e-3                                # ... and a short gap
    t = np.cumsum(periods)
    lat = rng.lognormal(np.log(0.6e-3), 0.2, n)
    lat[4000] = 0.2                                     # a 200 ms latency spike
    timing = {'_periods': periods, '_period_t': t, '_latency_reported': lat, '_state_t': t,
              'steps': {'count': n, 'missed': 48}}
    fig, (a1, a2) = plt.subplots(2, 1)
    panel_period(a1, PlotContext(timing=timing), 0.0)
    panel_latency(a2, PlotContext(timing=timing), 0.0)
    fig.canvas.draw()
    assert a1.yaxis.get_offset_text().get_text() == ''
    labels = [tl.get_text() for tl in a1.get_yticklabels() if tl.get_text()]
    assert '1.0' in labels or '1' in labels                    # the nominal reads as 1 ms
    lo, hi = a1.get_ylim()
    assert lo == 0.0 and 2.5 <= hi <= 6.5                      # the stall does not stretch it
    legend = ' '.join(tx.get_text() for tx in a1.get_legend().get_texts())
    assert 'gaps above' in legend and 'max 48 ms' in legend     # but is marked and named
    assert '48 missed periods' in legend
    assert a2.get_yscale() == 'log'
    lo, hi = a2.get_ylim()
    p99 = np.percentile(lat, 99) * 1e3
    assert lo < np.median(lat) * 1e3 < p99 < hi and hi >= 200  # median, p99 and the spike
    assert {round(line.get_ydata()[0], 6) for line in a2.lines if len(line.get_ydata()) == 2} \
        >= {round(np.median(lat) * 1e3, 6), round(p99, 6)}     # their lines are drawn
    plt.close(fig)
