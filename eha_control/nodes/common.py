# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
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
from typing import List

from builtin_interfaces.msg import Time
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from sensor_msgs.msg import FluidPressure, JointState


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
