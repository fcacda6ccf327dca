# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The input/output mapping: a driver's own dialect read as the contract's SI values.

``io.*`` parameters (control/spec.py) say, for each measurement, which topic,
message type, joint and interface carries it and how it scales to SI; and
where the command goes.  The default mapping is the native contract.  A rig
built on ros2_control connects without code::

    io.piston:  {topic: /joint_states, joint: cylinder, interface: position}
    io.spool:   {topic: /joint_states, joint: valve, interface: position}
    io.p_load:  {topic: /dynamic_joint_states, type: DynamicJointState,
                 joint: cylinder, interface: load_pressure}
    io.command: {topic: /valve_controller/commands, type: Float64MultiArray}

Several measurements on one topic share one subscription.  A
``DynamicJointState`` (control_msgs, not on PyPI: lab machines) is taken as raw
bytes and decoded by :func:`decode_dynamic_joint_state`, the way bag/cdr.py
decodes the contract's messages, so the decoding is tested without control_msgs.
"""

from dataclasses import dataclass
import math
import struct
from typing import Dict, List, Mapping, Tuple

from eha_control.bag import cdr
from eha_control.control.params import ALL_SPEC, ParameterError
from eha_control.control.supervisor import INPUTS

JOINT_FIELDS = ('position', 'velocity', 'effort')
CHAMBERS = ('p_a', 'p_b')       # io.chambers.combine: measured in place of p_load
DYNAMIC_JOINT_STATE = 'control_msgs/msg/DynamicJointState'


@dataclass(frozen=True)
class Input:
    """One measurement: where it arrives and how its raw value becomes SI."""

    key: str            # 'piston', 'p_load' or 'spool' (supervisor.INPUTS)
    topic: str
    type: str           # spec.INPUT_TYPES
    joint: str
    interface: str
    scale: float
    offset: float

    def read(self, msg) -> Tuple[int, float]:
        """Return (stamp ns, SI value) of a message (raw bytes for DynamicJointState)."""
        if self.type == 'DynamicJointState':
            stamp, values = decode_dynamic_joint_state(msg)
            joint = values.get(self.joint) if self.joint else next(iter(values.values()), None)
            raw = (joint or {}).get(self.interface, math.nan)
        else:
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            raw = msg.fluid_pressure if self.type == 'FluidPressure' else _joint(msg, self)
        return stamp, self.scale * float(raw) + self.offset


def _joint(msg, ch: Input) -> float:
    values = getattr(msg, ch.interface)
    try:
        i = list(msg.name).index(ch.joint) if ch.joint else 0
        return float(values[i])
    except (ValueError, IndexError):
        return math.nan            # absent: the supervisor's non-finite fault


@dataclass(frozen=True)
class Command:
    """Where the command goes: raw = scale * u + offset."""

    topic: str
    type: str           # spec.COMMAND_TYPES
    joint: str
    scale: float
    offset: float

    def msg_class(self):
        """Return the rclpy message class of the command."""
        if self.type == 'Float64MultiArray':
            from std_msgs.msg import Float64MultiArray
            return Float64MultiArray
        from sensor_msgs.msg import JointState
        return JointState

    def message(self, t_ns: int, u: float):
        """Return the command message of u volts answering the set stamped t_ns."""
        raw = self.scale * u + self.offset
        if self.type == 'Float64MultiArray':
            msg = self.msg_class()()
            msg.data = [float(raw)]   # unstamped: its stamp is on <topic>/stamp (stamp())
            return msg
        from eha_control.nodes.common import joint_state
        return joint_state(t_ns, [self.joint], effort=[raw])

    def stamp(self, t_ns: int):
        """Return the std_msgs/Header published on ``<topic>/stamp`` before a Float64MultiArray."""
        from std_msgs.msg import Header
        msg = Header(frame_id=self.joint or 'valve')
        msg.stamp.sec, msg.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
        return msg


def inputs_of(params: Mapping[str, object]) -> List[Input]:
    """
    Return the measurements of ``io.*`` parameters; refuse a field a type lacks.

    piston, p_load and spool; with ``io.chambers.combine`` p_a and p_b in place
    of p_load (the node combines them: :func:`load_pressure`).
    """
    keys = [k for k in INPUTS if k != 'p_load' or not params['io.chambers.combine']]
    if params['io.chambers.combine']:
        keys[1:1] = list(CHAMBERS)
    out = []
    for key in keys:
        p = {k: params[f'io.{key}.{k}'] for k in ('topic', 'type', 'joint', 'interface',
                                                  'scale', 'offset')}
        ch = Input(key=key, **p)
        if ch.type == 'JointState' and ch.interface not in JOINT_FIELDS:
            raise ParameterError(f'io.{key}.interface', ch.interface,
                                 'a JointState carries position, velocity or effort')
        if ch.type == 'DynamicJointState' and not ch.interface:
            raise ParameterError(f'io.{key}.interface', ch.interface,
                                 'a DynamicJointState needs the interface name')
        out.append(ch)
    return out


def load_pressure(p_a: float, p_b: float, area_ratio: float) -> float:
    """Return P_L = P_A - (A_B / A_A) P_B: the load force over the piston-side area."""
    return p_a - area_ratio * p_b


def command_of(params: Mapping[str, object]) -> Command:
    """Return the command of ``io.command.*`` parameters (its topic no measurement's)."""
    for rule in ALL_SPEC['io.command.topic'].rules:
        if rule.uses and not rule.check(params['io.command.topic'], params):
            raise ParameterError('io.command.topic', params['io.command.topic'],
                                 rule.describe(params))
    keys = ('topic', 'type', 'joint', 'scale', 'offset')
    return Command(**{k: params[f'io.command.{k}'] for k in keys})


def subscriptions(inputs: List[Input]) -> Dict[Tuple[str, str], List[Input]]:
    """Group the measurements by (topic, type): one subscription each, in order."""
    out: Dict[Tuple[str, str], List[Input]] = {}
    for ch in inputs:
        out.setdefault((ch.topic, ch.type), []).append(ch)
    return out


def msg_class(kind: str, name: str = 'io.*.type'):
    """Return the rclpy class of an input type; a clear error where its package is missing."""
    if kind == 'DynamicJointState':
        try:
            from control_msgs.msg import DynamicJointState
        except ImportError:
            raise ParameterError(name, kind, 'needs control_msgs (ros-jazzy-control-msgs on a '
                                 'lab machine; not among the PyPI wheels)') from None
        return DynamicJointState
    if kind == 'FluidPressure':
        from sensor_msgs.msg import FluidPressure
        return FluidPressure
    from sensor_msgs.msg import JointState
    return JointState


# -- control_msgs/msg/DynamicJointState in CDR --------------------------------
# header, string[] joint_names, InterfaceValue[] interface_values, where
# InterfaceValue = string[] interface_names, float64[] values.

def _strings(buf: bytes, pos: int, end: int) -> Tuple[List[str], int]:
    n, pos = cdr._seq_len(buf, pos, end)
    out = []
    for _ in range(n):
        text, pos = cdr._string(buf, pos, end)
        out.append(text)
    return out, pos


def decode_dynamic_joint_state(data: bytes) -> Tuple[int, Dict[str, Dict[str, float]]]:
    """Return (stamp ns, {joint: {interface: value}}) of a serialised DynamicJointState."""
    buf = bytes(data)
    end = len(buf)
    stamp = cdr.stamp_of(buf)
    _, pos = cdr._header(buf, 0, end)
    joints, pos = _strings(buf, pos, end)
    n_values, pos = cdr._seq_len(buf, pos, end)
    if n_values != len(joints):
        raise cdr.CdrError(f'DynamicJointState: {len(joints)} joints, {n_values} value sets')
    out: Dict[str, Dict[str, float]] = {}
    for joint in joints:
        names, pos = _strings(buf, pos, end)
        m, pos = cdr._seq_len(buf, pos, end)
        if m != len(names):
            raise cdr.CdrError(f'DynamicJointState: joint {joint}: {len(names)} names, '
                               f'{m} values')
        if m:
            pos = cdr._align(pos, 8)
            if pos + 8 * m > end:
                raise cdr.CdrError('DynamicJointState: values beyond payload')
            values = struct.unpack_from(f'<{m}d', buf, pos)
            pos += 8 * m
        else:
            values = ()
        out[joint] = dict(zip(names, values))
    return stamp, out
