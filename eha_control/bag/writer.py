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
"""

import json
import time
from io import BytesIO
from pathlib import Path
from typing import Dict, Optional, Sequence

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter, write_record, write_string, write_uint32
from rosbags.typesys import get_typestore, Stores

from eha_control.bag.reader import CUSTOM_DATA_KEY, RUN_METADATA_NAME

CHUNK_BYTES = 64 * 1024
CHUNK_SECONDS = 0.1

_TYPESTORE = None


def typestore():
    """Return the (cached) ROS 2 Jazzy typestore."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def contract_qos(depth: int = 10) -> Qos:
    """Return the contract's publisher QoS (RELIABLE, KEEP_LAST depth, VOLATILE)."""
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
               zero, zero, QosLiveliness.AUTOMATIC, zero, False)


class _McapStorage(McapWriter):
    """rosbags' MCAP storage with a small, time-bounded chunk and a flush per chunk."""

    def __init__(self, path: Path, compression, chunk_bytes: int, chunk_seconds: float,
                 run_json: Optional[str]):
        super().__init__(path, compression)
        self.chunk_bytes = chunk_bytes
        self.chunk_seconds = chunk_seconds
        self.opened_at: Optional[float] = None
        self.chunks_written = 0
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
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() >= self.chunk_bytes or (
                time.monotonic() - self.opened_at >= self.chunk_seconds):
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Close the open chunk (if it holds anything) and flush the file."""
        if self.chunk.bio.tell():
            self.close_chunk()
            self.chunks_written += 1
        self.opened_at = None
        self.bio.flush()

    def flush_if_stale(self) -> bool:
        if self.opened_at is not None and (
                time.monotonic() - self.opened_at >= self.chunk_seconds):
            self.flush_chunk()
            return True
        return False


class _Writer(Writer):
    def __init__(self, path, chunk_bytes, chunk_seconds, run_json):
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._chunk_args = (chunk_bytes, chunk_seconds, run_json)

    def open(self) -> None:
        self.path.mkdir(mode=0o755, parents=True)
        self.storage = _McapStorage(self.path, self.compression_mode, *self._chunk_args)


class BagWriter:
    """
    Write a rosbag2 MCAP bag from raw CDR payloads, as they arrive.

    ``path`` is the bag directory (must not exist).  ``metadata`` is the run's
    parameters (any JSON-serialisable dict).  Use as a context manager or call
    :meth:`close`; :meth:`abort` leaves the file as a crash would.
    """

    def __init__(self, path, metadata: Optional[Dict] = None, chunk_bytes: int = CHUNK_BYTES,
                 chunk_seconds: float = CHUNK_SECONDS):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already; a bag is never overwritten')
        run_json = json.dumps(metadata, sort_keys=True, default=str) if metadata else None
        self._writer = _Writer(self.path, chunk_bytes, chunk_seconds, run_json)
        if run_json is not None:
            self._writer.set_custom_data(CUSTOM_DATA_KEY, run_json)
        self._writer.open()
        self._conns: Dict[str, object] = {}
        self.counts: Dict[str, int] = {}
        self.closed = False

    @property
    def mcap_path(self) -> Path:
        """Return the single ``.mcap`` file of the bag."""
        return self._writer.storage.path if self._writer.storage else (
            self.path / f'{self.path.name}.mcap')

    def add_topic(self, topic: str, msgtype: str,
                  qos: Optional[Sequence[Qos]] = None) -> None:
        """Register a topic (once) with its type and offered QoS."""
        if topic in self._conns:
            return
        qos = list(qos) if qos is not None else [contract_qos()]
        self._conns[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore(), offered_qos_profiles=qos)
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write one serialised message; ``timestamp_ns`` becomes the MCAP log time."""
        self._writer.write(self._conns[topic], int(timestamp_ns), data)
        self.counts[topic] += 1

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``metadata.yaml`` custom_data entry (written at close)."""
        self._writer.set_custom_data(key, value)

    def flush_if_stale(self) -> bool:
        """Close the open chunk if it is older than ``chunk_seconds`` (call from a timer)."""
        return self._writer.storage.flush_if_stale() if self._writer.storage else False

    def flush(self) -> None:
        """Close the open chunk now and hand the bytes to the kernel."""
        if self._writer.storage:
            self._writer.storage.flush_chunk()

    def close(self) -> None:
        """Finish the file (summary, footer) and write ``metadata.yaml``."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def abort(self) -> None:
        """Flush what was written and stop, without summary or metadata.yaml (tests)."""
        if not self.closed:
            self.closed = True
            self.flush()
            self._writer.storage.bio.close()
            self._writer.storage = None

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
