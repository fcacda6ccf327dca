# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""One progress report on stderr for every long command (simulate, analyze, batch runs)."""

import os
import sys
import time
from typing import Optional


class Progress:
    """
    ``label [#####     ]  50.0 % (amount), elapsed, time left`` on stderr.

    Redrawn in place on a terminal (or with ``EHA_PROGRESS=1``).  Elsewhere it
    prints one line per tenth of the work if ``log`` is true (batch runs whose
    stderr is a log file), else nothing.  Nothing shows before the work has
    taken ``delay`` seconds, so fast work stays quiet.  ``amount`` is
    ``done/total`` in ``unit`` (times ``scale``: bytes shown as MB), or a count.
    """

    WIDTH = 30

    def __init__(self, label: str, total: float = 0.0, unit: str = '', scale: float = 1.0,
                 log: bool = False, delay: float = 0.0, stream=None):
        self.label, self.total, self.unit, self.scale = label, total, unit, scale
        self.log, self.delay = log, delay
        self.stream = stream or sys.stderr
        self.in_place = self.stream.isatty() or os.environ.get('EHA_PROGRESS') == '1'
        self.start = time.monotonic()
        self.tenth = -1
        self.open_line = False
        self.width = 0                  # of the longest line drawn in place

    def __call__(self, done: float, total: Optional[float] = None) -> None:
        """Report ``done`` of ``total`` (default: the total given before)."""
        if total is not None:
            self.total = total
        elapsed = time.monotonic() - self.start
        if elapsed < self.delay or not (self.in_place or self.log):
            return
        frac = min(done / self.total, 1.0) if self.total else 1.0
        if self.unit:
            amount = f'{done * self.scale:.4g}/{self.total * self.scale:.4g} {self.unit}'
        else:
            amount = f'{done:g}/{self.total:g}'
        text = (f'{self.label} [{"#" * int(self.WIDTH * frac):<{self.WIDTH}}] '
                f'{100 * frac:5.1f} % ({amount}), {elapsed:.1f} s')
        if 0 < frac < 1:
            text += f', ~{elapsed / frac * (1 - frac):.0f} s left'
        if self.in_place:
            self.width = max(self.width, len(text))
            print('\r' + text.ljust(self.width), end='', file=self.stream, flush=True)
            self.open_line = frac < 1
            if not self.open_line:
                print(file=self.stream, flush=True)
        elif int(10 * frac) > self.tenth:
            self.tenth = int(10 * frac)
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        """End a line left open (the work stopped short of its total)."""
        if self.open_line:
            print(file=self.stream, flush=True)
            self.open_line = False
