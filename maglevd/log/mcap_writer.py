"""Vectorised MCAP writer: one `write_block` call = one Chunk + its MessageIndexes.

Layout of the file (https://mcap.dev/spec):

    magic | Header | Schema/Channel records (outside chunks, written at register
    time) | per block: Chunk, MessageIndex per channel | Metadata / Attachment
    records (between chunks) | DataEnd | summary: Schemas, Channels, Statistics,
    ChunkIndexes, AttachmentIndexes, MetadataIndexes, SummaryOffsets | Footer | magic

Inside a chunk, sample k of every proto channel (in registration order) forms
one fixed-size group, so the uncompressed chunk is an (N, group_size) uint8
array filled column-block-wise by `FixedProtoMessage.encode_records`.  Queued
JSON messages are spliced in between groups by log time.  The file is flushed
after every chunk, so a killed process leaves every complete chunk readable.
"""

from __future__ import annotations

import json
import os
import struct
import tempfile
import zlib
from dataclasses import dataclass, field

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from .proto_layout import FixedProtoMessage

__all__ = ["McapLogWriter"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, length, start, end, usize, crc
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel_id, entries bytes
_MSG_HEAD = struct.Struct("<BQHIQQ")  # Message record header (31 bytes)


@dataclass
class _Chan:
    record: Channel
    message: FixedProtoMessage | None  # None for JSON channels
    next_seq: int = 0
    count: int = 0


@dataclass
class _Stats:
    start: int | None = None
    end: int = 0
    messages: int = 0

    def see(self, lo: int, hi: int, n: int) -> None:
        self.start = lo if self.start is None else min(self.start, lo)
        self.end = max(self.end, hi)
        self.messages += n


@dataclass
class _JsonQueue:
    items: list[tuple[int, int, int, bytes]] = field(default_factory=list)  # t, order, ch, data
    order: int = 0

    def push(self, t: int, ch: int, data: bytes) -> None:
        self.items.append((t, self.order, ch, data))
        self.order += 1

    def pop_until(self, t_max: int | None) -> list[tuple[int, int, int, bytes]]:
        """Remove and return (time-sorted) items with t <= t_max (all if None)."""
        take = [i for i in self.items if t_max is None or i[0] <= t_max]
        self.items = [i for i in self.items if not (t_max is None or i[0] <= t_max)]
        return sorted(take)


class McapLogWriter:
    """Append-only MCAP writer for blocks of fixed-layout protobuf samples.

    compression: "zstd" (default level 3), "lz4" (optional `lz4` package) or "none";
    compression_level overrides the zstd / lz4 level (zstd 1 or -1 trades ratio for speed).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        compression: str = "zstd",
        library: str = "maglevd",
        profile: str = "",
        compression_level: int | None = None,
    ) -> None:
        self._compress, self._compression = _compressor(compression, compression_level)
        self._f = open(path, "wb")
        self._pos = 0
        self._crc = 0
        self._closed = False
        self._schemas: dict[int, Schema] = {}
        self._schema_ids: dict[tuple[str, str, bytes], int] = {}
        self._chans: dict[int, _Chan] = {}
        # ChunkIndex records, serialised as they are made and spilled to an unlinked
        # file beside the log (not /tmp, which may be RAM): a long log keeps none of
        # its summary in memory until close()
        self._chunk_index_spill = tempfile.TemporaryFile(dir=os.path.dirname(os.path.abspath(path)) or ".")
        self._chunk_count = 0
        self._metadata_indexes: list[MetadataIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._json = _JsonQueue()
        self._stats = _Stats()
        self.messages_written = 0
        self.bytes_written = 0
        self.chunks_written = 0
        self._write(MCAP_MAGIC)
        self._write_records([Header(profile=profile, library=library)])
        self._f.flush()

    # -- low level ----------------------------------------------------------
    def _write(self, data) -> None:
        """Write bytes-like data to the data section, tracking offset and CRC."""
        n = memoryview(data).nbytes
        self._f.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += n
        self.bytes_written += n

    def _write_records(self, records) -> int:
        """Serialize records with mcap.records and write them; returns start offset."""
        rb = RecordBuilder()
        for r in records:
            r.write(rb)
        start = self._pos
        self._write(rb.end())
        return start

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("McapLogWriter is closed")

    # -- registration -------------------------------------------------------
    def _add_channel(self, topic, encoding, schema_name, schema_enc, schema_data, msg) -> int:
        self._check_open()
        if any(c.record.topic == topic for c in self._chans.values()):
            raise ValueError(f"topic {topic!r} already registered")
        key = (schema_name, schema_enc, schema_data)
        new = []
        if key not in self._schema_ids:
            sid = len(self._schemas) + 1
            self._schema_ids[key] = sid
            self._schemas[sid] = Schema(id=sid, name=schema_name, encoding=schema_enc, data=schema_data)
            new.append(self._schemas[sid])
        cid = len(self._chans) + 1
        rec = Channel(id=cid, topic=topic, message_encoding=encoding,
                      metadata={}, schema_id=self._schema_ids[key])
        self._chans[cid] = _Chan(rec, msg)
        self._write_records(new + [rec])
        self._f.flush()
        return cid

    def register_proto(self, topic: str, message: FixedProtoMessage) -> int:
        """Register a protobuf channel for `message`; returns the channel id."""
        return self._add_channel(topic, "protobuf", message.full_name, "protobuf",
                                 message.file_descriptor_set(), message)

    def register_json(self, topic: str, schema_name: str, json_schema: dict) -> int:
        """Register a JSON channel with a JSON Schema; returns the channel id."""
        data = json.dumps(json_schema, separators=(",", ":")).encode()
        return self._add_channel(topic, "json", schema_name, "jsonschema", data, None)

    # -- data ---------------------------------------------------------------
    def write_json(self, channel_id: int, log_time_ns: int, obj: dict) -> None:
        """Queue one JSON message; it is written in the next block (or at close)."""
        self._check_open()
        ch = self._chans.get(channel_id)
        if ch is None or ch.message is not None:
            raise ValueError(f"channel {channel_id} is not a registered JSON channel")
        t = int(log_time_ns)
        if t < 0:
            raise ValueError("log_time_ns must be >= 0")
        self._json.push(t, channel_id, json.dumps(obj, separators=(",", ":")).encode())

    def write_block(self, log_time_ns: np.ndarray, columns_by_channel: dict[int, dict[str, np.ndarray]]) -> None:
        """Write N samples for each proto channel in columns_by_channel (plus due JSON) as one chunk.

        Channels not in columns_by_channel get no messages in this block."""
        self._check_open()
        t = np.asarray(log_time_ns)
        if t.ndim != 1 or t.dtype.kind not in "iu":
            raise ValueError("log_time_ns must be a 1-D integer array")
        n = t.shape[0]
        if n == 0:
            return
        t = t.astype(np.int64, copy=False)
        if t[0] < 0 or np.any(t[1:] < t[:-1]):
            raise ValueError("log_time_ns must be >= 0 and non-decreasing")
        protos = [c for c in self._chans.values() if c.message is not None and c.record.id in columns_by_channel]
        unknown = set(columns_by_channel) - {c.record.id for c in protos}
        if unknown or not protos:
            raise ValueError(f"columns_by_channel holds no or unregistered proto channels: {sorted(columns_by_channel)}")
        offs = np.cumsum([0] + [c.message.record_size for c in protos])
        group = int(offs[-1])
        buf = np.empty((n, group), np.uint8)
        for c, off in zip(protos, offs[:-1]):
            view = np.ndarray((n,), c.message.record_dtype, buffer=buf, offset=int(off), strides=(group,))
            c.message.encode_records(c.record.id, c.next_seq, t, columns_by_channel[c.record.id], out=view)

        jsons = self._json.pop_until(int(t[-1]))
        slot = np.searchsorted(t, [j[0] for j in jsons], side="right")  # insert before group slot
        recs = [self._json_record(j) for j in jsons]
        sizes = np.array([len(r) for r in recs], np.int64)
        shift = np.cumsum(np.bincount(slot, weights=sizes, minlength=n + 1).astype(np.int64))
        flat = memoryview(buf.reshape(-1))
        if recs:
            pieces, prev = [], 0
            for s, r in zip(slot.tolist(), recs):
                pieces += [flat[prev * group:s * group], r]
                prev = s
            pieces.append(flat[prev * group:])
            data = memoryview(b"".join(pieces))
        else:
            data = flat

        index: dict[int, tuple] = {}  # channel -> (log times, offsets in chunk)
        base = np.arange(n, dtype=np.int64) * group + shift[:n]
        for c, off in zip(protos, offs[:-1]):
            index[c.record.id] = (t, base + int(off))
            c.next_seq += n
            c.count += n
        # JSON j sits at the start of group slot[j], after all earlier JSON records
        before = np.cumsum(sizes) - sizes
        for (jt, _, ch, _), s, b in zip(jsons, slot, before):
            index.setdefault(ch, ([], []))
            index[ch][0].append(jt)
            index[ch][1].append(int(s) * group + int(b))
        lo = int(t[0]) if not jsons else min(int(t[0]), jsons[0][0])
        self._write_chunk(data, lo, int(t[-1]), index, n * len(protos) + len(jsons))

    def _json_record(self, item) -> bytes:
        """Full Message record bytes for one queued JSON message (advances its sequence)."""
        t, _, ch, data = item
        c = self._chans[ch]
        head = _MSG_HEAD.pack(Opcode.MESSAGE, 22 + len(data), ch, c.next_seq & 0xFFFFFFFF, t, t)
        c.next_seq += 1
        c.count += 1
        return head + data

    def _write_chunk(self, data, start: int, end: int, index: dict, n_messages: int) -> None:
        """Compress `data` and write Chunk + MessageIndex records, then flush."""
        if n_messages == 0:
            return
        payload = self._compress(data)
        comp = self._compression.encode()
        body = 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(payload)
        chunk_start = self._pos
        self._write(_CHUNK_HEAD.pack(Opcode.CHUNK, body, start, end, len(data), zlib.crc32(data))
                    + struct.pack("<I", len(comp)) + comp + struct.pack("<Q", len(payload)))
        self._write(payload)
        chunk_len = self._pos - chunk_start

        idx_start = self._pos
        offsets: dict[int, int] = {}
        parts = []
        for ch in sorted(index):
            times, offs = index[ch]
            entries = np.empty((len(offs), 2), "<u8")
            entries[:, 0] = times
            entries[:, 1] = offs
            offsets[ch] = idx_start + sum(len(p) for p in parts)
            parts.append(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + entries.nbytes, ch, entries.nbytes)
                         + entries.tobytes())
        self._write(b"".join(parts))
        self._f.flush()

        rb = RecordBuilder()
        ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=chunk_len, message_index_offsets=offsets,
            message_index_length=self._pos - idx_start, compression=self._compression,
            compressed_size=len(payload), uncompressed_size=len(data)).write(rb)
        self._chunk_index_spill.write(rb.end())
        self._chunk_count += 1
        self._stats.see(start, end, n_messages)
        self.messages_written += n_messages
        self.chunks_written += 1

    def _flush_json(self) -> None:
        """Write every queued JSON message as one JSON-only chunk."""
        jsons = self._json.pop_until(None)
        if not jsons:
            return
        recs = [self._json_record(j) for j in jsons]
        index: dict[int, tuple[list, list]] = {}
        pos = 0
        for (jt, _, ch, _), r in zip(jsons, recs):
            index.setdefault(ch, ([], []))
            index[ch][0].append(jt)
            index[ch][1].append(pos)
            pos += len(r)
        self._write_chunk(b"".join(recs), jsons[0][0], jsons[-1][0], index, len(recs))

    # -- metadata / attachments ---------------------------------------------
    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a Metadata record (between chunks) and index it."""
        self._check_open()
        rec = Metadata(name=name, metadata={str(k): str(v) for k, v in data.items()})
        start = self._write_records([rec])
        self._metadata_indexes.append(MetadataIndex(offset=start, length=self._pos - start, name=name))
        self._f.flush()

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time_ns: int = 0) -> None:
        """Write an Attachment record (between chunks, create_time 0) and index it."""
        self._check_open()
        rec = Attachment(create_time=0, log_time=int(log_time_ns), name=name,
                         media_type=media_type, data=bytes(data))
        start = self._write_records([rec])
        self._attachment_indexes.append(AttachmentIndex(
            offset=start, length=self._pos - start, log_time=rec.log_time, create_time=0,
            data_size=len(rec.data), name=name, media_type=media_type))
        self._f.flush()

    # -- close --------------------------------------------------------------
    def close(self) -> None:
        """Flush queued JSON, write DataEnd, summary and footer; idempotent."""
        if self._closed:
            return
        try:
            self._flush_json()
            self._write_records([DataEnd(data_section_crc=self._crc)])
            summary_start = self._pos
            rb = RecordBuilder()
            offsets: list[SummaryOffset] = []
            self._chunk_index_spill.seek(0)
            chunk_indexes = self._chunk_index_spill.read()
            stats = Statistics(
                message_count=self._stats.messages,
                schema_count=len(self._schemas),
                channel_count=len(self._chans),
                attachment_count=len(self._attachment_indexes),
                metadata_count=len(self._metadata_indexes),
                chunk_count=self._chunk_count,
                message_start_time=self._stats.start or 0,
                message_end_time=self._stats.end,
                channel_message_counts={cid: c.count for cid, c in self._chans.items()},
            )
            groups = [
                (Opcode.SCHEMA, list(self._schemas.values())),
                (Opcode.CHANNEL, [c.record for c in self._chans.values()]),
                (Opcode.STATISTICS, [stats]),
                (Opcode.CHUNK_INDEX, [chunk_indexes] if self._chunk_count else []),
                (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
                (Opcode.METADATA_INDEX, self._metadata_indexes),
            ]
            for opcode, records in groups:
                if not records:
                    continue
                g0 = rb.count
                for r in records:
                    if isinstance(r, bytes):        # already serialised (chunk indexes)
                        rb.write(r)
                    else:
                        r.write(rb)
                offsets.append(SummaryOffset(opcode, summary_start + g0, rb.count - g0))
            offsets_start = summary_start + rb.count
            for o in offsets:
                o.write(rb)
            summary = rb.end()
            footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start)
            crc = zlib.crc32(footer_head, zlib.crc32(summary))
            self._write(summary)
            self._write_records([Footer(summary_start, offsets_start, crc)])
            self._write(MCAP_MAGIC)
            self._f.flush()
        finally:
            self._closed = True
            self._f.close()
            self._chunk_index_spill.close()

    def __enter__(self) -> "McapLogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _compressor(name: str, level: int | None):
    """(compress function, MCAP compression string) for 'zstd' | 'lz4' | 'none'."""
    if name == "zstd":
        import zstandard

        cctx = zstandard.ZstdCompressor(level=3 if level is None else level)
        return cctx.compress, "zstd"
    if name == "lz4":
        import lz4.frame  # optional dependency

        lv = 0 if level is None else level
        return (lambda b: lz4.frame.compress(b, compression_level=lv)), "lz4"
    if name == "none":
        return (lambda b: b), ""
    raise ValueError(f"compression must be 'zstd', 'lz4' or 'none', not {name!r}")
