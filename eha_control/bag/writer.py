# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
ROS-free writer of rosbag2 MCAP bags from already-serialised CDR bytes.

Built on the ``mcap`` library's public :class:`mcap.writer.Writer` (chunked,
uncompressed, chunk CRCs, data-section CRC and summary CRC all written), with
the rosbag2 layout ``ros2 bag record -s mcap`` (Jazzy) writes: one
``<bag>/<bag>.mcap``, profile ``ros2``, schemas ``ros2msg`` with the
definitions of rosbags' Jazzy typestore (its public ``generate_msgdef`` and
``hash_rihs01``), channels ``cdr`` with ``offered_qos_profiles`` and
``topic_type_hash``, the MCAP ``rosbag2`` metadata record, and ``metadata.yaml``
(version 9).  rosbags is used only for that typestore and its public
``Qos`` type.  Crash safety:

* Chunks are small and time bounded: a chunk is closed (``Writer.flush()``)
  and written to the file when it holds ``chunk_bytes`` or its first message
  is older than ``chunk_seconds`` (checked on every write and by
  :meth:`BagWriter.flush_if_stale`, which a recorder calls from a timer).  A
  SIGKILLed writer therefore loses at most the open chunk:
  ``min(chunk_bytes of data, chunk_seconds + timer period)``.  (The bytes are
  handed to the kernel; they survive a killed process, not a power cut: there
  is no fsync.)
* The run's parameters (a JSON-able dict) are stored twice: in
  ``metadata.yaml`` ``custom_data['eha_control.run']`` (written at close, the
  rosbag2 place for user data, repeated in the MCAP ``rosbag2`` record), and
  in an MCAP Metadata record named ``eha_control`` (key ``json``) written
  right after the file header, so a killed recorder's bag still says how the
  run was configured.

The MCAP writer writes into :class:`_File`, which holds its bytes until the
chunk is complete and then writes them at the file's end with ``pwrite``; so
the file only ever grows by whole chunks, and a failed write is cut back
(``ftruncate``) to the last complete one.

A full disk (ENOSPC, or any ``OSError`` while writing) never loses a
recorded run.  The writer keeps a reserve file (``.eha-space-reserve`` in the
bag directory, ``posix_fallocate``d, grown with the number of chunks) big
enough for one more chunk, the summary and ``metadata.yaml``.  On the first
failure the file is cut back to its last complete chunk, nothing more is
written, and :meth:`BagWriter.write` raises :class:`BagWriteError`; the
chunk that failed stays in memory.  :meth:`BagWriter.close` then deletes the
reserve and writes that chunk, the summary and ``metadata.yaml`` into the
freed space, so the bag is complete and holds every message
:meth:`BagWriter.write` accepted.  If even that chunk does not fit, it is
dropped and counted (:attr:`BagWriter.dropped`): the summary of the file's
complete chunks is rebuilt by replaying them into a new MCAP writer, whose
output is checked byte for byte against the file.  ``keep_free`` (bytes) makes
the writer stop the same way when less than that is free on the bag's file
system (checked at every chunk), leaving room to the other writers of that
disk.  A killed writer leaves the reserve file behind; readers ignore it.
"""

import errno
import json
import os
import shutil
import time
from pathlib import Path
from typing import Dict, Optional, Sequence

from mcap import records as mrec
from mcap.exceptions import EndOfFile, McapError
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.typesys import get_typestore, Stores
import yaml

from eha_control import __version__
from eha_control.bag.reader import BagError, chunk_records, CUSTOM_DATA_KEY
from eha_control.bag.reader import decompress_chunk
from eha_control.bag.reader import RUN_METADATA_NAME

ROS_DISTRO = 'jazzy'
CHUNK_BYTES = 64 * 1024
CHUNK_SECONDS = 0.1
RESERVE_NAME = '.eha-space-reserve'
# what closing needs beyond one chunk: schemas, channels, statistics and
# metadata.yaml (about 30 kB with the run's parameters), plus per chunk its
# index record in the summary (about 150 B with 8 channels)
RESERVE_BASE = 64 * 1024
RESERVE_PER_CHUNK = 256
RESERVE_STEP = 64 * 1024
# a type given as a .msg text (not in the Jazzy typestore) has no hash we can compute
UNKNOWN_HASH = 'RIHS01_' + '0' * 64
IDL_PREFIX = '=' * 80 + '\nIDL: '


class BagWriteError(OSError):
    """Writing the bag failed (disk full, I/O error); ``str()`` is one line naming the bag."""

    def __init__(self, bag, cause: OSError, detail: str = ''):
        super().__init__(cause.errno, cause.strerror or str(cause), str(bag))
        self.bag = str(bag)
        self.cause = cause
        self.detail = detail

    def __str__(self) -> str:
        reason = self.cause.strerror or str(self.cause)
        if self.cause.errno:
            reason = f'[Errno {self.cause.errno}] {reason}'
        return f'cannot write bag {self.bag}: {reason}' + (
            f'; {self.detail}' if self.detail else '')


_TYPESTORE = None


def typestore():
    """Return the (cached) ROS 2 Jazzy typestore."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def contract_qos(depth: int = 1000) -> Qos:
    """Return the contract's publisher QoS (RELIABLE, KEEP_LAST depth, VOLATILE)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


def qos_from_rclpy(profile) -> Qos:
    """Return an rclpy QoSProfile (a publisher's, from the graph) as rosbags' Qos."""
    def dur(d) -> QosTime:
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return QosTime(sec, nsec)
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               dur(profile.deadline), dur(profile.lifespan),
               QosLiveliness(int(profile.liveliness)), dur(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def qos_dicts(profiles: Sequence[Qos]) -> list:
    """Return QoS profiles as rosbag2 (metadata version 9) writes them: short lowercase names."""
    def t(d: QosTime) -> dict:
        return {'sec': int(d.sec), 'nsec': int(d.nsec)}
    return [{'history': q.history.name.lower(), 'depth': int(q.depth),
             'reliability': q.reliability.name.lower(),
             'durability': q.durability.name.lower(), 'deadline': t(q.deadline),
             'lifespan': t(q.lifespan), 'liveliness': q.liveliness.name.lower(),
             'liveliness_lease_duration': t(q.liveliness_lease_duration),
             'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)}
            for q in profiles]


def _yaml(value) -> str:
    return yaml.safe_dump(value, default_flow_style=False, sort_keys=False)


class _File:
    """
    The MCAP writer's output stream: its bytes reach the file only at :meth:`commit`.

    ``durable`` is the file's length: every byte below it is a complete record
    on disk.  A failed commit cuts the file back to it and keeps the bytes.
    """

    def __init__(self, path: Path):
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.durable = 0
        self.buf = bytearray()
        self.failed: Optional[OSError] = None
        self.unusable = False

    # the stream interface mcap.writer.Writer uses
    def write(self, data) -> int:
        self.buf += data
        return len(data)

    def tell(self) -> int:
        return self.durable + len(self.buf)

    def flush(self) -> None:
        """Do nothing: :meth:`commit` is the writer's own decision."""

    def commit(self) -> bool:
        """Write the held bytes at the file's end; on OSError remember it and cut back."""
        if self.unusable:
            return False
        try:
            with memoryview(self.buf) as view:
                done = 0
                while done < len(view):
                    done += os.pwrite(self.fd, view[done:], self.durable + done)
        except OSError as exc:
            if self.failed is None:
                self.failed = exc
            self.cut()
            return False
        self.durable += len(self.buf)
        self.buf.clear()
        return True

    def cut(self) -> None:
        """Cut the file back to its last complete chunk (a failed write may have left part)."""
        try:
            os.ftruncate(self.fd, self.durable)
        except OSError:
            self.unusable = True      # not even that: the file stays as the kernel has it

    def close(self) -> None:
        try:
            os.close(self.fd)
        except OSError:
            pass


class _Replay:
    """
    Stream of a new MCAP writer that replays a file's first ``end`` bytes.

    Below ``end`` every byte written must equal the file's (else
    :class:`_ReplayMismatch`); beyond it the bytes go to the :class:`_File`.
    """

    def __init__(self, file: _File, end: int):
        self.file = file
        self.end = end
        self.pos = 0
        self.src = open(file.path, 'rb')

    def write(self, data) -> int:
        data = bytes(data)
        if self.pos < self.end:
            k = min(len(data), self.end - self.pos)
            if os.pread(self.src.fileno(), k, self.pos) != data[:k]:
                raise _ReplayMismatch(f'replayed bytes differ from the file at {self.pos}')
            self.file.buf += data[k:]
        else:
            self.file.buf += data
        self.pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        """Do nothing (as :meth:`_File.flush`)."""


class _ReplayMismatch(McapError):
    pass


def _same(what: str, got: int, want: int) -> None:
    if got != want:
        raise _ReplayMismatch(f'replayed {what} id {got}, the file has {want}')


def _new_mcap(stream, chunk_bytes: int) -> Writer:
    # uncompressed chunks as ros2 bag's default; every CRC mcap can write
    return Writer(stream, chunk_size=int(chunk_bytes), compression=CompressionType.NONE,
                  enable_crcs=True, enable_data_crcs=True)


class BagWriter:
    """
    Write a rosbag2 MCAP bag from raw CDR payloads, as they arrive.

    ``path`` is the bag directory (must not exist).  ``metadata`` is the run's
    parameters (any JSON-serialisable dict).  Use as a context manager or call
    :meth:`close`; :meth:`abort` leaves the file as a crash would.  A failed
    write raises :class:`BagWriteError` (and every later one too); the bag is
    then still closed by :meth:`close`, with every message written before.
    """

    def __init__(self, path, metadata: Optional[Dict] = None, chunk_bytes: int = CHUNK_BYTES,
                 chunk_seconds: float = CHUNK_SECONDS, keep_free: int = 0):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already; a bag is never overwritten')
        if not hasattr(Writer, 'flush'):
            raise BagError(f'{self.path}: not written: eha_control needs mcap >= 1.6 '
                           '(mcap.writer.Writer.flush); pip install "mcap>=1.6"')
        self.chunk_bytes = int(chunk_bytes)
        self.chunk_seconds = float(chunk_seconds)
        self.keep_free = int(keep_free)
        run_json = json.dumps(metadata, sort_keys=True, default=str) if metadata else None
        self.custom_data: Dict[str, str] = {}
        if run_json is not None:
            self.custom_data[CUSTOM_DATA_KEY] = run_json
        self._topics: Dict[str, dict] = {}     # topic -> channel id, type, hash, QoS
        self._schemas: Dict[str, int] = {}
        self.counts: Dict[str, int] = {}
        self.dropped = 0          # accepted messages that did not fit at close (lost)
        self.closed = False
        self.chunks = 0
        self._opened_at: Optional[float] = None
        self._t_min = 2 ** 63 - 1
        self._t_max = 0
        self._reserved = 0
        self._closing = False
        self._reserve = self.path / RESERVE_NAME
        self.path.mkdir(mode=0o755, parents=True)
        try:
            self._file = _File(self.mcap_path)
            self._mcap = _new_mcap(self._file, self.chunk_bytes)
            self._mcap.start(profile='ros2', library=f'eha_control-{__version__}')
            if run_json is not None:
                self._mcap.add_metadata(RUN_METADATA_NAME, {'json': run_json})
            if not self._file.commit():
                raise self._file.failed
            self._check_space()
        except OSError as exc:
            # nothing was recorded (a full disk at the start): leave nothing behind
            if hasattr(self, '_file'):
                self._file.close()
            shutil.rmtree(self.path, ignore_errors=True)
            raise BagWriteError(self.path, exc, 'nothing was recorded') from None

    @property
    def mcap_path(self) -> Path:
        """Return the single ``.mcap`` file of the bag."""
        return self.path / f'{self.path.name}.mcap'

    @property
    def failed(self) -> Optional[OSError]:
        """Return the first error writing the file (None while all is well)."""
        return self._file.failed

    def add_topic(self, topic: str, msgtype: str,
                  qos: Optional[Sequence[Qos]] = None, msgdef: Optional[str] = None) -> None:
        """
        Register a topic (once) with its type and offered QoS (one per publisher).

        ``msgdef``: the type's definition (``.msg`` text with its dependencies,
        as rosbag2 stores it) for a type the Jazzy typestore lacks.
        """
        if topic in self._topics:
            return
        qos = list(qos) if qos is not None else [contract_qos()]
        if msgdef is None:
            msgdef, _ = typestore().generate_msgdef(msgtype, ros_version=2)
            digest = typestore().hash_rihs01(msgtype)
        else:
            digest = UNKNOWN_HASH
        if msgtype not in self._schemas:
            encoding = 'ros2idl' if msgdef.startswith(IDL_PREFIX) else 'ros2msg'
            self._schemas[msgtype] = self._mcap.register_schema(
                msgtype, encoding, msgdef.encode())
        profiles = qos_dicts(qos)
        cid = self._mcap.register_channel(
            topic, 'cdr', self._schemas[msgtype],
            {'offered_qos_profiles': _yaml(profiles).strip(), 'topic_type_hash': digest})
        self._topics[topic] = {'id': cid, 'type': msgtype, 'hash': digest, 'qos': profiles}
        self.counts[topic] = 0
        if self._opened_at is None:
            self._opened_at = time.monotonic()

    def has_topic(self, topic: str) -> bool:
        """Return whether ``topic`` is registered."""
        return topic in self._topics

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """
        Write one serialised message; ``timestamp_ns`` becomes the MCAP log time.

        Raises :class:`BagWriteError` if the file could not be written (this
        message is kept for :meth:`close`) or had failed before (it is not).
        """
        if self._file.failed is not None:
            raise BagWriteError(self.path, self._file.failed, 'the bag failed before')
        t = int(timestamp_ns)
        self._mcap.add_message(self._topics[topic]['id'], log_time=t, data=data,
                               publish_time=t)
        self.counts[topic] += 1
        if t < self._t_min:
            self._t_min = t
        if t > self._t_max:
            self._t_max = t
        now = time.monotonic()
        if self._opened_at is None:
            self._opened_at = now
        # the MCAP writer closed a chunk itself (chunk_bytes), or the open one is old
        if self._file.buf or now - self._opened_at >= self.chunk_seconds:
            self._end_chunk()
            self._raise_if_failed()

    def _raise_if_failed(self) -> None:
        if self._file.failed is not None:
            raise BagWriteError(self.path, self._file.failed)

    def _end_chunk(self) -> None:
        """Close the open chunk, write it to the file, check the space."""
        self._opened_at = None
        self._mcap.flush()
        if self._file.buf:
            if not self._file.commit():
                return
            self.chunks += 1
        try:
            self._check_space()
        except OSError as exc:
            self._file.failed = exc

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``metadata.yaml`` custom_data entry (written at close)."""
        if not isinstance(value, str):
            raise TypeError(f'custom_data {key!r}: a string, not {value!r}')
        self.custom_data[key] = value

    def flush_if_stale(self) -> bool:
        """
        Close the open chunk if it is older than ``chunk_seconds`` (call from a timer).

        Raises :class:`BagWriteError` if that write failed.
        """
        if self.closed or self._file.failed is not None or self._opened_at is None:
            return False
        if time.monotonic() - self._opened_at < self.chunk_seconds:
            return False
        self._end_chunk()
        self._raise_if_failed()
        return True

    def flush(self) -> None:
        """Close the open chunk now and hand the bytes to the kernel."""
        if not self.closed and self._file.failed is None:
            self._end_chunk()
            self._raise_if_failed()

    def _check_space(self) -> None:
        """Grow the reserve with the summary; refuse to go on below ``keep_free``."""
        if self._closing:
            return
        need = (RESERVE_BASE + 2 * self.chunk_bytes + 16 * 1024
                + RESERVE_PER_CHUNK * (self.chunks + 1))
        if need > self._reserved:
            fd = os.open(self._reserve, os.O_WRONLY | os.O_CREAT, 0o644)
            try:
                os.posix_fallocate(fd, 0, need + RESERVE_STEP)
            finally:
                os.close(fd)
            self._reserved = need + RESERVE_STEP
        if self.keep_free > 0:
            st = os.statvfs(self.path)
            free = st.f_bavail * st.f_frsize
            if free < self.keep_free:
                raise OSError(errno.ENOSPC, f'{os.strerror(errno.ENOSPC)} ({free} bytes '
                              f'free; {self.keep_free} are kept free)')

    def _release_reserve(self) -> None:
        """Delete the reserve file: its space is what closing writes into."""
        try:
            os.unlink(self._reserve)
        except FileNotFoundError:
            pass
        self._reserved = 0
        self._closing = True

    def _bag_information(self) -> dict:
        """Return metadata.yaml's ``rosbag2_bagfile_information``, as rosbag2 writes it."""
        name = self.mcap_path.name
        count = sum(self.counts.values())
        start = self._t_min if count else 0
        duration = max(0, self._t_max - start) if count else 0
        return {
            'version': 9, 'storage_identifier': 'mcap', 'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': topic, 'type': t['type'],
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t['qos'],
                                    'type_description_hash': t['hash']},
                 'message_count': self.counts[topic]}
                for topic, t in self._topics.items()],
            'compression_format': '', 'compression_mode': '', 'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': dict(self.custom_data) or None, 'ros_distro': ROS_DISTRO}

    def close(self) -> None:
        """
        Finish the file (summary, footer) and write ``metadata.yaml``.

        Also after a failed write: the reserve is freed first and the open
        chunk written into it; only if even that fails is the open chunk
        dropped (and the counts with it).  Raises :class:`BagWriteError` if the
        summary or ``metadata.yaml`` cannot be written (the file then ends at
        its last complete chunk, which ``eha_control.bag.recover`` reads).
        """
        if self.closed:
            return
        self.closed = True
        f = self._file
        try:
            self._release_reserve()
            if f.unusable:
                raise BagWriteError(self.path, f.failed, 'the file could not be cut back; '
                                    'eha_control.bag.recover reads its complete chunks')
            self._mcap.flush()
            if f.buf and not f.commit():
                self._drop_pending()
            info = self._bag_information()
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': _yaml(info).strip()})
            self._mcap.finish()
            if not f.commit():
                raise BagWriteError(self.path, f.failed, 'metadata.yaml not written; the MCAP '
                                    'file ends with its last complete chunk '
                                    '(eha_control.bag.recover reads it)')
        finally:
            f.close()
        meta = self.path / 'metadata.yaml'
        tmp = meta.with_suffix('.yaml.tmp')
        try:
            tmp.write_text(_yaml({'rosbag2_bagfile_information': info}))
            tmp.replace(meta)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise BagWriteError(self.path, exc, 'metadata.yaml not written; the MCAP file is '
                                'complete') from None

    def _drop_pending(self) -> None:
        """
        Forget the chunk that did not fit: rebuild the writer from the file's complete chunks.

        The new MCAP writer is given the file's records again (same calls, same
        chunk boundaries); :class:`_Replay` checks that it writes the very bytes
        the file holds, so its summary indexes exactly them.
        """
        f = self._file
        f.buf.clear()
        f.cut()
        replay = _Replay(f, f.durable)
        w = _new_mcap(replay, self.chunk_bytes)
        kept: Dict[int, int] = {}
        t_min, t_max = 2 ** 63 - 1, 0
        try:
            with open(self.mcap_path, 'rb') as src:
                for rec in StreamReader(src, emit_chunks=True).records:
                    if isinstance(rec, mrec.Header):
                        w.start(profile=rec.profile, library=rec.library)
                    elif isinstance(rec, mrec.Metadata):
                        w.add_metadata(rec.name, dict(rec.metadata))
                    elif isinstance(rec, mrec.Chunk):
                        for r in chunk_records(decompress_chunk(rec)):
                            if isinstance(r, mrec.Schema):
                                _same('schema', w.register_schema(r.name, r.encoding, r.data),
                                      r.id)
                            elif isinstance(r, mrec.Channel):
                                _same('channel', w.register_channel(
                                    r.topic, r.message_encoding, r.schema_id,
                                    dict(r.metadata)), r.id)
                            elif isinstance(r, mrec.Message):
                                w.add_message(r.channel_id, r.log_time, r.data,
                                              r.publish_time, r.sequence)
                                kept[r.channel_id] = kept.get(r.channel_id, 0) + 1
                                t_min, t_max = min(t_min, r.log_time), max(t_max, r.log_time)
                        w.flush()
        except EndOfFile:
            pass
        except McapError as exc:
            raise BagWriteError(self.path, OSError(errno.EIO, str(exc)), (
                'the chunk that did not fit could not be left out; the MCAP file ends with '
                'its last complete chunk (eha_control.bag.recover reads it)')) from None
        finally:
            replay.src.close()
        if replay.pos != f.durable:
            raise BagWriteError(self.path, OSError(errno.EIO, 'replay ended early'), (
                'the MCAP file ends with its last complete chunk (eha_control.bag.recover '
                'reads it)'))
        self._mcap = w
        for topic, t in self._topics.items():
            n = kept.get(t['id'], 0)
            self.dropped += self.counts[topic] - n
            self.counts[topic] = n
        self._t_min, self._t_max = t_min, t_max

    def abort(self) -> None:
        """Flush what was written and stop, without summary or metadata.yaml (tests)."""
        if not self.closed:
            self.closed = True
            if self._file.failed is None:
                self._end_chunk()
            self._file.close()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
