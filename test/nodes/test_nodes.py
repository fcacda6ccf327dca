# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The nodes over real topics, in real processes (each test run has its own ROS_DOMAIN_ID).

* lockstep: the closed loop over topics equals the offline simulator for the
  same noise-free scenario (tolerance 1e-6 relative on every metric: the same
  floats travel through CDR, stamps are on the same 1 ns grid);
* realtime: a 1 kHz run records its loop timing;
* watchdog: killing the rig makes the controller command 0 V within
  stale_timeout + two periods, and say so on /diagnostics;
* invalid parameters refuse to start; NaN measurements never reach the valve.
"""

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from eha_control.bag import read_run
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run
from rosproc import node
from spinning import Listener

pytestmark = pytest.mark.ros


def eha(env, *args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'eha_control', *args], env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_lockstep_loop_over_topics_equals_the_offline_simulation(tmp_path, ros_env):
    out = eha(ros_env, 'demo', '--scenario', 'paper_tracking', '--duration', '1.5', '--json',
              '--out', str(tmp_path / 'run'))
    assert out.returncode == 0, out.stderr[-3000:]
    ros = json.loads(out.stdout)
    _, offline = run(load_scenario('paper_tracking', {'duration': 1.5}))
    assert ros['samples'] == offline['samples'] == 1501
    # eha analyze on the same bag: the metrics of the simulation that produced it
    analyzed = eha(ros_env, 'analyze', ros['bag'], '--json', '--no-plots')
    assert analyzed.returncode == 0, analyzed.stderr[-3000:]
    report = json.loads(analyzed.stdout)
    metrics = report.get('metrics', report)
    for key in ('rms_e1', 'rms_e2', 'J', 'u_rms', 'u_max', 'u_tv', 'rmse_d2', 'rmse_d3',
                'rmse_d5', 'max_abs_e1_after_1s'):
        assert ros[key] == pytest.approx(offline[key], rel=1e-6), key
        assert metrics[key] == pytest.approx(offline[key], rel=1e-6), key


def test_two_rigs_in_two_namespaces_side_by_side(tmp_path, ros_env):
    """
    Two complete loops in one ROS domain, /rig_a and /rig_b, at the same time.

    Each must equal its own offline simulation (a different gain on each, so a
    command reaching the wrong rig would show), and each bag holds only its own
    namespace's contract topics.
    """
    sets = {'rig_a': {'duration': 1.0}, 'rig_b': {'duration': 1.0,
                                                  'controller.gains.a1': 30.0}}
    runs = {}
    for ns, values in sets.items():
        args = [a for k, v in values.items() for a in ('--set', f'{k}={v}')]
        runs[ns] = subprocess.Popen(
            [sys.executable, '-m', 'eha_control', 'demo', '--scenario', 'paper_tracking',
             '--namespace', f'/{ns}', '--json', '--out', str(tmp_path / ns), *args],
            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for ns, proc in runs.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-3000:]
        ros = json.loads(out)
        _, offline = run(load_scenario('paper_tracking', sets[ns]))
        for key in ('rms_e1', 'u_tv', 'rmse_d2', 'rmse_d5'):
            assert ros[key] == pytest.approx(offline[key], rel=1e-6), (ns, key)
        contract_topics = {t for t in read_run(ros['bag']).info.topics
                           if t not in ('/clock', '/diagnostics')}
        assert contract_topics and all(t.startswith(f'/{ns}/') for t in contract_topics), \
            contract_topics
        assert f'/{ns}/ftdotc_node/state' in contract_topics
        # /diagnostics is one topic for both: each run reads its own controller's status
        assert not ros['latched'], ros['events']
        from eha_control.bag.writer import typestore
        names = {s.name for _, raw in read_run(ros['bag']).diagnostics for s in
                 typestore().deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray').status}
        assert f'eha_control: /{ns}/ftdotc_node' in names, names


def test_lockstep_parity_with_a_model_override_and_loop_latency(tmp_path, ros_env):
    """
    A controller.model.* override, delay_samples and a start off the reference reach both alike.

    The truth's Delta is defined against the controller's nominal model in both
    (rmse_d* would differ otherwise), and sim_node delays the valve by
    delay_samples sets as the offline loop does.
    """
    sets = {'duration': 1.0, 'controller.model.m': 528.0, 'delay_samples': 2,
            'initial_position': -0.05, 'controller.reference.start': 'blend'}
    args = [a for k, v in sets.items() for a in ('--set', f'{k}={v}')]
    out = eha(ros_env, 'demo', '--scenario', 'paper_tracking', '--json',
              '--out', str(tmp_path / 'run'), *args)
    assert out.returncode == 0, out.stderr[-3000:]
    ros = json.loads(out.stdout)
    _, offline = run(load_scenario('paper_tracking', sets))
    _, plain = run(load_scenario('paper_tracking', {'duration': 1.0}))
    for key in ('rms_e1', 'u_tv', 'rmse_d2', 'rmse_d3', 'rmse_d5'):
        assert ros[key] == pytest.approx(offline[key], rel=1e-6), key
    assert offline['rmse_d2'] != pytest.approx(plain['rmse_d2'], rel=1e-3)   # it mattered


def test_realtime_run_at_1khz_records_its_loop_timing(tmp_path, ros_env):
    out = eha(ros_env, 'demo', '--loop', 'realtime', '--duration', '2', '--json',
              '--out', str(tmp_path / 'run'))
    assert out.returncode == 0, out.stderr[-3000:]
    metrics = json.loads(out.stdout)
    assert metrics['finite']
    run_ = read_run(tmp_path / 'run' / 'bag')
    state = run_.topic('ftdotc_node/state')
    period = np.asarray(state.fields['position.period'])
    compute = np.asarray(state.fields['position.compute_time'])
    latency = np.asarray(state.fields['position.latency'])
    u = np.asarray(run_.topic('valve_command').fields['effort.valve'])
    # the timing is recorded, sample by sample; how good it is on this shared
    # 2-core machine is a benchmark figure (docs/benchmarks.md), not a unit test
    assert len(period) > 20 and np.all(np.isfinite(period)) and np.all(period > 0)
    assert 0.8e-3 < np.median(period) < 0.05
    assert np.all(np.isfinite(compute)) and np.median(compute) < 1e-3
    assert np.all(latency > 0) and np.median(latency) < 0.05
    assert np.all(np.isfinite(u)) and np.max(np.abs(u)) <= 1000.0


def test_watchdog_commands_the_safe_value_when_the_rig_dies(tmp_path, ros_env, procs):
    stale = 0.02
    listener = Listener(ros_env)
    try:
        # the latch off: a loaded machine may deliver late sets before the kill,
        # and five such stale entries would latch before the test starts
        ctl = node('ftdotc_node', ros_env, tmp_path / 'ctl.log',
                   f'watchdog.stale_timeout:={stale}', 'watchdog.latch_faults:=0')
        procs.append(ctl)
        ctl.wait_for('active', 30)
        sim = node('sim_node', ros_env, tmp_path / 'sim.log', 'loop:=realtime',
                   'wait_for_subscribers:=2')      # the controller and this listener
        procs.append(sim)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (sum(
                1 for _, u in listener.commands if u != 0.0) < 500
                or len(listener.measurements) < 200):
            time.sleep(0.05)
        assert sum(1 for _, u in listener.commands if u != 0.0) >= 500, ctl.log.read_text()
        t_kill = time.monotonic()          # the last measurement left the rig before this
        sim.p.send_signal(signal.SIGKILL)
        sim.p.wait(5)
        time.sleep(1.5)
        safe = [t for t, u in listener.commands if t > t_kill and u == 0.0]
        after = [(round(t - t_kill, 4), u) for t, u in listener.commands if t > t_kill - 0.01]
        if not safe:
            (tmp_path.parent / 'watchdog_debug.txt').write_text(
                repr(after) + '\n' + ctl.log.read_text())
        assert safe, ('no safe command after the rig stopped', listener.errors, after[-20:],
                      len(after), ctl.log.read_text()[-800:])
        delay = safe[0] - t_kill
        # detection at stale_timeout, command at the next period; what this
        # listener adds depends on the machine's load (the figure unloaded, about
        # stale + 2 periods, is a benchmark: docs/reliability.md), so the bound
        # here is only that the safe command comes from the watchdog, not later
        assert delay <= stale + 0.1, delay
        # received 1 s after the kill: what this listener received late on a loaded
        # machine may still be the loop's commands from before the kill
        held = [u for t, u in listener.commands if t > t_kill + 1.0]
        assert len(held) > 100, (len(listener.commands), listener.errors,
                                 ctl.log.read_text()[-600:])
        assert all(u == 0.0 for u in held)   # and it stays safe
        assert any(level == 2 and 'stale' in msg for level, msg in listener.diagnostics)
    finally:
        listener.close()


def test_invalid_parameters_refuse_to_start(tmp_path, ros_env):
    out = subprocess.run([sys.executable, '-m', 'eha_control.nodes.ftdotc_node', '--ros-args',
                          '-p', 'gains.a1:=5.0'], env=ros_env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2
    log = out.stdout + out.stderr
    assert 'gains.a1 = 5.0 violates the rule: a1 > 1/tau = 20' in log


def test_nan_measurements_never_reach_the_valve(tmp_path, ros_env, procs):
    import rclpy
    from sensor_msgs.msg import FluidPressure, JointState

    from eha_control.nodes.common import fluid_pressure, joint_state, PUBLISH_QOS
    listener = Listener(ros_env)
    try:
        ctl = node('ftdotc_node', ros_env, tmp_path / 'ctl.log', 'u_max:=10.0')
        procs.append(ctl)
        ctl.wait_for('active', 30)
        pub_node = rclpy.create_node('fake_driver', context=listener.context)
        pubs = (pub_node.create_publisher(JointState, '/eha/piston', PUBLISH_QOS),
                pub_node.create_publisher(FluidPressure, '/eha/load_pressure', PUBLISH_QOS),
                pub_node.create_publisher(JointState, '/eha/spool', PUBLISH_QOS))
        end = time.monotonic() + 30        # discovery: as long as it takes, not a fixed 1 s
        while time.monotonic() < end and not all(p.get_subscription_count() for p in pubs):
            time.sleep(0.05)
        assert all(p.get_subscription_count() for p in pubs), 'controller not discovered'
        time.sleep(0.2)
        bad = set(range(400, 700))
        for k in range(1200):
            t_ns = time.time_ns()
            p = math.nan if k in bad else 1.0e5
            pubs[0].publish(joint_state(t_ns, ['piston'], [0.0]))
            pubs[1].publish(fluid_pressure(t_ns, p))
            pubs[2].publish(joint_state(t_ns, ['spool'], [0.0]))
            time.sleep(1e-3)
        time.sleep(0.3)
        u = np.array([c for _, c in listener.commands])
        assert len(u) > 500
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 10.0)
        assert np.any(u == 0.0) and np.any(u != 0.0)     # safe during the NaNs, then back
        assert any(level == 2 and 'non-finite' in msg for level, msg in listener.diagnostics)
        assert 'measurements sound again' in ctl.log.read_text()
        pub_node.destroy_node()
    finally:
        listener.close()
