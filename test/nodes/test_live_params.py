# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``ros2 param set`` on a running ftdotc_node, through its real parameter services.

ftdotc_node and sim_node run as processes in lockstep (a private
ROS_DOMAIN_ID); an rclpy client calls ``/eha/ftdotc_node/set_parameters``,
``get_parameters`` and ``describe_parameters`` as ``ros2 param`` does.
"""

import math
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.parameter import Parameter, parameter_value_to_python

from rosproc import node
from spinning import Listener

pytestmark = pytest.mark.ros


class ParamClient:
    """The parameter services of /eha/ftdotc_node (as ``ros2 param`` calls them), change_state."""

    def __init__(self, listener):
        self.clients = {srv: listener.node.create_client(kind, f'/eha/ftdotc_node/{srv}')
                        for srv, kind in (('set_parameters', SetParameters),
                                          ('get_parameters', GetParameters),
                                          ('describe_parameters', DescribeParameters),
                                          ('change_state', ChangeState))}
        for client in self.clients.values():
            assert client.wait_for_service(timeout_sec=30.0)

    def _call(self, srv, request):
        future = self.clients[srv].call_async(request)
        end = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert future.done(), srv
        return future.result()

    def set(self, name, value):
        request = SetParameters.Request(parameters=[Parameter(name, value=value)
                                                    .to_parameter_msg()])
        return self._call('set_parameters', request).results[0]

    def get(self, name):
        values = self._call('get_parameters', GetParameters.Request(names=[name])).values
        return parameter_value_to_python(values[0])

    def transition(self, transition_id):
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return self._call('change_state', request).success

    def describe(self, names):
        request = DescribeParameters.Request(names=names)
        return dict(zip(names, self._call('describe_parameters', request).descriptors))


def _commands_after(listener, t):
    return [u for s, u in listener.commands if s > t]


def test_live_gain_changes_apply_and_everything_else_is_refused(tmp_path, ros_env, procs):
    listener = Listener(ros_env)
    try:
        # staleness is the fault suite's subject: a busy core that stalls the lockstep
        # rig past 50 ms must not put a watchdog 0 V among the commands checked here
        ctl = node('ftdotc_node', ros_env, tmp_path / 'ctl.log', 'loop:=lockstep',
                   'watchdog.stale_timeout:=2.0')
        procs.append(ctl)
        ctl.wait_for('active', 30)
        # the node says which gain set it runs: config/ftdotc.yaml's -1 = from the model
        assert 'gains: scaled defaults from the model (K = 0.155 m/s/V' in ctl.log.read_text()
        sim = node('sim_node', ros_env, tmp_path / 'sim.log', 'loop:=lockstep',
                   'wait_for_subscribers:=2')       # the controller and this listener
        procs.append(sim)
        params = ParamClient(listener)
        end = time.monotonic() + 60      # past the start transient: 2 s of rig time
        while time.monotonic() < end and sum(1 for _, u in listener.commands if u) < 2000:
            time.sleep(0.05)
        assert sum(1 for _, u in listener.commands if u) >= 2000, ctl.log.read_text()[-2000:]

        # every parameter describes itself: type, description with unit, range, rules
        d = params.describe(['gains.a1', 'gains.kv_cancel', 'latency_samples', 'rate_hz',
                             'autostart', 'reference.amplitudes', 'loop'])
        assert {n: x.name for n, x in d.items()} == {n: n for n in d}
        assert d['gains.a1'].type == ParameterType.PARAMETER_DOUBLE
        assert 'position stage' in d['gains.a1'].description and '[1/s]' in (
            d['gains.a1'].description)
        assert 'a1 > 1/tau = 20 (36)' in d['gains.a1'].additional_constraints
        assert 'live' in d['gains.a1'].additional_constraints
        assert not d['gains.a1'].floating_point_range       # its bound depends on tau
        r = d['gains.kv_cancel'].floating_point_range[0]
        assert (r.from_value, r.to_value) == (0.0, 1.0)
        assert d['latency_samples'].type == ParameterType.PARAMETER_INTEGER
        # -1 (from the model) lies outside 0..20: no ROS range, the rule says both
        assert not d['latency_samples'].integer_range
        assert '0 <= latency_samples <= 20' in d['latency_samples'].additional_constraints
        r = d['rate_hz'].floating_point_range[0]
        assert (r.from_value, r.to_value) == (0.0, math.inf)
        assert 'needs a reconfigure' in d['rate_hz'].additional_constraints
        assert d['autostart'].type == ParameterType.PARAMETER_BOOL and d['autostart'].read_only
        assert d['reference.amplitudes'].type == ParameterType.PARAMETER_DOUBLE_ARRAY
        assert "must be 'realtime' or 'lockstep'" in d['loop'].additional_constraints
        assert len({x.description for x in d.values()}) == len(d)

        # a live gain: applied from the next step, no observer restart, no jump
        before = _commands_after(listener, 0.0)[-300:]
        t_set = time.monotonic()
        result = params.set('gains.a1', 25.0)
        assert result.successful, result.reason
        assert params.get('gains.a1') == 25.0
        ctl.wait_for('applied from the next step: gains.a1 = 25.0', 10)
        end = time.monotonic() + 30
        while time.monotonic() < end and len(_commands_after(listener, t_set)) < 300:
            time.sleep(0.05)
        after = _commands_after(listener, t_set)[:300]
        assert len(after) == 300 and all(u != 0.0 and math.isfinite(u) for u in after)
        step = np.max(np.abs(np.diff(before + after)))
        print(f"LIVE a1 21 -> 25: max |du| over the change {step:.4g} V, before "
              f"{np.max(np.abs(np.diff(before))):.4g} V")
        assert step < 2.0 * np.max(np.abs(np.diff(before))) + 0.01, step
        # from the change on (a loaded machine may stall the lockstep rig before it:
        # a stale fault then, and its restart, are not the change's)
        log = ctl.log.read_text().split('applied from the next step')[1]
        assert 'restarting the observer' not in log and 'watchdog: ' not in log, log[-2000:]
        # as ros2 param set sends it: an integer for a double
        result = params.set('gains.a1', 26)
        assert result.successful and params.get('gains.a1') == 26.0, result.reason

        # everything else is refused, with the reason, and changes nothing
        for name, value, reason in (
                ('gains.a1', 0.1, 'gains.a1 = 0.1 violates the rule: a1 > 1/tau = 20 (36)'),
                ('gains.a3', 10.0, 'a3 > 1/tau = 20 when the hydraulic coupling is kept'),
                ('gains.a1', 'thirty', 'Wrong parameter type'),
                ('rate_hz', -5.0, 'Parameter rate_hz out of range'),
                ('rate_hz', 500.0, 'rate_hz: needs reconfigure'),
                ('latency_samples', 2, 'latency_samples: needs reconfigure'),
                ('controller', 'pid', 'controller: needs reconfigure'),
                ('mode', 'full_state', 'mode: needs reconfigure'),
                ('gains.kv_cancel', 1.5, 'Parameter gains.kv_cancel out of range'),
                ('autostart', False, 'read-only'),
                ('gains.a7', 1.0,
                 'gains.a7: not a parameter of ftdotc_node (did you mean gains.a'),
                ('foo', 1.0, 'foo: not a parameter of ftdotc_node')):
            result = params.set(name, value)
            print(f"LIVE set {name} = {value!r}: {result.reason}")
            assert not result.successful and reason in result.reason, (name, result.reason)
        assert params.get('gains.a1') == 26.0 and params.get('rate_hz') == 1000.0
        assert params.get('gains.a7') is None and params.get('foo') is None   # not declared
        assert sum(1 for u in _commands_after(listener, t_set) if u == 0.0) == 0

        # the reconfigure that "needs reconfigure" asks for
        for transition in (Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_CLEANUP):
            assert params.transition(transition), transition
        result = params.set('rate_hz', 500.0)
        assert result.successful, result.reason
        assert params.transition(Transition.TRANSITION_CONFIGURE)
        ctl.wait_for('configured ftdotc (output_feedback), 500 Hz', 10)
    finally:
        listener.close()
