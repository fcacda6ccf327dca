# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Republish a recorded bag with its original timing: ``ros2 run eha_control replay_node``.

(``eha replay-observer`` is the other reader of bags in time order: it re-runs the
observer offline, analysis/replay.py.)

``ros2 run eha_control replay_node --ros-args -p bag:=BAG [-p speed:=2.0] [-p clock:=true]``

Node parameters (all optional except ``bag``):

* ``bag`` (string): bag directory or ``.mcap`` file (an unclosed bag is fine).
* ``speed`` (double, 1.0): 2.0 plays twice as fast (``rate`` until the next release;
  a rate is in Hz everywhere else).
* ``timing`` (``receive`` | ``stamp``, ``receive``): pace by the recorded receive
  (MCAP log) times, as ``ros2 bag play`` does, or by the header stamps.
* ``clock`` (bool, false): publish ``/clock`` once per distinct time step, i.e.
  at the message rate (1 kHz for a 1 kHz bag), not at a fixed 40 Hz; its value
  is the header stamp of the messages about to be published (the sim time a
  ``use_sim_time`` controller expects).  A recorded ``/clock`` is never replayed.
* ``topics`` (string array, all): topics to publish, by their names in the bag,
  e.g. only the measurements ``['/eha/piston', '/eha/load_pressure',
  '/eha/spool']`` to run a controller against them.
* ``publish_commands`` (bool, false): see below.

Where it publishes: every topic goes out relative to the node's namespace,
``/replay`` unless ``-r __ns:=...`` moves it: the bag's ``/eha/piston``
becomes ``/replay/piston``, ``/diagnostics`` becomes ``/replay/diagnostics``,
so a replay on the lab network never lands on the live names by default.
A recorded valve command (``valve_command`` in any namespace, an ``io.*``
``Float64MultiArray`` command and its stamp) is never published unless
``publish_commands:=true``: wherever it lands, a driver may listen.  Replayed
into the live namespace (``-r __ns:=/eha``, to drive a controller from
recorded measurements), the controller's state and ``/diagnostics`` are left
out too.
* ``wait_for_subscribers`` (double, 0.0): wait up to this many seconds for a
  subscriber on every published topic before starting.

Payloads are published as the recorded bytes (no deserialisation).  Timing
comes from a dedicated thread that sleeps to absolute deadlines; the node
exits when the bag is done, logging how late the messages were published.
"""

import sys
import threading
import time
from typing import Iterator, Optional, Sequence, Tuple

from eha_control import contract
from eha_control.nodes.common import allowed_msg_class
from eha_control.analysis.stats import rank_percentile
from eha_control.bag.cdr import encode_clock, stamp_of

STAMPED = {contract.JOINT_STATE, contract.FLUID_PRESSURE, contract.DIAGNOSTIC_ARRAY}


def iter_raw(path) -> Iterator[Tuple[str, str, int, bytes]]:
    """Yield ``(topic, msgtype, log_time_ns, payload)`` in receive order."""
    from mcap.exceptions import EndOfFile
    from mcap.reader import make_reader, NonSeekingReader

    from eha_control.bag.reader import bag_files, BagError

    files, _ = bag_files(path)
    for f in files:
        with open(f, 'rb') as fh:
            try:
                reader = make_reader(fh)
                summary = reader.get_summary()
            except Exception:  # noqa: BLE001 - no summary: an unclosed file
                summary = None
            fh.seek(0)
            if summary is not None and summary.chunk_indexes:
                it = make_reader(fh).iter_messages(log_time_order=True)
            else:
                it = NonSeekingReader(fh).iter_messages(log_time_order=False)
            try:
                for schema, channel, msg in it:
                    yield channel.topic, schema.name if schema else '', msg.log_time, msg.data
            except EndOfFile:
                pass
            except Exception as exc:  # noqa: BLE001
                raise BagError(f'{f}: {exc}') from None


REPLAY_NAMESPACE = '/replay'
# what a controller publishes, relative to the bag's namespace
CONTROLLER_OUTPUTS = {contract.VALVE_COMMAND, contract.CONTROLLER_STATE,
                      contract.DIAGNOSTICS.lstrip('/')}


def is_command(topic: str, msg_type: str) -> bool:
    """Say whether a recorded topic is a valve command (the contract's, or an io.* one)."""
    name = topic.rstrip('/').rsplit('/', 1)[-1]
    return name == contract.VALVE_COMMAND or msg_type == 'std_msgs/msg/Float64MultiArray' or (
        name == 'stamp' and msg_type == 'std_msgs/msg/Header')


def relative(topic: str, bag_namespace: str) -> str:
    """Return a bag topic's name relative to the bag's namespace (or to the root)."""
    prefix = bag_namespace.rstrip('/') + '/'
    return topic[len(prefix):] if topic.startswith(prefix) else topic.lstrip('/')


class Replayer:
    """Publish a bag's messages from a thread, paced by receive time or stamp."""

    def __init__(self, node, bag: str, speed: float = 1.0, timing: str = 'receive',
                 clock: bool = False, topics: Sequence[str] = (),
                 publish_commands: bool = False):
        if not speed > 0:
            raise ValueError(f'speed must be > 0, got {speed}')
        if timing not in ('receive', 'stamp'):
            raise ValueError(f"timing must be 'receive' or 'stamp', got {timing!r}")
        from eha_control.bag.reader import read_run
        self.node = node
        self.bag = bag
        self.speed = speed
        self.timing = timing
        self.clock = clock
        run = read_run(bag)              # types and counts (fast), before publishing
        info = run.info
        wanted = set(topics) if topics else set(info.topics)
        wanted.discard(contract.CLOCK)
        unknown = wanted - set(info.topics)
        if unknown:
            raise ValueError(f'topics not in the bag: {sorted(unknown)}')
        self.pubs = {}
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.withheld = []
        for t in sorted(wanted):
            name = relative(t, run.namespace)
            live = node.resolve_topic_name(name) == t
            output = relative(t, run.namespace) in CONTROLLER_OUTPUTS
            if not publish_commands and (is_command(t, info.topics[t]) or live and output):
                # a command by what it is, in any namespace (a bag of /rig3 replayed
                # into /eha would drive the live valve); other outputs on live names
                self.withheld.append(t)
                continue
            self.pubs[t] = node.create_publisher(allowed_msg_class(info.topics[t], t), name, qos)
        self.clock_pub = None
        if clock:
            self.clock_pub = node.create_publisher(allowed_msg_class(contract.CLOCK_TYPE),
                                                   contract.CLOCK, qos)
        self.published = 0
        self.clock_published = 0
        self.late = []
        self.first_publish = self.last_publish = None    # monotonic, sender side
        self.schedule = 0.0          # seconds the bag's timing asks for, at ``speed``
        self.done = threading.Event()
        self.error: Optional[BaseException] = None

    def wait_for_subscribers(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(p.get_subscription_count() > 0 for p in self.pubs.values()):
                return True
            time.sleep(0.02)
        return False

    def run(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # noqa: BLE001 - reported by main
            self.error = exc
        finally:
            self.done.set()

    def _run(self) -> None:
        from eha_control.nodes.rt import LoopTimer
        timer = LoopTimer()
        start_wall = None
        start_bag = None
        last_clock = None
        for topic, msgtype, log_ns, data in iter_raw(self.bag):
            pub = self.pubs.get(topic)
            if pub is None:
                continue
            stamp = stamp_of(data) if msgtype in STAMPED and len(data) >= 12 else log_ns
            when = log_ns if self.timing == 'receive' else stamp
            if start_wall is None:
                start_wall, start_bag = timer.at(time.monotonic()), when
                # the deadlines count from here, so the span does too: the
                # first publish itself may be late on a loaded machine
                self.first_publish = start_wall
            timer.at(start_wall + (when - start_bag) * 1e-9 / self.speed)
            late = timer.wait()
            if late > 1e-3:
                self.late.append(late)
            self.schedule = timer.deadline - start_wall
            if self.clock_pub is not None and stamp != last_clock:
                self.clock_pub.publish(encode_clock(stamp))
                self.clock_published += 1
                last_clock = stamp
            pub.publish(bytes(data))
            self.last_publish = time.monotonic()
            self.published += 1


def _exit_line(rep) -> None:
    """Print what was published and how late, on stderr."""
    late = rep.late
    p99 = rank_percentile(late, 99.0) if late else 0.0
    span = (rep.last_publish - rep.first_publish) if rep.first_publish is not None else 0.0
    print(f'replay_node: published {rep.published} messages and {rep.clock_published} '
          f'/clock in {span:.6f} s (schedule {rep.schedule:.6f} s); {len(late)} more '
          f'than 1 ms behind schedule (p99 of those {p99 * 1e3:.3f} ms)',
          file=sys.stderr, flush=True)


def main(args=None) -> int:
    """Entry point of ``replay_node``."""
    import rclpy
    from rclpy.parameter import Parameter

    from eha_control.control.params import validate
    from eha_control.nodes import parameters
    from eha_control.nodes.settings import REPLAY_SPEC

    rclpy.init(args=args)
    node = rclpy.create_node('replay_node', namespace=REPLAY_NAMESPACE,
                             automatically_declare_parameters_from_overrides=True,
                             allow_undeclared_parameters=True)   # refuse_unknown
    log = node.get_logger()
    try:
        for name in parameters.declare(node, REPLAY_SPEC):
            if name != 'topics':          # a string array: declared below
                log.warning(f'parameter {name} is not a parameter of replay_node: ignored')
        p = validate(parameters.current(node, REPLAY_SPEC), REPLAY_SPEC)
        topics = node.declare_parameter('topics', Parameter.Type.STRING_ARRAY).value or []
        parameters.refuse_unknown(node)
        rep = Replayer(node, p['bag'], float(p['speed']), p['timing'], bool(p['clock']),
                       list(topics), p['publish_commands'])
    except Exception as exc:  # noqa: BLE001 - BagError, ValueError: report and exit
        log.error(str(exc))
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    if p['wait_for_subscribers'] > 0 and not rep.wait_for_subscribers(
            float(p['wait_for_subscribers'])):
        log.warning('not every topic has a subscriber; replaying anyway')
    if rep.withheld:
        log.warning(f'not publishing {", ".join(rep.withheld)}: the controller\'s outputs on '
                    'their live names would command the valve (publish_commands:=true does)')
    log.info(f'replaying {p["bag"]} ({len(rep.pubs)} topics) under '
             f'{node.get_namespace()} at {rep.speed}x, '
             f'timing by {rep.timing}' + (', publishing /clock' if rep.clock else ''))
    th = threading.Thread(target=rep.run, daemon=True)
    th.start()
    try:
        while not rep.done.wait(0.1) and rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0)
    except KeyboardInterrupt:
        pass
    code = 0
    if rep.error is not None:
        log.error(f'replay failed: {rep.error}')
        code = 1
    _exit_line(rep)
    for pub in rep.pubs.values():
        from rclpy.duration import Duration
        pub.wait_for_all_acked(Duration(seconds=2.0))
    node.destroy_node()
    rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
