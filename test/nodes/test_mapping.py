# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The ``io.*`` mapping: a ros2_control-style rig connects to ftdotc_node without code.

* a fake ros2_control driver (test/ros2_control_driver.py: one multi-joint
  ``/joint_states`` in mm and bar, a normalised ``Float64MultiArray`` command)
  closes the lockstep loop with the commands of the offline simulation;
* ``control_msgs/DynamicJointState`` is decoded from bytes that rosbags
  serialises from the message definition (control_msgs is not on PyPI);
* a mapping a message type cannot carry is refused at start, naming it.
"""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
import yaml

from eha_control.control.params import nest
from eha_control.nodes.mapping import decode_dynamic_joint_state, Input
from eha_sim.scenarios import load_scenario
from eha_sim.simulate import run

from rosproc import Proc

HERE = Path(__file__).resolve().parents[1]   # test/: the helper scripts

ROS2_CONTROL = {
    'io.piston.topic': '/joint_states', 'io.piston.joint': 'cylinder', 'io.piston.scale': 1e-3,
    'io.p_load.topic': '/joint_states', 'io.p_load.type': 'JointState',
    'io.p_load.joint': 'cylinder', 'io.p_load.interface': 'effort', 'io.p_load.scale': 1e5,
    'io.spool.topic': '/joint_states', 'io.spool.joint': 'valve',
    'io.command.topic': '/valve_controller/commands', 'io.command.type': 'Float64MultiArray',
    'io.command.scale': 0.1,
}


CHAMBERS = {'io.chambers.combine': True, 'io.p_a.topic': '/joint_states',
            'io.p_a.scale': 1e5, 'io.p_b.topic': '/joint_states', 'io.p_b.scale': 1e5}


@pytest.mark.ros
@pytest.mark.parametrize('pressures', ['p_load', 'chambers'])
def test_a_ros2_control_rig_closes_the_loop_as_the_native_contract(pressures, tmp_path,
                                                                   ros_env, procs):
    scenario = load_scenario('paper_tracking', {'duration': 1.0})
    params = {**scenario.controller_params, **ROS2_CONTROL, 'loop': 'lockstep',
              'autostart': True, **(CHAMBERS if pressures == 'chambers' else {})}
    path = tmp_path / 'ftdotc.yaml'
    path.write_text(yaml.safe_dump({'/**/ftdotc_node': {'ros__parameters': nest(params)}}))
    ctl = Proc([sys.executable, '-m', 'eha_control.nodes.ftdotc_node', '--ros-args',
                '--params-file', str(path)], ros_env, tmp_path / 'ftdotc.log')
    procs.append(ctl)
    ctl.wait_for('active', 30)
    driver = subprocess.run([sys.executable, str(HERE / 'ros2_control_driver.py'),
                             'paper_tracking', '1.0', pressures], env=ros_env,
                            capture_output=True,
                            text=True, timeout=240)
    assert driver.returncode == 0, driver.stderr[-2000:]
    answer = json.loads(driver.stdout.splitlines()[-1])
    applied = np.array(answer['u'])
    # every array came with its stamp, the stamp of the set it answers
    assert all(beside == own for beside, own in answer['stamps']), answer['stamps'][:5]
    traj, _ = run(scenario)
    offline = np.asarray(traj['u'])
    assert len(applied) == len(offline) == 1001
    # mm and bar scaled back to SI round off in the last bit: equal to 1e-6 of u_max
    np.testing.assert_allclose(applied, offline, rtol=0, atol=1e-5)
    assert np.max(np.abs(offline)) > 1.0      # the loop did work


# control_msgs/msg/DynamicJointState and InterfaceValue, as control_msgs defines them
DYNAMIC = {
    'control_msgs/msg/InterfaceValue': 'string[] interface_names\nfloat64[] values\n',
    'control_msgs/msg/DynamicJointState': 'std_msgs/Header header\nstring[] joint_names\n'
                                          'control_msgs/InterfaceValue[] interface_values\n',
}


def test_dynamic_joint_state_decodes_as_rosbags_serialises_it():
    from rosbags.typesys import get_typestore, get_types_from_msg, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, text in DYNAMIC.items():
        store.register(get_types_from_msg(text, name))
    iv = store.types['control_msgs/msg/InterfaceValue']
    header = store.types['std_msgs/msg/Header']
    time = store.types['builtin_interfaces/msg/Time']
    msg = store.types['control_msgs/msg/DynamicJointState'](
        header=header(stamp=time(sec=12, nanosec=345), frame_id='rig'),
        joint_names=['boom', 'cylinder'],
        interface_values=[iv(interface_names=['position'], values=np.array([0.5])),
                          iv(interface_names=['position', 'pressure_a', 'pressure_b'],
                             values=np.array([0.123, 80.5, 20.25]))])
    data = bytes(store.serialize_cdr(msg, 'control_msgs/msg/DynamicJointState'))
    stamp, values = decode_dynamic_joint_state(data)
    assert stamp == 12 * 10**9 + 345
    assert values == {'boom': {'position': 0.5},
                      'cylinder': {'position': 0.123, 'pressure_a': 80.5, 'pressure_b': 20.25}}
    ch = Input('p_load', '/dynamic_joint_states', 'DynamicJointState', 'cylinder',
               'pressure_a', 1e5, 0.0)
    assert ch.read(data) == (stamp, 80.5e5)
    missing = Input('p_load', '/dynamic_joint_states', 'DynamicJointState', 'cylinder',
                    'pressure_c', 1e5, 0.0)
    assert np.isnan(missing.read(data)[1])   # absent: NaN, the supervisor's fault


@pytest.mark.ros
@pytest.mark.parametrize('param, value, rule', [
    ('io.piston.interface', 'pressure', 'a JointState carries position, velocity or effort'),
    ('io.command.type', 'Float32', 'must be one of JointState, Float64MultiArray'),
    ('io.spool.scale', '0.0', 'must not be 0'),
    ('io.p_load.type', 'DynamicJointState', 'needs control_msgs'),
])
def test_a_mapping_a_message_cannot_carry_is_refused(tmp_path, ros_env, param, value, rule):
    extra = ['-p', 'io.p_load.interface:=pressure_a'] if value == 'DynamicJointState' else []
    p = subprocess.run([sys.executable, '-m', 'eha_control.nodes.ftdotc_node', '--ros-args',
                        '-p', f'{param}:={value}', *extra], env=ros_env, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2, p.stderr[-2000:]
    assert rule in p.stderr + p.stdout


GRAPH = """
import json, sys, time
import rclpy
rclpy.init()
node = rclpy.create_node('graph_probe')
want = set(sys.argv[1:])
end = time.monotonic() + 20
while time.monotonic() < end:
    names = {n for n, _ in node.get_topic_names_and_types()}
    if want <= names:
        break
    time.sleep(0.1)
print(json.dumps(sorted(names)))
"""


@pytest.mark.ros
def test_each_contract_topic_remaps_and_the_namespace_moves_the_rest(tmp_path, ros_env, procs):
    ctl = Proc([sys.executable, '-m', 'eha_control.nodes.ftdotc_node', '--ros-args',
                '-r', '__ns:=/rig3', '-r', 'piston:=/lab/cylinder_y',
                '-r', 'valve_command:=/lab/valve_u'], ros_env, tmp_path / 'ftdotc.log')
    procs.append(ctl)
    want = ['/lab/cylinder_y', '/lab/valve_u', '/rig3/load_pressure', '/rig3/spool',
            '/rig3/ftdotc_node/state']
    probe = subprocess.run([sys.executable, '-c', GRAPH, *want], env=ros_env,
                           capture_output=True, text=True, timeout=60)
    names = set(json.loads(probe.stdout.splitlines()[-1]))
    assert set(want) <= names, names
    assert not {n for n in names if n.startswith('/eha/')}, names
