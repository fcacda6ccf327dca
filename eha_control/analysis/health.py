# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
What the supervisor said during a recorded run, from the bag's /diagnostics.

The same three keys ``eha simulate`` reports from the supervisor itself:
``faults`` (entries from controlling into a fault), ``latched`` (the run
ended latched) and ``events`` (one line per change of status, seconds from
the first diagnostics message); and ``restarts``, the observer (re)starts the
node last reported (its ``restarts`` value; None from a bag without it).  The
controller publishes /diagnostics at every change of status, so entries are
transitions OK -> ERROR.
"""

from typing import Dict, Iterable, Optional, Tuple

from eha_control import contract

OK, WARN, ERROR = 0, 1, 2
PREFIX = 'eha_control: '
FORMER_NAME = PREFIX + contract.CONTROLLER_NODE   # before names were resolved (0.1)


def supervision(diagnostics: Iterable[Tuple[int, bytes]], until_ns: Optional[int] = None,
                namespace: str = contract.DEFAULT_NAMESPACE) -> Dict[str, object]:
    """
    Return faults, latched and events from raw (log time ns, CDR) diagnostics.

    Only the controller of ``namespace`` counts: /diagnostics is one topic for
    every rig of a ROS domain.

    ``until_ns``: ignore what was reported after it (``eha demo`` passes the
    rig's end, after which a stale fault is the end of the run, not a fault in it).
    """
    from eha_control.bag.writer import typestore
    ts = typestore()
    statuses = []
    restarts: Optional[int] = None      # a bag of an older node: not reported
    names = (FORMER_NAME, PREFIX + contract.topic(namespace, contract.CONTROLLER_NODE))
    for t_ns, raw in sorted(diagnostics, key=lambda d: d[0]):
        if until_ns is not None and t_ns > until_ns:
            break
        msg = ts.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
        for s in msg.status:
            if s.name not in names:
                continue
            level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            # the fault's kind: the 'fault' value (Fault enum name), else the level
            kind = next((kv.value for kv in s.values if kv.key == 'fault'), str(level))
            statuses.append((t_ns, level, kind, s.message))
            # observer (re)starts, the first one included: the node's newest count
            restarts = next((int(kv.value) for kv in s.values if kv.key == 'restarts'
                             and kv.value.isdigit()), restarts)
    faults, events, prev, t0 = 0, [], None, None
    for t_ns, level, kind, message in statuses:
        t0 = t_ns if t0 is None else t0
        if prev is not None and (level, kind) == prev:
            continue                  # the same state reported again (a periodic message)
        if level == ERROR and prev is not None and prev[0] == OK:
            faults += 1
        events.append(f'{(t_ns - t0) * 1e-9:.4f} s {("ok", "warn", "error")[level]}: {message}')
        prev = (level, kind)
    latched = prev is not None and prev[1] == 'LATCHED'
    return {'faults': faults, 'latched': latched, 'restarts': restarts, 'events': events}
