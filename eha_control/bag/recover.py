# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Rewrite a bag that was not closed (a SIGKILLed recorder) as a complete bag.

The source is read record by record with ``mcap``'s stream reader until the
last complete record; every message found is copied, bytes unchanged, into a
new bag written by :class:`~eha_control.bag.writer.BagWriter`, which adds the
summary, footer and ``metadata.yaml`` (with the run parameters recovered from
the source's MCAP metadata record).  ``rosbags`` and ``ros2 bag`` can then read it.
Every chunk's CRC is checked first: a chunk whose bytes changed is refused
(:class:`~eha_control.bag.reader.BagCorrupt`, naming the file and the chunk),
not copied into a bag that would then carry a valid CRC over wrong values.
"""

from pathlib import Path
import shutil
from typing import Dict, Iterator

from mcap import records as mrec
from mcap.exceptions import EndOfFile
from mcap.stream_reader import StreamReader

from eha_control.bag.reader import _run_metadata, bag_files, BagError, check_chunk
from eha_control.bag.reader import chunk_records
from eha_control.bag.writer import BagWriter, typestore


def _records(path: Path) -> Iterator:
    """Yield the top-level records of ``path`` and those of each chunk, its CRC checked."""
    with open(path, 'rb') as fh:
        k = 0
        offset = fh.tell()
        try:
            for rec in StreamReader(fh, emit_chunks=True).records:
                if isinstance(rec, mrec.Chunk):
                    raw = check_chunk(path, k, offset, rec)
                    k += 1
                    yield from chunk_records(raw)
                else:
                    yield rec
                offset = fh.tell()
        except EndOfFile:
            pass


def recover(src, dst) -> Dict[str, int]:
    """
    Copy every complete message of bag ``src`` into a new, closed bag ``dst``.

    Returns the per-topic counts written.  Types unknown to the Jazzy typestore
    are skipped (their definitions cannot be re-hashed here).
    """
    files, meta = bag_files(Path(src))
    counts: Dict[str, int] = {}
    w = BagWriter(dst, metadata=_run_metadata(meta, _mcap_metadata(files[0])) or None)
    try:
        for f in files:
            _copy(f, w, counts)
    except BaseException:
        w.abort()                # no half-copied bag that looks complete
        shutil.rmtree(dst, ignore_errors=True)
        raise
    w.close()
    if not counts:
        raise BagError(f'{src}: no complete message to recover')
    return counts


def _mcap_metadata(path) -> Dict[str, Dict[str, str]]:
    """Return the MCAP metadata records BagWriter puts before the first message."""
    metadata: Dict[str, Dict[str, str]] = {}
    with open(path, 'rb') as fh:
        try:
            for rec in StreamReader(fh).records:
                if isinstance(rec, mrec.Metadata):
                    metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, (mrec.Message, mrec.Chunk)):
                    break
        except EndOfFile:
            pass
    return metadata


def _copy(path, w: BagWriter, counts: Dict[str, int]) -> None:
    """Write every complete message of one file whose type the typestore knows."""
    ts = typestore()
    schemas: Dict[int, str] = {}          # each file of a split bag numbers its own
    channels: Dict[int, mrec.Channel] = {}
    for rec in _records(path):
        if isinstance(rec, mrec.Schema):
            schemas[rec.id] = rec.name
        elif isinstance(rec, mrec.Channel):
            channels[rec.id] = rec
        elif isinstance(rec, mrec.Message):
            ch = channels.get(rec.channel_id)
            typ = schemas.get(ch.schema_id) if ch else None
            if typ is None or typ not in ts.fielddefs:
                continue
            if ch.topic not in counts:
                w.add_topic(ch.topic, typ)
                counts[ch.topic] = 0
            w.write(ch.topic, rec.log_time, rec.data)
            counts[ch.topic] += 1
