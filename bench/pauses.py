# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
What the machine itself does to a 1 kHz loop: a cyclictest in a few lines.

One thread at SCHED_FIFO 50 (memory locked) sleeps to absolute 1 ms deadlines
and records how late it woke; nothing of ROS, nothing of the package. Its worst
wake-ups are the floor under any loop on this machine: a pause of the machine
(a virtual machine's host, a firmware interrupt) shows here as it shows in the
controller's dt.

    python bench/pauses.py --duration 60
"""

import argparse
import ctypes
import json
import os
import time

import numpy as np


def measure(duration: float, period: float = 1e-3, priority: int = 50) -> dict:
    """Sleep to absolute deadlines for ``duration`` s; return the wake-up lateness."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        policy = f'SCHED_FIFO {priority}'
    except OSError as exc:
        policy = f'normal (SCHED_FIFO refused: {exc.strerror})'
    ctypes.CDLL(None).mlockall(1 | 2 | 4)
    late = []
    deadline = time.monotonic()
    end = deadline + duration
    while deadline < end:
        deadline += period
        remaining = deadline - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)
        late.append(time.monotonic() - deadline)
    v = np.maximum(np.array(late), 0.0)
    return {'policy': policy, 'wakeups': int(v.size), 'median_us': 1e6 * float(np.median(v)),
            'p99_us': 1e6 * float(np.percentile(v, 99)),
            'p999_us': 1e6 * float(np.percentile(v, 99.9)), 'max_ms': 1e3 * float(v.max()),
            'over_5ms': int((v > 5e-3).sum()), 'over_20ms': int((v > 20e-3).sum())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=60.0)
    args = ap.parse_args()
    print(json.dumps(measure(args.duration)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
