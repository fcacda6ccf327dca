# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Fast, ROS-free reading of rosbag2 MCAP bags of the topic contract.

The file is walked once, in file order, one top-level record at a time with
``struct`` (schemas, channels, chunks and metadata parsed by ``mcap``'s record
classes; message indexes, chunk indexes and the summary's index records skipped
unread: parsing them with ``mcap``'s StreamReader took about half of the read).
Each chunk is decompressed, its message records are located
with one ``struct`` walk, and the payloads of the contract types are decoded
per channel with numpy (:mod:`eha_control.bag.cdr`).  Memory holds the decoded
columns plus one chunk; payload bytes are kept only for ``/diagnostics``.

Checksums are checked as the file is read: each chunk's CRC (of its
uncompressed records), the data section's (``DataEnd``) and the summary's
(footer).  A mismatch raises :class:`BagCorrupt` naming the file, the chunk,
its byte offset and log-time range: values whose bytes changed after they were
written are not analysed.  A CRC of 0 means "not computed" (other writers, and
this package's bags written before its writer moved to ``mcap``) and is not
checked.

A file without a footer (a writer killed by SIGKILL) is read up to its last
complete record; :class:`BagInfo` says how many bytes were lost and estimates
how many messages that was.  Unchunked MCAP (``ros2 bag record
--storage-preset-profile fastwrite``) takes the same path: its message records
are gathered into batches and decoded like a chunk.

Every other rosbag2 bag (sqlite3 storage, file- or message-compressed, as
``ros2 bag record`` writes them) is read by ``rosbags``' :class:`AnyReader`;
its raw payloads go through the same batch decoder, so columns and metrics
are identical to the fast path.  :func:`read_run` chooses (``reader='auto'``)
and :attr:`BagInfo.reader` says which path read a bag.
"""

from dataclasses import dataclass, field
import io
import json
import os
from pathlib import Path
import struct
from typing import Callable, Dict, List, Optional, Tuple
import zlib

from mcap import records as mrec
from mcap.exceptions import EndOfFile, McapError
from mcap.stream_reader import StreamReader
import numpy as np
import yaml

from eha_control import contract
from eha_control.bag import cdr

MAGIC = b'\x89MCAP0\r\n'
RUN_METADATA_NAME = 'eha_control'   # MCAP Metadata record written at open
CUSTOM_DATA_KEY = 'eha_control.run'  # metadata.yaml custom_data key (JSON string)
RECORDER_STATS_KEY = 'eha_control.recorder'  # counts and drops, written at close

_MSG = struct.Struct('<BQHIQQ')      # opcode, record length, channel, seq, log, publish
_REC = struct.Struct('<BQ')
_MSG_BODY = struct.Struct('<HIQQ')    # a Message record's channel, seq, log, publish
# top-level records the scan needs nothing of: skipped unread (parsing the
# message and chunk indexes and the summary took about half of the read)
_SKIPPED = frozenset((0x01, 0x07, 0x08, 0x09, 0x0A, 0x0B, 0x0D, 0x0E))
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_METADATA, OP_FOOTER, OP_DATA_END = (
    0x03, 0x04, 0x05, 0x06, 0x0C, 0x02, 0x0F)

Progress = Callable[[int, int], None]


class BagError(ValueError):
    """A path that is not a readable bag, or a bag that lacks what was asked for."""


@dataclass
class TopicData:
    """
    One topic's messages as arrays, in receive order.

    ``receive_ns`` is the MCAP log time (the recorder's receive time),
    ``stamp_ns`` the message's ``header.stamp`` (``clock`` for Clock), and
    ``fields`` maps ``position.<joint>``, ``velocity.<joint>``,
    ``effort.<joint>`` (JointState) or ``fluid_pressure``/``variance``
    (FluidPressure) to float64 arrays (NaN where a message lacked the field).
    """

    topic: str
    msgtype: str
    receive_ns: np.ndarray
    stamp_ns: np.ndarray
    fields: Dict[str, np.ndarray]
    frame_id: str = ''

    def __len__(self) -> int:
        return len(self.receive_ns)

    @property
    def stamp(self) -> np.ndarray:
        """Header stamps in seconds."""
        return self.stamp_ns * 1e-9

    def joint(self, name: str, kind: str = 'position') -> np.ndarray:
        """Return the JointState values of joint ``name`` (``kind``: position/velocity/effort)."""
        key = f'{kind}.{name}'
        if key not in self.fields:
            have = sorted(self.fields)
            raise BagError(f'{self.topic}: no {kind} for {name!r} (has {have})')
        return self.fields[key]


@dataclass
class BagInfo:
    """What was read, and what could not be."""

    path: Path
    files: List[Path]
    file_bytes: int = 0
    read_bytes: int = 0
    chunks: int = 0
    message_count: int = 0
    topics: Dict[str, str] = field(default_factory=dict)    # topic -> type
    counts: Dict[str, int] = field(default_factory=dict)    # topic -> messages read
    expected: Dict[str, int] = field(default_factory=dict)  # from metadata.yaml, if any
    closed: bool = True        # every file had its footer
    truncated: bool = False    # some file ended inside a record
    lost_bytes: int = 0
    lost_messages_estimate: int = 0
    lost_seconds_estimate: float = 0.0
    kind: str = 'mcap'         # chunked/unchunked mcap, sqlite3, file-/message-compressed
    reader: str = 'fast'       # 'fast' (this module's walk) or 'rosbags' (AnyReader)

    @property
    def damaged(self) -> bool:
        """Whether messages were lost: a file ended inside a record or lacks its footer."""
        return self.truncated or not self.closed

    def summary(self) -> str:
        """One line a user can read."""
        s = (f'{self.message_count} messages on {len(self.counts)} topics '
             f'from {len(self.files)} file(s), {self.chunks} chunks')
        if self.reader != 'fast':
            s += f' ({self.kind} bag, read by {self.reader})'
        elif self.kind != 'mcap':
            s += f' ({self.kind})'

        if self.truncated:
            s += (f'; TRUNCATED: {self.lost_bytes} bytes after the last complete '
                  f'record lost (about {self.lost_messages_estimate} messages, '
                  f'{self.lost_seconds_estimate:.3f} s)')
        if not self.closed:
            s += ('; NOT CLOSED (the writer was killed or crashed): read up to its last '
                  'flushed chunk; messages still in its open chunk are lost and cannot '
                  'be counted (BagWriter: at most ~0.15 s)')
        return s


@dataclass
class Run:
    """Everything :func:`read_run` extracts from a bag."""

    path: Path
    topics: Dict[str, TopicData]
    info: BagInfo
    metadata: Dict[str, object]               # the run's parameters (JSON given at record)
    bag_metadata: Optional[dict] = None       # metadata.yaml, if present
    diagnostics: List[Tuple[int, bytes]] = field(default_factory=list)
    namespace: str = '/eha'
    recorder: Dict[str, object] = field(default_factory=dict)  # counts, drops (if closed)

    def _full(self, name: str) -> str:
        """Return the bag's name of a contract-relative or absolute topic."""
        return contract.topic(self.namespace, name)

    def topic(self, name: str) -> TopicData:
        """Return a topic by contract-relative (``piston``) or absolute name."""
        full = self._full(name)
        if full not in self.topics:
            raise BagError(f'{self.path}: topic {full} not in bag (has {sorted(self.topics)})')
        return self.topics[full]

    def has(self, name: str) -> bool:
        """Return whether a contract-relative or absolute topic has messages."""
        full = self._full(name)
        return full in self.topics and len(self.topics[full]) > 0


# ------------------------------------------------------------------ files

def _inside(bag: Path, relative) -> Path:
    """Return ``bag / relative``; refuse a path that leaves the bag directory."""
    if not isinstance(relative, str) or not relative:
        raise BagError(f'{bag}/metadata.yaml: relative_file_paths entry {relative!r} '
                       'is not a file name')
    if Path(relative).is_absolute():
        raise BagError(f'{bag}/metadata.yaml: relative_file_paths entry {relative!r} is '
                       'absolute; a bag reads only files inside its directory')
    target = (bag / relative).resolve()
    if not target.is_relative_to(bag.resolve()):
        raise BagError(f'{bag}/metadata.yaml: relative_file_paths entry {relative!r} '
                       'points outside the bag directory; a bag reads only files inside it')
    return bag / relative


def bag_files(path: Path) -> Tuple[List[Path], Optional[dict]]:
    """Return the storage files of a bag directory or file, and its metadata.yaml."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if path.is_file():
        if not _has_magic(path):
            raise BagError(f'{path}: not an MCAP file (bad magic); expected a rosbag2 '
                           'bag directory (mcap or sqlite3, compressed or not) or a .mcap file')
        return [path], None
    meta = None
    metafile = path / 'metadata.yaml'
    if metafile.is_file():
        meta = read_metadata_yaml(metafile)
        info = _bag_information(meta)
        storage = info.get('storage_identifier', 'mcap')
        if storage not in STORAGES:
            raise BagError(f'{path}: storage {storage!r} is not supported '
                           f'(rosbag2 storages: {", ".join(STORAGES)})')
        files = [_inside(path, p) for p in info.get('relative_file_paths') or []]
        files = [f for f in files if f.is_file()] or sorted(path.glob(STORAGES[storage]))
    else:
        files = sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: not a bag: no metadata.yaml and no .mcap file in it')
    if bag_kind(files, meta) == 'mcap':
        for f in files:
            if not _has_magic(f):
                raise BagError(f'{f}: not an MCAP file (bad magic)')
    return files, meta


def _kind_of(value) -> str:
    return {dict: 'a mapping', list: 'a list', str: 'a string', bool: 'a boolean',
            int: 'an integer', float: 'a number', type(None): 'empty'}.get(
                type(value), type(value).__name__)


# metadata.yaml keys (rosbag2_bagfile_information) this package reads, and their types
_INFO_TYPES = {'version': int, 'storage_identifier': str, 'relative_file_paths': list,
               'files': list, 'topics_with_message_count': list, 'custom_data': dict,
               'compression_mode': str, 'compression_format': str, 'message_count': int,
               'duration': dict, 'starting_time': dict, 'ros_distro': str}
_NAMES = {int: 'an integer', str: 'a string', list: 'a list', dict: 'a mapping'}


def _yaml(text: str):
    """``yaml.safe_load`` with libyaml's parser when PyYAML has it (the same tree, faster)."""
    return yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))


def _bad(metafile: Path, key: str, value, want: str) -> BagError:
    shown = repr(value)
    shown = shown if len(shown) <= 40 else shown[:36] + ' ...'
    return BagError(f'{metafile}: {key} is {_kind_of(value)} ({shown}), expected {want}')


def read_metadata_yaml(metafile: Path) -> dict:
    """
    Return a bag's metadata.yaml, its keys checked; refuse it in one line naming file and key.

    Only the keys this package reads are checked (a key rosbag2 may add later
    passes); an empty value (``custom_data:``) is allowed where rosbag2 writes one.
    """
    try:
        meta = _yaml(metafile.read_text(encoding='utf-8'))
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as exc:
        raise BagError(f'{metafile}: unreadable metadata.yaml: {exc}') from None
    if meta is None:
        return {}
    if not isinstance(meta, dict):
        raise _bad(metafile, 'the document', meta, 'a mapping with rosbag2_bagfile_information')
    info = meta.get('rosbag2_bagfile_information')
    if info is None:
        return meta
    key = 'rosbag2_bagfile_information'
    if not isinstance(info, dict):
        raise _bad(metafile, key, info, 'a mapping')
    for name, want in _INFO_TYPES.items():
        value = info.get(name)
        if value is not None and (not isinstance(value, want) or isinstance(value, bool)):
            raise _bad(metafile, f'{key}.{name}', value, _NAMES[want])
    for name, value in (info.get('custom_data') or {}).items():
        if not isinstance(value, str):
            raise _bad(metafile, f'{key}.custom_data.{name}', value,
                       'a string (rosbag2 stores strings)')
    for i, p in enumerate(info.get('relative_file_paths') or []):
        if not isinstance(p, str):
            raise _bad(metafile, f'{key}.relative_file_paths[{i}]', p, 'a file name')
    for i, t in enumerate(info.get('topics_with_message_count') or []):
        _check_topic_count(metafile, f'{key}.topics_with_message_count[{i}]', t)
    return meta


def _check_topic_count(metafile: Path, where: str, t) -> None:
    """Refuse a topics_with_message_count entry that is not what rosbag2 writes."""
    if not isinstance(t, dict):
        raise _bad(metafile, where, t, 'a mapping')
    tm = t.get('topic_metadata')
    if not isinstance(tm, dict):
        raise _bad(metafile, f'{where}.topic_metadata', tm, 'a mapping')
    if not isinstance(tm.get('name'), str):
        raise _bad(metafile, f'{where}.topic_metadata.name', tm.get('name'), 'a string')
    n = t.get('message_count', 0)
    if not isinstance(n, int) or isinstance(n, bool):
        raise _bad(metafile, f'{where}.message_count', n, 'an integer')


# storage identifier -> the file pattern when metadata.yaml lists none
STORAGES = {'mcap': '*.mcap', 'sqlite3': '*.db3'}


def _bag_information(meta: Optional[dict]) -> dict:
    info = meta.get('rosbag2_bagfile_information', {}) if isinstance(meta, dict) else {}
    return info if isinstance(info, dict) else {}


def bag_kind(files: List[Path], meta: Optional[dict]) -> str:
    """
    Return what a bag is: ``mcap`` (the fast path reads it) or what needs rosbags.

    ``sqlite3``, ``file-compressed`` (``*.mcap.zstd``) or ``message-compressed``
    (each payload compressed on its own); a compressed sqlite3 bag is ``sqlite3``.
    """
    info = _bag_information(meta)
    if info.get('storage_identifier', 'mcap') == 'sqlite3':
        return 'sqlite3'
    mode = str(info.get('compression_mode') or '').lower()
    if mode == 'message':
        return 'message-compressed'
    if mode == 'file' or any(f.suffix in ('.zstd', '.lz4') for f in files):
        return 'file-compressed'
    return 'mcap'


def _has_magic(path: Path) -> bool:
    with open(path, 'rb') as f:
        return f.read(8) == MAGIC


# ---------------------------------------------------------------- decoding

def decompress_chunk(chunk: mrec.Chunk) -> bytes:
    """Return a chunk's records, uncompressed."""
    if chunk.compression == '':
        return chunk.data
    if chunk.compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(chunk.data)
    raise BagError(f'unsupported chunk compression {chunk.compression!r}')


def chunk_records(raw: bytes):
    """Yield the records of a decompressed chunk (schemas, channels, messages)."""
    try:
        yield from StreamReader(io.BytesIO(raw), skip_magic=True).records
    except EndOfFile:
        return      # a chunk has no footer: its records end with its bytes


class _Channel:
    """Accumulates the decoded groups of one channel."""

    __slots__ = ('topic', 'msgtype', 'parts', 'raw', 'count', 'frame_id')

    def __init__(self, topic: str, msgtype: str):
        self.topic = topic
        self.msgtype = msgtype
        self.parts: List[Tuple[np.ndarray, np.ndarray, Dict[str, np.ndarray]]] = []
        self.raw: List[Tuple[int, bytes]] = []
        self.count = 0
        self.frame_id = ''

    def finish(self) -> TopicData:
        if not self.parts:
            e = np.zeros(0, dtype=np.int64)
            return TopicData(self.topic, self.msgtype, e, e.copy(), {}, self.frame_id)
        recv = np.concatenate([p[0] for p in self.parts])
        stamp = np.concatenate([p[1] for p in self.parts])
        names: List[str] = []
        for p in self.parts:
            names.extend(k for k in p[2] if k not in names)
        fields = {}
        for k in names:
            fields[k] = np.concatenate([
                p[2][k] if k in p[2] else np.full(len(p[0]), np.nan) for p in self.parts])
        self.parts.clear()
        if len(recv) > 1 and np.any(np.diff(recv) < 0):
            order = np.argsort(recv, kind='stable')
            recv, stamp = recv[order], stamp[order]
            fields = {k: v[order] for k, v in fields.items()}
        return TopicData(self.topic, self.msgtype, recv, stamp, fields, self.frame_id)


KEEP_RAW = ('diagnostic_msgs/msg/DiagnosticArray',)


class _Scanner:
    def __init__(self):
        self.schemas: Dict[int, str] = {}
        self.channels: Dict[int, _Channel] = {}
        self.by_topic: Dict[Tuple[str, str], _Channel] = {}
        self.metadata: Dict[str, Dict[str, str]] = {}
        self.chunks = 0
        self.messages = 0

    def schema(self, rec: mrec.Schema) -> None:
        self.schemas[rec.id] = rec.name

    def channel(self, rec: mrec.Channel) -> None:
        if rec.id in self.channels:
            return
        msgtype = self.schemas.get(rec.schema_id, '')
        key = (rec.topic, msgtype)
        ch = self.by_topic.get(key) or _Channel(rec.topic, msgtype)
        self.by_topic[key] = ch
        self.channels[rec.id] = ch

    def new_file(self) -> None:
        """Forget the ids of the previous file: each file of a split bag numbers its own."""
        self.schemas.clear()
        self.channels.clear()

    def add_channel(self, cid: int, topic: str, msgtype: str) -> None:
        """Register a channel known from elsewhere (a rosbags connection)."""
        key = (topic, msgtype)
        ch = self.by_topic.get(key) or _Channel(topic, msgtype)
        self.by_topic[key] = ch
        self.channels[cid] = ch

    def chunk(self, raw: bytes) -> None:
        """Walk the records of one decompressed (and checked) chunk."""
        self.chunks += 1
        self.records(raw)

    def records(self, raw: bytes) -> None:
        """Walk the records of a decompressed chunk (or unchunked data)."""
        pos, end = 0, len(raw)
        cids: List[int] = []
        logs: List[int] = []
        offs: List[int] = []
        lens: List[int] = []
        unpack_msg, unpack_rec = _MSG.unpack_from, _REC.unpack_from
        while pos + 9 <= end:
            op, length = unpack_rec(raw, pos)
            if op == 0x05:
                _, _, cid, _, log, _ = unpack_msg(raw, pos)
                cids.append(cid)
                logs.append(log)
                offs.append(pos + 31)
                lens.append(length - 22)
            elif op in (0x03, 0x04):
                self._flush(raw, cids, logs, offs, lens)
                cids, logs, offs, lens = [], [], [], []
                stream = _stream(raw[pos + 9:pos + 9 + length])
                if op == 0x03:
                    self.schema(mrec.Schema.read(stream))
                else:
                    self.channel(mrec.Channel.read(stream))
            pos += 9 + length
        self._flush(raw, cids, logs, offs, lens)

    def _flush(self, raw, cids, logs, offs, lens) -> None:
        if not cids:
            return
        self.messages += len(cids)
        buf = np.frombuffer(raw, dtype=np.uint8)
        c = np.array(cids, dtype=np.int64)
        lg = np.array(logs, dtype=np.int64)
        of = np.array(offs, dtype=np.int64)
        ln = np.array(lens, dtype=np.int64)
        for cid in np.unique(c):
            ch = self.channels.get(int(cid))
            if ch is None:
                continue  # message before its channel: not valid MCAP, skip
            sel = np.flatnonzero(c == cid)
            ch.count += len(sel)
            if ch.msgtype in cdr.DECODABLE:
                try:
                    groups = cdr.decode_batch(ch.msgtype, raw, buf, of[sel], ln[sel])
                except cdr.CdrError as exc:
                    raise BagError(f'{ch.topic}: payload is not {ch.msgtype}: {exc}') from None
                for idx, stamps, fields, frame in groups:
                    ch.parts.append((lg[sel][idx], stamps, fields))
                    ch.frame_id = frame
            elif ch.msgtype in KEEP_RAW:
                ch.raw.extend((int(lg[i]), raw[of[i]:of[i] + ln[i]]) for i in sel)
            else:
                ch.parts.append((lg[sel], np.full(len(sel), -1, dtype=np.int64), {}))


class _Batch:
    """
    Message records rebuilt into one buffer, walked like a chunk when full.

    Decoding costs per batch, not per message: one record at a time (an
    unchunked MCAP file, a rosbags reader) would pay the layout search and the
    numpy set-up for every message.
    """

    LIMIT = 4 << 20

    def __init__(self, sc: _Scanner):
        self.sc = sc
        self.buf = bytearray()

    def add(self, cid: int, seq: int, log: int, publish: int, data) -> None:
        self.buf += _MSG.pack(0x05, 22 + len(data), cid, seq, log, publish)
        self.buf += data
        if len(self.buf) >= self.LIMIT:
            self.flush()

    def flush(self) -> None:
        if self.buf:
            self.sc.records(bytes(self.buf))
            self.buf = bytearray()


def _stream(data: bytes):
    from mcap.data_stream import ReadDataStream
    return ReadDataStream(io.BytesIO(data))


def _crc_of(path: Path, end: int) -> int:
    """Return the CRC-32 of the first ``end`` bytes of ``path`` (one pass, 1 MiB blocks)."""
    crc = 0
    with open(path, 'rb', buffering=0) as f:
        left = end
        while left > 0:
            block = f.read(min(left, 1 << 20))
            if not block:
                break
            crc = zlib.crc32(block, crc)
            left -= len(block)
    return crc


class BagCorrupt(BagError):
    """A bag whose bytes fail their CRC (changed after they were written)."""


CORRUPT_ADVICE = ('the file changed after it was written (disk or copy error, or an edit); '
                  'its values cannot be trusted, so it is not analysed')


def check_chunk(path: Path, k: int, offset: int, rec: mrec.Chunk) -> bytes:
    """Return chunk ``k`` (at byte ``offset`` of ``path``) uncompressed; refuse a bad CRC."""
    where = (f'{path}: chunk {k} (at byte {offset}, log time {rec.message_start_time} to '
             f'{rec.message_end_time} ns)')
    try:
        raw = decompress_chunk(rec)
    except BagError:
        raise
    except Exception as exc:        # a corrupt zstd/lz4 frame: the library's own error
        raise BagCorrupt(f'{where} does not decompress ({exc}): {CORRUPT_ADVICE}') from None
    if rec.uncompressed_crc:
        crc = zlib.crc32(raw)
        if crc != rec.uncompressed_crc:
            raise BagCorrupt(f'{where} fails its CRC (stored {rec.uncompressed_crc:08x}, '
                             f'computed {crc:08x}): {CORRUPT_ADVICE}')
    return raw


def _record(path: Path, sc: _Scanner, op: int, body: bytes, good: int, chunks: int) -> int:
    """Take one top-level record other than a message; return the chunks it adds (0, 1)."""
    try:
        if op == OP_CHUNK:
            sc.chunk(check_chunk(path, chunks, good, mrec.Chunk.read(_stream(body))))
            return 1
        if op == OP_SCHEMA:
            sc.schema(mrec.Schema.read(_stream(body)))
        elif op == OP_CHANNEL:
            sc.channel(mrec.Channel.read(_stream(body)))
        elif op == OP_METADATA:
            rec = mrec.Metadata.read(_stream(body))
            sc.metadata[rec.name] = dict(rec.metadata)
        elif op == OP_DATA_END:
            stored = mrec.DataEnd.read(_stream(body)).data_section_crc
            # one pass over the bytes before it (page cache): cheaper than a CRC per
            # field read
            crc = _crc_of(path, good) if stored else 0
            if crc != stored:
                raise BagCorrupt(
                    f'{path}: the data section (bytes 0 to {good}) fails its CRC '
                    f'(stored {stored:08x}, computed {crc:08x}): {CORRUPT_ADVICE}')
    except (ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, BagError):
            raise
        # a record whose fields are not what they say (a string not UTF-8, ...)
        raise BagCorrupt(f'{path}: unreadable record after byte {good}: {exc}') from None
    return 0


def _scan_file(path: Path, sc: _Scanner, info: BagInfo, progress: Optional[Progress],
               done_before: int, total: int) -> None:
    """Walk one MCAP file's top-level records with struct; check every chunk's CRC."""
    size = os.path.getsize(path)
    with open(path, 'rb', buffering=1 << 20) as f:
        footer = False
        last_progress = 0
        chunks = 0
        batch = _Batch(sc)       # unchunked messages
        if f.read(len(MAGIC)) != MAGIC:
            raise BagError(f'{path}: not a readable MCAP file: bad magic')
        good = f.tell()
        unpack_rec = _REC.unpack
        while True:
            head = f.read(9)
            if len(head) < 9:
                break                    # end of a file without its footer
            op, length = unpack_rec(head)
            if length > size - good - 9:
                break                    # a record cut off by the end of the file
            if op in _SKIPPED:
                f.seek(length, os.SEEK_CUR)
                good = f.tell()
                continue
            body = f.read(length)
            if op == OP_MESSAGE:
                cid, seq, log, publish = _MSG_BODY.unpack_from(body, 0)
                batch.add(cid, seq, log, publish, body[_MSG_BODY.size:])
                good = f.tell()
                continue
            batch.flush()    # a channel must be known before its messages
            try:
                chunks += _record(path, sc, op, body, good, chunks)
            except (EndOfFile, McapError, struct.error) as exc:
                if chunks == 0 and not sc.channels:
                    raise BagError(f'{path}: not a readable MCAP file: {exc}') from None
                break                    # a record cut short: what came before it stands
            if op in (OP_DATA_END, OP_FOOTER):
                good = f.tell()
                footer = _has_footer(path, size)
                break
            good = f.tell()
            if progress and good - last_progress > (4 << 20):
                last_progress = good
                progress(done_before + good, total)
        batch.flush()
        if footer:
            _read_summary(path, f, sc)
    info.read_bytes += good
    if not footer:
        info.closed = False
        if good < size:
            info.truncated = True
            info.lost_bytes += size - good


def check_crcs(path: Path) -> int:
    """
    Check every CRC of an MCAP file without decoding it; return the chunks checked.

    For a bag another reader decodes (``reader='rosbags'``): the same refusal
    as the fast path's.  Stops quietly at the end of a truncated file.
    """
    chunks = 0
    with open(path, 'rb', buffering=1 << 20) as f:
        good = 0
        try:
            for rec in StreamReader(f, emit_chunks=True, record_size_limit=1 << 31).records:
                if isinstance(rec, mrec.Chunk):
                    check_chunk(path, chunks, good, rec)
                    chunks += 1
                elif isinstance(rec, mrec.DataEnd):
                    crc = _crc_of(path, good)
                    if rec.data_section_crc and crc != rec.data_section_crc:
                        raise BagCorrupt(
                            f'{path}: the data section (bytes 0 to {good}) fails its CRC '
                            f'(stored {rec.data_section_crc:08x}, computed {crc:08x}): '
                            f'{CORRUPT_ADVICE}')
                    if _has_footer(path, os.path.getsize(path)):
                        _read_summary(path, f, _Scanner())
                    break
                good = f.tell()
        except (EndOfFile, struct.error, McapError):
            pass
        except (ValueError, UnicodeDecodeError) as exc:
            raise BagCorrupt(f'{path}: unreadable record after byte {good}: {exc}') from None
    return chunks


_FOOTER = struct.Struct('<BQQQI')     # opcode, length, summary start, offsets start, crc


def _read_summary(path: Path, f, sc: _Scanner) -> None:
    """
    Check the summary's CRC; register its schemas and channels.

    The summary repeats every schema and channel: a topic registered but never
    written has its channel only there (the MCAP writer puts records into a
    chunk only with a message).
    """
    size = os.path.getsize(path)
    end = size - 8 - _FOOTER.size         # where the footer starts
    if end < 8:
        return
    f.seek(end)
    _, _, start, _, crc = _FOOTER.unpack(f.read(_FOOTER.size))
    if not start:
        return
    if not 8 <= start <= end:
        raise BagCorrupt(f'{path}: the footer puts the summary at byte {start}, outside the '
                         f'file ({size} bytes): {CORRUPT_ADVICE}')
    f.seek(start)
    data = f.read(size - 8 - 4 - start)
    if crc and zlib.crc32(data) != crc:
        raise BagCorrupt(f'{path}: the summary (bytes {start} to {size}) fails its CRC '
                         f'(stored {crc:08x}, computed {zlib.crc32(data):08x}): '
                         f'{CORRUPT_ADVICE}')
    try:
        for rec in StreamReader(io.BytesIO(data), skip_magic=True).records:
            if isinstance(rec, mrec.Schema):
                sc.schema(rec)
            elif isinstance(rec, mrec.Channel):
                sc.channel(rec)
    except (McapError, struct.error, ValueError):
        pass     # the footer's own fields end the stream; the data section was read


def _has_footer(path: Path, size: int) -> bool:
    with open(path, 'rb') as f:
        f.seek(max(0, size - 8))
        return f.read(8) == MAGIC


# ------------------------------------------------------------------ public

def _scan_rosbags(path: Path, sc: _Scanner, info: BagInfo,
                  progress: Optional[Progress]) -> None:
    """Read a bag with rosbags' AnyReader; its raw payloads go through the batch decoder."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import get_typestore, Stores
    if path.is_file():
        raise BagError(f'{path}: a {info.kind} bag is read as its directory (with '
                       'metadata.yaml), not as one file')
    batch = _Batch(sc)
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            for conn in reader.connections:
                sc.add_channel(conn.id, conn.topic, conn.msgtype)
            total = max(1, reader.message_count)
            for k, (conn, log, data) in enumerate(reader.messages()):
                batch.add(conn.id, 0, log, log, data)
                if progress and k % 200_000 == 0:
                    progress(int(info.file_bytes * k / total), info.file_bytes)
    except AnyReaderError as exc:
        raise BagError(f'{path}: rosbags cannot read this {info.kind} bag: {exc}') from None
    batch.flush()
    info.read_bytes = info.file_bytes


READERS = ('auto', 'fast', 'rosbags')


def read_run(path, progress: Optional[Progress] = None,
             namespace: Optional[str] = None, reader: str = 'auto') -> Run:
    """
    Read every topic of a bag directory or ``.mcap`` file into arrays.

    ``namespace`` defaults to the one whose ``piston`` topic is in the bag
    (falling back to ``/eha``).  ``progress(bytes_done, bytes_total)`` is called
    every few MB.  ``reader``: ``auto`` (the fast path for MCAP, rosbags for
    the rest), ``fast`` or ``rosbags`` (any bag rosbags reads; for comparisons).
    Raises :class:`BagError` for a path that is not a bag.
    """
    if reader not in READERS:
        raise BagError(f'reader {reader!r}: must be one of {", ".join(READERS)}')
    path = Path(path)
    files, meta = bag_files(path)
    info = BagInfo(path=path, files=files, kind=bag_kind(files, meta))
    info.file_bytes = sum(os.path.getsize(f) for f in files)
    if reader == 'fast' and info.kind != 'mcap':
        raise BagError(f'{path}: a {info.kind} bag needs the rosbags reader (reader=auto)')
    info.reader = 'fast' if (reader == 'fast' or reader == 'auto' and info.kind == 'mcap') \
        else 'rosbags'
    sc = _scan(path, files, info, progress)
    topics: Dict[str, TopicData] = {}
    diagnostics: List[Tuple[int, bytes]] = []
    for ch in sc.by_topic.values():
        info.topics[ch.topic] = ch.msgtype
        info.counts[ch.topic] = info.counts.get(ch.topic, 0) + ch.count
        if ch.raw:
            diagnostics.extend(ch.raw)
        topics[ch.topic] = ch.finish()
    info.message_count = sc.messages
    info.chunks = sc.chunks
    if meta:
        binfo = _bag_information(meta)
        for t in binfo.get('topics_with_message_count', []) or []:
            info.expected[t['topic_metadata']['name']] = int(t.get('message_count', 0))
    _estimate_loss(info, topics)
    run_meta = _run_metadata(meta, sc.metadata)
    ns = namespace or _detect_namespace(topics)
    recorder = _recorder_stats(meta)
    return Run(path=path, topics=topics, info=info, metadata=run_meta, bag_metadata=meta,
               diagnostics=diagnostics, namespace=ns, recorder=recorder)


def _scan(path: Path, files, info: BagInfo, progress: Optional[Progress]) -> _Scanner:
    """Scan every file of the bag with the reader ``info`` names."""
    sc = _Scanner()
    if info.reader == 'rosbags':
        if info.kind == 'mcap':          # an MCAP bag decoded by rosbags: its CRCs all the same
            for f in files:
                check_crcs(f)
        _scan_rosbags(path, sc, info, progress)
    else:
        done = 0
        for f in files:
            sc.new_file()
            _scan_file(f, sc, info, progress, done, info.file_bytes)
            done += os.path.getsize(f)
        if sc.chunks == 0 and sc.messages:
            info.kind = 'unchunked mcap'
    if progress:
        progress(info.file_bytes, info.file_bytes)
    return sc


def _estimate_loss(info: BagInfo, topics: Dict[str, TopicData]) -> None:
    """Estimate the messages and seconds a truncated file lost, from its bytes per message."""
    if info.truncated and info.read_bytes and info.message_count:
        per_msg = info.read_bytes / info.message_count
        info.lost_messages_estimate = int(round(info.lost_bytes / per_msg))
        span = _span_seconds(topics)
        if span > 0:
            info.lost_seconds_estimate = info.lost_messages_estimate / (
                info.message_count / span)


def _recorder_stats(meta: Optional[dict]) -> Dict[str, object]:
    """Return the recorder's counts and drops from metadata.yaml's custom_data ({} if none)."""
    if not meta:
        return {}
    custom = _bag_information(meta).get('custom_data') or {}
    try:
        recorder = json.loads(custom.get(RECORDER_STATS_KEY) or '{}')
    except json.JSONDecodeError:
        return {}
    return recorder if isinstance(recorder, dict) else {}


def _span_seconds(topics: Dict[str, TopicData]) -> float:
    lo, hi = None, None
    for td in topics.values():
        if len(td):
            a, b = int(td.receive_ns[0]), int(td.receive_ns[-1])
            lo = a if lo is None else min(lo, a)
            hi = b if hi is None else max(hi, b)
    return 0.0 if lo is None else (hi - lo) * 1e-9


def _run_metadata(meta: Optional[dict], mcap_meta: Dict[str, Dict[str, str]]) -> Dict:
    """Return the run parameters: metadata.yaml custom_data, else the MCAP record."""
    text = None
    if meta:
        custom = _bag_information(meta).get('custom_data') or {}
        text = custom.get(CUSTOM_DATA_KEY)
    if text is None and RUN_METADATA_NAME in mcap_meta:
        text = mcap_meta[RUN_METADATA_NAME].get('json')
    if text is None and 'rosbag2' in mcap_meta:
        try:
            inner = _yaml(mcap_meta['rosbag2'].get('serialized_metadata', '')) or {}
            custom = inner.get('custom_data') if isinstance(inner, dict) else None
            text = custom.get(CUSTOM_DATA_KEY) if isinstance(custom, dict) else None
            text = text if isinstance(text, str) else None
        except yaml.YAMLError:
            text = None
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        return {'raw': text}
    return value if isinstance(value, dict) else {'value': value}


def _detect_namespace(topics: Dict[str, TopicData]) -> str:
    cands = sorted(t[:-len('/piston')] for t, td in topics.items()
                   if t.endswith('/piston') and td.msgtype == cdr.JOINT_STATE)
    if '/eha' in cands or not cands:
        return '/eha'
    return cands[0] or '/'
