# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""control/loop.py's Loop with a fake I/O and clock: the rules the node and the simulator share."""

from eha_control.control.loop import Loop
from eha_control.control.params import settings_of
from eha_control.control.supervisor import Fault, Sample


class FakeRig:
    """I/O and clock: the samples and clock readings given, the commands recorded."""

    def __init__(self, steady=(), wall_ns=0):
        self.samples = {}
        self.steady_readings = list(steady)
        self.wall = wall_ns
        self.written = []

    def set(self, stamp_ns, received, y=0.0):
        self.samples = {'piston': Sample(stamp_ns, y, received),
                        'p_load': Sample(stamp_ns, 0.0, received),
                        'spool': Sample(stamp_ns, 0.0, received)}

    def read(self):
        return self.samples, None

    def write(self, stamp_ns, u):
        self.written.append(u)
        return u, False

    def steady(self):
        return self.steady_readings.pop(0)

    def wall_ns(self):
        return self.wall


class Targets:
    """One setpoint due from 1 ms on."""

    def __init__(self):
        self.given = []

    def due(self, stamp_ns):
        return 0.01 if stamp_ns >= 1_000_000 and not self.given else None

    def give(self, controller, position, now):
        self.given.append(position)
        controller.setpoint(position)


def test_a_realtime_answer_to_a_set_older_than_the_stale_limit_is_withheld():
    rig = FakeRig(steady=[10.0, 10.2], wall_ns=10 ** 9)    # the loop froze 200 ms in the step
    rig.set(10 ** 9, 10.0)
    loop = Loop(settings_of(), rig, rig, lockstep=False)
    loop.supervisor.activate()
    out = loop.update()
    assert out.u == 0.0 and not out.stepped and rig.written == [0.0]
    assert 'command withheld: it answers a set 200 ms old' in out.events[-1].text
    assert loop.controller.held_known          # the valve holds the safe value: told


def test_a_lockstep_rig_over_topics_gets_a_faults_0_V_once_and_the_controller_is_not_told():
    rig = FakeRig(steady=[0.001, 0.2, 0.3], wall_ns=1_000_000)
    rig.set(1_000_000, 0.001)
    loop = Loop(settings_of(), rig, rig, lockstep=True, valve_takes_safe=False)
    loop.supervisor.activate()
    assert loop.update().stepped
    loop.update(step=False)                    # the rig stopped answering: stale at 200 ms
    loop.update(step=False)
    assert loop.supervisor.fault is Fault.STALE
    assert rig.written[1:] == [0.0, None] and not loop.controller.held_known


def test_setpoints_due_at_the_pistons_stamp_reach_the_controller_before_its_step():
    rig = FakeRig(steady=[0.001], wall_ns=1_000_000)
    rig.set(1_000_000, 0.001)
    targets = Targets()
    loop = Loop(settings_of({'reference.source': 'topic'}), rig, rig, lockstep=True,
                setpoints=targets)
    loop.supervisor.activate()
    assert loop.update().stepped
    assert targets.given == [0.01] and loop.controller.target == 0.01
