# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
What the supervisor said during a recorded run, from the bag's /diagnostics.

The same three keys ``eha simulate`` reports from the supervisor itself:
``faults`` (entries from controlling into a fault), ``latched`` (the run
ended latched) and ``events`` (one line per change of status, seconds from
the first diagnostics message).  The controller publishes /diagnostics at
every change of status, so entries are transitions OK -> ERROR.

:func:`record` is the same as a table for report.md and the console: each
change of status, entry into a latch and observer restart with its time from
the run's start, and the counts.  Faults and restarts are the controller's
own counts (the ``faults`` and ``restarts`` values it reports); a bag from a
controller that did not report them has faults counted as transitions from
OK to ERROR and ``restarts`` None.
"""

from typing import Dict, Iterable, List, Optional, Tuple

from eha_control import contract

OK, WARN, ERROR = 0, 1, 2
LEVELS = ('ok', 'warn', 'error')
PREFIX = 'eha_control: '
FORMER_NAME = PREFIX + contract.CONTROLLER_NODE   # before names were resolved (0.1)


def _statuses(diagnostics, until_ns, namespace) -> List[Tuple[int, int, str, str, Dict]]:
    """Return (log time ns, level, fault kind, message, values) of the controller's statuses."""
    from eha_control.bag.writer import typestore
    ts = typestore()
    statuses = []
    names = (FORMER_NAME, PREFIX + contract.topic(namespace, contract.CONTROLLER_NODE))
    for t_ns, raw in sorted(diagnostics, key=lambda d: d[0]):
        if until_ns is not None and t_ns > until_ns:
            break
        msg = ts.deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
        for s in msg.status:
            if s.name not in names:
                continue
            level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            values = {kv.key: kv.value for kv in s.values}
            # the fault's kind: the 'fault' value (Fault enum name), else the level
            statuses.append((t_ns, level, values.get('fault', str(level)), s.message, values))
    return statuses


def activation_times(diagnostics: Iterable[Tuple[int, bytes]],
                     namespace: str = contract.DEFAULT_NAMESPACE) -> List[int]:
    """
    Return the log times (ns) of the controller's WAITING statuses: an activation.

    ftdotc_node reports one at each activation, before the first step of it (the
    INACTIVE status at a deactivation can arrive among its last steps' states).
    """
    return [t for t, _, kind, _, _ in _statuses(diagnostics, None, namespace)
            if kind == 'WAITING']


def supervision(diagnostics: Iterable[Tuple[int, bytes]], until_ns: Optional[int] = None,
                namespace: str = contract.DEFAULT_NAMESPACE) -> Dict[str, object]:
    """
    Return faults, latched and events from raw (log time ns, CDR) diagnostics.

    Only the controller of ``namespace`` counts: /diagnostics is one topic for
    every rig of a ROS domain.

    ``until_ns``: ignore what was reported after it (``eha demo`` passes the
    rig's end, after which a stale fault is the end of the run, not a fault in it).
    """
    rec = record(diagnostics, until_ns, namespace)
    t0 = rec['t0_ns']
    events = [f'{(e["t_ns"] - t0) * 1e-9:.4f} s {e["level"]}: {e["message"]}'
              for e in rec['entries'] if e['what'] != 'restart']
    return {'faults': rec['faults'], 'latched': rec['latched'], 'restarts': rec['restarts'],
            'events': events}


def record(diagnostics: Iterable[Tuple[int, bytes]], until_ns: Optional[int] = None,
           namespace: str = contract.DEFAULT_NAMESPACE, t0_ns: Optional[int] = None,
           end_ns: Optional[int] = None) -> Dict[str, object]:
    """
    Return the supervisor's record: counts and entries with times (see the module docstring).

    ``entries``: dicts of ``t`` (s from ``t0_ns``, default the first
    diagnostics message; log times), ``t_ns``, ``level`` (ok, warn, error),
    ``what`` (status, fault, latch or restart), ``kind`` (the Fault name) and
    ``message``.  Counts: ``faults``, ``latches``, ``restarts`` (observer
    restarts after the first start; None when the bag does not say), ``latched``.
    ``end_ns``: the run's last measurement; what follows it is listed as
    ``after end`` and not counted (the stale fault of a rig that stopped).
    """
    statuses = _statuses(diagnostics, until_ns, namespace)
    first = statuses[0][0] if statuses else None
    t0 = first if t0_ns is None else t0_ns
    entries: List[Dict[str, object]] = []
    entered = latches = 0               # entries from controlling seen as transitions
    counts: Dict[str, Optional[int]] = {'faults': None, 'restarts': None}   # the node's own
    last: Dict[str, Optional[int]] = {'faults': None, 'restarts': None}
    prev, latched = None, False

    def add(t_ns, level, what, kind, message):
        entries.append({'t': (t_ns - t0) * 1e-9, 't_ns': t_ns, 'level': LEVELS[level],
                        'what': what, 'kind': kind, 'message': message})
    for t_ns, level, kind, message, values in statuses:
        if end_ns is not None and t_ns > end_ns:
            if (level, kind) != prev:
                add(t_ns, level, 'after end', kind, message)
                prev = (level, kind)
            continue
        if (level, kind) != prev:     # else the same state reported again (periodic)
            # counted from controlling (as the supervisor counts); listed from any state
            entered += level == ERROR and prev is not None and prev[0] == OK
            latches += kind == 'LATCHED'
            add(t_ns, level, 'latch' if kind == 'LATCHED' else 'fault' if level == ERROR
                else 'status', kind, message)
            prev = (level, kind)
            latched = kind == 'LATCHED'
        for key in counts:
            text = values.get(key, '')
            if not text.isdigit():
                continue
            n = _rise(last[key], int(text), includes_start=key == 'restarts')
            counts[key] = (counts[key] or 0) + n
            last[key] = int(text)
            if key == 'restarts' and n > 0:
                add(t_ns, OK, 'restart', kind,
                    f'observer restarted{f" ({n} times)" if n > 1 else ""}')
    # the supervisor's own count when the bag has it: an entry whose OK the
    # node never published (a fault at the first steps) is no transition
    faults = entered if counts['faults'] is None else counts['faults']
    return {'faults': faults, 'latches': latches, 'restarts': counts['restarts'],
            'latched': latched, 'entries': entries, 't0_ns': t0}


def _rise(last: Optional[int], value: int, includes_start: bool) -> int:
    """Return how much a cumulative count rose (a drop: configured again, a new count)."""
    if last is None or value == last:
        return 0
    base = 0 if value < last else last
    return max(value - base - (includes_start and base == 0), 0)    # the first start
