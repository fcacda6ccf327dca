# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The closed loop's one sequence, ROS-free: measure, supervise, step, hold, command.

As ros2_control's controller manager owns the loop around a controller plugin
(``update()``) and the hardware's ``read()`` and ``write()``, ``Loop`` owns one
period around the ``Controller`` and its ``Supervisor``: the adapter passes in
the I/O (``Io``: the newest samples in, the valve command out) and the clock,
and calls ``update()`` once per period.  ftdotc_node is the ROS adapter
(topics, lifecycle, parameters, diagnostics), eha_sim/loop.py the offline one
(the rig model, a lockstep loop on the rig's time); both run this code, so
lockstep over ROS equals offline to the bit.  Compiled with the rest of the
hot path (control/compiled.py).

A period: the samples and the clocks are read; the setpoints due at the
piston's stamp reach the controller; the supervisor decides step or hold; a
realtime answer to a set older than the stale limit is withheld (the loop was
frozen: 0 V instead); the command goes out; the controller hears what the valve
holds: a safe command that reaches the valve (``Controller.held``), or a
command the I/O changed (``Controller.command_applied``).  A lockstep rig over
topics never takes a safe command for an answer: it is sent once, when the
fault begins, and the controller is not told (``valve_takes_safe`` False).
"""

import time
from typing import Mapping, Optional, Protocol, Tuple

from eha_control.control.controllers import Controller, make_controller
from eha_control.control.signals import Measurement
from eha_control.control.spec import Params
from eha_control.control.supervisor import Event, Output, Sample, Supervisor


class Io(Protocol):
    """The loop's I/O: the newest samples in, the valve command out."""

    def read(self) -> Tuple[Mapping[str, Optional[Sample]], Optional[Measurement]]:
        """Return the newest sample of each measured output (and the full state, if any)."""

    def write(self, stamp_ns: int, u: Optional[float]) -> Tuple[Optional[float], bool]:
        """
        Command ``u`` stamped ``stamp_ns`` (None: hold, the valve keeps its command).

        Return what the valve holds now (None: unknown) and whether it differs
        from ``u`` (a range clip, an open-loop experiment).
        """


class Clock(Protocol):
    """The loop's two clocks."""

    def steady(self) -> float:
        """Return the steady clock (s): the ages of the samples."""

    def wall_ns(self) -> int:
        """Return the clock stamps share (ns): a realtime rig's, or a lockstep rig's time."""


class Setpoints(Protocol):
    """Run-time targets of ``reference.source: topic`` (nodes/setpoints.py)."""

    def due(self, stamp_ns: int) -> Optional[float]:
        """Return the newest target due at ``stamp_ns`` (None: none)."""

    def give(self, controller: Controller, position: float, now: float) -> None:
        """Hand a target to the controller."""


class SystemClock:
    """The process's clocks: time.monotonic and time.time_ns."""

    def steady(self) -> float:
        """Return time.monotonic()."""
        return time.monotonic()

    def wall_ns(self) -> int:
        """Return time.time_ns()."""
        return time.time_ns()


class Loop:
    """One controller, its supervisor and the period's sequence around them."""

    def __init__(self, settings: Params, io: Io, clock: Clock, lockstep: bool,
                 valve_takes_safe: bool = True, setpoints: Optional[Setpoints] = None) -> None:
        self.settings = settings
        self.controller = make_controller(settings)
        self.supervisor = Supervisor(self.controller, settings.watchdog, settings.limits,
                                     lockstep=lockstep)
        self.io = io
        self.clock = clock
        self.lockstep = lockstep
        self.valve_takes_safe = valve_takes_safe
        self.setpoints = setpoints

    def update(self, step: bool = True) -> Output:
        """
        Run one period; return the supervisor's decision as it went out.

        ``step`` False: only the watchdog (a lockstep loop between sets).
        """
        samples, meas = self.io.read()
        now, wall_ns = self.clock.steady(), self.clock.wall_ns()
        piston = samples.get('piston')
        c = self.controller
        if self.setpoints is not None and piston is not None:
            target = self.setpoints.due(piston.stamp_ns)
            if target is not None:
                self.setpoints.give(c, target, now)
        out = self.supervisor.tick(samples, now, wall_ns, step, meas)
        if out.stepped and not self.lockstep:
            out = self._unless_frozen(out, samples)
        u = out.u
        if not self.valve_takes_safe and not out.stepped and not out.events:
            u = None        # a fault's 0 V once, when it begins: a rig that waits needs no more
        applied, changed = self.io.write(out.stamp_ns, u)
        if c.t0 is not None and applied is not None:
            if u is not None and not out.stepped and self.valve_takes_safe:
                c.held(applied, wall_ns / 1e9)      # the valve holds the safe value from now
            elif changed:
                c.command_applied(applied)          # another command than the step's
        return out

    def _unless_frozen(self, out: Output, samples: Mapping[str, Optional[Sample]]) -> Output:
        """
        Withhold an answer to a set older than the stale limit: 0 V instead.

        A SIGSTOP (or a pause of the machine) inside a step: that answer must
        not reach the valve (the driver rule refuses it too); the watchdog takes over.
        """
        received = max(s.received for s in samples.values() if s is not None)
        age = self.clock.steady() - received
        if age <= self.supervisor.watchdog.stale_timeout:
            return out
        text = (f'command withheld: it answers a set {1e3 * age:.0f} ms old (the loop was '
                'frozen); 0 V')
        return Output(0.0, out.stamp_ns, False, out.events + (Event('warning', text),))
