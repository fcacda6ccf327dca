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
ROS-free writer of rosbag2 MCAP bags from already-serialised CDR bytes.

Built on ``rosbags.rosbag2.Writer`` (version 9, MCAP storage, Jazzy
typestore), so ``metadata.yaml`` and the MCAP layout are what ``ros2 bag``
writes.  Two things are added for crash safety:

* Chunks are small and time bounded: a chunk is closed and the file flushed
  to the OS when it holds ``chunk_bytes`` or its first byte is older than
  ``chunk_seconds`` (checked on every write and by :meth:`BagWriter.flush_if_stale`,
  which a recorder calls from a timer).  A SIGKILLed writer therefore loses at
  most the open chunk: ``min(chunk_bytes of data, chunk_seconds + timer period)``.
  (Flushing hands data to the kernel; it survives a killed process, not a
  power cut: there is no fsync.)
* The run's parameters (a JSON-able dict) are stored twice: in
  ``metadata.yaml`` ``custom_data['eha_control.run']`` (written at close, the
  rosbag2 place for user data, and repeated by rosbags in the MCAP ``rosbag2``
  metadata record), and in an MCAP Metadata record named ``eha_control``
  (key ``json``) written and flushed right after the file header, so a killed
  recorder's bag still says how the run was configured.  That early record is
  not listed in the summary's metadata index (rosbags indexes only its own),
  so index-based readers see it only through ``metadata.yaml``.

A full disk (ENOSPC, or any ``OSError`` while writing) never loses a
recorded run.  The writer keeps a reserve file (``.eha-space-reserve`` in the
bag directory, ``posix_fallocate``d, grown with the number of chunks) big
enough for one more chunk, the summary and ``metadata.yaml``.  On the first
failure the file is cut back to its last complete chunk, nothing more is
written, and :meth:`BagWriter.write` raises :class:`BagWriteError`; the
message that failed is kept in memory with the open chunk.  :meth:`BagWriter.close`
then deletes the reserve and writes that chunk, the summary and
``metadata.yaml`` into the freed space, so the bag is complete and holds every
message :meth:`BagWriter.write` accepted.  ``keep_free`` (bytes) makes the
writer stop the same way when less than that is free on the bag's file system
(checked at every chunk), leaving room to the other writers of that disk.  A
killed writer leaves the reserve file behind; readers ignore it.

rosbags' public ``Writer`` has neither chunk control nor a flush, so
:class:`_McapStorage` subclasses its MCAP storage and uses its module's record
helpers.  That ties the writer to rosbags' internals: the versions it is known
to work with are ``ROSBAGS_RANGE`` (also the bound in requirements.txt and
package.xml), and test_bag_io checks every internal it touches, so a rosbags
that changed them fails a test, not a recording.  ``metadata.yaml`` and the
MCAP ``rosbag2`` record get ``ros_distro`` of the recording (rosbags writes
its own name there).
"""

from collections import defaultdict
import errno
from io import BytesIO
import json
import os
import shutil
import time
from pathlib import Path
from typing import Dict, Optional, Sequence

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk, write_record
from rosbags.rosbag2.storage_mcap import write_string, write_uint32
from rosbags.typesys import get_typestore, Stores

from eha_control.bag.reader import CUSTOM_DATA_KEY, RUN_METADATA_NAME

# rosbags versions whose McapWriter internals this module is known to work with
ROSBAGS_RANGE = ('0.10.11', '0.12')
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


class _McapStorage(McapWriter):
    """
    rosbags' MCAP storage with a small, time-bounded chunk and a flush per chunk.

    Every write to the file goes through :meth:`_guarded`: on the first
    ``OSError`` the storage remembers it (``failed``), cuts the file back to the
    end of its last complete chunk (``durable``) and writes nothing more except
    what :meth:`BagWriter.close` asks for after freeing the reserve.
    """

    def __init__(self, path: Path, compression, chunk_bytes: int, chunk_seconds: float,
                 run_json: Optional[str], keep_free: int = 0):
        super().__init__(path, compression)
        self.chunk_bytes = chunk_bytes
        self.chunk_seconds = chunk_seconds
        self.keep_free = int(keep_free)
        self.opened_at: Optional[float] = None
        self.failed: Optional[OSError] = None
        self.unusable = False
        self.closing = False
        self.reserve_path = path / RESERVE_NAME
        self.ros_distro = ROS_DISTRO
        self.reserved = 0
        # the last chunk that may still have to be written, plus its message indexes
        self.chunk_limit = 2 * min(int(chunk_bytes), 2 ** 20) + 16 * 1024
        if run_json is not None:
            rec = BytesIO()
            write_string(rec, RUN_METADATA_NAME)
            kv = BytesIO()
            write_string(kv, 'json')
            write_string(kv, run_json)
            write_uint32(rec, kv.tell())
            rec.write(kv.getbuffer())
            write_record(self.bio, 0x0C, rec)
        self.bio.flush()
        self.durable = (self.bio.tell(), 0, 0)   # file offset, chunks, newest log time
        self._check_space()

    @property
    def chunks_written(self) -> int:
        return len(self.chunks)

    def _touch(self) -> None:
        if self.opened_at is None:
            self.opened_at = time.monotonic()

    def add_msgtype(self, connection) -> None:
        self._touch()
        super().add_msgtype(connection)

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        self._touch()
        super().add_connection(connection, offered_qos_profiles)

    def write(self, connection, timestamp: int, data) -> None:
        self._touch()
        # rosbags closes a chunk itself above 1 MiB: that write to the file is guarded too
        self._guarded(super().write, connection, timestamp, data)
        if self.failed is None and (self.chunk.bio.tell() >= self.chunk_bytes or (
                time.monotonic() - self.opened_at >= self.chunk_seconds)):
            self.flush_chunk()

    def _guarded(self, op, *args, force: bool = False) -> None:
        """Run a file operation; on OSError remember it and cut back to the last chunk."""
        if self.unusable or (self.failed is not None and not force):
            return
        pending = self.chunk
        try:
            op(*args)
        except OSError as exc:
            if self.failed is None:
                self.failed = exc
            # close_chunk makes a new pending chunk only once the old one is
            # written: the old one, untouched, is what the file lacks
            self.chunk = pending
            self._rewind()

    def _rewind(self) -> None:
        offset, n_chunks, _ = self.durable
        del self.chunks[n_chunks:]
        try:
            self.bio.close()          # its buffer may not flush: the bytes are cut below
        except OSError:
            pass
        try:
            self.bio = self.path.open('r+b')
            self.bio.truncate(offset)
            self.bio.seek(offset)
        except OSError:
            self.unusable = True      # not even that: the file stays as the kernel has it

    def _flush_chunk(self) -> None:
        end_time = max(self.durable[2], self.chunk.message_end_time)
        if self.chunk.bio.tell():
            self.close_chunk()
        self.opened_at = None
        self.bio.flush()
        self.durable = (self.bio.tell(), len(self.chunks), end_time)

    def flush_chunk(self, force: bool = False) -> None:
        """Close the open chunk (if it holds anything) and flush the file."""
        self._guarded(self._flush_chunk, force=force)
        self._guarded(self._check_space)

    def flush_if_stale(self) -> bool:
        if self.opened_at is not None and (
                time.monotonic() - self.opened_at >= self.chunk_seconds):
            self.flush_chunk()
            return True
        return False

    def _check_space(self) -> None:
        """Grow the reserve with the summary; refuse to go on below ``keep_free``."""
        if self.closing:
            return
        need = RESERVE_BASE + self.chunk_limit + RESERVE_PER_CHUNK * (len(self.chunks) + 1)
        if need > self.reserved:
            fd = os.open(self.reserve_path, os.O_WRONLY | os.O_CREAT, 0o644)
            try:
                os.posix_fallocate(fd, 0, need + RESERVE_STEP)
            finally:
                os.close(fd)
            self.reserved = need + RESERVE_STEP
        if self.keep_free > 0:
            st = os.statvfs(self.path)
            free = st.f_bavail * st.f_frsize
            if free < self.keep_free:
                raise OSError(errno.ENOSPC, f'{os.strerror(errno.ENOSPC)} ({free} bytes '
                              f'free; {self.keep_free} are kept free)')

    def close(self, version: int, metadata: str) -> None:
        # rosbags names itself as the distro; the bag was recorded on ROS_DISTRO
        super().close(version, _with_distro(metadata, self.ros_distro))

    def release_reserve(self) -> None:
        """Delete the reserve file: its space is what closing writes into."""
        try:
            os.unlink(self.reserve_path)
        except FileNotFoundError:
            pass
        self.reserved = 0
        self.closing = True

    def drop_pending(self) -> Dict[int, int]:
        """Forget the open chunk (it did not fit); return its message counts per channel."""
        dropped = {cid: len(msgs) for cid, msgs in self.chunk.msgs.items()}
        for cid, n in dropped.items():
            self.channel_stats[cid] -= n
        self.message_end_time = self.durable[2]
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        return dropped


def _with_distro(text: str, distro: str) -> str:
    """Replace rosbags' ``ros_distro: rosbags`` line (metadata YAML text) by ``distro``."""
    return '\n'.join(
        (line.split(':')[0] + f': {distro}') if line.strip() == 'ros_distro: rosbags' else line
        for line in text.split('\n'))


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


class _Writer(Writer):
    def __init__(self, path, chunk_bytes, chunk_seconds, run_json, keep_free):
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._chunk_args = (chunk_bytes, chunk_seconds, run_json, keep_free)

    def open(self) -> None:
        self.path.mkdir(mode=0o755, parents=True)
        try:
            self.storage = _McapStorage(self.path, self.compression_mode, *self._chunk_args)
        except OSError as exc:
            # nothing was recorded (a full disk at the start): leave nothing behind
            shutil.rmtree(self.path, ignore_errors=True)
            raise BagWriteError(self.path, exc, 'nothing was recorded') from None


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
        run_json = json.dumps(metadata, sort_keys=True, default=str) if metadata else None
        self._writer = _Writer(self.path, chunk_bytes, chunk_seconds, run_json, keep_free)
        if run_json is not None:
            self._writer.set_custom_data(CUSTOM_DATA_KEY, run_json)
        self._writer.open()
        self._conns: Dict[str, object] = {}
        self.counts: Dict[str, int] = {}
        self.dropped = 0          # accepted messages that did not fit at close (lost)
        self.closed = False

    @property
    def mcap_path(self) -> Path:
        """Return the single ``.mcap`` file of the bag."""
        return self._writer.storage.path if self._writer.storage else (
            self.path / f'{self.path.name}.mcap')

    @property
    def failed(self) -> Optional[OSError]:
        """Return the first error writing the file (None while all is well)."""
        storage = self._writer.storage
        return storage.failed if storage is not None else None

    def add_topic(self, topic: str, msgtype: str,
                  qos: Optional[Sequence[Qos]] = None, msgdef: Optional[str] = None) -> None:
        """
        Register a topic (once) with its type and offered QoS (one per publisher).

        ``msgdef``: the type's definition (``.msg`` text with its dependencies,
        as rosbag2 stores it) for a type the Jazzy typestore lacks.
        """
        if topic in self._conns:
            return
        qos = list(qos) if qos is not None else [contract_qos()]
        if msgdef is None:
            self._conns[topic] = self._writer.add_connection(
                topic, msgtype, typestore=typestore(), offered_qos_profiles=qos)
        else:
            self._conns[topic] = self._writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01='RIHS01_' + '0' * 64,
                offered_qos_profiles=qos)
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        """Return whether ``topic`` is registered."""
        return topic in self._conns

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """
        Write one serialised message; ``timestamp_ns`` becomes the MCAP log time.

        Raises :class:`BagWriteError` if the file could not be written (this
        message is kept for :meth:`close`) or had failed before (it is not).
        """
        if self.failed is not None:
            raise BagWriteError(self.path, self.failed, 'the bag failed before')
        self._writer.write(self._conns[topic], int(timestamp_ns), data)
        self.counts[topic] += 1
        self._raise_if_failed()

    def _raise_if_failed(self) -> None:
        if self.failed is not None:
            raise BagWriteError(self.path, self.failed)

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``metadata.yaml`` custom_data entry (written at close)."""
        self._writer.set_custom_data(key, value)

    def flush_if_stale(self) -> bool:
        """
        Close the open chunk if it is older than ``chunk_seconds`` (call from a timer).

        Raises :class:`BagWriteError` if that write failed.
        """
        if self._writer.storage is None or self.failed is not None:
            return False
        done = self._writer.storage.flush_if_stale()
        self._raise_if_failed()
        return done

    def flush(self) -> None:
        """Close the open chunk now and hand the bytes to the kernel."""
        if self._writer.storage and self.failed is None:
            self._writer.storage.flush_chunk()
            self._raise_if_failed()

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
        storage = self._writer.storage
        storage.release_reserve()
        storage.flush_chunk(force=True)
        if storage.unusable:
            raise BagWriteError(self.path, storage.failed, 'the file could not be reopened; '
                                'eha_control.bag.recover reads its complete chunks')
        if storage.chunk.bio.tell():       # did not fit: drop it, honestly counted
            dropped = storage.drop_pending()
            names = {c.id: c.topic for c in self._writer.connections}
            for cid, n in dropped.items():
                self._writer.counts[cid] -= n
                self.counts[names[cid]] -= n
            self.dropped = sum(dropped.values())
            self._writer.max_timestamp = min(self._writer.max_timestamp, storage.durable[2])
        try:
            self._writer.close()
        except OSError as exc:
            detail = 'metadata.yaml not written; the MCAP file is complete'
            if self._writer.storage is not None:    # the summary failed: back to the chunks
                storage._rewind()
                if not storage.unusable:
                    storage.bio.close()
                detail = ('metadata.yaml not written; the MCAP file ends with its last '
                          'complete chunk (eha_control.bag.recover reads it)')
            raise BagWriteError(self.path, exc, detail) from None
        self._set_distro()

    def _set_distro(self) -> None:
        """Put ROS_DISTRO into metadata.yaml, atomically; on a full disk rosbags' stays."""
        meta = self.path / 'metadata.yaml'
        tmp = meta.with_suffix('.yaml.distro')
        try:
            tmp.write_text(_with_distro(meta.read_text(), ROS_DISTRO))
            tmp.replace(meta)
        except OSError:
            tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        """Flush what was written and stop, without summary or metadata.yaml (tests)."""
        if not self.closed:
            self.closed = True
            self._writer.storage.flush_chunk()
            self._writer.storage.bio.close()
            self._writer.storage = None

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
