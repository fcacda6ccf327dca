# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Hand-written CDR for the contract's message types (no ROS, no generic deserialiser).

ROS 2 serialises with XCDR1 little endian (encapsulation header ``00 01 00 00``);
alignment is relative to the byte after that 4-byte header and primitives align
to their own size (float64 to 8).  Only the types the contract uses are handled:

* ``sensor_msgs/msg/JointState``: header, name[], position[], velocity[], effort[]
* ``sensor_msgs/msg/FluidPressure``: header, fluid_pressure, variance
* ``rosgraph_msgs/msg/Clock``: clock (builtin_interfaces/Time)

Decoding is vectorised: the messages of one channel in one chunk that have the
same length *and* the same non-numeric bytes (frame id, names, sequence lengths)
as a template message share one layout, so their stamps and values are gathered
with numpy fancy indexing in one go.  Messages that differ fall back to the
template of their own group.  The encoders exist for tests, benchmarks and
synthetic bags; they produce the same bytes as rclpy / rosbags.
"""

import struct
from typing import Dict, List, NamedTuple, Sequence, Tuple

import numpy as np

from eha_control.contract import CLOCK_TYPE, FLUID_PRESSURE, JOINT_STATE

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
_HDR = 4

DECODABLE = (JOINT_STATE, FLUID_PRESSURE, CLOCK_TYPE)

JOINT_KINDS = ('position', 'velocity', 'effort')


class CdrError(ValueError):
    """A payload that does not parse as the message type it claims to be."""


class Layout(NamedTuple):
    """
    Where the numbers of one message shape live, as byte offsets into the payload.

    ``fields`` maps a column name (``position.piston``, ``fluid_pressure``) to the
    offset of its float64; ``mask`` is True on every byte that is not a number
    (stamp or float64), i.e. the bytes two messages of one shape share.
    """

    length: int
    fields: Dict[str, int]
    mask: np.ndarray
    frame_id: str


def _align(pos: int, n: int) -> int:
    rel = pos - _HDR
    return pos + (-rel) % n


def _string(buf: bytes, pos: int, end: int) -> Tuple[str, int]:
    pos = _align(pos, 4)
    if pos + 4 > end:
        raise CdrError('string length beyond payload')
    (n,) = struct.unpack_from('<I', buf, pos)
    pos += 4
    if n == 0 or pos + n > end:
        raise CdrError('bad string length')
    s = bytes(buf[pos:pos + n - 1]).decode('utf-8', 'replace')
    return s, pos + n


def _seq_len(buf: bytes, pos: int, end: int) -> Tuple[int, int]:
    pos = _align(pos, 4)
    if pos + 4 > end:
        raise CdrError('sequence length beyond payload')
    (n,) = struct.unpack_from('<I', buf, pos)
    return n, pos + 4


def _header(buf: bytes, pos: int, end: int) -> Tuple[str, int]:
    if end - pos < 16 or bytes(buf[pos:pos + 2]) != b'\x00\x01':
        raise CdrError('not little-endian CDR (encapsulation header)')
    return _string(buf, pos + _HDR + 8, end)


def layout_of(msgtype: str, buf: bytes, start: int, length: int) -> Layout:
    """Parse one payload ``buf[start:start+length]`` and return its layout."""
    buf = bytes(buf[start:start + length])
    start, end = 0, length
    numeric = [(_HDR, 8)]  # the stamp: int32 sec + uint32 nanosec
    fields: Dict[str, int] = {}
    if msgtype == CLOCK_TYPE:
        if length < _HDR + 8:
            raise CdrError('Clock payload too short')
        frame = ''
    elif msgtype == FLUID_PRESSURE:
        frame, pos = _header(buf, start, end)
        pos = _align(pos, 8)
        if pos + 16 > end:
            raise CdrError('FluidPressure payload too short')
        fields['fluid_pressure'] = pos - start
        fields['variance'] = pos + 8 - start
        numeric.append((pos - start, 16))
    elif msgtype == JOINT_STATE:
        frame, pos = _header(buf, start, end)
        count, pos = _seq_len(buf, pos, end)
        names = []
        for _ in range(count):
            name, pos = _string(buf, pos, end)
            names.append(name)
        for kind in JOINT_KINDS:
            n, pos = _seq_len(buf, pos, end)
            if n:
                pos = _align(pos, 8)
                if pos + 8 * n > end:
                    raise CdrError(f'JointState.{kind} beyond payload')
                numeric.append((pos - start, 8 * n))
                for i in range(n):
                    key = names[i] if i < len(names) else str(i)
                    fields[f'{kind}.{key}'] = pos - start + 8 * i
                pos += 8 * n
    else:
        raise CdrError(f'no decoder for {msgtype}')
    mask = np.ones(length, dtype=bool)
    for off, n in numeric:
        mask[off:off + n] = False
    return Layout(length, fields, mask, frame)


def _gather_f8(rows: np.ndarray, off: int) -> np.ndarray:
    return np.ascontiguousarray(rows[:, off:off + 8]).view('<f8')[:, 0]


Group = Tuple[np.ndarray, np.ndarray, Dict[str, np.ndarray], str]


def decode_batch(msgtype: str, raw: bytes, buf: np.ndarray, offsets: np.ndarray,
                 lengths: np.ndarray) -> List[Group]:
    """
    Decode many payloads of one type that live in one buffer.

    ``raw`` is a decompressed chunk, ``buf`` the same bytes as a uint8 array,
    ``offsets``/``lengths`` the payload positions.  Returns groups
    ``(index, stamp_ns, fields, frame_id)``: ``index`` says which of the input
    messages the group holds, ``fields`` maps a column name to float64 values.
    Most channels give exactly one group.
    """
    groups = []
    remaining = np.arange(len(offsets))
    while len(remaining):
        first = remaining[0]
        length = int(lengths[first])
        lay = layout_of(msgtype, raw, int(offsets[first]), length)
        same_len = remaining[lengths[remaining] == length]
        rows = buf[offsets[same_len][:, None] + np.arange(length)]
        skeleton = rows[:, lay.mask]
        ok = (skeleton == skeleton[0]).all(axis=1)
        idx = same_len[ok]
        rows = rows[ok]
        st = np.ascontiguousarray(rows[:, _HDR:_HDR + 8])
        sec = st[:, :4].copy().view('<i4')[:, 0].astype(np.int64)
        nsec = st[:, 4:].copy().view('<u4')[:, 0].astype(np.int64)
        fields = {k: _gather_f8(rows, off) for k, off in lay.fields.items()}
        groups.append((idx, sec * 1_000_000_000 + nsec, fields, lay.frame_id))
        remaining = np.setdiff1d(remaining, idx, assume_unique=True)
    return groups


# ---------------------------------------------------------------- encoders

def _pad(out: bytearray, n: int) -> None:
    out.extend(b'\x00' * ((-(len(out) - _HDR)) % n))


def _put_string(out: bytearray, s: str) -> None:
    _pad(out, 4)
    b = s.encode() + b'\x00'
    out.extend(struct.pack('<I', len(b)))
    out.extend(b)


def _put_header(out: bytearray, stamp_ns: int, frame_id: str) -> None:
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    out.extend(struct.pack('<iI', sec, nsec))
    _put_string(out, frame_id)


def encode_joint_state(stamp_ns: int, names: Sequence[str], position: Sequence[float] = (),
                       velocity: Sequence[float] = (), effort: Sequence[float] = (),
                       frame_id: str = '') -> bytes:
    """Serialise a ``sensor_msgs/msg/JointState`` exactly as rclpy does."""
    out = bytearray(ENCAPSULATION_LE)
    _put_header(out, stamp_ns, frame_id)
    _pad(out, 4)
    out.extend(struct.pack('<I', len(names)))
    for n in names:
        _put_string(out, n)
    for arr in (position, velocity, effort):
        _pad(out, 4)
        out.extend(struct.pack('<I', len(arr)))
        if len(arr):
            _pad(out, 8)
            out.extend(struct.pack(f'<{len(arr)}d', *arr))
    return bytes(out)


def encode_fluid_pressure(stamp_ns: int, pressure: float, variance: float = 0.0,
                          frame_id: str = '') -> bytes:
    """Serialise a ``sensor_msgs/msg/FluidPressure``."""
    out = bytearray(ENCAPSULATION_LE)
    _put_header(out, stamp_ns, frame_id)
    _pad(out, 8)
    out.extend(struct.pack('<dd', pressure, variance))
    return bytes(out)


def encode_clock(stamp_ns: int) -> bytes:
    """Serialise a ``rosgraph_msgs/msg/Clock``."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return ENCAPSULATION_LE + struct.pack('<iI', sec, nsec)


def stamp_of(data: bytes) -> int:
    """Return header.stamp (ns) of any stamped message (the stamp leads the payload)."""
    sec, nsec = struct.unpack_from('<iI', data, _HDR)
    return sec * 1_000_000_000 + nsec
