# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Run-time setpoints of ftdotc_node (``reference.source: topic``), ROS-free.

Two inputs feed the controller's one pre-filter (control/reference.py):

* ``~/reference`` (std_msgs/Float64, m): a target, taken at the next step.
  A setpoint sent before the node was configured is kept and applied at
  configure (the newest one), so none is lost to the order of starting.
* ``~/trajectory`` (trajectory_msgs/JointTrajectory): its points, each a
  target at ``time_from_start`` after the trajectory's start (its header
  stamp, or the newest measurement's when zero), on the measurements' time
  base; the pre-filter smooths between them within its velocity,
  acceleration and jerk limits.

Every refusal or clamp is logged once per distinct text and second.
"""

from collections import deque
import math
from typing import Deque, List, Optional, Sequence, Tuple

REPEAT_LOG_S = 1.0


class Setpoints:
    """The setpoints waiting for the controller: a held one and a trajectory's points."""

    def __init__(self, joint: str, log):
        self.joint = joint               # the trajectory's joint (io.piston.joint)
        self.log = log                   # log(text): a WARN
        self.held: Optional[float] = None    # arrived before configure
        self.points: Deque[Tuple[int, float]] = deque()   # (due stamp ns, position m)
        self._last: Tuple[str, float] = ('', -math.inf)

    def warn(self, text: str, now: float) -> None:
        """Log ``text`` unless the same text was logged less than a second ago."""
        if text and (text != self._last[0] or now - self._last[1] >= REPEAT_LOG_S):
            self._last = (text, now)
            self.log(text)

    def give(self, controller, position: float, now: float) -> None:
        """Hand a target to the controller (or hold it until there is one)."""
        if controller is None:
            self.held = float(position)
            self.warn(f'setpoint {position!r} m held: the controller is not configured yet '
                      '(it applies at configure)', now)
            return
        try:
            self.warn(controller.setpoint(position), now)
        except ValueError as exc:
            self.warn(str(exc), now)

    def configured(self, controller, now: float) -> None:
        """Apply the setpoint that arrived before configure."""
        if self.held is not None:
            held, self.held = self.held, None
            self.give(controller, held, now)

    def trajectory(self, names: Sequence[str], points, start_ns: int, newest_ns: int,
                   now: float) -> None:
        """
        Schedule a JointTrajectory's points (a new trajectory replaces the rest of the old).

        ``points``: (time_from_start ns, positions); ``start_ns`` the header
        stamp (0: start at ``newest_ns``, the newest measurement's stamp).
        """
        names = list(names)
        if self.joint in names:
            index = names.index(self.joint)
        elif len(names) == 1:
            index = 0
        else:
            self.warn(f'trajectory refused: joints {names} do not include {self.joint!r} '
                      '(io.piston.joint)', now)
            return
        start = start_ns or newest_ns
        due: List[Tuple[int, float]] = []
        for offset_ns, positions in points:
            if index >= len(positions) or not math.isfinite(positions[index]):
                self.warn(f'trajectory refused: a point without a finite position of '
                          f'{names[index]!r}', now)
                return
            due.append((start + int(offset_ns), float(positions[index])))
        if any(b[0] < a[0] for a, b in zip(due, due[1:])):
            self.warn('trajectory refused: time_from_start must not decrease', now)
            return
        self.points = deque(due)

    def due(self, stamp_ns: int) -> Optional[float]:
        """Return the newest trajectory target due at ``stamp_ns`` (None: none due)."""
        target = None
        while self.points and self.points[0][0] <= stamp_ns:
            target = self.points.popleft()[1]
        return target
