# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A DDS probe process: does a publisher here find a subscriber there, and what arrives.

``python ddsprobe.py pub --count N --timeout T``: waits up to T s for a
subscriber of ``/eha_probe``, then publishes N messages about 1 ms apart
(RELIABLE, KEEP_ALL) and waits until they are acknowledged.
``python ddsprobe.py sub --count N --timeout T``: counts what arrives, until N
or T s.  Each prints one JSON line: matched / discovery_s / sent, or received.
"""

import argparse
import json
import os
import threading
import time


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument('role', choices=('pub', 'sub'))
    p.add_argument('--count', type=int, default=100)
    p.add_argument('--timeout', type=float, default=30.0)
    args = p.parse_args()

    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import UInt32

    qos = QoSProfile(depth=args.count, history=HistoryPolicy.KEEP_ALL,
                     reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = rclpy.create_node(f'eha_probe_{args.role}')
    start = time.monotonic()
    end = start + args.timeout
    try:
        if args.role == 'pub':
            pub = node.create_publisher(UInt32, '/eha_probe', qos)
            while pub.get_subscription_count() == 0 and time.monotonic() < end:
                time.sleep(0.02)
            matched = pub.get_subscription_count() > 0
            out = {'role': 'pub', 'matched': matched,
                   'discovery_s': time.monotonic() - start if matched else None, 'sent': 0}
            if matched:
                time.sleep(0.5)        # the subscriber's side of the match completes too
                for k in range(args.count):
                    pub.publish(UInt32(data=k))
                    out['sent'] += 1
                    time.sleep(1e-3)
                out['acked'] = pub.wait_for_all_acked(
                    Duration(seconds=max(end - time.monotonic(), 1.0)))
        else:
            got = []
            node.create_subscription(UInt32, '/eha_probe', lambda m: got.append(m.data), qos)
            while len(got) < args.count and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            out = {'role': 'sub', 'received': len(got), 'distinct': len(set(got))}
        # the answer first: tearing down a participant with unreachable static
        # peers has hung past the test's timeout (seen once in CI)
        print(json.dumps(out), flush=True)
    finally:
        stop = threading.Timer(10.0, os._exit, (0,))
        stop.daemon = True      # exits with the process when the teardown returns
        stop.start()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
