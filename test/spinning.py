# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""An in-process rclpy node of a test, in its own context, spun by its own thread."""

import threading
import time


class SpinningNode:
    """
    A test's node: create its entities after ``__init__``, then ``start``; ``close`` at the end.

    Its own context and domain (the test's ROS_DOMAIN_ID); the spin thread keeps
    going through callback exceptions and remembers them in ``errors``.
    """

    def __init__(self, env, name: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(env['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node(name, context=self.context)
        self.errors = []
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)

    def start(self) -> None:
        """Start spinning (entities created before: none is added while the executor waits)."""
        self.thread.start()

    def _spin(self) -> None:
        while self.running:
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001 - keep spinning, remember why
                self.errors.append(repr(exc))

    def close(self) -> None:
        """Stop the thread, then destroy the node (rclpy can crash destroying it while spun)."""
        self.running = False
        if self.thread.is_alive():
            self.thread.join(10)
            assert not self.thread.is_alive(), f'{self.node.get_name()}: spin thread did not stop'
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


class Listener(SpinningNode):
    """An in-process rclpy node that records commands and diagnostics with receive times."""

    def __init__(self, env):
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        from eha_control.nodes.common import CONTROL_SUB_QOS
        super().__init__(env, 'test_listener')
        self.commands, self.diagnostics, self.measurements = [], [], []
        self.node.create_subscription(
            JointState, '/eha/valve_command',
            lambda m: self.commands.append((time.monotonic(), m.effort[0])), CONTROL_SUB_QOS)
        self.node.create_subscription(
            JointState, '/eha/piston',
            lambda m: self.measurements.append(time.monotonic()), CONTROL_SUB_QOS)
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: self.diagnostics.append((ord(m.status[0].level), m.status[0].message)),
            10)
        self.start()
