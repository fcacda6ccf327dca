# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Recorded runs and bags a user hands over.

A lockstep bag replays exactly, truncated and foreign bags are named, and a bag
is data from elsewhere: its paths and schema names never choose what is read
or imported.
"""

import json
import re
import signal
import subprocess
import sys
import time

import pytest

from spinning import Listener

pytestmark = pytest.mark.ros


# -- recorded runs -------------------------------------------------------------

def test_lockstep_bag_replays_exactly(tmp_path, ros_env):
    """Safe commands on exit carry rig time; the replay ignores commands outside it."""
    import numpy as np

    from eha_control import contract
    from eha_control.analysis.replay import replay, replay_params
    from eha_control.bag import read_run
    out = subprocess.run([sys.executable, '-m', 'eha_control', 'demo', '--duration', '0.5',
                          '--json', '--out', str(tmp_path / 'run')], env=ros_env,
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-3000:]
    bag = json.loads(out.stdout)['bag']
    run_ = read_run(bag)
    meas, cmd = run_.topic(contract.PISTON), run_.topic(contract.VALVE_COMMAND)
    lo, hi = meas.stamp_ns.min(), meas.stamp_ns.max()
    assert np.all((cmd.stamp_ns >= lo) & (cmd.stamp_ns <= hi + 1)), 'command off rig time'
    res = replay(run_, replay_params(run_))
    assert res['notes'] == []
    for name in ('v_hat', 'd2_hat', 'd3_hat'):
        row = res['summary'][name]
        assert row['max_abs_diff_vs_recorded'] <= 1e-9 * max(1.0, row['rms_recorded']), name
    # a bag recorded before the fix: a 0 V command stamped with the wall clock
    cmd.stamp_ns = np.append(cmd.stamp_ns, time.time_ns())
    cmd.receive_ns = np.append(cmd.receive_ns, cmd.receive_ns[-1])
    for k in cmd.fields:
        cmd.fields[k] = np.append(cmd.fields[k], 0.0)
    res = replay(run_, replay_params(run_))
    assert res['notes'] and 'ignored 1 valve command' in res['notes'][0]
    assert res['summary']['v_hat']['max_abs_diff_vs_recorded'] <= 1e-9 * max(
        1.0, res['summary']['v_hat']['rms_recorded'])
    # the README's form of --set is accepted, as is the short one
    for key in ('controller.observer.lambda2', 'observer.lambda2'):
        done = subprocess.run([sys.executable, '-m', 'eha_control', 'replay-observer', bag,
                               '--set', f'{key}=600', '--json'], env=ros_env,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        assert json.loads(done.stdout)['overrides'] == {'observer.lambda2': 600}


# -- bags a user hands to the analysis -------------------------------------------

def _short_cut_bag(tmp_path, duration=0.3, frac=0.5):
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    bag = tmp_path / 'bag'
    write_trajectory_bag(synthetic_trajectory(duration, seed=8), bag)
    data = next(bag.glob('*.mcap')).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * frac)])
    return cut


def test_analyze_of_a_short_truncated_bag_reports_without_plots(
        tmp_path, capsys, monkeypatch):
    """A plot numpy cannot draw ("Too many bins" once) must not lose the whole analysis."""
    from eha_control import cli
    from eha_control.analysis import plots

    def undrawable(*_args, **_kwargs):
        raise ValueError('Too many bins for data range. Cannot create 3 finite-sized bins.')

    monkeypatch.setattr(plots, 'plot_run', undrawable)
    cut = _short_cut_bag(tmp_path)
    assert cli.main(['analyze', str(cut), '--out', str(tmp_path / 'o'), '--json']) == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)
    assert 'plots skipped (Too many bins' in captured.err
    assert res['bag']['truncated'] and 'J' in res and res['plots'] == []
    assert (tmp_path / 'o' / 'report.md').is_file()


def test_compare_warns_about_runs_it_cannot_rank(tmp_path, capsys):
    """Different scenarios or durations, and truncated bags, are named, one line per run."""
    from eha_control import cli
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    for name, scenario, duration in (('a', 'paper_tracking', 1.0), ('b', 'paper_noise', 1.0),
                                     ('c', 'paper_tracking', 0.6), ('e', 'paper_tracking', 1.0)):
        write_trajectory_bag(synthetic_trajectory(duration, seed=3), tmp_path / name,
                             metadata={'scenario': scenario})
    data = next((tmp_path / 'a').glob('*.mcap')).read_bytes()
    (tmp_path / 'd.mcap').write_bytes(data[:int(len(data) * 0.6)])
    bags = [str(tmp_path / n) for n in ('a', 'b', 'c', 'd.mcap', 'e')]
    assert cli.main(['compare', *bags, '--out', str(tmp_path / 'cmp'), '--no-plots']) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if 'warning' in line]
    assert len(err) == 3, err
    assert any(' b: scenario paper_noise (the first run: paper_tracking)' in e for e in err)
    assert any(' c: duration 0.599 s (the first run: 0.999 s)' in e for e in err)
    assert any(' d.mcap: ' in e and 'incomplete bag: ' in e for e in err)
    assert 'warning: b: scenario paper_noise' in (tmp_path / 'cmp' / 'compare.md').read_text()


# -- security hygiene: a bag is data from elsewhere ------------------------------

@pytest.mark.parametrize('entry', ['ABS', '../outside/outside.mcap', 'sub/../../outside/o.mcap'])
def test_bag_metadata_paths_outside_the_bag_are_refused(entry, tmp_path, capsys):
    """metadata.yaml used to make ``eha analyze`` read an MCAP file anywhere."""
    import yaml

    from eha_control import cli
    from eha_control.bag.synth import synthetic_trajectory, write_trajectory_bag
    write_trajectory_bag(synthetic_trajectory(0.3, seed=2), tmp_path / 'bag')
    write_trajectory_bag(synthetic_trajectory(0.3, seed=2), tmp_path / 'outside')
    outside = next((tmp_path / 'outside').glob('*.mcap'))
    (tmp_path / 'outside' / 'o.mcap').write_bytes(outside.read_bytes())
    outside.rename(tmp_path / 'outside' / 'outside.mcap')
    for f in (tmp_path / 'bag').glob('*.mcap'):
        f.unlink()                      # nothing but the listed file could be read
    meta_path = tmp_path / 'bag' / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    listed = str(tmp_path / 'outside' / 'outside.mcap') if entry == 'ABS' else entry
    meta['rosbag2_bagfile_information']['relative_file_paths'] = [listed]
    meta_path.write_text(yaml.safe_dump(meta))
    assert cli.main(['analyze', str(tmp_path / 'bag'), '--out', str(tmp_path / 'o'),
                     '--no-plots']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and repr(listed) in err[0], err
    assert ('is absolute' if entry == 'ABS' else 'points outside the bag directory') in err[0]


def test_recorder_node_imports_a_graph_type_only_from_the_allow_list(tmp_path, ros_env, procs):
    """Red team: extra_topics imported <pkg>.msg for any type name read off the graph."""
    from lifecycle_msgs.msg import State
    from recording import start_recorder
    rec = start_recorder(tmp_path / 'bag', ros_env, tmp_path, procs, topics=12,
                         extra_topics="['/eha/other']")
    listener = Listener(ros_env)
    try:
        pub = listener.node.create_publisher(State, '/eha/other', 10)
        pub.publish(State(id=1, label='unconfigured'))
        rec.wait_for("/eha/other: not recorded: message type 'lifecycle_msgs/msg/State' "
                     "(topic /eha/other) refused: package 'lifecycle_msgs' is not one of the "
                     'allowed', 30)
    finally:
        listener.close()
    assert rec.stop(signal.SIGINT) == 0


def test_replay_node_imports_message_modules_only_from_the_allow_list(tmp_path, ros_env):
    from eha_control.bag.writer import BagWriter
    from eha_control.nodes.common import allowed_msg_class
    from sensor_msgs.msg import JointState
    assert allowed_msg_class('sensor_msgs/msg/JointState') is JointState
    for bad, rule in (('os/msg/Path', "package 'os' is not one of the allowed"),
                      ('lifecycle_msgs/msg/State', "package 'lifecycle_msgs' is not one"),
                      ('sensor_msgs/msg/__loader__', 'not of the form pkg/msg/Name'),
                      ('../x/msg/Y', 'not of the form'), ('sensor_msgs/msg/Nope', 'has no Nope')):
        with pytest.raises(ValueError, match=re.escape(rule)):
            allowed_msg_class(bad)
    with BagWriter(tmp_path / 'bag') as w:      # a bag whose schema names another package
        w.add_topic('/eha/other', 'lifecycle_msgs/msg/State')
        w.write('/eha/other', 1000, bytes([0, 1, 0, 0, 3, 0, 0, 0, 2, 0, 0, 0, 97, 0]))
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.replay_node', '--ros-args',
                        '-p', f'bag:={tmp_path / "bag"}'], env=ros_env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2, p.stderr[-2000:]
    assert "'lifecycle_msgs/msg/State' (topic /eha/other) refused" in p.stderr + p.stdout
    assert 'Traceback' not in p.stderr


@pytest.mark.parametrize('command', ['replay-observer', 'identify'])
def test_a_truncated_bag_is_named_by_every_command_that_reads_one(tmp_path, capsys, command):
    """replay-observer and identify said nothing about the messages a cut bag lost."""
    from eha_control import cli
    cut = _short_cut_bag(tmp_path, duration=2.0, frac=0.6)
    args = ['--out', str(tmp_path / 'model.yaml')] if command == 'identify' else ['--json']
    cli.main([command, str(cut), *args])          # identify may then refuse the fit itself
    err = capsys.readouterr().err
    assert f'eha {command}: warning: {cut}: ' in err and 'TRUNCATED' in err, err
