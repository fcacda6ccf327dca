# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha check-driver``: the thresholds on synthetic samples, then real processes.

Against sim_node (realtime) every check passes, the probe included; against a
deliberately broken driver (wrong type on piston, no load_pressure, NaN and
frozen stamps on spool) each defect is reported and the exit code is non-zero.
"""

import json
import math
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from eha_control.commands.check_driver import (_polarity, evaluate_samples, FAIL, PASS,
                                               polarity_row)

ROOT = Path(__file__).resolve().parents[2]
RATE = 1000.0


def _samples(n=500, period_ns=1_000_000, value=0.1, joint_ok=True, age_ns=200_000):
    t0 = time.time_ns()
    return [(t0 + k * period_ns, t0 + k * period_ns + age_ns, value, joint_ok)
            for k in range(n)]


def _status(rows):
    return {r.check: r.status for r in rows}


def test_good_samples_pass_every_check():
    rows = evaluate_samples('piston', _samples(), RATE, 0.02)
    assert set(_status(rows).values()) == {PASS}, [r.detail for r in rows]
    assert {'messages', 'rate', 'regularity', 'monotonic', 'stamp_age', 'finite',
            'plausible', 'joint'} <= set(_status(rows))


def test_each_defect_fails_its_own_check():
    t_frozen = time.time_ns()
    frozen = [(t_frozen,) + s[1:] for s in _samples()]
    assert _status(evaluate_samples('piston', frozen, RATE, 0.02))['monotonic'] == FAIL
    nan = _samples(value=math.nan)
    st = _status(evaluate_samples('piston', nan, RATE, 0.02))
    assert st['finite'] == FAIL and st['plausible'] == PASS
    wild = _samples(value=5.0)                   # 5 m stroke: outside [-2, 2]
    assert _status(evaluate_samples('piston', wild, RATE, 0.02))['plausible'] == FAIL
    slow = _samples(period_ns=2_000_000)         # 500 Hz where 1 kHz is expected
    assert _status(evaluate_samples('piston', slow, RATE, 0.02))['rate'] == FAIL
    gappy = [s for k, s in enumerate(_samples()) if k % 10 != 5]   # 10 % missing
    st = _status(evaluate_samples('piston', gappy, RATE, 0.02))
    assert st['regularity'] == FAIL and st['rate'] == PASS
    late = _samples(age_ns=100_000_000)          # stamped 100 ms before receipt
    assert _status(evaluate_samples('piston', late, RATE, 0.02))['stamp_age'] == FAIL
    unnamed = _samples(joint_ok=False)
    assert _status(evaluate_samples('piston', unnamed, RATE, 0.02))['joint'] == FAIL
    assert _status(evaluate_samples('piston', [], RATE, 0.02)) == {'messages': FAIL}


def _pulse_response(piston_sign=1.0, chambers=False, per_pulse=25):
    """Return (collected, sent): 100 Hz sets answering +1, 0, -1, 0 V pulses, a lagging spool."""
    stamps = [1_000_000_000 + k * 10_000_000 for k in range(4 * per_pulse)]
    sent = {s: (1.0, 0.0, -1.0, 0.0)[i // per_pulse] for i, s in enumerate(stamps)}
    collected = {'piston': [], 'p_load': [], 'p_a': [], 'p_b': [], 'spool': []}
    ve = y = held = 0.0
    for s in stamps:
        ve += 0.3 * (held - ve)          # the command in force: the one of the set before
        y += 0.05 * ve * 0.01
        values = {'piston': piston_sign * y, 'spool': ve}
        values.update({'p_a': 1e6 * 0.05 * ve + 0.5 * 2e6, 'p_b': 2e6} if chambers
                      else {'p_load': 1e6 * 0.05 * ve})
        for key, value in values.items():
            collected[key].append((s, 0, value, 0))
        held = sent[s]
    return collected, sent


@pytest.mark.parametrize('chambers', [False, True])
def test_the_polarity_row_passes_the_model_signs_and_names_an_inverted_sensor(chambers):
    io = {'io.chambers.combine': chambers, 'io.chambers.area_ratio': 0.5}
    row = polarity_row('/eha/valve_command', *_pulse_response(chambers=chambers), 1.0, io)
    assert row.status == PASS and 'every sign as the model' in row.detail, row.detail
    row = polarity_row('/eha/valve_command', *_pulse_response(-1.0, chambers), 1.0, io)
    assert row.status == FAIL and 'io.piston.scale' in row.detail, row.detail
    collected, sent = _pulse_response(chambers=chambers)
    row = polarity_row('/eha/valve_command', {k: v[:9] for k, v in collected.items()}, sent,
                       1.0, io)
    assert row.status == FAIL and '9 complete measurement sets' in row.detail, row.detail


@pytest.mark.parametrize('volts', [0.0, 2.5, -3.0, math.nan])
def test_polarity_volts_beyond_a_pulse_fail_before_any_command(volts):
    from argparse import Namespace
    row, = _polarity(None, None, None, Namespace(polarity_volts=volts), None, '/eha/v', None, {})
    assert row.status == FAIL and '|V| must be in (0, 2] V' in row.detail, row.detail


# -- real processes ----------------------------------------------------------

BROKEN_DRIVER = textwrap.dedent('''
    import math, time
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node('broken_driver')
    piston = node.create_publisher(Float64, '/eha/piston', 10)      # wrong type
    spool = node.create_publisher(JointState, '/eha/spool', 10)     # NaN, frozen stamp
    # no /eha/load_pressure at all; and two commanders of the valve
    rogues = [rclpy.create_node(f'rogue_{i}').create_publisher(JointState, '/eha/valve_command',
                                                               10) for i in range(2)]
    frozen = node.get_clock().now().to_msg()
    print('publishing', flush=True)
    try:
        while rclpy.ok():
            piston.publish(Float64(data=0.1))
            msg = JointState()
            msg.header.stamp = frozen
            msg.name = ['spool']
            msg.position = [math.nan]
            spool.publish(msg)
            time.sleep(0.001)
    except KeyboardInterrupt:
        pass
''')


@pytest.fixture
def driver_env():
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randint(1, 101))
    env['PYTHONPATH'] = str(ROOT) + os.pathsep + env.get('PYTHONPATH', '')
    return env


@pytest.fixture
def started():
    procs = []
    yield procs
    for p, log in procs:             # end every process we started, by its PID
        if p.poll() is None:
            os.kill(p.pid, signal.SIGINT)
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait(5)
        log.close()


def _start(started, args, env, log: Path):
    fh = open(log, 'w')
    p = subprocess.Popen(args, env=env, stdout=fh, stderr=subprocess.STDOUT)
    started.append((p, fh))
    return p


def _wait_for(log: Path, text: str, proc, timeout: float = 20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in log.read_text(errors='replace'):
            return
        assert proc.poll() is None, log.read_text()
        time.sleep(0.05)
    raise AssertionError(f'{text!r} not in {log}:\n{log.read_text()}')


def _check_driver(env, *args):
    out = subprocess.run([sys.executable, '-m', 'eha_control', 'check-driver', '--json',
                          '--duration', '1.5', *args], env=env, capture_output=True,
                         text=True, timeout=120)
    report = json.loads(out.stdout)
    rows = {(r['topic'], r['check']): r for r in report['rows']}
    return out.returncode, report, rows


@pytest.mark.ros
def test_check_driver_passes_against_the_simulated_rig(tmp_path, driver_env, started):
    # 100 Hz: this test is about check-driver and the contract, not about how
    # regularly sim_node's realtime loop keeps 1 kHz on a busy 2-core machine
    # (that is measured with eha check-driver separately and reported)
    log = tmp_path / 'sim.log'
    sim = _start(started, [sys.executable, '-m', 'eha_control.nodes.sim_node', '--ros-args',
                           '-p', 'loop:=realtime', '-p', 'rate_hz:=100.0'],
                 driver_env, log)
    _wait_for(log, 'realtime loop', sim)
    rc, report, rows = _check_driver(driver_env, '--rate', '100', '--probe')
    # how regularly and how promptly a realtime rig publishes depends on the load of
    # the machine (a busy core delays it by tens of ms): those two rows are measured
    # and reported, and decide the exit code, but are not what this test asserts
    timing = {'regularity', 'stamp_age'}
    failed = [r for r in report['rows'] if r['status'] == 'FAIL' and r['check'] not in timing]
    assert not failed, failed
    assert (rc == 0) == report['passed']
    for topic in ('/eha/piston', '/eha/load_pressure', '/eha/spool'):
        for check in ('present', 'type', 'qos', 'rate', 'monotonic', 'finite', 'plausible'):
            assert rows[(topic, check)]['status'] == 'PASS', rows[(topic, check)]
        for check in timing:
            assert rows[(topic, check)]['status'] in ('PASS', 'FAIL')
            assert ' ms' in rows[(topic, check)]['detail']
    assert 'sim_node' in rows[('/eha/piston', 'present')]['detail']
    assert rows[('/eha/valve_command', 'probe')]['status'] == 'PASS'
    assert rows[('/eha/valve_command', 'commanders')]['status'] == 'PASS'
    assert sim.poll() is None, 'the probe must not stop the driver'


@pytest.mark.ros
def test_polarity_pulses_pass_on_the_rig_and_name_an_inverted_sensor(
        tmp_path, driver_env, started):
    """--polarity: open-loop pulses, the model's three signs; a wrong one fails, exit 1."""
    log = tmp_path / 'sim.log'
    sim = _start(started, [sys.executable, '-m', 'eha_control.nodes.sim_node', '--ros-args',
                           '-p', 'loop:=realtime', '-p', 'rate_hz:=100.0'],
                 driver_env, log)
    _wait_for(log, 'realtime loop', sim)
    _, _, rows = _check_driver(driver_env, '--rate', '100', '--polarity')
    row = rows[('/eha/valve_command', 'polarity')]
    assert row['status'] == 'PASS' and 'every sign as the model' in row['detail'], row
    rc, _, rows = _check_driver(driver_env, '--rate', '100', '--polarity',
                                '--set', 'io.piston.scale=-1.0')
    row = rows[('/eha/valve_command', 'polarity')]
    assert rc == 1 and row['status'] == 'FAIL', row
    assert 'the piston moves against the spool opening' in row['detail'], row
    assert 'io.piston.scale' in row['detail']
    assert sim.poll() is None, 'the pulses must not stop the driver'


@pytest.mark.ros
def test_check_driver_reports_each_defect_of_a_broken_driver(tmp_path, driver_env, started):
    script = tmp_path / 'broken_driver.py'
    script.write_text(BROKEN_DRIVER)
    log = tmp_path / 'broken.log'
    proc = _start(started, [sys.executable, str(script)], driver_env, log)
    _wait_for(log, 'publishing', proc)
    # discovery takes what it takes on a loaded machine: a generous bound, which
    # check-driver leaves early once the driver's topics have appeared
    rc, report, rows = _check_driver(driver_env, '--discovery', '60')
    assert rc != 0 and not report['passed']
    assert rows[('/eha/piston', 'type')]['status'] == 'FAIL'
    assert 'std_msgs/msg/Float64' in rows[('/eha/piston', 'type')]['detail']
    assert rows[('/eha/load_pressure', 'present')]['status'] == 'FAIL'
    assert rows[('/eha/spool', 'type')]['status'] == 'PASS'
    assert rows[('/eha/spool', 'finite')]['status'] == 'FAIL'
    assert rows[('/eha/spool', 'monotonic')]['status'] == 'FAIL'
    assert 'frozen' in rows[('/eha/spool', 'monotonic')]['detail']
    assert rows[('/eha/spool', 'joint')]['status'] == 'PASS'
    assert rows[('/eha/valve_command', 'commanders')]['status'] == 'FAIL'
    assert '2 nodes command the valve' in rows[('/eha/valve_command', 'commanders')]['detail']


ROS2_CONTROL_DRIVER = '''
import time
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
rclpy.init()
node = rclpy.create_node('fake_hardware')
pub = node.create_publisher(JointState, '/joint_states', 10)
got = []
node.create_subscription(Float64MultiArray, '/valve_controller/commands',
                         lambda m: got.append(m.data[0]), 10)
node.create_subscription(Header, '/valve_controller/commands/stamp', lambda m: None, 10)
print('publishing', flush=True)
try:
    while rclpy.ok():
        msg = JointState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = ['boom', 'cylinder', 'valve', 'cylinder_a', 'cylinder_b']
        msg.position = [0.0, 12.0, 0.01, 0.0, 0.0]      # mm, v_e
        msg.effort = [0.0, 0.0, 0.0, 60.0, 40.0]        # bar: P_L = 20 bar
        pub.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.0)
        time.sleep(0.01)
except KeyboardInterrupt:
    pass
'''


@pytest.mark.ros
def test_check_driver_checks_a_ros2_control_driver_through_the_io_mapping(
        tmp_path, driver_env, started):
    """Chamber pressures in bar, mm, a Float64MultiArray command: the controller's io.*."""
    import yaml
    script = tmp_path / 'ros2_control_driver.py'
    script.write_text(ROS2_CONTROL_DRIVER)
    log = tmp_path / 'hw.log'
    proc = _start(started, [sys.executable, str(script)], driver_env, log)
    _wait_for(log, 'publishing', proc)
    params = tmp_path / 'rig.yaml'
    params.write_text(yaml.safe_dump({'/**/ftdotc_node': {'ros__parameters': {'io': {
        'piston': {'topic': '/joint_states', 'joint': 'cylinder', 'scale': 1e-3},
        'spool': {'topic': '/joint_states', 'joint': 'valve'},
        'command': {'topic': '/valve_controller/commands', 'type': 'Float64MultiArray',
                    'scale': 0.1}}}}}))
    rc, report, rows = _check_driver(
        driver_env, '--rate', '100', '--discovery', '60', '--probe', '--params-file',
        str(params), '--set', 'io.chambers.combine=true', '--set', 'io.p_a.scale=1e5',
        '--set', 'io.p_b.scale=1e5', '--set', 'io.p_a.topic=/joint_states',
        '--set', 'io.p_b.topic=/joint_states')
    timing = {'regularity', 'stamp_age', 'rate'}
    failed = [r for r in report['rows'] if r['status'] == 'FAIL' and r['check'] not in timing]
    assert not failed, failed
    for check in ('present', 'type', 'qos'):
        assert rows[('/joint_states', check)]['status'] == 'PASS'
    for key in ('piston', 'spool', 'p_a', 'p_b'):
        for check in ('messages', 'finite', 'plausible', 'joint'):
            assert rows[(f'/joint_states ({key})', check)]['status'] == 'PASS'
    assert '[0.012, 0.012]' in rows[('/joint_states (piston)', 'plausible')]['detail']
    assert '6e+06' in rows[('/joint_states (p_a)', 'plausible')]['detail']
    assert rows[('/valve_controller/commands', 'probe')]['status'] == 'PASS'
    # a key outside the mapping, or a value that breaks its rule: one line
    out = subprocess.run([sys.executable, '-m', 'eha_control', 'check-driver', '--set',
                          'io.spool.scale=0'], env=driver_env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and 'io.spool.scale = 0 violates the rule: must not be 0' in (
        out.stderr), out.stderr
