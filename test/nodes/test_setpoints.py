# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""The setpoints of ftdotc_node, ROS-free: held until configure, trajectories, refusals."""

from eha_control.control.controllers import make_controller
from eha_control.control.params import settings_of
from eha_control.nodes.setpoints import Setpoints

MS = 1_000_000


def _setpoints():
    logged = []
    return Setpoints('piston', logged.append), logged


def test_a_setpoint_before_configure_is_held_and_applied_then():
    s, logged = _setpoints()
    s.give(None, 0.04, now=0.0)
    assert 'held' in logged[-1]
    ctrl = make_controller(settings_of({'reference.source': 'topic'}))
    s.configured(ctrl, now=0.1)
    assert ctrl.target == 0.04 and s.held is None


def test_clamps_and_refusals_are_logged_once_per_text_and_second():
    s, logged = _setpoints()
    ctrl = make_controller(settings_of({'reference.source': 'topic', 'limits.position_max': 0.1}))
    for k in range(100):
        s.give(ctrl, 1e308, now=k * 1e-3)
    assert len(logged) == 1 and 'setpoint 1e+308 m clamped to 0.09 m' in logged[0]
    s.give(ctrl, float('inf'), now=0.2)           # another text: logged at once
    assert 'must be finite' in logged[-1] and len(logged) == 2
    s.give(ctrl, 1e308, now=1.5)                  # the first text again, a second later
    assert len(logged) == 3


def test_a_trajectory_becomes_timed_targets_on_the_measurement_stamps():
    s, logged = _setpoints()
    s.trajectory(['boom', 'piston'], [(0, [1.0, 0.01]), (500 * MS, [1.0, 0.02]),
                                      (800 * MS, [1.0, -0.01])], 0, 10_000 * MS, now=0.0)
    assert s.due(10_000 * MS) == 0.01
    assert s.due(10_400 * MS) is None
    assert s.due(11_000 * MS) == -0.01          # two due at once: the newest wins
    assert not s.points and not logged


def test_a_trajectory_that_cannot_be_followed_is_refused_with_its_reason():
    s, logged = _setpoints()
    s.trajectory(['boom', 'arm'], [(0, [0.0, 0.0])], 0, 0, now=0.0)
    assert "do not include 'piston'" in logged[-1]
    s.trajectory(['piston'], [(0, [float('nan')])], 0, 0, now=1.0)
    assert 'without a finite position' in logged[-1]
    s.trajectory(['piston'], [(5 * MS, [0.0]), (1 * MS, [0.1])], 0, 0, now=2.0)
    assert 'must not decrease' in logged[-1] and not s.points
