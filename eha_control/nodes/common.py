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
Shared rclpy helpers of the nodes: contract QoS, message builders, stamps.

QoS of the contract:

* publishers: RELIABLE, VOLATILE, KEEP_LAST 1000 (one second at 1 kHz), so a
  reliable recorder that stalls briefly loses nothing inside the publisher;
* the controller subscribes BEST_EFFORT, KEEP_LAST 10: it connects to reliable
  and best-effort drivers alike and never waits for a retransmission;
* the simulated rig subscribes to the command BEST_EFFORT: a dead reliable reader
  would block the controller's publisher (see COMMAND_SUB_QOS).
"""

import importlib
import math
import re
from typing import Callable, List

from builtin_interfaces.msg import Time
from rclpy.exceptions import InvalidTopicNameException
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_topic_name import validate_topic_name
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from sensor_msgs.msg import FluidPressure, JointState

from eha_control import contract
from eha_control.control.params import ParameterError
from eha_control.deprecation import message

PUBLISH_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE,
                         history=HistoryPolicy.KEEP_LAST, depth=1000)
CONTROL_SUB_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST, depth=10)
# Best effort on purpose: a reliable reader that dies (a killed rig) keeps the
# controller's reliable writer waiting for acknowledgements until its history
# is full, and then publish() blocks (measured: the safe command stopped for
# seconds).  A lost command in lockstep is recovered: the rig re-sends the set.
COMMAND_SUB_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE,
                             history=HistoryPolicy.KEEP_LAST, depth=10)

# Setpoints: a latched publisher's last message reaches a subscriber that
# starts later (ros2 topic pub --qos-durability transient_local ...)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST, depth=1)


def to_stamp(t_ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def stamp_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def seconds_to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (rounded, so k * 1 ms stays exact)."""
    return int(round(t * 1e9))


def joint_state(t_ns: int, names, position=(), effort=(), frame_id: str = '') -> JointState:
    """Build a stamped JointState (the contract's vector message)."""
    msg = JointState()
    msg.header.stamp = to_stamp(t_ns)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.effort = [float(v) for v in effort]
    return msg


def fluid_pressure(t_ns: int, value: float) -> FluidPressure:
    """Build the stamped load-pressure message (P_L = P_A - P_B, Pa)."""
    msg = FluidPressure()
    msg.header.stamp = to_stamp(t_ns)
    msg.fluid_pressure = float(value)
    msg.variance = 0.0
    return msg


def joint_value(msg: JointState, name: str, field: str = 'position') -> float:
    """Return the named joint's value of ``field``; NaN if absent (never raises)."""
    values = getattr(msg, field)
    try:
        i = list(msg.name).index(name) if msg.name else 0
        return float(values[i])
    except (ValueError, IndexError):
        return math.nan


def check_namespace(namespace, name: str = 'namespace') -> str:
    """
    Return ``namespace`` if every contract topic under it is a valid ROS name.

    ``''`` (the default) means the node's own namespace.  Raise
    :class:`ParameterError` naming the parameter, the value and the rule
    otherwise (rclpy would raise deep inside create_publisher).
    """
    if not isinstance(namespace, str):
        raise ParameterError(name, namespace, 'must be a string (a ROS namespace such as /eha)')
    if namespace == '':
        return namespace
    for topic in (contract.PISTON, contract.VALVE_COMMAND):
        full = contract.topic(namespace, topic)
        # a relative name as the node expands it (in the root namespace)
        try:
            validate_topic_name(full)
            validate_full_topic_name(full if full.startswith(('/', '~')) else '/' + full)
        except (InvalidTopicNameException, ValueError) as exc:
            reason = str(exc).split(':', 1)[-1].strip().splitlines()[0].rstrip(':')
            raise ParameterError(name, namespace,
                                 f'must be a ROS namespace such as /eha ({reason})') from None
    return namespace


def contract_names(node, namespace: str) -> Callable[[str], str]:
    """
    Return ``name -> topic`` for the contract names a node uses.

    With ``namespace`` empty (the default) a contract name stays relative, so
    rcl resolves it in the node's namespace and ``-r __ns:=/rig3``, launch
    ``namespace=`` and remapping move it like any ROS topic.  The former
    ``namespace`` parameter, when set, puts the topics under it (absolute), as
    before, with a deprecation notice; private names (``~/x``) under the node's
    name there.
    """
    if not namespace:
        return lambda name: name
    node.get_logger().warning(message(
        f'parameter namespace={namespace!r}', f"'--ros-args -r __ns:={namespace}'"))
    # a private name (~/state) goes under the node's name there, as rcl would put it
    return lambda name: contract.topic(
        namespace, node.get_name() + name[1:] if name.startswith('~') else name)


def params_files(argv) -> List[str]:
    """Return the ``--params-file`` paths of a command line's ``--ros-args`` sections."""
    out, ros = [], False
    for i, arg in enumerate(argv):
        if arg == '--ros-args':
            ros = True
        elif arg == '--':
            ros = False
        elif ros and arg == '--params-file' and i + 1 < len(argv):
            out.append(argv[i + 1])
    return out


def check_number(name: str, value, low: float, integer: bool = False,
                 strict: bool = True) -> float:
    """
    Return ``value`` if it is a finite number > ``low`` (>= if not ``strict``).

    ``integer`` also requires an int.  Raise :class:`ParameterError` otherwise.
    """
    kind = 'an integer' if integer else 'a finite number'
    rule = f'must be {kind} {">" if strict else ">="} {low:g}'
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value) or (
            value <= low if strict else value < low):
        raise ParameterError(name, value, rule)
    return value


def former_parameter(node, old: str, new: str, value, kind):
    """
    Return ``old``'s value if it was set (logging that ``new`` replaces it), else ``value``.

    ``value`` is what the node read under ``new``; ``kind`` the rclpy parameter
    type of ``old``, declared without a default so that "not set" is visible.
    """
    former = node.declare_parameter(old, kind).value
    if former is None:
        return value
    node.get_logger().warning(message(f'parameter {old!r}', repr(new)))
    return former


# Message packages whose modules are imported by a name read from outside (a
# bag's schema, the ROS graph): anything else could name any Python module
ALLOWED_MSG_PACKAGES = ('sensor_msgs', 'std_msgs', 'diagnostic_msgs', 'builtin_interfaces',
                        'rosgraph_msgs', 'trajectory_msgs', 'geometry_msgs', 'control_msgs')
_MSG_TYPE = re.compile(r'^([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)$')


def allowed_msg_class(msgtype: str, topic: str = ''):
    """Return the class of ``pkg/msg/Name`` if ``pkg`` is allowed; ValueError otherwise."""
    where = f' (topic {topic})' if topic else ''
    m = _MSG_TYPE.match(str(msgtype))
    if not m:
        raise ValueError(f'message type {msgtype!r}{where} is not of the form pkg/msg/Name')
    pkg, name = m.groups()
    if pkg not in ALLOWED_MSG_PACKAGES:
        raise ValueError(f'message type {msgtype!r}{where} refused: package {pkg!r} is not '
                         f'one of the allowed {", ".join(ALLOWED_MSG_PACKAGES)}')
    module = importlib.import_module(f'{pkg}.msg')
    cls = getattr(module, name, None)
    if cls is None:
        raise ValueError(f'message type {msgtype!r}{where}: {pkg}.msg has no {name}')
    return cls
