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

"""``eha check-driver`` against the simulated rig and against a deliberately broken driver."""

import subprocess
import sys
import time

import pytest

from rosproc import Proc

pytestmark = pytest.mark.ros

BROKEN_DRIVER = '''
import math, time, rclpy
from std_msgs.msg import Float64
from sensor_msgs.msg import FluidPressure, JointState
from eha_control.nodes.common import fluid_pressure, joint_state, PUBLISH_QOS
rclpy.init()
node = rclpy.create_node('broken_driver')
piston = node.create_publisher(Float64, '/eha/piston', PUBLISH_QOS)        # wrong type
pressure = node.create_publisher(FluidPressure, '/eha/load_pressure', PUBLISH_QOS)
spool = node.create_publisher(JointState, '/eha/spool', PUBLISH_QOS)
frozen = time.time_ns()
end = time.monotonic() + 30
while time.monotonic() < end:
    piston.publish(Float64(data=0.0))
    pressure.publish(fluid_pressure(time.time_ns(), math.nan))             # NaN values
    spool.publish(joint_state(frozen, ['spool'], [0.0]))                    # frozen stamps
    time.sleep(0.001)
'''


def check_driver(env, *args):
    return subprocess.run([sys.executable, '-m', 'eha_control', 'check-driver',
                           '--duration', '1.5', *args], env=env, capture_output=True,
                          text=True, timeout=120)


def verdict(stdout, check, topic):
    for line in stdout.splitlines():
        if line.startswith(('PASS', 'FAIL')) and f' {check} ' in f' {line} ' and topic in line:
            return line.split()[0]
    return None


def test_the_simulated_rig_passes_every_check_including_the_probe(tmp_path, ros_env, procs):
    sim = Proc([sys.executable, '-m', 'eha_control.nodes.sim_node', '--ros-args',
                '-p', 'mode:=realtime', '-p', 'duration:=20.0'], ros_env, tmp_path / 'sim.log')
    procs.append(sim)
    sim.wait_for('realtime mode', 30)
    out = check_driver(ros_env, '--probe')
    assert out.returncode == 0, out.stdout + out.stderr
    assert ' 0 failed' in out.stdout
    assert verdict(out.stdout, 'probe', '/eha/valve_command') == 'PASS'


def test_a_broken_driver_fails_each_broken_rule(tmp_path, ros_env, procs):
    drv = Proc([sys.executable, '-c', BROKEN_DRIVER], ros_env, tmp_path / 'driver.log')
    procs.append(drv)
    time.sleep(1.0)
    out = check_driver(ros_env)
    assert out.returncode == 1, out.stdout + out.stderr
    s = out.stdout
    assert verdict(s, 'type', '/eha/piston') == 'FAIL'                    # wrong type
    assert verdict(s, 'finite', '/eha/load_pressure') == 'FAIL'           # NaN values
    assert verdict(s, 'increase', '/eha/spool') == 'FAIL'                 # frozen stamps
    assert verdict(s, 'present', '/eha/spool') == 'PASS'


def test_missing_topics_are_named(ros_env):
    out = check_driver(ros_env, '--namespace', '/nobody', '--discovery', '1.0')
    assert out.returncode == 1
    for topic in ('/nobody/piston', '/nobody/load_pressure', '/nobody/spool'):
        assert verdict(out.stdout, 'present', topic) == 'FAIL'
        assert 'no publisher on this topic' in out.stdout
