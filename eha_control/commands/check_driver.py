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
``eha check-driver``: does whatever publishes the topic contract honour it?

Run it against a lab's own valve driver before the loop is ever closed (or
against ``sim_node --ros-args -p mode:=realtime``).  It prints one row per check
and exits non-zero if any fails:

* each measurement topic is present, with the contract's type, and offered with
  a QoS the controller (best effort) and the recorder (reliable) can take;
* its rate and stamp regularity, stamps strictly increasing and close to the
  receive time (the driver stamps with the sample time, on the same clock);
* values finite and inside their plausible range (``contract.PLAUSIBLE``);
* with ``--probe`` only: a small command (``--probe-volts``, then 0 V) is
  answered: the spool moves by more than its noise.
"""

import math
import statistics
import sys
import time

from eha_control import contract


def register(sub) -> None:
    """Add the ``check-driver`` sub-command."""
    p = sub.add_parser('check-driver', help='check a valve driver against the topic contract')
    p.add_argument('--namespace', default=contract.DEFAULT_NAMESPACE)
    p.add_argument('--duration', type=float, default=2.0, help='seconds to listen')
    p.add_argument('--rate', type=float, default=1000.0, help='expected sample rate (Hz)')
    p.add_argument('--probe', action='store_true',
                   help='send a small command and check that the valve answers')
    p.add_argument('--probe-volts', type=float, default=0.2)
    p.add_argument('--discovery', type=float, default=3.0, help='seconds to discover topics')
    p.set_defaults(func=run)


TYPES = {contract.JOINT_STATE: 'sensor_msgs/msg/JointState',
         contract.FLUID_PRESSURE: 'sensor_msgs/msg/FluidPressure'}


def run(args) -> int:
    """Listen, check, print the table."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure, JointState

    from eha_control.nodes.common import (CONTROL_SUB_QOS, joint_state, joint_value,
                                          PUBLISH_QOS, stamp_ns)

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('eha_check_driver', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    rows = []

    def check(name, topic, ok, detail):
        rows.append(('PASS' if ok else 'FAIL', name, topic, detail))

    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    try:
        spin_for(args.discovery)
        present = dict(node.get_topic_names_and_types())
        samples = {}
        for rel, msgtype, joint in contract.MEASUREMENT_TOPICS:
            topic = contract.topic(args.namespace, rel)
            types = present.get(topic)
            check('present', topic, types is not None,
                  'publisher found' if types else 'no publisher on this topic')
            if types is None:
                continue
            right = msgtype in types
            check('type', topic, right, f'{", ".join(types)} (contract: {msgtype})')
            if not right:
                continue
            infos = node.get_publishers_info_by_topic(topic)
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for i in infos)
            check('qos', topic, bool(infos) and reliable,
                  f'{len(infos)} publisher(s), '
                  + ('RELIABLE: controller and recorder connect' if reliable else
                     'BEST_EFFORT: the controller connects, the reliable recorder cannot'))
            store = samples.setdefault(topic, [])
            if msgtype == contract.FLUID_PRESSURE:
                node.create_subscription(FluidPressure, topic, lambda m, s=store: s.append(
                    (stamp_ns(m.header.stamp), m.fluid_pressure, time.time_ns())),
                    CONTROL_SUB_QOS)
            else:
                node.create_subscription(JointState, topic, lambda m, s=store, j=joint: s.append(
                    (stamp_ns(m.header.stamp), joint_value(m, j), time.time_ns())),
                    CONTROL_SUB_QOS)
        spin_for(args.duration)
        for rel, msgtype, joint in contract.MEASUREMENT_TOPICS:
            topic = contract.topic(args.namespace, rel)
            if topic not in samples:
                continue
            s = samples[topic]
            rate = len(s) / args.duration
            check('rate', topic, rate >= 0.5 * args.rate,
                  f'{rate:.0f} Hz received (expected {args.rate:g} Hz)')
            if len(s) < 3:
                continue
            stamps = [a for a, _, _ in s]
            diffs = [b - a for a, b in zip(stamps, stamps[1:])]
            check('stamps increase', topic, all(d > 0 for d in diffs),
                  f'{sum(1 for d in diffs if d <= 0)} of {len(diffs)} steps not increasing')
            positive = [d for d in diffs if d > 0]
            if positive:
                mean = statistics.fmean(positive)
                jitter = statistics.pstdev(positive) / mean
                check('stamp regularity', topic, jitter < 0.5,
                      f'period {mean * 1e-6:.3f} ms, jitter {100 * jitter:.0f} % of the period')
            offset = statistics.median([(r - a) * 1e-9 for a, _, r in s])
            check('stamp vs receive time', topic, abs(offset) < 0.1,
                  f'median receive - stamp = {1e3 * offset:.2f} ms')
            values = [v for _, v, _ in s]
            finite = all(math.isfinite(v) for v in values)
            check('finite', topic, finite,
                  f'{sum(1 for v in values if not math.isfinite(v))} non-finite of {len(values)}')
            lo, hi = contract.PLAUSIBLE[rel]
            inside = all(lo <= v <= hi for v in values if math.isfinite(v))
            check('plausible', topic, inside, f'range [{min(values):.4g}, {max(values):.4g}] '
                  f'within [{lo:g}, {hi:g}]' if finite else 'non-finite values')
        if args.probe:
            rows.extend(_probe(node, executor, args, samples, joint_state, PUBLISH_QOS,
                               spin_for))
    finally:
        node.destroy_node()
        context.try_shutdown()
    width = max(len(r[1]) for r in rows) if rows else 10
    twidth = max(len(r[2]) for r in rows) if rows else 10
    for verdict, name, topic, detail in rows:
        print(f'{verdict}  {name:<{width}}  {topic:<{twidth}}  {detail}')
    failed = sum(1 for r in rows if r[0] == 'FAIL')
    print(f'{len(rows) - failed} passed, {failed} failed')
    return 1 if failed or not rows else 0


def _probe(node, executor, args, samples, joint_state, qos, spin_for):
    """Send probe_volts for 0.3 s, then 0 V; the spool must move beyond its noise."""
    from sensor_msgs.msg import JointState
    topic = contract.topic(args.namespace, contract.VALVE_COMMAND)
    spool_topic = contract.topic(args.namespace, contract.SPOOL)
    spool = samples.get(spool_topic)
    if not spool or len(spool) < 10:
        return [('FAIL', 'probe', topic, 'no spool measurements to judge the answer by')]
    pub = node.create_publisher(JointState, topic, qos)
    before = [v for _, v, _ in spool[-200:]]
    n0 = len(spool)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        pub.publish(joint_state(spool[-1][0], ['valve'], effort=[args.probe_volts]))
        spin_for(0.005)
    during = [v for _, v, _ in spool[n0:]]
    for _ in range(20):
        pub.publish(joint_state(spool[-1][0], ['valve'], effort=[0.0]))
        spin_for(0.005)
    if len(during) < 10:
        return [('FAIL', 'probe', topic, 'measurements stopped while probing')]
    noise = statistics.pstdev(before) or 1e-12
    moved = abs(statistics.fmean(during[len(during) // 2:]) - statistics.fmean(before))
    return [('PASS' if moved > 3 * noise else 'FAIL', 'probe', topic,
             f'{args.probe_volts:g} V moved the spool by {moved:.4g} '
             f'(noise {noise:.2g}); 0 V sent after')]


if __name__ == '__main__':
    sys.exit(0)
