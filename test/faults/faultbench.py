# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The fault suite's bench: a fake driver, the node under test and its listener."""

import threading
import time

from rosproc import node_args, Proc
from spinning import Listener

ACTIVATE, DEACTIVATE = 3, 4          # lifecycle_msgs/msg/Transition ids


class Driver:
    """A fake valve driver: publishes measurement sets from a thread at about 1 kHz."""

    def __init__(self, listener, stamp=None, rate=1000.0):
        from sensor_msgs.msg import FluidPressure, JointState

        from eha_control.nodes.common import PUBLISH_QOS
        import rclpy
        self.node = rclpy.create_node('fake_driver', context=listener.context)
        self.pubs = (self.node.create_publisher(JointState, '/eha/piston', PUBLISH_QOS),
                     self.node.create_publisher(FluidPressure, '/eha/load_pressure',
                                                PUBLISH_QOS),
                     self.node.create_publisher(JointState, '/eha/spool', PUBLISH_QOS))
        self.period = 1.0 / rate
        self.stamp = stamp or (lambda k: time.time_ns())   # k -> stamp in ns
        self.k = 0
        self.sent = []                  # (monotonic, stamp ns)
        self.running = threading.Event()
        self.alive = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        from eha_control.nodes.common import fluid_pressure, joint_state
        while self.alive:
            if not self.running.wait(0.05):
                continue
            t_ns = self.stamp(self.k)
            self.k += 1
            self.pubs[0].publish(joint_state(t_ns, ['piston'], [0.0]))
            self.pubs[1].publish(fluid_pressure(t_ns, 1.0e5))
            self.pubs[2].publish(joint_state(t_ns, ['spool'], [0.0]))
            self.sent.append((time.monotonic(), t_ns))
            time.sleep(self.period)

    def matched(self, timeout=20.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(p.get_subscription_count() >= 1 for p in self.pubs):
                return True
            time.sleep(0.05)
        return False

    def close(self):
        self.alive = False
        self.thread.join(5)
        self.node.destroy_node()


class Bench:
    """A running ftdotc_node, a listener (commands, diagnostics) and service clients."""

    def __init__(self, tmp_path, env, procs, params=()):
        self.tmp_path, self.env, self.procs = tmp_path, env, procs
        self.listener = Listener(env)
        self.node = self.listener.node
        self.ctl = node_proc('ftdotc_node', env, tmp_path / 'ctl.log', *params)
        procs.append(self.ctl)
        self.ctl.wait_for('active', 30)
        self.driver = None

    def start_driver(self, stamp=None):
        self.driver = Driver(self.listener, stamp)
        assert self.driver.matched(), self.log()
        self.driver.running.set()
        return self.driver

    def log(self) -> str:
        return self.ctl.log.read_text(errors='replace')

    def call(self, srv_type, name, request, timeout=10.0):
        """Call a service of ftdotc_node; return the response (None on timeout)."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return None
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                time.sleep(0.01)
            return future.result() if future.done() else None
        finally:
            self.node.destroy_client(client)

    def transition(self, transition_id):
        """Raw ChangeState request (no client-side check, as ros2 service call sends it)."""
        from lifecycle_msgs.srv import ChangeState
        req = ChangeState.Request()
        req.transition.id = transition_id
        resp = self.call(ChangeState, '/eha/ftdotc_node/change_state', req)
        return None if resp is None else resp.success

    def state(self):
        from lifecycle_msgs.srv import GetState
        resp = self.call(GetState, '/eha/ftdotc_node/get_state', GetState.Request())
        return None if resp is None else resp.current_state.label

    def parameter(self, name):
        from rcl_interfaces.srv import GetParameters
        resp = self.call(GetParameters, '/eha/ftdotc_node/get_parameters',
                         GetParameters.Request(names=[name]))
        return None if resp is None else resp.values[0]

    def commands_since(self, t):
        return [(tc, u) for tc, u in list(self.listener.commands) if tc > t]

    def wait(self, predicate, timeout=10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.02)
        return False

    def wait_nonzero(self, n=200, since=0.0, timeout=20.0):
        ok = self.wait(lambda: sum(1 for _, u in self.commands_since(since) if u != 0.0) >= n,
                       timeout)
        assert ok, ('the loop never commanded', self.log()[-1500:])

    def error_seen(self, text, since_index=0) -> bool:
        return any(level == 2 and text in msg
                   for level, msg in list(self.listener.diagnostics)[since_index:])

    def close(self):
        if self.driver is not None:
            self.driver.running.clear()
            self.driver.close()
        self.listener.close()


def node_proc(module, env, log, *params):
    return Proc(node_args(module, *params), env, log)


def first_safe_after(bench, t):
    """Seconds from t to the first 0 V command after it (None if none)."""
    safe = [tc for tc, u in bench.commands_since(t) if u == 0.0]
    return None if not safe else safe[0] - t
