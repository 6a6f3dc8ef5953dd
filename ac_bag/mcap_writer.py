"""A chunked MCAP writer for rosbag2 bag directories (no rclpy import).

Why not `mcap.writer.Writer`: it puts schemas and channels inside the current chunk (as
rosbag2's libmcap does) and has no way to close a chunk on a timer.  For a recorder that
may be SIGKILLed, the schema and channel of a topic are written outside any chunk the
moment the topic is added, and a chunk is closed (written to the OS, not fsynced) at
least every `max_chunk_age` seconds of wall time by a background thread, so a kill loses
at most that much.  The receive path only appends a tuple to a deque; message records,
message indexes and zstd/lz4 compression are done on the writer thread.

Layout (MCAP spec, profile `ros2`): magic, Header, the opening `rosbag2` Metadata record
(rosbag2's `update_metadata` at open), then Schema/Channel records and Chunks each
followed by its MessageIndex records, the closing `rosbag2` Metadata, DataEnd, the
summary (schemas, channels, Statistics, ChunkIndex, MetadataIndex, SummaryOffsets),
Footer, magic.  On close metadata.yaml is written next to the file (temp file + rename).

While recording, the file is a whole MCAP between writes: after each record written (a
chunk, a topic), the summary and footer of what the file holds follow it, and the next
record overwrites them.  metadata.yaml is rewritten for each new topic (readers such as
`rosbags` go by its topic list) and otherwise at most every second.  A recorder
that cannot close the bag (a folder that became read-only, SIGKILL) leaves a bag readers
open, up to its last chunk.

A write that fails (a full disk: ENOSPC, or any OSError) stops the recording cleanly:
the file is cut back to the end of the last whole record, so it stays a valid MCAP data
section; later messages are dropped and counted, and `error` says what happened.  A small
reserve file, deleted before the summary is written, leaves room for the summary and
metadata.yaml on a full disk; if even they fail, the file still ends on a whole record
and `ac_record --recover` rebuilds the bag.
"""

from __future__ import annotations

import collections
import dataclasses
import errno
import os
import struct
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Deque, Dict, List, Optional, Sequence, Tuple

from .bagmeta import (
    OfferedQos,
    TopicInfo,
    bag_metadata_node,
    emit,
    metadata_yaml_text,
    qos_to_channel_text,
)

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
LIBRARY = 'ac_bag 0.1.0 (rosbag2_storage_mcap layout)'
COMPRESSIONS = ('zstd', 'lz4', 'none')

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F

_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log, publish
RESERVE_BYTES = 256 * 1024  # room kept for the summary and metadata.yaml on a full disk
METADATA_REFRESH_SEC = 1.0  # metadata.yaml is rewritten at most this often while recording


def _str(s: str) -> bytes:
    b = s.encode('utf-8')
    return struct.pack('<I', len(b)) + b


def _map(d: Dict[str, str]) -> bytes:
    body = b''.join(_str(k) + _str(v) for k, v in d.items())
    return struct.pack('<I', len(body)) + body


def record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    return record(
        OP_SCHEMA,
        struct.pack('<H', schema_id)
        + _str(name)
        + _str(encoding)
        + struct.pack('<I', len(data))
        + data,
    )


def channel_record(
    channel_id: int, schema_id: int, topic: str, encoding: str, metadata: Dict[str, str]
) -> bytes:
    return record(
        OP_CHANNEL,
        struct.pack('<HH', channel_id, schema_id) + _str(topic) + _str(encoding) + _map(metadata),
    )


def metadata_record(name: str, metadata: Dict[str, str]) -> bytes:
    return record(OP_METADATA, _str(name) + _map(metadata))


def _compressor(compression: str):
    if compression == 'zstd':
        import zstandard

        return 'zstd', zstandard.ZstdCompressor(level=1).compress
    if compression == 'lz4':
        import lz4.frame

        return 'lz4', lz4.frame.compress
    if compression == 'none':
        return '', None
    raise ValueError(f'compression {compression!r} is not one of {COMPRESSIONS}')


@dataclasses.dataclass
class _Topic:
    info: TopicInfo
    channel_id: int
    sequence: int = 0


class _Chunk:
    """Message records of the open chunk and their per-channel index."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.index: Dict[int, List[Tuple[int, int]]] = {}
        self.start: Optional[int] = None  # log times of the first and last message
        self.end: Optional[int] = None
        self.opened = time.monotonic()

    def add(
        self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes
    ) -> None:
        offset = len(self.data)
        self.data += _MESSAGE_HEAD.pack(
            OP_MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time
        )
        self.data += data
        self.index.setdefault(channel_id, []).append((log_time, offset))
        if self.start is None or log_time < self.start:
            self.start = log_time
        if self.end is None or log_time > self.end:
            self.end = log_time


@dataclass
class _Summary:
    """What the summary section and metadata.yaml will hold, gathered as the bag is written."""

    schemas: Dict[str, Tuple[int, bytes]] = field(default_factory=dict)  # type -> (id, record)
    channel_records: List[bytes] = field(default_factory=list)
    chunk_indexes: List[bytes] = field(default_factory=list)
    metadata_indexes: List[bytes] = field(default_factory=list)
    counts: Dict[int, int] = field(default_factory=dict)  # channel id -> messages
    start: Optional[int] = None  # log times of the first and last message
    end: Optional[int] = None


@dataclass
class _Checkpoints:
    """metadata.yaml refreshes while recording (none when writing elsewhere: recovery)."""

    refresh_metadata: bool
    metadata_due: float = float('-inf')  # monotonic time of the next refresh


class BagWriter:
    """Writes one rosbag2 bag directory: `<dir>/<dir name>_0.mcap` and metadata.yaml.

    `add_topic` and `write` may be called from any thread; `write` is cheap (a deque
    append).  Call `start()` to close chunks from a background thread, or `drain()`
    yourself; `close()` finishes the file and writes metadata.yaml.
    """

    def __init__(
        self,
        bag_dir,
        compression: str = 'zstd',
        chunk_size: int = 1 << 20,
        max_chunk_age: float = 0.15,
        file_name: Optional[str] = None,
        output_path: Optional[Path] = None,
    ) -> None:
        """Open a bag in `bag_dir`.

        `file_name` defaults to rosbag2's `<dir name>_0.mcap`; `output_path` (used by
        recovery) writes the bytes elsewhere while metadata names `file_name`.
        """
        self.bag_dir = Path(bag_dir)
        if output_path is None and self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            # rosbag2 refuses an existing output directory too.
            raise FileExistsError(f'output directory {self.bag_dir} exists and is not empty')
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or f'{self.bag_dir.name}_0.mcap'
        self.path = Path(output_path) if output_path is not None else self.bag_dir / self.file_name
        self.compression, self._compress = _compressor(compression)
        self.chunk_size = int(chunk_size)
        self.max_chunk_age = float(max_chunk_age)

        self._queue: Deque[tuple] = collections.deque()
        self._file_lock = threading.Lock()  # file, schemas, channels, summary state
        self._drain_lock = threading.Lock()  # one drainer at a time
        self._topics: Dict[str, _Topic] = {}
        self._by_channel: Dict[int, _Topic] = {}
        self._summary = _Summary()
        self._chunk = _Chunk()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._closed = False
        self.error: Optional[str] = None  # why recording stopped (a failed write), or None
        self._dropped_on_write = 0  # messages refused by write() (receive thread)
        self._dropped_on_drain = 0  # queued or chunked when recording stopped (drainer)
        self.complete = False  # close() wrote the summary, footer and metadata.yaml

        # Unbuffered: every record reaches the OS whole or is cut off again (`_append`).
        self._file = open(self.path, 'wb', buffering=0)
        self._good_end = 0  # end of the last record written whole
        self._reserve = self.bag_dir / f'.{self.file_name}.reserve'
        self._checkpoints = _Checkpoints(refresh_metadata=output_path is None)
        try:
            self._append(MAGIC + record(OP_HEADER, _str(PROFILE) + _str(LIBRARY)), fail=False)
            self._append(self._metadata_record(), fail=False)
        except OSError:
            self._file.close()
            raise
        self._write_reserve()
        with self._file_lock:
            self._checkpoint()

    # -- writing to the file ------------------------------------------------------------

    def _append(self, data: bytes, fail: bool = True) -> bool:
        """Write `data` at the end of the file, all of it or none (call under the file lock).

        On an OSError the file is cut back to where it was, with the last checkpoint's
        summary and footer written again, and recording stops with the cause in `error`
        (or, with fail=False, the error is raised).
        """
        view = memoryview(data)
        try:
            while view:
                view = view[self._file.write(view) :]
        except OSError as exc:
            self._cut_back()
            if not fail:
                raise
            self._fail(exc)
            self._write_tail()  # the cut took the last checkpoint's; best effort
            return False
        self._good_end += len(data)
        return True

    def _write_tail(self) -> bool:
        """The summary and footer of what the file holds, after its end; the file stays put."""
        view = memoryview(self._tail())
        try:
            while view:
                view = view[self._file.write(view) :]
            self._file.seek(self._good_end)  # the next record goes over them
        except OSError as exc:
            self._cut_back()
            self._fail(exc)
            return False
        return True

    def _checkpoint(self) -> None:
        """After a record: the file a whole MCAP again, and metadata.yaml when it is due."""
        if self.error is not None or not self._write_tail():
            return
        checkpoints = self._checkpoints
        if checkpoints.refresh_metadata and time.monotonic() >= checkpoints.metadata_due:
            checkpoints.metadata_due = time.monotonic() + METADATA_REFRESH_SEC
            try:
                write_metadata_yaml(self.bag_dir, self._metadata_node())
            except OSError:
                pass  # a full or read-only disk: the next record's write says so

    def _truncate_at_end(self) -> None:
        try:
            os.ftruncate(self._file.fileno(), self._good_end)
        except OSError:
            pass  # nothing follows the footer but a checkpoint's bytes, which readers skip

    def _cut_back(self) -> None:
        try:
            os.ftruncate(self._file.fileno(), self._good_end)
            self._file.seek(self._good_end)
        except OSError:
            pass  # the file keeps a cut-off record; `ac_record --recover` stops before it

    def _fail(self, exc: OSError) -> None:
        if self.error is None:
            cause = exc.strerror or str(exc)
            code = errno.errorcode.get(exc.errno, '') if exc.errno else ''
            self.error = (
                f'cannot write {self.path}: {cause}{f" ({code})" if code else ""}; '
                f'recording stopped after {self.message_count} messages'
            )
        self._release_reserve()

    def _write_reserve(self) -> None:
        try:
            with open(self._reserve, 'wb') as f:
                f.write(bytes(RESERVE_BYTES))
        except OSError:
            self._release_reserve()  # no room for it: the bag is written without one

    def _release_reserve(self) -> None:
        try:
            self._reserve.unlink()
        except OSError:
            pass  # gone already, or the folder turned read-only: then it stays

    # -- set-up -------------------------------------------------------------------------

    def add_topic(
        self,
        topic: str,
        type_name: str,
        definition: str,
        type_hash: str,
        offered_qos: Sequence[OfferedQos],
        encoding: str = 'ros2msg',
    ) -> int:
        """Register a topic; its Schema and Channel reach the OS at once. Returns channel id."""
        with self._file_lock:
            if topic in self._topics:
                return self._topics[topic].channel_id
            channel_id = len(self._by_channel) + 1
            info = TopicInfo(topic, type_name, type_hash, list(offered_qos))
            entry = _Topic(info, channel_id)
            self._by_channel[channel_id] = entry
            if self.error is not None:
                return channel_id  # not recorded: its messages are dropped
            out = b''
            schema = self._summary.schemas.get(type_name)
            if schema is None:
                schema = (
                    len(self._summary.schemas) + 1,
                    schema_record(
                        len(self._summary.schemas) + 1,
                        type_name,
                        encoding,
                        definition.encode('utf-8'),
                    ),
                )
                out += schema[1]
            rec = channel_record(
                channel_id,
                schema[0],
                topic,
                'cdr',
                {
                    'offered_qos_profiles': qos_to_channel_text(info.offered_qos),
                    'topic_type_hash': type_hash,
                },
            )
            if not self._append(out + rec):
                return channel_id
            self._summary.schemas[type_name] = schema
            self._summary.channel_records.append(rec)
            self._topics[topic] = entry
            self._summary.counts[channel_id] = 0
            self._checkpoints.metadata_due = float('-inf')  # readers go by its topic list
            self._checkpoint()
            return channel_id

    # -- receive path -------------------------------------------------------------------

    def write(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Queue one serialized message (thread-safe, O(1)); dropped once recording stopped."""
        if self.error is not None:
            self._dropped_on_write += 1
            return
        self._queue.append((channel_id, log_time, publish_time, data))

    # -- chunking -----------------------------------------------------------------------

    def start(self) -> None:
        """Close chunks from a background thread (size or `max_chunk_age`, whichever first)."""
        self._thread = threading.Thread(target=self._run, name='ac_bag-writer', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        period = self.max_chunk_age / 4
        while not self._stop.wait(period):
            try:
                self.drain()
            except Exception as exc:  # never die silently: say why, stop recording
                with self._file_lock:
                    self._fail(OSError(f'{type(exc).__name__}: {exc}'))

    def drain(self, force: bool = False) -> None:
        """Move queued messages into chunks; close the open chunk when due (or `force`)."""
        with self._drain_lock:
            queue, chunk = self._queue, self._chunk
            for _ in range(len(queue)):
                if self.error is not None:
                    break
                channel_id, log_time, publish_time, data = queue.popleft()
                if channel_id not in self._summary.counts:
                    self._dropped_on_drain += 1  # a topic added after recording stopped
                    continue
                entry = self._by_channel[channel_id]
                chunk.add(channel_id, entry.sequence, log_time, publish_time, data)
                entry.sequence += 1
                if len(chunk.data) >= self.chunk_size:
                    self._close_chunk()
                    chunk = self._chunk
            age = time.monotonic() - chunk.opened
            if self.error is not None:
                self._discard()
                return
            if chunk.data and (force or age >= self.max_chunk_age):
                self._close_chunk()
            elif not chunk.data:
                chunk.opened = time.monotonic()

    def _discard(self) -> None:
        """Recording stopped: count what is queued or in the open chunk, and drop it."""
        queue, chunk = self._queue, self._chunk
        while queue:
            queue.popleft()
            self._dropped_on_drain += 1
        self._dropped_on_drain += sum(len(entries) for entries in chunk.index.values())
        self._chunk = _Chunk()

    def _close_chunk(self) -> None:
        chunk, self._chunk = self._chunk, _Chunk()
        raw = bytes(chunk.data)
        compressed = self._compress(raw) if self._compress else raw
        body = (
            struct.pack('<QQQI', chunk.start, chunk.end, len(raw), zlib.crc32(raw))
            + _str(self.compression)
            + struct.pack('<Q', len(compressed))
        )
        chunk_head = struct.pack('<BQ', OP_CHUNK, len(body) + len(compressed)) + body
        indexes = []
        for channel_id, entries in chunk.index.items():
            packed = b''.join(struct.pack('<QQ', t, o) for t, o in entries)
            indexes.append(
                (
                    channel_id,
                    record(OP_MESSAGE_INDEX, struct.pack('<HI', channel_id, len(packed)) + packed),
                )
            )
        with self._file_lock:
            if self.error is not None:
                self._dropped_on_drain += sum(len(entries) for entries in chunk.index.values())
                return
            chunk_start = self._good_end
            index_start = chunk_start + len(chunk_head) + len(compressed)
            offsets = {}
            position = index_start
            for channel_id, rec in indexes:
                offsets[channel_id] = position
                position += len(rec)
            index_length = position - index_start
            if not self._append(b''.join([chunk_head, compressed] + [rec for _, rec in indexes])):
                self._dropped_on_drain += sum(len(entries) for entries in chunk.index.values())
                return
            offsets_map = b''.join(struct.pack('<HQ', c, o) for c, o in offsets.items())
            self._summary.chunk_indexes.append(
                record(
                    OP_CHUNK_INDEX,
                    struct.pack(
                        '<QQQQ', chunk.start, chunk.end, chunk_start, index_start - chunk_start
                    )
                    + struct.pack('<I', len(offsets_map))
                    + offsets_map
                    + struct.pack('<Q', index_length)
                    + _str(self.compression)
                    + struct.pack('<QQ', len(compressed), len(raw)),
                )
            )
            for channel_id, entries in chunk.index.items():
                self._summary.counts[channel_id] += len(entries)
            assert chunk.start is not None and chunk.end is not None  # a chunk holds messages
            summary = self._summary
            summary.start = (
                chunk.start if summary.start is None else min(summary.start, chunk.start)
            )
            summary.end = chunk.end if summary.end is None else max(summary.end, chunk.end)
            self._checkpoint()

    # -- finishing ----------------------------------------------------------------------

    @property
    def message_count(self) -> int:
        return sum(self._summary.counts.values())

    @property
    def dropped(self) -> int:
        """Messages handed to write() that are not in the file because recording stopped."""
        return self._dropped_on_write + self._dropped_on_drain

    def topics(self) -> List[TopicInfo]:
        """Topic metadata with the counts of messages already in closed chunks."""
        out = []
        for entry in self._topics.values():
            count = self._summary.counts[entry.channel_id]
            out.append(dataclasses.replace(entry.info, message_count=count))
        return out

    def _metadata_node(self) -> dict:
        return bag_metadata_node(
            self.file_name,
            self.topics(),
            self.message_count,
            self._summary.start,
            self._summary.end,
        )

    def _metadata_record(self) -> bytes:
        """The `rosbag2` metadata record for the end of the file, indexed at that offset."""
        rec = metadata_record('rosbag2', {'serialized_metadata': emit(self._metadata_node())})
        self._summary.metadata_indexes.append(
            record(
                OP_METADATA_INDEX, struct.pack('<QQ', self._good_end, len(rec)) + _str('rosbag2')
            )
        )
        return rec

    def close(self) -> None:
        """Write the last chunk, summary, footer, then metadata.yaml. Idempotent.

        Never raises for a failed write: `error` names it, `complete` says whether the bag
        was finished (else the file ends on a whole record, for `ac_record --recover`).
        """
        if self._closed:
            return
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
        self.drain(force=True)
        with self._file_lock:
            self._closed = True
            self._release_reserve()  # room for what follows, if the disk is full
            # The checkpoint's bytes are the final tail's; on a failure `_append` writes the
            # last checkpoint's again, so the file stays a whole MCAP.
            finished = self._append(self._tail())
            if finished:
                self._truncate_at_end()
            self._file.close()
        if not finished:
            return
        try:
            write_metadata_yaml(self.bag_dir, self._metadata_node())
        except OSError as exc:
            self.error = (
                self.error + '; ' if self.error else ''
            ) + f'cannot write {self.bag_dir / "metadata.yaml"}: {exc.strerror or exc}'
            return
        self.complete = True

    def _tail(self) -> bytes:
        """The closing metadata record, DataEnd, the summary, the footer and the magic.

        The same bytes serve a checkpoint, which the next record overwrites, and the close:
        the closing record's index entry is not kept, so the next tail indexes its own.
        """
        indexed = len(self._summary.metadata_indexes)
        try:
            return self._tail_after(bytearray(self._metadata_record()))
        finally:
            del self._summary.metadata_indexes[indexed:]

    def _tail_after(self, tail: bytearray) -> bytes:
        """DataEnd, the summary, the footer and the magic, after the closing `tail` record."""
        tail += record(OP_DATA_END, struct.pack('<I', 0))
        summary_start = self._good_end + len(tail)
        groups = [
            (OP_SCHEMA, [rec for _, rec in self._summary.schemas.values()]),
            (OP_CHANNEL, self._summary.channel_records),
            (OP_STATISTICS, [self._statistics_record()]),
            (OP_CHUNK_INDEX, self._summary.chunk_indexes),
            (OP_METADATA_INDEX, self._summary.metadata_indexes),
        ]
        summary = bytearray()
        offsets = bytearray()
        for opcode, recs in groups:
            if not recs:
                continue
            group = b''.join(recs)
            offsets += record(
                OP_SUMMARY_OFFSET,
                struct.pack('<BQQ', opcode, summary_start + len(summary), len(group)),
            )
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += offsets
        footer_head = struct.pack('<BQQQ', OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(bytes(summary)))
        return bytes(tail + summary + footer_head + struct.pack('<I', crc) + MAGIC)

    def _statistics_record(self) -> bytes:
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in self._summary.counts.items())
        return record(
            OP_STATISTICS,
            struct.pack(
                '<QHIIIIQQ',
                self.message_count,
                len(self._summary.schemas),
                len(self._topics),
                0,
                len(self._summary.metadata_indexes),
                len(self._summary.chunk_indexes),
                self._summary.start or 0,
                self._summary.end or 0,
            )
            + struct.pack('<I', len(counts))
            + counts,
        )


def write_metadata_yaml(bag_dir: Path, node: dict) -> None:
    """metadata.yaml via a temp file and rename, so a reader never sees half a file."""
    tmp = Path(bag_dir) / 'metadata.yaml.tmp'
    try:
        tmp.write_text(metadata_yaml_text(node), encoding='utf-8')
    except OSError:
        tmp.unlink(missing_ok=True)  # no half file left behind on a full disk
        raise
    os.replace(tmp, Path(bag_dir) / 'metadata.yaml')
