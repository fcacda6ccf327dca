# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A step setpoint on ftdotc_node's ``~/reference`` topic, over real nodes.

sim_node (paper rig, no noise) and ftdotc_node (``reference.source: topic``, a
command rate limit that binds) close the loop in lockstep; this test's own
node publishes the setpoint (std_msgs/Float64) and records the piston and the
commands with their stamps (the rig's time), so nothing depends on the
machine's load.
"""

import time

import numpy as np
import pytest

from rosproc import node_args, Proc
from spinning import SpinningNode

pytestmark = pytest.mark.ros

STEP = 0.05             # m, from the position held at activation (0)
RATE = 100.0            # limits.command_rate, u_max/s: 1000 V/s at u_max 10 V
U_MAX = 10.0
OVERSHOOT = 1e-3        # m: 2 % of the step


class Rig(SpinningNode):
    """Records piston and command (stamp ns, value); publishes setpoints."""

    def __init__(self, env):
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        from eha_control.nodes.common import CONTROL_SUB_QOS
        super().__init__(env, 'test_setpoints')
        self.Float64 = Float64
        self.piston, self.commands = [], []

        def stamp(m):
            return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        self.node.create_subscription(
            JointState, '/eha/piston',
            lambda m: self.piston.append((stamp(m), m.position[0])), CONTROL_SUB_QOS)
        self.node.create_subscription(
            JointState, '/eha/valve_command',
            lambda m: self.commands.append((stamp(m), m.effort[0])), CONTROL_SUB_QOS)
        self.pub = self.node.create_publisher(Float64, '/eha/ftdotc_node/reference', 10)
        self.start()

    def rig_time(self) -> float:
        return self.piston[-1][0] * 1e-9 if self.piston else 0.0

    def setpoint(self, y: float) -> None:
        self.pub.publish(self.Float64(data=y))


def wait_until(condition, timeout: float, what: str, log) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return
        time.sleep(0.02)
    raise AssertionError(f'{what} not reached; log:\n{log.read_text()[-2000:]}')


def test_a_step_on_the_reference_topic_is_tracked_within_the_command_rate(
        tmp_path, ros_env, procs):
    rig = Rig(ros_env)
    try:
        ctl = Proc(node_args('ftdotc_node', 'loop:=lockstep', 'reference.source:=topic',
                             f'limits.command_rate:={RATE}', f'u_max:={U_MAX}'),
                   ros_env, tmp_path / 'ctl.log')
        procs.append(ctl)
        ctl.wait_for('active', 30)
        sim = Proc(node_args('sim_node', 'loop:=lockstep', 'noise:=false',
                             'wait_for_subscribers:=2', 'duration:=4.0'),
                   ros_env, tmp_path / 'sim.log')
        procs.append(sim)
        wait_until(lambda: rig.rig_time() >= 0.3, 60, 'rig time 0.3 s', ctl.log)
        t_set = rig.rig_time()
        rig.setpoint(STEP)
        wait_until(lambda: rig.rig_time() >= 3.9, 120, 'rig time 3.9 s', sim.log)
    finally:
        rig.close()
    piston = np.array(rig.piston)
    y = piston[:, 1]
    assert abs(y[piston[:, 0] * 1e-9 <= t_set]).max() < 1e-3     # held where it was
    assert y.max() - STEP < OVERSHOOT, y.max() - STEP
    assert abs(y[-1] - STEP) < OVERSHOOT, y[-1]
    # the commands that answered a set (a safe command's stamp is the set's + 1 ns)
    answered = np.array(sorted({s: u for s, u in rig.commands if s % 1_000_000 == 0}.items()))
    assert len(answered) > 3000, len(answered)
    du_dt = np.abs(np.diff(answered[:, 1])) / (np.diff(answered[:, 0]) * 1e-9)
    limit = RATE * U_MAX
    assert du_dt.max() <= limit * (1 + 1e-9), du_dt.max()
    assert du_dt.max() >= 0.99 * limit          # it bound: the step asks for more


def test_a_latched_setpoint_sent_before_the_node_then_a_trajectory_are_tracked(
        tmp_path, ros_env, procs):
    """Sent before ftdotc_node exists: received (TRANSIENT_LOCAL); then a JointTrajectory."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from eha_control.nodes.common import LATCHED_QOS
    rig = Rig(ros_env)
    latched = rig.node.create_publisher(rig.Float64, '/eha/ftdotc_node/reference', LATCHED_QOS)
    trajectory = rig.node.create_publisher(JointTrajectory, '/eha/ftdotc_node/trajectory', 10)
    latched.publish(rig.Float64(data=0.03))          # nobody listens yet
    try:
        ctl = Proc(node_args('ftdotc_node', 'loop:=lockstep', 'reference.source:=topic'),
                   ros_env, tmp_path / 'ctl.log')
        procs.append(ctl)
        ctl.wait_for('active', 30)
        sim = Proc(node_args('sim_node', 'loop:=lockstep', 'noise:=false',
                             'wait_for_subscribers:=2', 'duration:=5.0'),
                   ros_env, tmp_path / 'sim.log')
        procs.append(sim)
        wait_until(lambda: rig.rig_time() >= 2.0, 120, 'rig time 2 s', ctl.log)
        y_latched = rig.piston[-1][1]
        msg = JointTrajectory(joint_names=['piston'], points=[
            JointTrajectoryPoint(positions=[0.0], time_from_start=Duration(sec=0,
                                                                           nanosec=300_000_000)),
            JointTrajectoryPoint(positions=[-0.02], time_from_start=Duration(sec=1))])
        t_sent = rig.rig_time()
        trajectory.publish(msg)
        wait_until(lambda: rig.rig_time() >= 4.9, 120, 'rig time 4.9 s', sim.log)
    finally:
        rig.close()
    assert abs(y_latched - 0.03) < 1e-3, y_latched
    piston = np.array(rig.piston)
    after = piston[piston[:, 0] * 1e-9 > t_sent + 1.0]
    assert abs(after[-1, 1] + 0.02) < 1e-3, after[-1, 1]      # at the last point, at rest
    assert after[:, 1].min() > -0.02 - 1e-3                   # no overshoot past it
