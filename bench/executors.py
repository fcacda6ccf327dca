# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
What taking a measurement costs the loop thread: rt.py's wait set against rclpy's executors.

nodes/rt.py takes the measurements with ``_rclpy.WaitSet``, the binding every
rclpy executor uses, because the public executors cost a few hundred
microseconds per callback.  This measures it again, each in a process of its
own: a publisher sends three JointState topics at 1 kHz; a subscriber takes
them for 9 s with (a) rt.PolledSubscriptions, (b) SingleThreadedExecutor,
(c) rclpy.experimental EventsExecutor, and prints its CPU time per message.

    python bench/executors.py          # docs/benchmarks.md has the figures
"""

import os
import random
import resource
import subprocess
import sys
import time

KINDS = ('waitset', 'single', 'events')


def publish() -> None:
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    pubs = [node.create_publisher(JointState, f'/bench/t{i}', 100) for i in range(3)]
    time.sleep(2.0)
    end, k = time.monotonic() + 12.0, 0
    while time.monotonic() < end:
        for p in pubs:
            p.publish(JointState(name=['x'], position=[float(k)]))
        k += 1
        time.sleep(0.001)


def subscribe(kind: str) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from eha_control.nodes.rt import PolledSubscriptions
    rclpy.init()
    node = rclpy.create_node('bench_subscriber')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    count = [0]
    if kind == 'waitset':
        polled = PolledSubscriptions(node)
        for i in range(3):
            polled.add(JointState, f'/bench/t{i}', qos)

        def take():
            count[0] += len(polled.wait(0.01))
    else:
        for i in range(3):
            node.create_subscription(JointState, f'/bench/t{i}',
                                     lambda m: count.__setitem__(0, count[0] + 1), qos)
        if kind == 'events':
            from rclpy.experimental.events_executor import EventsExecutor
            executor = EventsExecutor()
        else:
            from rclpy.executors import SingleThreadedExecutor
            executor = SingleThreadedExecutor()
        executor.add_node(node)

        def take():
            executor.spin_once(timeout_sec=0.01)
    end, started = time.monotonic() + 11.0, None
    while time.monotonic() < end:
        take()
        if count[0] and started is None:
            started = (resource.getrusage(resource.RUSAGE_SELF), count[0])
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    r0, c0 = started
    cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    n = count[0] - c0
    print(f'{kind:8} {n} messages, {1e6 * cpu / max(n, 1):.0f} us of CPU per message')


def main() -> int:
    if len(sys.argv) == 3:
        publish() if sys.argv[1] == 'publish' else subscribe(sys.argv[2])
        return 0
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.randint(150, 200)))
    for kind in KINDS:
        pub = subprocess.Popen([sys.executable, __file__, 'publish', '-'], env=env)
        subprocess.run([sys.executable, __file__, 'subscribe', kind], env=env, check=True)
        pub.wait(30)
    return 0


if __name__ == '__main__':
    sys.exit(main())
