# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Record the topic contract to a rosbag2 MCAP bag: ``ros2 run eha_control recorder_node``.

Node parameters (all optional except ``bag``):

* ``bag`` (string, required): output bag directory; must not exist.
* the contract topics are relative names in the node's namespace (``/eha``
  unless ``-r __ns:=/rig3`` moves it).
* ``metadata_json`` (string, ``{}``): the run's parameters (gains, rig, scenario),
  stored in the bag's metadata with the package version added.
* ``record_clock`` (bool, true): also record ``/clock``.
* ``extra_topics`` (string array, none): more topics to record, any type
  (a load cell, oil temperature, ...); relative names are in the node's namespace.
  Each is subscribed once a publisher of it appears, with the type the graph
  reports, and recorded raw like the contract's.
Every parameter is checked before the bag directory is made: a bad one is one
log line naming it, its value and the rule, exit 2, and no directory.

* ``queue_depth`` (int, 1000): depth of each subscription (1 s at 1 kHz).
* ``chunk_bytes`` (int, 65536) and ``chunk_seconds`` (double, 0.1): the chunk
  policy; a SIGKILL loses at most the open chunk, i.e. at most
  ``chunk_seconds`` + ``flush_period`` of data (and never more than
  ``chunk_bytes``), plus whatever DDS had delivered but the node not yet taken.
* ``flush_period`` (double, 0.05): timer that closes a stale chunk when no
  message arrives.
* ``keep_free_bytes`` (int, 262144): stop recording, as on a full disk, when
  less than this is free on the bag's file system (checked at every chunk), so
  the run's logs on the same disk can still be written; 0: only a real ENOSPC.

A full disk (ENOSPC) or any other error writing the bag stops the recording:
the bag is closed with every message received before the fault (the writer
keeps a reserve for the last chunk, the summary and ``metadata.yaml``, see
bag/writer.py), one ERROR line names the bag and the error, the same text goes
to ``/diagnostics`` (level ERROR, name ``eha_control: recorder_node``: the
recorder publishes only then) and the node exits with 1.

Subscriptions take serialised bytes (``raw=True``); each is written as it
arrives with the middleware's receive time (system clock, ns) as the MCAP log
time.  QoS follows the publishers, as ``ros2 bag record`` does: a topic is
subscribed RELIABLE until the graph shows a publisher offering BEST_EFFORT
(a driver with sensor-data QoS), then BEST_EFFORT (a reliable subscription
would never match it and record nothing); TRANSIENT_LOCAL if every publisher
offers it.  The graph is read every ``graph_period`` s (0.1).  A topic enters
the bag when its first publisher is seen, with the QoS each publisher offers
as ``offered_qos_profiles`` (history and depth are not visible through
discovery: UNKNOWN and 0, as ``ros2 bag`` records them); a topic nobody
published is not in the bag.  SIGINT and SIGTERM close the bag (summary,
footer, ``metadata.yaml``).

Scheduling: the recorder runs below the loop, at normal scheduling
(SCHED_OTHER, nice 0) whatever it inherited: started under ``chrt -f`` (or by a
launcher at SCHED_FIFO) it returns to SCHED_OTHER before rclpy starts its
middleware threads, which inherit it, and says so.  Every SCHED_FIFO loop
thread then preempts it on its core; a lower nice or SCHED_IDLE would buy
nothing against the loop and lose against the machine's other normal load
(at nice 10 it fell behind a busy core, SCHED_IDLE never runs while a core is
busy).  It catches up from its queues: ``queue_depth`` 1000 per topic, as
deep as the contract publishers' KEEP_LAST 1000, i.e. 1 s at 1 kHz before a
sample is lost (and counted); KEEP_LAST, not KEEP_ALL, so a recorder that falls
behind never blocks a publisher: the loop never waits for it.

Losses are counted from gaps in each topic's ``publication_sequence_number``
(one publisher per topic assumed; best effort loses messages by design, and
they are counted the same way) and stored with the per-topic counts and the
reliability each topic was recorded with in
``custom_data['eha_control.recorder']``; the closing log line repeats them.
"""

import json
import os
from pathlib import Path
import shutil
import socket
import sys
import time
from typing import Optional

from eha_control import __version__, contract
from eha_control.bag.reader import RECORDER_STATS_KEY
from eha_control.bag.writer import BagWriteError, BagWriter
from eha_control.bag.writer import qos_from_rclpy
from eha_control.nodes.common import allowed_msg_class
from eha_control.nodes.rt import middleware_threads, normal_scheduling, PolledSubscriptions
from eha_control.control.params import ParameterError

TOPICS = (
    (contract.PISTON, contract.JOINT_STATE),
    (contract.LOAD_PRESSURE, contract.FLUID_PRESSURE),
    (contract.PRESSURE_A, contract.FLUID_PRESSURE),
    (contract.PRESSURE_B, contract.FLUID_PRESSURE),
    (contract.SUPPLY_PRESSURE, contract.FLUID_PRESSURE),
    (contract.SPOOL, contract.JOINT_STATE),
    (contract.VALVE_COMMAND, contract.JOINT_STATE),
    (contract.CONTROLLER_STATE, contract.JOINT_STATE),
    (contract.SIM_TRUTH, contract.JOINT_STATE),
    (contract.DIAGNOSTICS, contract.DIAGNOSTIC_ARRAY),
)


def _msg_class(msgtype: str):
    pkg, _, name = msgtype.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(module, name)


def _msgdef(msgtype: str):
    """
    Return None if the Jazzy typestore knows ``msgtype``, else its ``.msg`` text.

    The text comes from the package's share directory (ament index); a type
    found nowhere raises ValueError.
    """
    from eha_control.bag.writer import typestore
    if msgtype in typestore().types:
        return None
    pkg, _, name = msgtype.split('/')
    try:
        from ament_index_python.packages import get_package_share_directory
        return (Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg').read_text()
    except Exception:  # noqa: BLE001 - not installed, no ament index: one reason
        raise ValueError(f'type {msgtype}: no message definition (not in the Jazzy '
                         f'typestore, no share/{pkg}/msg/{name}.msg)') from None


def check_extra_topics(value) -> list:
    """Return ``extra_topics`` as a list of names; refuse anything else."""
    if value is None:
        return []
    if not isinstance(value, (list, tuple)) or not all(isinstance(t, str) for t in value):
        raise ParameterError('extra_topics', value, 'must be a list of topic names')
    for t in value:
        if not t or any(c.isspace() for c in t) or t.endswith('/') or '//' in t:
            raise ParameterError('extra_topics', t, 'must be a topic name (no spaces, '
                                 'no empty or trailing /)')
    return list(value)


def adapted_qos(infos, depth: int):
    """
    Return the subscription QoS for these publishers (as ``ros2 bag record`` chooses).

    BEST_EFFORT if any publisher offers best effort, else RELIABLE;
    TRANSIENT_LOCAL if every publisher offers it, else VOLATILE.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
    latched = bool(infos) and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def run_metadata(user_json: str, namespace: str) -> dict:
    """Merge the caller's JSON with what the recorder knows about the run."""
    try:
        meta = json.loads(user_json) if user_json.strip() else {}
    except json.JSONDecodeError as exc:
        raise ValueError(f'metadata_json is not valid JSON: {exc}') from None
    if not isinstance(meta, dict):
        meta = {'value': meta}
    meta.setdefault('package', {'name': 'eha_control', 'version': __version__})
    meta['recorder'] = {
        'namespace': namespace, 'host': socket.gethostname(),
        'started_unix_ns': time.time_ns(), 'pid': os.getpid(),
        'ros_domain_id': os.environ.get('ROS_DOMAIN_ID', '0'),
        'rmw': os.environ.get('RMW_IMPLEMENTATION', ''),
    }
    return meta


class Recorder:
    """The rclpy part: subscriptions that hand bytes to a :class:`BagWriter`."""

    def __init__(self, node):
        self.node = node
        from eha_control.control.params import validate
        from eha_control.nodes import parameters
        from eha_control.nodes.settings import RECORDER_SPEC
        # every check before the bag directory exists: a refusal leaves nothing
        for name in parameters.declare(node, RECORDER_SPEC):
            if name != 'extra_topics':          # a string array: declared below
                node.get_logger().warning(f'parameter {name} is not a parameter of '
                                          'recorder_node: ignored')
        p = validate(parameters.current(node, RECORDER_SPEC), RECORDER_SPEC)
        from rclpy.exceptions import ParameterUninitializedException
        from rclpy.parameter import Parameter
        node.declare_parameter('extra_topics', Parameter.Type.STRING_ARRAY)
        try:
            p['extra_topics'] = node.get_parameter('extra_topics').value
        except ParameterUninitializedException:
            p['extra_topics'] = []
        parameters.refuse_unknown(node)
        p['extra_topics'] = check_extra_topics(p['extra_topics'])
        meta = run_metadata(p['metadata_json'], node.get_namespace())
        self.writer = BagWriter(p['bag'], metadata=meta, chunk_bytes=int(p['chunk_bytes']),
                                chunk_seconds=float(p['chunk_seconds']),
                                keep_free=int(p['keep_free_bytes']))
        self.path = self.writer.path
        try:
            self._subscribe(node, p)
        except Exception:
            # nothing was recorded: do not leave an empty bag behind
            self.writer.close()
            shutil.rmtree(self.writer.path, ignore_errors=True)
            raise

    def _subscribe(self, node, p: dict) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        self.depth = int(p['queue_depth'])
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        full_name = node.resolve_topic_name        # relative: in the node's namespace
        topics = [(full_name(t), typ) for t, typ in TOPICS]
        if p['record_clock']:
            topics.append((contract.CLOCK, contract.CLOCK_TYPE))
        known = {full for full, _ in topics}
        # extra topics: type and QoS from the graph once a publisher appears
        self.extra = []
        for extra in p['extra_topics']:
            full = full_name(extra)       # relative: in the node's namespace
            if full not in known and full not in self.extra:
                self.extra.append(full)
        self.last_seq = {}
        self.drops = {}
        self.types = dict(topics)
        self.msgdefs = {}      # topic -> .msg text, for a type the typestore lacks
        self.qos = {}          # topic -> the QoSProfile it is subscribed with
        self.index = {}        # topic -> its index in self.polled
        # the messages are taken by the main loop from one reused wait set, in
        # batches (nodes/rt.py): an executor callback per message would cost a few
        # hundred microseconds of Python each, at 8 kHz of messages
        self.polled = PolledSubscriptions(node)
        self.callbacks = []
        for full, typ in topics:
            self._open(full, typ, qos)
        self.subs = self.polled.subs
        self.pub_diag = node.create_publisher(DiagnosticArray, contract.DIAGNOSTICS, 10)
        self.timer = node.create_timer(float(p['flush_period']), self.writer.flush_if_stale)
        # say once per topic when a publisher is matched: a launcher can wait for
        # "matched <topic>" before it starts the loop (eha demo does)
        self.unmatched = [full for full, _ in topics] + list(self.extra)
        self.graph_timer = node.create_timer(float(p['graph_period']), self._watch_graph)
        node.get_logger().info(f'recording {len(topics) + len(self.extra)} topics under '
                               f'{node.get_namespace()} '
                               f'to {self.path}')

    def _open(self, topic: str, msgtype: str, qos) -> None:
        self.qos[topic] = qos
        if topic in self.index:
            self.polled.replace(self.index[topic], _msg_class(msgtype), topic, qos, raw=True)
            return
        self.index[topic] = self.polled.add(_msg_class(msgtype), topic, qos, raw=True)
        self.callbacks.append(self._callback(topic))

    def _publishers(self, topic: str) -> list:
        """Return the graph's publishers of ``topic``, except this node's own."""
        me = (self.node.get_name(), self.node.get_namespace())
        return [i for i in self.node.get_publishers_info_by_topic(topic)
                if (i.node_name, i.node_namespace) != me]

    def _watch_graph(self) -> None:
        """Subscribe extra topics, adapt QoS to the publishers, register seen topics."""
        from rclpy.qos import ReliabilityPolicy
        for topic in list(self.types) + [t for t in self.extra if t not in self.types]:
            infos = self._publishers(topic)
            if not infos:
                continue
            if topic not in self.types:
                typ = infos[0].topic_type
                try:
                    allowed_msg_class(typ, topic)   # a module named by the graph: listed only
                    msgdef = _msgdef(typ)
                except (ImportError, AttributeError, ValueError) as exc:
                    self.node.get_logger().error(f'{topic}: not recorded: {exc}')
                    self.extra.remove(topic)
                    self.unmatched.remove(topic)
                    continue
                self.types[topic] = typ
                self.msgdefs[topic] = msgdef
                self._open(topic, typ, adapted_qos(infos, self.depth))
                self.subs = self.polled.subs
            else:
                want = adapted_qos(infos, self.depth)
                have = self.qos[topic]
                if (want.reliability, want.durability) != (have.reliability, have.durability):
                    self.poll(0.0)      # what the old subscription holds, first
                    self._open(topic, self.types[topic], want)
                    rel = 'best effort' if want.reliability == ReliabilityPolicy.BEST_EFFORT \
                        else 'reliable'
                    self.node.get_logger().info(f'{topic}: subscribed {rel}, as its '
                                                'publishers offer')
            self._register(topic, infos)
        for topic in list(self.unmatched):
            if topic in self.index and self.subs[self.index[topic]].get_publisher_count() > (
                    1 if topic == contract.DIAGNOSTICS else 0):
                self.node.get_logger().info(f'matched {topic}')
                self.unmatched.remove(topic)

    def _register(self, topic: str, infos=None) -> None:
        """Add ``topic`` to the bag with what its publishers offer (once)."""
        if self.writer.has_topic(topic):
            return
        if infos is None:
            infos = self._publishers(topic)
        offered = [qos_from_rclpy(i.qos_profile) for i in infos]
        self.writer.add_topic(topic, self.types[topic], offered,
                              msgdef=self.msgdefs.get(topic))

    def poll(self, timeout: float) -> int:
        """Write every message that arrived within ``timeout`` s; return how many."""
        batch = self.polled.wait(timeout, info=True)
        callbacks = self.callbacks
        for i, data, info in batch:
            callbacks[i](data, info)
        return len(batch)

    def _callback(self, topic: str):
        write = self.writer.write
        last_seq = self.last_seq
        drops = self.drops
        drops[topic] = 0
        registered = []

        def cb(data, info=None):
            if not registered:      # a message before the graph showed its publisher
                self._register(topic)
                registered.append(True)
            t = None
            if info:
                t = info.get('received_timestamp')
                seq = info.get('publication_sequence_number')
                if seq:
                    prev = last_seq.get(topic)
                    if prev is not None and seq > prev + 1:
                        drops[topic] += seq - prev - 1
                    last_seq[topic] = seq
            write(topic, t or time.time_ns(), data)
        return cb

    def close(self, fault: Exception = None) -> dict:
        """
        Close the bag (with counts and drops in its custom_data); return the stats.

        ``fault``: why the recording stopped early (stored as ``error``).
        Raises :class:`BagWriteError` if the bag could not be finished.
        """
        from rclpy.qos import ReliabilityPolicy
        stats = {'counts': self._counts(), 'drops': dict(self.drops),
                 'reliability': {t: 'best_effort' if q.reliability == ReliabilityPolicy.BEST_EFFORT
                                 else 'reliable' for t, q in self.qos.items()},
                 'stopped_unix_ns': time.time_ns()}
        if fault is not None:
            stats['error'] = str(fault)
        self.writer.set_custom_data(RECORDER_STATS_KEY, json.dumps(stats, sort_keys=True))
        self.writer.close()
        stats['counts'] = self._counts()   # a chunk that did not fit is not counted
        return stats

    def _counts(self) -> dict:
        """Return the messages written per subscribed topic (0: never published)."""
        return {t: self.writer.counts.get(t, 0) for t in self.index}

    def report_error(self, message: str) -> None:
        """Say ``message`` on /diagnostics at level ERROR (and wait for it to be taken)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        from rclpy.duration import Duration
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name='eha_control: recorder_node',
                                  message=message, hardware_id='eha',
                                  values=[KeyValue(key='bag', value=str(self.path))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub_diag.publish(msg)
        self.pub_diag.wait_for_all_acked(Duration(seconds=0.5))


def below_the_loop() -> str:
    """Return to SCHED_OTHER if started at a realtime policy; return what was done ('')."""
    try:
        policy = os.sched_getscheduler(0)
    except (OSError, AttributeError):
        return ''
    if policy not in (os.SCHED_FIFO, os.SCHED_RR):
        return ''
    normal_scheduling()
    for tid in middleware_threads():   # started at import (numpy's BLAS pool): inherited it
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass                        # a thread that ended meanwhile
    return ('started at a realtime policy: now SCHED_OTHER, below the loop'
            if os.sched_getscheduler(0) == os.SCHED_OTHER else '')


def main(args=None) -> int:
    """Entry point of ``recorder_node``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    lowered = below_the_loop()        # before rclpy.init: the DDS threads inherit it
    rclpy.init(args=args)
    node = rclpy.create_node('recorder_node', namespace=contract.DEFAULT_NAMESPACE,
                             automatically_declare_parameters_from_overrides=True,
                             allow_undeclared_parameters=True)   # refuse_unknown
    if lowered:
        node.get_logger().info(lowered)
    try:
        rec = Recorder(node)
    except (ValueError, FileExistsError, BagWriteError) as exc:
        node.get_logger().error(str(exc))
        node.destroy_node()
        rclpy.try_shutdown()
        return 1 if isinstance(exc, BagWriteError) else 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    fault = None
    try:
        while rclpy.ok():
            rec.poll(0.02)
            executor.spin_once(timeout_sec=0.0)   # the flush and match timers
    except BagWriteError as exc:               # disk full, I/O error: stop, keep the data
        fault = exc
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 - a signal shut the context down mid-wait
        if rclpy.ok():
            raise
    finally:
        closed = _close(node, rec, fault)
        executor.shutdown(timeout_sec=0.1) if hasattr(executor, 'shutdown') else None
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if fault is None and closed is None else 1


def _close(node, rec, fault) -> Optional[BagWriteError]:
    """Close the bag and say how (one line, also on /rosout); return the close's own error."""
    try:
        stats, closed = rec.close(fault), None
    except BagWriteError as exc:
        stats, closed = None, exc
    if fault is None and closed is None:
        _say(f'recorder_node: closed {rec.path} with {sum(stats["counts"].values())} '
             'messages: ' + ', '.join(f'{t}={n}' for t, n in stats['counts'].items())
             + f'; drops (publication sequence gaps): {sum(stats["drops"].values())} '
             + json.dumps({t: d for t, d in stats['drops'].items() if d}))
        return None
    if closed is None:
        lost = rec.writer.dropped
        line = (f'{fault}; recording stopped, the bag is closed with the '
                f'{sum(stats["counts"].values())} messages received before '
                '(metadata.yaml written)' + (
                    f'; the last {lost} did not fit and are lost' if lost else ''))
    else:
        line = f'{fault}; {closed}' if fault is not None else str(closed)
    node.get_logger().error(line)
    try:
        rec.report_error(line)
    except Exception:  # noqa: BLE001 - the context may be going down (a signal)
        pass
    return closed


def _say(line: str) -> None:
    """Print a line on stderr; a full disk under the log must not raise here."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        pass


if __name__ == '__main__':
    sys.exit(main())
