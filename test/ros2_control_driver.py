# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A ros2_control-style valve driver for tests, in lockstep.

The scenario's rig behind ``/joint_states`` and an unstamped
``std_msgs/Float64MultiArray`` command.
``/joint_states`` carries three joints, as a ros2_control joint_state_broadcaster
does: ``boom`` (another joint, 0), ``cylinder`` (position in **mm**, effort =
load pressure in **bar**) and ``valve`` (spool position).  The command on
``/valve_controller/commands`` is normalised, ±1 = ±10 V.  Each set waits for
the next command (unstamped: the first after the set is its answer), re-sent
every 0.5 s unanswered.  At the end, prints the applied commands as JSON.

    python ros2_control_driver.py SCENARIO DURATION [chambers]

``chambers``: the cylinder's two chamber pressures (joints ``cylinder_a`` and
``cylinder_b``, effort in bar) in place of the load pressure.
"""

import json
import sys
import time

from eha_control.control.controllers import make_controller
from eha_control.control.params import settings_of
from eha_control.nodes.common import joint_state, seconds_to_ns
from eha_control.nodes.rt import PolledSubscriptions
from eha_sim.rig import Rig
from eha_sim.scenarios import load_scenario

MM, BAR, FULL_SCALE_V = 1e3, 1e-5, 10.0


def main() -> int:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, Header

    scenario = load_scenario(sys.argv[1], {'duration': float(sys.argv[2])})
    nominal = make_controller(settings_of(dict(scenario.controller_params))).model
    rig = Rig(scenario.rig, seed=scenario.seed, noise=scenario.noise, nominal=nominal)
    dt = 1.0 / scenario.control_rate
    n = int(round(scenario.duration * scenario.control_rate)) + 1
    rclpy.init()
    node = rclpy.create_node('fake_ros2_control')
    pub = node.create_publisher(JointState, '/joint_states', 1000)
    polled = PolledSubscriptions(node)
    polled.add(Float64MultiArray, '/valve_controller/commands',
               QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    # the array's stamp, published just before it (docs/topic-contract.md)
    polled.add(Header, '/valve_controller/commands/stamp',
               QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    while pub.get_subscription_count() < 1:
        time.sleep(0.05)

    chambers = len(sys.argv) > 3 and sys.argv[3] == 'chambers'
    supply = scenario.rig.plant.P_s

    def measure():
        m = rig.measure()
        if chambers:        # P_A, P_B of a symmetric cylinder: P_A - P_B = P_L
            return joint_state(seconds_to_ns(m.t),
                               ['boom', 'cylinder', 'valve', 'cylinder_a', 'cylinder_b'],
                               position=[0.0, m.y * MM, m.spool, 0.0, 0.0],
                               effort=[0.0, 0.0, 0.0, 0.5 * (supply + m.p_load) * BAR,
                                       0.5 * (supply - m.p_load) * BAR])
        return joint_state(seconds_to_ns(m.t), ['boom', 'cylinder', 'valve'],
                           position=[0.0, m.y * MM, m.spool],
                           effort=[0.0, m.p_load * BAR, 0.0])

    applied = []
    stamps = []         # the stamp beside each applied command, and the set's own
    newest_stamp = None
    msg = measure()
    pub.publish(msg)
    sent = time.monotonic()
    while len(applied) < n:
        msgs = polled.wait(0.05)
        for index, m, _ in msgs:
            if index == 1:
                newest_stamp = int(m.stamp.sec) * 1_000_000_000 + m.stamp.nanosec
        msgs = [m for m in msgs if m[0] == 0]
        if not msgs:
            if time.monotonic() - sent > 0.5:
                pub.publish(msg)       # unanswered (discovery): the same set again
                sent = time.monotonic()
            continue
        u, _ = rig.sanitize_command(float(msgs[-1][1].data[0]) * FULL_SCALE_V)
        applied.append(u)
        stamps.append((newest_stamp, int(msg.header.stamp.sec) * 1_000_000_000
                       + msg.header.stamp.nanosec))
        if len(applied) < n:
            rig.advance(u, dt)
            msg = measure()
            pub.publish(msg)
            sent = time.monotonic()
    print(json.dumps({'u': applied, 'stamps': stamps}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
