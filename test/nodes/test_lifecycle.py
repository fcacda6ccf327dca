# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The lifecycle as a lifecycle manager drives it.

* nodes/lifecycle.py's state table against rcl's own state machine: every
  transition id and label from every primary state, valid or not, with every
  callback result (success, failure, error recovered or not), both served over
  the ChangeState/GetState services in one process.
* ftdotc_node with ``autostart:=false`` while a realtime sim_node publishes at
  1 kHz, driven from this process through configure, activate, deactivate,
  cleanup, configure, activate, shutdown, twice (two node processes).
"""

import itertools
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
import pytest
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from eha_control.nodes.lifecycle import (ACTIVATE, CLEANUP, CONFIGURE, DEACTIVATE,
                                         ManagedNode, SHUTDOWN)
from rosproc import node_args, Proc
from spinning import Listener, SpinningNode

SUCCESS, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                           TransitionCallbackReturn.ERROR)
PERIOD_NS = 1_000_000       # the rig's and the controller's default 1 kHz
# primary state label -> the transitions that reach it from unconfigured
PATHS = {'unconfigured': [], 'inactive': [CONFIGURE], 'active': [CONFIGURE, ACTIVATE],
         'finalized': [Transition.TRANSITION_UNCONFIGURED_SHUTDOWN]}
# (id, label) requests: every id of a primary-state transition and a few that are none
REQUESTS = [(tid, '') for tid in range(0, 10)] + [
    (0, label) for label in ('configure', 'cleanup', 'activate', 'deactivate', 'shutdown',
                             'destroy', 'bogus')]
# (result of the transition's callback, result of on_error)
RESULTS = [(SUCCESS, SUCCESS), (FAILURE, SUCCESS), (ERROR, SUCCESS), (ERROR, FAILURE)]


def scripted(base):
    """Return a lifecycle node class whose callbacks return what ``script`` says."""
    class Scripted(base):
        def __init__(self, name, **kwargs):
            self.script = (SUCCESS, SUCCESS)
            super().__init__(name, **kwargs)

        def _result(self, state):
            return self.script[0]

        on_configure = on_cleanup = on_activate = on_deactivate = on_shutdown = _result

        def on_error(self, state):
            return self.script[1]
    return Scripted


class Pair(SpinningNode):
    """rcl's own lifecycle node and a ManagedNode, each behind its services."""

    def __init__(self, env):
        super().__init__(env, 'lifecycle_client')
        self.nodes = {}
        self.clients = {}

    def make(self, index):
        """Fresh nodes (a finalized node cannot leave its state)."""
        for node in self.nodes.values():
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes = {
            'rcl': scripted(LifecycleNode)(f'rcl_{index}', context=self.context),
            'ours': scripted(ManagedNode)(f'ours_{index}', context=self.context)}
        for kind, node in self.nodes.items():
            self.executor.add_node(node)
            name = node.get_fully_qualified_name()
            self.clients[kind] = {srv: self.node.create_client(srv_type, f'{name}/{srv}')
                                  for srv, srv_type in (('change_state', ChangeState),
                                                        ('get_state', GetState),
                                                        ('get_available_transitions',
                                                         GetAvailableTransitions))}

    def call(self, kind, srv, request):
        client = self.clients[kind][srv]
        assert client.wait_for_service(timeout_sec=20.0), (kind, srv)
        future = client.call_async(request)
        end = time.monotonic() + 20.0
        while not future.done() and time.monotonic() < end:
            time.sleep(0.002)
        return future.result() if future.done() else None

    def state(self, kind):
        return self.call(kind, 'get_state', GetState.Request()).current_state.label

    def available(self, kind):
        resp = self.call(kind, 'get_available_transitions', GetAvailableTransitions.Request())
        return sorted((t.transition.id, t.transition.label, t.goal_state.label)
                      for t in resp.available_transitions)

    def change(self, kind, tid, label=''):
        resp = self.call(kind, 'change_state',
                         ChangeState.Request(transition=Transition(id=tid, label=label)))
        return None if resp is None else resp.success


@pytest.fixture
def pair(ros_env):
    p = Pair(ros_env)
    p.start()
    yield p
    p.running = False
    p.thread.join(10)
    for node in p.nodes.values():
        node.destroy_node()
    p.close()


def test_the_state_table_is_rcls_from_every_state_for_every_request_and_result(pair):
    """Every (state, request, results) against rcl: same answer, same state after."""
    index = itertools.count()

    def reach(start):
        pair.make(next(index))
        for kind in ('rcl', 'ours'):
            for step in PATHS[start]:
                assert pair.change(kind, step) is True
            assert pair.state(kind) == start
    for start in PATHS:
        reach(start)
        rcl_available = pair.available('rcl')
        assert [a[:2] for a in pair.available('ours')] == [a[:2] for a in rcl_available], start
        valid = [(tid, label) for tid, label in REQUESTS
                 if any(t == tid and not label or label and name == label
                        for t, name, _ in rcl_available)]
        for tid, label in REQUESTS:
            if (tid, label) in valid:
                continue
            # rcl's service raises out of the executor for an invalid id (the
            # reason ManagedNode exists); ours refuses, and nothing changes
            assert pair.change('ours', tid, label) is False, (start, tid, label)
            assert pair.state('ours') == start
        for (tid, label), script in itertools.product(valid, RESULTS):
            reach(start)
            answers = {}
            for kind, node in pair.nodes.items():
                node.script = script
                answers[kind] = (pair.change(kind, tid, label), pair.state(kind))
            assert answers['ours'] == answers['rcl'], (start, tid, label, script)
            assert pair.nodes['ours'].finalized.is_set() == (answers['ours'][1] == 'finalized')


def test_an_invalid_request_is_refused_and_the_node_keeps_serving(pair):
    pair.make(0)
    assert pair.change('ours', ACTIVATE) is False        # unconfigured has no activate
    assert pair.change('ours', 0, 'deactivate') is False
    assert pair.state('ours') == 'unconfigured'
    assert pair.change('ours', CONFIGURE) is True
    assert pair.change('ours', 0, 'shutdown') is True     # the label of three transitions
    assert pair.state('ours') == 'finalized'
    assert pair.nodes['ours'].finalized.is_set()
    assert pair.change('ours', CONFIGURE) is False
    assert pair.state('ours') == 'finalized'


class Manager(SpinningNode):
    """A lifecycle manager in this process, commanding /eha/ftdotc_node."""

    def __init__(self, env):
        from sensor_msgs.msg import JointState

        from eha_control.nodes.common import CONTROL_SUB_QOS, stamp_ns
        super().__init__(env, 'test_lifecycle_manager')
        self.commands = []          # (monotonic receive, stamp ns, u)
        self.node.create_subscription(
            JointState, '/eha/valve_command',
            lambda m: self.commands.append((time.monotonic(), stamp_ns(m.header.stamp),
                                            m.effort[0])), CONTROL_SUB_QOS)
        self.change_client = self.node.create_client(ChangeState, '/eha/ftdotc_node/change_state')
        self.state_client = self.node.create_client(GetState, '/eha/ftdotc_node/get_state')
        self.start()

    def _call(self, client, request):
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(request)
        end = time.monotonic() + 20.0
        while not future.done() and time.monotonic() < end:
            time.sleep(0.002)
        assert future.done(), 'no answer from ftdotc_node'
        return future.result()

    def change(self, tid):
        return self._call(self.change_client,
                          ChangeState.Request(transition=Transition(id=tid))).success

    def state(self):
        return self._call(self.state_client, GetState.Request()).current_state.label


@pytest.mark.ros
def test_a_lifecycle_manager_drives_ftdotc_node_twice_while_the_rig_publishes(
        tmp_path, ros_env, procs):
    """
    Configure, activate, deactivate, cleanup, configure, activate, shutdown; twice.

    The node stays up throughout, commands only while active, commands 0 V
    within 2 periods of deactivate, and exits (rc 0) on shutdown.
    """
    sim = Proc(node_args('sim_node', 'loop:=realtime', 'rig:=realistic', 'noise:=false'),
               ros_env, tmp_path / 'sim.log')
    procs.append(sim)
    listener = Listener(ros_env)
    manager = Manager(ros_env)
    try:
        for run in range(2):
            t_start = time.monotonic()
            ctl = Proc(node_args('ftdotc_node', 'autostart:=false'), ros_env,
                       tmp_path / f'ctl{run}.log')
            procs.append(ctl)
            assert manager.state() == 'unconfigured'
            time.sleep(0.5)                        # the rig publishes into an idle node
            assert ctl.p.poll() is None, ctl.log.read_text()
            assert all(u == 0.0 for t, u in list(listener.commands) if t > t_start), \
                'commanded while unconfigured'
            for cycle in range(2):
                assert manager.change(CONFIGURE) is True, ctl.log.read_text()
                t_inactive = time.monotonic()
                time.sleep(0.3)
                assert not [u for t, u in list(listener.commands)
                            if t > t_inactive and u != 0.0], 'commanded while inactive'
                assert manager.change(ACTIVATE) is True
                assert manager.state() == 'active'
                end = time.monotonic() + 20
                t_active = time.monotonic()
                while time.monotonic() < end and sum(
                        1 for t, u in list(listener.commands) if t > t_active and u != 0) < 50:
                    time.sleep(0.02)
                assert sum(1 for t, u in list(listener.commands)
                           if t > t_active and u != 0) >= 50, ctl.log.read_text()[-2000:]
                if cycle == 1:
                    break
                t_request = time.monotonic()
                assert manager.change(DEACTIVATE) is True
                time.sleep(0.3)
                after = [(s, u) for t, s, u in list(manager.commands) if t > t_request]
                first_zero = [u for _, u in after].index(0.0)
                assert all(u == 0.0 for _, u in after[first_zero:]), after[first_zero:][:10]
                # 0 V within 2 periods of the last step, on the rig's own clock
                last_step = max(s for _, s, u in list(manager.commands) if u != 0.0)
                assert 0 <= after[first_zero][0] - last_step <= 2 * PERIOD_NS, (
                    after[first_zero][0] - last_step)
                assert manager.state() == 'inactive'
                assert manager.change(CLEANUP) is True
                assert manager.state() == 'unconfigured'
                assert ctl.p.poll() is None
            t_request = time.monotonic()
            assert manager.change(SHUTDOWN[3]) is True
            assert ctl.p.wait(15) == 0, ctl.log.read_text()[-2000:]
            after = [u for t, u in list(listener.commands) if t > t_request]
            assert after and after[-1] == 0.0
            assert 'Traceback' not in ctl.log.read_text()
            procs.remove(ctl)
    finally:
        manager.close()
        listener.close()
