# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha check-driver``: check that a valve driver honours the topic contract.

Connects to whatever publishes the contract under ``--namespace`` (the
simulated rig or a lab's own driver), through the same ``io.*`` mapping the
controller reads (``--params-file``, ``--set io.KEY=VALUE``: a ros2_control
driver's /joint_states in mm and bar, chamber pressures, a Float64MultiArray
command), listens for ``--duration`` seconds with
the controller's own subscription QoS, and prints a pass/fail table, one row
per (topic, check):

* ``present``: at least one publisher; ``type``: the contract's message type;
* ``qos``: the publisher's QoS connects to the controller's (BEST_EFFORT,
  KEEP_LAST) subscription; ``messages``: samples did arrive;
* ``rate``: the median stamp interval is within 10 % of ``--rate``;
* ``regularity``: p99 of |interval - nominal| below half a period and at most
  1 % of the intervals are gaps (> 1.5 periods);
* ``monotonic``: stamps strictly increase (a repeated, i.e. frozen, stamp fails);
* ``stamp_age``: p99 of |receive time - stamp| below ``--max-age`` (the driver
  stamps with the sample time on the system clock);
* ``finite`` and ``plausible``: every value finite and inside contract.PLAUSIBLE;
* ``joint``: a JointState names its joint (``piston``, ``spool``);
* ``aligned`` (WARN only): the three topics carry the same stamps, which the
  lockstep controller needs (the realtime controller takes the newest of each).
* ``commanders``: at most one node publishes the command topic (a second
  commander fails, named; the controller itself faults on one too).

With ``--probe`` (never without it) the command topic is checked too: the
driver subscribes to it with a compatible QoS, no other node commands the
valve, and a small command (``--probe-volts``, default 0.05 V, stamped with the
newest measurement stamp, for 0.3 s, then 0 V) is answered: measurements keep
arriving while it is applied (a lockstep driver advances only on a command).

With ``--polarity`` (never without it, and refused while another node commands
the valve) open-loop pulses of ``--polarity-volts`` (default 1 V: +V, 0, -V, 0,
``PULSE_S`` each, then 0 V) check the three signs the model assumes (+u opens
the spool positively, a positive opening extends the piston, P_L rises with
the motion it drives: ``identification/polarity.py``); a contradicted sign
fails, naming the ``io.*`` scale to fix.

The exit code is 0 only if no row failed.  ROS is imported inside ``run``.
"""

import json
import math
import sys
import threading
import time

from eha_control import contract
from eha_control.analysis.stats import rank_percentile
from eha_control.errors import UsageError
from eha_control.tables import text_table

PASS, FAIL, WARN = 'PASS', 'FAIL', 'WARN'
IO_TYPES = {'JointState': contract.JOINT_STATE, 'FluidPressure': contract.FLUID_PRESSURE,
            'DynamicJointState': 'control_msgs/msg/DynamicJointState'}
# the plausible range of each measurement of the mapping (contract.PLAUSIBLE)
PLAUSIBLE_OF = {'piston': contract.PISTON, 'p_load': contract.LOAD_PRESSURE,
                'p_a': contract.LOAD_PRESSURE, 'p_b': contract.LOAD_PRESSURE,
                'spool': contract.SPOOL}
# Discovery on a loaded machine or a busy network takes seconds: a slow driver
# must not be reported as "no publisher".  The wait ends as soon as the three
# topics are there, or SETTLE_S after the last topic appeared (a driver that
# lacks one is not waited for DISCOVERY_S).
DISCOVERY_S = 15.0
SETTLE_S = 3.0

PULSE_S = 0.25      # s per pulse of --polarity: a few hydraulic and valve time constants


def register(sub) -> None:
    """Add the ``check-driver`` sub-command."""
    p = sub.add_parser('check-driver',
                       help='check that a valve driver publishes the topic contract')
    p.add_argument('--namespace', default=contract.DEFAULT_NAMESPACE,
                   help='namespace of the contract topics (default %(default)s)')
    p.add_argument('--duration', type=float, default=3.0,
                   help='seconds to listen (default %(default)s)')
    p.add_argument('--rate', type=float, default=1000.0,
                   help='expected measurement rate in Hz (default %(default)s)')
    p.add_argument('--max-age', type=float, default=0.02,
                   help='limit of the p99 receive time - stamp, s (default %(default)s)')
    p.add_argument('--discovery', type=float, default=DISCOVERY_S,
                   help='at most this many seconds to wait for the topics to appear; the '
                   f'wait ends when all are there, or {SETTLE_S:g} s after the last '
                   'new one (default %(default)s)')
    p.add_argument('--probe', action='store_true',
                   help='also send a small command and check that it is answered')
    p.add_argument('--probe-volts', type=float, default=0.05,
                   help='probe command in V (default %(default)s)')
    p.add_argument('--polarity', action='store_true',
                   help=f'also send small open-loop pulses (+V, 0, -V, 0; {PULSE_S:g} s each) '
                   'and check the signs the model assumes: +u opens the spool positively, a '
                   'positive opening extends the piston, P_L pushes the way it moves '
                   '(fails, exit 1, on a sign the rig contradicts)')
    p.add_argument('--polarity-volts', type=float, default=1.0,
                   help='pulse height in V, beyond the valve\'s dead zone '
                   '(0 < |V| <= 2; default %(default)s)')
    p.add_argument('--params-file', metavar='FILE',
                   help="ftdotc_node's parameter file: its io.* mapping is what is checked "
                   '(a driver in its own dialect: /joint_states in mm and bar, ...)')
    p.add_argument('--set', action='append', metavar='io.KEY=VALUE',
                   help='one io.* parameter, as ftdotc_node would take it (repeatable)')
    p.add_argument('--json', action='store_true', help='print the rows as one JSON object')
    p.set_defaults(func=run)


class Row:
    """One (topic, check) result."""

    def __init__(self, topic: str, check: str, status: str, detail: str):
        self.topic, self.check, self.status, self.detail = topic, check, status, detail

    def as_dict(self) -> dict:
        return {'topic': self.topic, 'check': self.check, 'status': self.status,
                'detail': self.detail}


def evaluate_samples(name: str, samples, rate: float, max_age: float):
    """
    Return the rows of the sample checks of one measurement topic.

    ``samples``: list of (stamp_ns, receive_ns, value, joint_ok) in arrival order.
    Pure Python so the thresholds are testable without ROS.
    """
    rows = []
    period = 1.0 / rate
    if not samples:
        rows.append(Row(name, 'messages', FAIL, 'no message received'))
        return rows
    rows.append(Row(name, 'messages', PASS, f'{len(samples)} received'))
    stamps = [s[0] for s in samples]
    intervals = [(b - a) * 1e-9 for a, b in zip(stamps, stamps[1:])]
    positive = [d for d in intervals if d > 0]
    if len(positive) < 2:
        rows.append(Row(name, 'rate', FAIL, 'fewer than 3 distinct stamps'))
        rows.append(Row(name, 'regularity', FAIL, 'fewer than 3 distinct stamps'))
    else:
        med = rank_percentile(positive, 50.0)
        measured = 1.0 / med
        ok = abs(measured - rate) <= 0.1 * rate
        rows.append(Row(name, 'rate', PASS if ok else FAIL,
                        f'{measured:.1f} Hz from the median stamp interval '
                        f'(expected {rate:g} Hz +-10 %)'))
        dev = [abs(d - period) for d in positive]
        p99 = rank_percentile(dev, 99.0)
        gaps = sum(1 for d in positive if d > 1.5 * period)
        ok = p99 <= 0.5 * period and gaps <= 0.01 * len(positive)
        rows.append(Row(name, 'regularity', PASS if ok else FAIL,
                        f'p99 |interval - period| {1e3 * p99:.3f} ms, {gaps} gaps '
                        f'> 1.5 periods in {len(positive)} intervals'))
    back = sum(1 for d in intervals if d < 0)
    same = sum(1 for d in intervals if d == 0)
    ok = back == 0 and same == 0
    rows.append(Row(name, 'monotonic', PASS if ok else FAIL,
                    'stamps strictly increase' if ok else
                    f'{same} repeated (frozen) and {back} decreasing stamps in '
                    f'{len(intervals)} intervals'))
    ages = [abs(s[1] - s[0]) * 1e-9 for s in samples]
    p99 = rank_percentile(ages, 99.0)
    rows.append(Row(name, 'stamp_age', PASS if p99 <= max_age else FAIL,
                    f'p99 |receive - stamp| {1e3 * p99:.3f} ms (limit {1e3 * max_age:g} ms)'))
    values = [s[2] for s in samples]
    bad = sum(1 for v in values if not math.isfinite(v))
    rows.append(Row(name, 'finite', PASS if bad == 0 else FAIL,
                    'all values finite' if bad == 0 else f'{bad} of {len(values)} not finite'))
    lo, hi = contract.PLAUSIBLE[name]
    out = sum(1 for v in values if math.isfinite(v) and not lo <= v <= hi)
    finite = [v for v in values if math.isfinite(v)]
    span = f'range [{min(finite):.4g}, {max(finite):.4g}]' if finite else 'no finite value'
    rows.append(Row(name, 'plausible', PASS if out == 0 else FAIL,
                    f'{span}, limits [{lo:g}, {hi:g}]' + (f', {out} outside' if out else '')))
    if samples[0][3] is not None:
        bad = sum(1 for s in samples if not s[3])
        rows.append(Row(name, 'joint', PASS if bad == 0 else FAIL,
                        'joint named' if bad == 0 else
                        f'{bad} messages without the joint name or its position'))
    return rows


def aligned_row(samples: dict) -> Row:
    """WARN unless the measurements carry the same stamps (``samples``: key -> samples)."""
    sets = [set(s[0] for s in v) for v in samples.values()]
    first = sets[0]
    if not first:
        return Row('(set)', 'aligned', WARN, 'no piston stamps')
    common = len(first.intersection(*sets[1:]))
    frac = common / len(first)
    return Row('(set)', 'aligned', PASS if frac >= 0.9 else WARN,
               f'{100 * frac:.1f} % of the piston stamps appear on every measurement')


def format_rows(rows) -> str:
    """Return the aligned pass/fail table."""
    return text_table([(r.topic, r.check, r.status, r.detail) for r in rows],
                      header=('topic', 'check', 'result', 'detail'))


class _Listener:
    """Collects (stamp, receive time, SI value, joint ok) per measurement of the mapping."""

    def __init__(self, keys):
        self.lock = threading.Lock()
        self.samples = {key: [] for key in keys}
        self.newest_stamp = None        # ns, of the piston: what a probe answers

    def callback(self, channels):
        """Return the callback of one subscription: every measurement it carries."""
        def on_message(msg):
            received = time.time_ns()
            for ch in channels:
                stamp, value = ch.read(msg)
                joint_ok = None
                if ch.type == 'JointState':
                    names = list(msg.name)
                    joint_ok = (not ch.joint or ch.joint in names) and \
                        len(getattr(msg, ch.interface)) > 0
                with self.lock:
                    self.samples[ch.key].append((stamp, received, value, joint_ok))
                    if ch.key == 'piston':
                        self.newest_stamp = stamp
        return on_message


def qos_connects(offered, requested):
    """
    Return (ok, reason): whether a publisher's and a subscription's QoS connect.

    Only reliability and durability are compared: the graph reports the
    deadline and liveliness of remote endpoints in a form that rclpy's
    ``qos_check_compatible`` misreads as set, and the contract sets neither.
    """
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    if (offered.reliability == ReliabilityPolicy.BEST_EFFORT
            and requested.reliability == ReliabilityPolicy.RELIABLE):
        return False, 'BEST_EFFORT publisher, RELIABLE subscription'
    if (offered.durability == DurabilityPolicy.VOLATILE
            and requested.durability == DurabilityPolicy.TRANSIENT_LOCAL):
        return False, 'VOLATILE publisher, TRANSIENT_LOCAL subscription'
    return True, ''


def _node_names(infos) -> str:
    names = sorted({(i.node_namespace.rstrip('/') + '/' + i.node_name) for i in infos
                    if not i.node_name.startswith('_NODE_NAME_UNKNOWN')})
    return ', '.join(names) if names else 'a publisher (node name not yet discovered)'


def commanders_row(node, topic: str) -> 'Row':
    """Return the ``commanders`` row: more than one publisher on the command topic fails."""
    pubs = node.get_publishers_info_by_topic(topic)
    if len(pubs) > 1:
        return Row(topic, 'commanders', FAIL, f'{len(pubs)} nodes command the valve: '
                   f'{_node_names(pubs)} (one commander only)')
    return Row(topic, 'commanders', PASS, _node_names(pubs) if pubs else 'none yet')


def _spin_for(executor, seconds: float, until=None) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        if until is not None and until():
            return


def _topic_rows(node, groups: dict, rows: list) -> list:
    """
    Append the present, type and qos rows of each measurement topic to ``rows``.

    ``groups``: (full topic, io type) -> the mapping's inputs on it.  Returns
    the subscriptions to make: (full topic, message class, inputs).
    """
    from eha_control.nodes import mapping
    from eha_control.nodes.common import CONTROL_SUB_QOS

    found = dict(node.get_topic_names_and_types())
    to_listen = []
    for (full, kind), channels in groups.items():
        msg_type = IO_TYPES[kind]
        pubs = node.get_publishers_info_by_topic(full)
        if not pubs:
            rows.append(Row(full, 'present', FAIL, 'no publisher'))
            continue
        present = Row(full, 'present', PASS, '')
        present.infos = (node, full)
        rows.append(present)
        offered = found.get(full, [])
        if msg_type not in offered:
            rows.append(Row(full, 'type', FAIL,
                            f'{", ".join(offered)} published, {msg_type} expected'))
            continue
        if len(offered) > 1:
            rows.append(Row(full, 'type', FAIL, f'several types: {", ".join(offered)}'))
            continue
        rows.append(Row(full, 'type', PASS, msg_type))
        bad = [reason for p in pubs
               for ok, reason in [qos_connects(p.qos_profile, CONTROL_SUB_QOS)] if not ok]
        qos = pubs[0].qos_profile
        rows.append(Row(full, 'qos', FAIL if bad else PASS, '; '.join(bad) if bad else
                        f'{qos.reliability.name} {qos.durability.name} offered, '
                        f'connects to the controller\'s BEST_EFFORT subscription'))
        if not bad:
            to_listen.append((full, mapping.msg_class(kind), channels))
    return to_listen


def io_mapping(args) -> dict:
    """Return the ``io.*`` parameters the controller would run with (defaults, file, --set)."""
    from eha_control.control.param_files import load_params_file
    from eha_control.control.params import ALL_SPEC, check_value
    from eha_control.options import parse_sets

    io = {k: e.default for k, e in ALL_SPEC.items() if k.startswith('io.')}
    given = {}
    if args.params_file:
        try:
            given.update({k: v for k, v in load_params_file(args.params_file).items()
                          if k.startswith('io.')})
        except (OSError, ValueError) as exc:
            raise UsageError(f'--params-file {args.params_file}: {exc}') from None
    for key, value in parse_sets(args.set).items():
        if not key.startswith('io.'):
            raise UsageError(f'--set {key}: only io.* keys (the mapping the controller reads)')
        given[key] = value
    for key, value in given.items():
        if key not in io:
            raise UsageError(f'{key}: not an io.* parameter of ftdotc_node')
        try:
            check_value(key, value, io)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        io[key] = float(value) if isinstance(io[key], float) and isinstance(value, int) \
            else value
    return io


def run(args) -> int:
    """Listen to the mapping's topics and print the table; non-zero exit on a failure."""
    import rclpy

    for name in ('duration', 'rate', 'max_age', 'discovery'):
        value = getattr(args, name, None)
        if value is not None and not (math.isfinite(value) and value > 0.0):
            flag = '--' + name.replace('_', '-')
            raise UsageError(f'{flag} {value:g} must be finite and > 0')
    io = io_mapping(args)
    inputs, command, groups = _mapped(args, io)
    rclpy.init(args=[])
    node = rclpy.create_node('eha_check_driver')
    try:
        rows = _check(node, args, io, inputs, command, groups)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    failed = [r for r in rows if r.status == FAIL]
    if args.json:
        print(json.dumps({'namespace': args.namespace, 'passed': not failed,
                          'rows': [r.as_dict() for r in rows]}))
    else:
        print(format_rows(rows))
        print(f'check-driver: {"PASS" if not failed else "FAIL"} '
              f'({len(failed)} of {len(rows)} checks failed)')
    sys.stdout.flush()
    return 1 if failed else 0


def _mapped(args, io: dict):
    """Return (inputs, command, {(topic, type): channels}) of the mapping; refuse a bad one."""
    from eha_control.control.params import ParameterError
    from eha_control.nodes import mapping
    try:
        inputs = mapping.inputs_of(io)
        command = mapping.command_of(io)
        groups = {(contract.topic(args.namespace, topic), kind): channels
                  for (topic, kind), channels in mapping.subscriptions(inputs).items()}
        for _, kind in groups:
            mapping.msg_class(kind)
    except ParameterError as exc:
        raise UsageError(str(exc)) from None
    return inputs, command, groups


def _check(node, args, io: dict, inputs, command, groups: dict) -> list:
    """Discover, listen, evaluate; then probe and pulse if asked: the rows."""
    from rclpy.executors import SingleThreadedExecutor

    from eha_control.nodes.common import CONTROL_SUB_QOS, PUBLISH_QOS

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    command_topic = contract.topic(args.namespace, command.topic)
    rows = []
    listener = _Listener([ch.key for ch in inputs])
    _spin_for(executor, args.discovery, _discovery(node, groups))
    to_listen = _topic_rows(node, groups, rows)
    for full, msg_cls, channels in to_listen:
        node.create_subscription(msg_cls, full, listener.callback(channels), CONTROL_SUB_QOS,
                                 raw=channels[0].type == 'DynamicJointState')
    _spin_for(executor, 0.3)      # discovery of our subscriptions
    with listener.lock:
        for s in listener.samples.values():
            s.clear()
    _spin_for(executor, args.duration)
    with listener.lock:
        collected = {k: list(v) for k, v in listener.samples.items()}
    for full, _, channels in to_listen:
        for ch in channels:
            label = full if len(channels) == 1 else f'{full} ({ch.key})'
            for r in evaluate_samples(PLAUSIBLE_OF[ch.key], collected[ch.key], args.rate,
                                      args.max_age):
                r.topic = label
                rows.append(r)
    if len(to_listen) == len(groups):
        rows.append(aligned_row(collected))
    rows.append(commanders_row(node, command_topic))
    if args.probe:
        rows += _probe(node, executor, listener, args, command, command_topic, PUBLISH_QOS)
    if args.polarity:
        rows += _polarity(node, executor, listener, args, command, command_topic,
                          PUBLISH_QOS, io)
    for r in rows:     # node names are discovered late (ros_discovery_info)
        if getattr(r, 'infos', None):
            r.detail = _node_names(node.get_publishers_info_by_topic(r.infos[1]))
    return rows


def _discovery(node, groups: dict):
    """Return until(): all topics found, or some and none new for SETTLE_S."""
    seen = {'n': 0, 'since': time.monotonic()}

    def discovered():
        found = dict(node.get_topic_names_and_types())
        n = sum(1 for t, _ in groups if t in found)
        if n != seen['n']:
            seen['n'], seen['since'] = n, time.monotonic()
        return n == len(groups) or (n > 0 and time.monotonic() - seen['since'] > SETTLE_S)
    return discovered


def _probe(node, executor, listener, args, command, full, qos):
    """Send a small command, stamped with the newest measurement stamp, then 0 V."""
    rows = []
    subs = node.get_subscriptions_info_by_topic(full)
    if not subs:
        return [Row(full, 'probe', FAIL, 'nobody subscribes to the valve command')]
    bad = [reason for s in subs for ok, reason in [qos_connects(qos, s.qos_profile)] if not ok]
    rows.append(Row(full, 'qos', FAIL if bad else PASS, '; '.join(bad) if bad else
                    f'{len(subs)} subscriber(s) accept a RELIABLE command'))
    others = node.get_publishers_info_by_topic(full)
    if others:
        rows.append(Row(full, 'probe', FAIL,
                        f'{_node_names(others)} already commands the valve; stop it first'))
        return rows
    if abs(args.probe_volts) > 0.5:
        rows.append(Row(full, 'probe', FAIL, f'--probe-volts {args.probe_volts} V is not '
                        'small (|u| <= 0.5 V)'))
        return rows
    send, close = _sender(node, command, full, qos)
    _spin_for(executor, 0.5)          # let the driver discover us
    with listener.lock:
        before = len(listener.samples['piston'])
    answered_stamps = set()
    end = time.monotonic() + 0.3
    last_sent = None
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.002)
        with listener.lock:
            stamp = listener.newest_stamp
        if stamp is not None and stamp != last_sent:
            last_sent = stamp
            answered_stamps.add(last_sent)
            send(last_sent, args.probe_volts)
    _close_valve(executor, listener, send)
    with listener.lock:
        after = len(listener.samples['piston'])
    new = after - before
    ok = new >= 3 and len(answered_stamps) >= 3
    rows.append(Row(full, 'probe', PASS if ok else FAIL,
                    f'{args.probe_volts:g} V for 0.3 s, then 0 V: {new} measurement sets '
                    f'arrived meanwhile' + ('' if ok else ' (the driver did not answer)')))
    close()
    return rows


def _sender(node, command, full: str, qos):
    """Return (send(stamp_ns, volts), close()) of a command as the controller sends it."""
    pub = node.create_publisher(command.msg_class(), full, qos)
    stamp_pub = None
    if command.type == 'Float64MultiArray':     # as the controller: its stamp beside it
        from std_msgs.msg import Header
        stamp_pub = node.create_publisher(Header, full + '/stamp', qos)

    def send(t_ns, volts):
        if stamp_pub is not None:
            stamp_pub.publish(command.stamp(t_ns))
        pub.publish(command.message(t_ns, volts))

    def close():
        node.destroy_publisher(pub)
        if stamp_pub is not None:
            node.destroy_publisher(stamp_pub)
    return send, close


def _close_valve(executor, listener, send) -> None:
    """Send 0 V three times, each on the newest measurement stamp: the valve closed."""
    for _ in range(3):
        with listener.lock:
            stamp = listener.newest_stamp
        send(stamp if stamp is not None else time.time_ns(), 0.0)
        _spin_for(executor, 0.02)


def _may_command(node, full: str) -> list:
    """Return the rows that forbid commanding the valve (no subscriber, another commander)."""
    subs = node.get_subscriptions_info_by_topic(full)
    if not subs:
        return [Row(full, 'polarity', FAIL, 'nobody subscribes to the valve command')]
    others = node.get_publishers_info_by_topic(full)
    if others:
        return [Row(full, 'polarity', FAIL,
                    f'{_node_names(others)} already commands the valve; stop it first')]
    return []


def _polarity(node, executor, listener, args, command, full, qos, io) -> list:
    """Pulse the valve open loop (+V, 0, -V, 0) and check the model's three signs."""
    volts = args.polarity_volts
    if not (math.isfinite(volts) and 0.0 < abs(volts) <= 2.0):
        return [Row(full, 'polarity', FAIL, f'--polarity-volts {volts:g} V: |V| must be in '
                    '(0, 2] V, a pulse, not a move')]
    refused = _may_command(node, full)
    if refused:
        return refused
    send, close = _sender(node, command, full, qos)
    _spin_for(executor, 0.5)          # let the driver discover us
    with listener.lock:
        for s in listener.samples.values():
            s.clear()
    sent = {}                         # measurement stamp -> the command answering it
    try:
        for u in (volts, 0.0, -volts, 0.0):
            end = time.monotonic() + PULSE_S
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.002)
                with listener.lock:
                    stamp = listener.newest_stamp
                if stamp is not None and stamp not in sent:
                    sent[stamp] = u
                    send(stamp, u)
    finally:
        _close_valve(executor, listener, send)      # whatever happened
        close()
    with listener.lock:
        collected = {k: list(v) for k, v in listener.samples.items()}
    return [polarity_row(full, collected, sent, volts, io)]


def polarity_row(full: str, collected: dict, sent: dict, volts: float, io: dict) -> Row:
    """Return the sign check of the pulses' response, on the piston's stamps."""
    import numpy as np

    from eha_control.identification.polarity import check_signs
    from eha_control.nodes.mapping import load_pressure

    by = {k: {stamp: value for stamp, _, value, _ in v} for k, v in collected.items()}
    stamps = sorted(by.get('piston', {}))
    if io.get('io.chambers.combine'):
        ratio = float(io['io.chambers.area_ratio'])
        pressure = {s: load_pressure(a, by['p_b'][s], ratio)
                    for s, a in by.get('p_a', {}).items() if s in by.get('p_b', {})}
    else:
        pressure = by.get('p_load', {})
    stamps = [s for s in stamps if s in pressure and s in by.get('spool', {})]
    if len(stamps) < 10:
        return Row(full, 'polarity', FAIL, f'{len(stamps)} complete measurement sets during '
                   'the pulses (needs 10): the driver did not answer')
    u, held = [], 0.0
    for s in stamps:                  # the command in force: the one answering the set before
        u.append(held)
        held = sent.get(s, held)
    signs = check_signs(np.array(stamps) * 1e-9, np.array([by['piston'][s] for s in stamps]),
                        np.array([pressure[s] for s in stamps]),
                        np.array([by['spool'][s] for s in stamps]), np.array(u))
    problems = signs.problems()
    if problems:
        return Row(full, 'polarity', FAIL, '; '.join(problems))
    unexcited = signs.unexcited()
    if unexcited:
        return Row(full, 'polarity', FAIL, 'too little motion to tell the sign of '
                   + ', '.join(unexcited) + f': raise --polarity-volts ({volts:g} V)')
    return Row(full, 'polarity', PASS, f'+-{volts:g} V pulses: corr(v_e, u) = '
               f'{signs.spool_vs_command:.2f}, corr(dy/dt, v_e) = {signs.piston_vs_spool:.2f}, '
               f'corr(P_L, dy/dt) = {signs.pressure_vs_piston:.2f}: every sign as the model')
