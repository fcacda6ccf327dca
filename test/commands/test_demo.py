# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha demo`` as a user runs it: output, bag, and no process left behind.

The numbers of the lockstep loop against the offline simulator are
test_nodes.py's; here: ``--json`` prints exactly one object with every key of
``eha simulate --json``, the bag is a rosbag2 MCAP directory that ``rosbags``
opens without this package, every node process of the run's ROS_DOMAIN_ID has
ended when the command returns, and the text form prints the table and the
bag's path.
"""

import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

import pytest

from rosproc import processes_of_domain

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.ros


@pytest.fixture
def demo_env():
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randint(1, 101))
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    return env


def _eha(env, *args, timeout=240):
    return subprocess.run([sys.executable, '-m', 'eha_control', *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_demo_json_bag_and_clean_stop(tmp_path, demo_env):
    out_dir = tmp_path / 'run'
    # the JSON, the bag and a clean stop; a busy core stalled the lockstep rig past
    # the 50 ms stale limit once (102 ms): the watchdog's business (test/faults)
    done = _eha(demo_env, 'demo', '--scenario', 'paper_tracking', '--duration', '1.0',
                '--loop', 'lockstep', '--json', '--out', str(out_dir),
                '--set', 'controller.watchdog.stale_timeout=2.0')
    assert done.returncode == 0, done.stderr[-3000:]
    lines = [ln for ln in done.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, done.stdout          # exactly one JSON object on stdout
    metrics = json.loads(lines[0])
    offline = _eha(demo_env, 'simulate', '--scenario', 'paper_tracking', '--set',
                   'duration=1.0', '--json', '--out', str(tmp_path / 'offline'))
    assert offline.returncode == 0, offline.stderr[-2000:]
    offline_keys = set(json.loads(offline.stdout.strip().splitlines()[-1]))
    assert offline_keys - set(metrics) == set(), 'demo reports every key of simulate'
    # the supervisor's record, read back from the bag's /diagnostics: controlling,
    # no fault (the controller stops before the rig: no stale fault at the end)
    assert metrics['faults'] == 0 and metrics['latched'] is False, metrics['events']
    assert any(e.endswith('ok: controlling') for e in metrics['events']), metrics['events']
    assert metrics['restarts'] == 0, metrics['events']     # after the observer's first start
    assert metrics['finite'] and metrics['samples'] == 1001
    bag = Path(metrics['bag'])
    assert bag.is_dir() and (bag / 'metadata.yaml').is_file() and list(bag.glob('*.mcap'))
    assert json.loads((out_dir / 'metrics.json').read_text())['J'] == metrics['J']
    assert 'ROS_DOMAIN_ID=' in done.stderr          # progress and set-up on stderr
    assert processes_of_domain(demo_env['ROS_DOMAIN_ID']) == []

    from rosbags.highlevel import AnyReader       # readable without eha_control
    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    assert topics['/eha/valve_command'] >= 1000
    assert topics['/eha/piston'] >= 1000
    assert topics.get('/eha/ftdotc_node/state', 0) >= 1000


def test_demo_text_output_names_the_bag(tmp_path, demo_env):
    done = _eha(demo_env, 'demo', '--duration', '0.3', '--out', str(tmp_path / 'run'))
    assert done.returncode == 0, done.stderr[-3000:]
    assert 'rms_e1' in done.stdout and 'bag: ' in done.stdout
    bag = done.stdout.split('bag: ')[1].split()[0]
    assert Path(bag).is_dir()
    assert processes_of_domain(demo_env['ROS_DOMAIN_ID']) == []
    again = _eha(demo_env, 'demo', '--duration', '0.3', '--out', str(tmp_path / 'run'))
    assert again.returncode == 2 and 'exists' in again.stderr   # never overwrites a bag


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGHUP], ids=['SIGTERM', 'SIGHUP'])
def test_demo_stopped_by_a_signal_stops_its_nodes_and_closes_the_bag(tmp_path, demo_env, sig):
    out_dir = tmp_path / 'run'
    log = open(tmp_path / 'demo.log', 'w')
    demo = subprocess.Popen([sys.executable, '-m', 'eha_control', 'demo', '--duration', '60',
                             '--out', str(out_dir)], env=demo_env, stdout=log,
                            stderr=subprocess.STDOUT)
    try:
        end = time.monotonic() + 90
        sim_log = out_dir / 'sim_node.log'
        while time.monotonic() < end and not (
                sim_log.exists() and 't = 0.500' in sim_log.read_text(errors='replace')):
            assert demo.poll() is None, (tmp_path / 'demo.log').read_text()
            time.sleep(0.1)
        assert processes_of_domain(demo_env['ROS_DOMAIN_ID']), 'the nodes are running'
        t0 = time.monotonic()
        demo.send_signal(sig)
        rc = demo.wait(60)
        stopped_in = time.monotonic() - t0
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait(10)
        log.close()
    text = (tmp_path / 'demo.log').read_text()
    assert rc == 128 + sig, text[-2000:]
    assert f'stopped by {signal.Signals(sig).name}' in text
    assert processes_of_domain(demo_env['ROS_DOMAIN_ID']) == []
    assert stopped_in < 30, stopped_in
    from rosbags.highlevel import AnyReader       # closed: readable without recovery
    bag = out_dir / 'bag'
    assert (bag / 'metadata.yaml').is_file()
    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    assert topics['/eha/piston'] >= 500 and topics['/eha/valve_command'] >= 500
    print(f'FAULT demo-{signal.Signals(sig).name}: ' + json.dumps(
        {'exit_s': round(stopped_in, 3), 'piston_messages': topics['/eha/piston']}))


def test_demo_record_off_has_no_bag_and_the_controllers_own_figures(tmp_path, demo_env):
    """``--record off``: the loop's figures come from the controller, as with the recorder."""
    runs = {}
    for record in ('on', 'off'):
        done = _eha(demo_env, 'demo', '--scenario', 'paper_tracking', '--duration', '1.5',
                    '--loop', 'lockstep', '--json', '--record', record,
                    '--out', str(tmp_path / record))
        assert done.returncode == 0, done.stderr[-3000:]
        runs[record] = json.loads(done.stdout.strip().splitlines()[-1])
    on, off = runs['on'], runs['off']
    assert off['bag'] is None and not (tmp_path / 'off' / 'bag').exists()
    # the controller's figures at its steps are the bag's (lockstep: it steps on every set)
    assert on['loop']['steps'] == on['samples']
    assert on['loop']['max_abs_e1_after_1s'] == pytest.approx(on['max_abs_e1_after_1s'],
                                                              rel=1e-9)
    assert on['loop']['rms_e1_after_1s'] == pytest.approx(on['rms_e1_after_1s'], rel=1e-9)
    # lockstep is deterministic: without the recorder the same steps and errors
    assert off['loop']['steps'] == on['loop']['steps']
    assert off['max_abs_e1_after_1s'] == pytest.approx(on['max_abs_e1_after_1s'], rel=1e-9)
    # (no assertion on faults: a loaded machine can stall the lockstep rig past the
    # 50 ms watchdog; the errors above are the same either way)
    assert off['diverged'] is False and off['loop']['missed'] == 0
    assert off['loop']['rig_steps'] == on['loop']['rig_steps']
    assert processes_of_domain(demo_env['ROS_DOMAIN_ID']) == []


def test_demo_refuses_a_domain_where_another_rig_runs(tmp_path, demo_env):
    """Red team: two demos in one domain cross-talked and ended in a crash."""
    from rosproc import node_args, Proc
    sim = Proc(node_args('sim_node', 'wait_for_subscribers:=5'), demo_env, tmp_path / 'sim.log')
    try:
        sim.wait_for('loop thread', 30)
        out = _eha(demo_env, 'demo', '--duration', '0.5', '--out', str(tmp_path / 'run'))
        assert out.returncode == 2, out.stderr[-2000:]
        assert f'ROS_DOMAIN_ID={demo_env["ROS_DOMAIN_ID"]} is busy: /eha/sim_node already ' \
            'run in /eha' in out.stderr, out.stderr[-2000:]
        assert not (tmp_path / 'run' / 'bag').exists()
    finally:
        sim.stop()
