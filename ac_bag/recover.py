"""Rebuild a bag whose recorder died before closing it (no rclpy import).

A SIGKILLed `ac_record` leaves an MCAP file without summary and footer, possibly ending
inside a chunk, and no metadata.yaml.  MCAP's data section can be read front to back
(`mcap recover` does the same): Schema and Channel records, then Chunks.  Records are
read in order until the first one that is truncated or does not decode (wrong length,
failed decompression, CRC mismatch); every Schema, Channel and complete Chunk before it
is kept and rewritten as a complete bag (summary, footer, `rosbag2` metadata record,
metadata.yaml).  The original file is kept as `<file>.truncated`.
"""

from __future__ import annotations

import dataclasses
import os
import struct
import zlib
from pathlib import Path
from typing import Dict, Iterator, List, Tuple

from .bagmeta import qos_from_text
from .mcap_writer import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_MESSAGE,
    OP_SCHEMA,
    BagWriter,
)


class RecoverError(Exception):
    """The file is not an MCAP file, or no bag can be rebuilt from it."""


@dataclasses.dataclass
class RecoveredData:
    schemas: Dict[int, Tuple[str, str, bytes]]  # id -> name, encoding, data
    channels: Dict[int, Tuple[int, str, str, Dict[str, str]]]  # id -> schema, topic, enc, meta
    messages: List[Tuple[int, int, int, bytes]]  # channel, log, publish, data
    chunks: int
    stop_reason: str


class _Bad(Exception):
    pass


def _u(fmt: str, buf: bytes, pos: int):
    size = struct.calcsize(fmt)
    if pos + size > len(buf):
        raise _Bad('short field')
    return struct.unpack_from(fmt, buf, pos), pos + size


def _string(buf: bytes, pos: int) -> Tuple[str, int]:
    (n,), pos = _u('<I', buf, pos)
    if pos + n > len(buf):
        raise _Bad('short string')
    return buf[pos : pos + n].decode('utf-8'), pos + n


def _bytes(buf: bytes, pos: int, fmt: str = '<I') -> Tuple[bytes, int]:
    (n,), pos = _u(fmt, buf, pos)
    if pos + n > len(buf):
        raise _Bad('short bytes')
    return bytes(buf[pos : pos + n]), pos + n


def _string_map(buf: bytes, pos: int) -> Tuple[Dict[str, str], int]:
    (n,), pos = _u('<I', buf, pos)
    end = pos + n
    out = {}
    while pos < end:
        key, pos = _string(buf, pos)
        value, pos = _string(buf, pos)
        out[key] = value
    if pos != end:
        raise _Bad('bad map')
    return out, pos


def _records(buf: bytes, pos: int) -> Iterator[Tuple[int, bytes, int]]:
    """(opcode, body, end) for each whole record; raise _Bad at a truncated one."""
    while pos < len(buf):
        if pos + 9 > len(buf):
            raise _Bad(f'truncated record header at {pos}')
        opcode, length = struct.unpack_from('<BQ', buf, pos)
        end = pos + 9 + length
        if end > len(buf):
            raise _Bad(f'truncated record (opcode {opcode:#x}) at {pos}')
        yield opcode, buf[pos + 9 : end], end
        pos = end


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame

        return lz4.frame.decompress(data)
    raise _Bad(f'unknown compression {compression!r}')


def scan(path) -> RecoveredData:
    """Every schema, channel and message up to the first truncated or invalid record."""
    buf = Path(path).read_bytes()
    if not buf.startswith(MAGIC):
        raise RecoverError(f'{path} does not start with the MCAP magic')
    data = RecoveredData({}, {}, [], 0, 'end of file')

    def take(opcode: int, body: bytes, messages: List) -> None:
        if opcode == OP_SCHEMA:
            (sid,), p = _u('<H', body, 0)
            name, p = _string(body, p)
            enc, p = _string(body, p)
            sdata, p = _bytes(body, p)
            data.schemas[sid] = (name, enc, sdata)
        elif opcode == OP_CHANNEL:
            (cid, sid), p = _u('<HH', body, 0)
            topic, p = _string(body, p)
            enc, p = _string(body, p)
            meta, p = _string_map(body, p)
            data.channels[cid] = (sid, topic, enc, meta)
        elif opcode == OP_MESSAGE:
            (cid, _seq, log, pub), p = _u('<HIQQ', body, 0)
            messages.append((cid, log, pub, bytes(body[p:])))

    try:
        for opcode, body, _ in _records(buf, len(MAGIC)):
            if opcode in (OP_DATA_END, OP_FOOTER):
                data.stop_reason = 'data end'
                break
            if opcode != OP_CHUNK:
                take(opcode, body, data.messages)
                continue
            (_start, _end, size, crc), p = _u('<QQQI', body, 0)
            compression, p = _string(body, p)
            records, p = _bytes(body, p, '<Q')
            try:
                raw = _decompress(compression, records, size)
            except _Bad:
                raise
            except Exception as exc:  # zstd/lz4 errors on a damaged chunk
                raise _Bad(f'chunk does not decompress: {exc}') from None
            if len(raw) != size or (crc and zlib.crc32(raw) != crc):
                raise _Bad('chunk size or CRC mismatch')
            chunk_messages: List = []
            for inner_op, inner_body, _ in _records(raw, 0):
                take(inner_op, inner_body, chunk_messages)
            data.messages.extend(chunk_messages)  # only once the whole chunk decoded
            data.chunks += 1
    except _Bad as exc:
        data.stop_reason = str(exc)
    return data


def recover(bag_dir, compression: str = 'zstd') -> RecoveredData:
    """Rebuild `bag_dir` in place from its (possibly truncated) MCAP file.

    The rebuilt file replaces the original under the same name, through a temp file and
    rename; the original is kept as `<file>.truncated`.  Returns what was kept.
    """
    bag_dir = Path(bag_dir)
    candidates = sorted(p for p in bag_dir.glob('*.mcap'))
    if len(candidates) != 1:
        raise RecoverError(f'{bag_dir} must hold exactly one .mcap file, has {candidates}')
    original = candidates[0]
    data = scan(original)
    tmp = original.with_name(original.name + '.recovering')
    writer = BagWriter(bag_dir, compression=compression, file_name=original.name, output_path=tmp)
    channel_map: Dict[int, int] = {}
    for cid, (sid, topic, _enc, meta) in sorted(data.channels.items()):
        if sid not in data.schemas:
            continue  # a channel whose schema was lost cannot be described in metadata
        name, enc, sdata = data.schemas[sid]
        channel_map[cid] = writer.add_topic(
            topic,
            name,
            sdata.decode('utf-8'),
            meta.get('topic_type_hash', ''),
            qos_from_text(meta.get('offered_qos_profiles', '')),
            encoding=enc,
        )
    for cid, log, pub, payload in data.messages:
        if cid in channel_map:
            writer.write(channel_map[cid], log, pub, payload)
    writer.close()
    if writer.error is not None or not writer.complete:
        tmp.unlink(missing_ok=True)  # the original stays as it was
        raise RecoverError(f'the rebuilt bag could not be written: {writer.error}')
    backup = original.with_name(original.name + '.truncated')
    os.replace(original, backup)
    os.replace(tmp, original)
    return data


def main_recover(bag_dir: str) -> str:
    """`ac_record --recover DIR`: a one-line summary, or raises RecoverError."""
    data = recover(bag_dir)
    return (
        f'recovered {len(data.messages)} messages in {data.chunks} chunks on '
        f'{len(data.channels)} topics ({data.stop_reason})'
    )
