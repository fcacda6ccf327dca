# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Publish synthetic contract traffic at a fixed rate (recorder tests and benchmarks).

``python bench/contract_publisher.py --rate 1000 --duration 5 [--namespace /eha]``
publishes piston, load_pressure, spool, valve_command, ftdotc_node/state,
sim/truth (and /clock with ``--clock``) once per period from a thread that sleeps
to absolute deadlines (re-anchored when it falls behind), stamps ``k * period``
(sim time from 0) or wall time with
``--wall-stamps``, and prints ``published N`` per topic on exit.  Values are
deterministic functions of k so a test can check every message.  It waits up to
``--wait`` s for a subscriber on every topic before it starts.
"""

import argparse
import math
import sys
import threading
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--duration', type=float, default=2.0)
    ap.add_argument('--namespace', default='/eha')
    ap.add_argument('--clock', action='store_true')
    ap.add_argument('--wall-stamps', action='store_true')
    ap.add_argument('--wait', type=float, default=10.0)
    ap.add_argument('--depth', type=int, default=1000,
                    help='publisher history depth (1000, as the contract publishers)')
    args = ap.parse_args(argv)

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import FluidPressure, JointState

    from eha_control import contract
    from eha_control.nodes.rt import LoopTimer

    rclpy.init()
    node = rclpy.create_node('contract_publisher')
    qos = QoSProfile(depth=args.depth, reliability=ReliabilityPolicy.RELIABLE)
    ns = args.namespace

    def pub(name, typ):
        return node.create_publisher(typ, contract.topic(ns, name), qos)

    pubs = {
        'piston': pub(contract.PISTON, JointState),
        'lp': pub(contract.LOAD_PRESSURE, FluidPressure),
        'spool': pub(contract.SPOOL, JointState),
        'cmd': pub(contract.VALVE_COMMAND, JointState),
        'state': pub(contract.CONTROLLER_STATE, JointState),
        'truth': pub(contract.SIM_TRUTH, JointState),
    }
    if args.clock:
        pubs['clock'] = node.create_publisher(Clock, contract.CLOCK, qos)
    deadline = time.monotonic() + args.wait
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in pubs.values()):
            break
        time.sleep(0.02)
    else:
        print('no subscriber on every topic; publishing anyway', file=sys.stderr)
    time.sleep(0.2)

    period = 1.0 / args.rate
    n = int(round(args.duration * args.rate))
    counts = dict.fromkeys(pubs, 0)
    state_names = list(contract.CONTROLLER_STATE_FIELDS)
    truth_names = list(contract.SIM_TRUTH_FIELDS)

    def loop():
        # Late (this process was descheduled): the timer skips the missed
        # periods instead of publishing them in a burst, as a driver would.  A
        # burst of more than the writer's history depth per topic is lost at
        # the DDS level before the subscriber ever sees it.
        timer = LoopTimer(period)
        for k in range(n):
            if k:
                timer.next()
            timer.wait()
            if args.wall_stamps:
                ns_stamp = time.time_ns()
            else:
                ns_stamp = int(round(k * period * 1e9))
            sec, nsec = divmod(ns_stamp, 1_000_000_000)
            x = math.sin(2 * math.pi * 0.5 * k * period)
            if args.clock:
                c = Clock()
                c.clock.sec, c.clock.nanosec = sec, nsec
                pubs['clock'].publish(c)
            for key, name, value in (('piston', 'piston', 0.1 * x), ('spool', 'spool', x)):
                m = JointState()
                m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                m.name = [name]
                m.position = [value]
                pubs[key].publish(m)
            fp = FluidPressure()
            fp.header.stamp.sec, fp.header.stamp.nanosec = sec, nsec
            fp.fluid_pressure = 1e6 * x
            pubs['lp'].publish(fp)
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            m.name = ['valve']
            m.effort = [float(k)]
            pubs['cmd'].publish(m)
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            m.name = state_names
            m.position = [float(k) + i for i in range(len(state_names))]
            pubs['state'].publish(m)
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            m.name = truth_names
            m.position = [float(k)] * len(truth_names)
            pubs['truth'].publish(m)
            for key in counts:
                counts[key] += 1

    th = threading.Thread(target=loop)
    th.start()
    th.join()
    # Let RELIABLE repair finish before exiting: a lagging subscriber (the
    # recorder) otherwise loses the samples still unacknowledged here.
    from rclpy.duration import Duration
    acked = all(p.wait_for_all_acked(Duration(seconds=5.0)) for p in pubs.values())
    if not acked:
        print('not every sample was acknowledged within 5 s', file=sys.stderr)
    print('published ' + ' '.join(f'{k}={v}' for k, v in counts.items()), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
