"""Rebuild a complete MCAP log from one cut off by a crash or power loss.

maglevd's writer (maglevd.log.mcap_writer) flushes the file after every
Chunk + MessageIndex block, so a log cut at an arbitrary byte still holds every
chunk written before the cut, but no summary or footer, and
`mcap.reader.make_reader` (hence `maglevd.log.reader.Log` and `maglevd report`)
cannot open it.  `recover_log(path, out)` reads `path` front to back with
`mcap.stream_reader.StreamReader`, keeps the Header, Schema, Channel, Metadata
and Attachment records and the messages of every complete chunk (CRC checked),
stops cleanly at the first damaged or truncated record, and writes `out` as a
complete MCAP with `mcap.writer.Writer`:

* same header profile, schemas (name, encoding, data), channels (topic, message
  encoding, metadata), metadata and attachments; schema and channel ids are
  kept when the source numbers them 1, 2, 3, ... in the order they appear (as
  maglevd does), otherwise renumbered the same way `Writer` numbers them;
* every message with its original log_time, publish_time and sequence, one
  output chunk (zstd) per source chunk;
* one extra event on /maglev/event (the channel is reused, or registered if
  the source has none): kind "recovered", at the last recovered sample's log
  time, detail = JSON {source, samples, lost_bytes, estimated_lost_samples}.

The output is written to a temporary file next to `out` (given the source's
permission bits) and moved over it with os.replace, so `out` is either the old file or the complete new one; `path` is
only ever read.  A file that is already complete is rewritten the same way
(complete=True, lost_bytes=0).  Problems that leave nothing to recover raise
RecoverError (a ValueError) with a message that says what is wrong.

    python -m maglevd.log.recover CUT.mcap RECOVERED.mcap      # prints the result as JSON
"""
import json
import os
import stat
import struct
import sys
import tempfile
import zlib

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from mcap.exceptions import EndOfFile, McapError
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
from zstandard import ZstdError

__all__ = ["RecoverError", "recover_log"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
SAMPLE_TOPIC = "/maglev/sample"
EVENT_TOPIC = "/maglev/event"
_FOOTER_HEAD = 1 + 8 + 8 + 8           # opcode, length, summary_start, summary_offset_start (CRC'd part)

# What a damaged or truncated record can raise while being parsed: EndOfFile /
# InvalidMagic / RecordLengthLimitExceeded (McapError), struct.error (a field cut
# short), ValueError (CRCValidationError, UnicodeDecodeError in a cut string),
# EOFError; decompressing a damaged chunk raises zstandard.ZstdError or lz4's
# RuntimeError.
_DAMAGE = (McapError, struct.error, ValueError, EOFError, ZstdError, RuntimeError)


class RecoverError(ValueError):
    """A file from which no log can be recovered; the message says why."""


class _Damaged(Exception):
    """A record that parsed but cannot be used (unknown ids); ends the read like a cut."""


def recover_log(path, out) -> dict:
    """Rebuild `out` (a complete MCAP) from the complete chunks of `path`; see the module docstring.

    Returns {"samples", "messages", "chunks", "last_seq", "complete", "lost_bytes",
    "estimated_lost_samples", "seq_gaps", "stopped"}:
    samples   /maglev/sample messages recovered; messages: all messages recovered from
              `path` (the output holds one more, the "recovered" event);
    chunks    complete (CRC-valid) chunks read;
    last_seq  `seq` of the last recovered sample (None without samples);
    complete  the source ended with a valid footer and had no damaged record;
    lost_bytes  bytes of `path` after the last intact record that follows the last
              complete chunk (its MessageIndex / Metadata records are intact, not lost);
    estimated_lost_samples  round(lost_bytes / compressed chunk bytes per sample of the
              complete chunks); 0 once the DataEnd record was read (only the summary is lost);
    seq_gaps  places where seq does not advance by exactly 1 from one sample to the next;
    stopped   None, or why reading stopped (offset and error) for an incomplete source.
    """
    src, dst = os.fspath(path), os.fspath(out)
    size = _check_source(src)
    out_dir = os.path.dirname(os.path.abspath(dst))
    if not os.path.isdir(out_dir):
        raise RecoverError(f"{dst}: output directory {out_dir} does not exist")
    if os.path.isdir(dst):
        raise RecoverError(f"{dst}: the output is a directory")
    if os.path.exists(dst) and os.path.samefile(src, dst):
        raise RecoverError(f"{dst}: the output must not be the file being recovered")
    fd, tmp = tempfile.mkstemp(dir=out_dir, prefix="." + os.path.basename(dst) + ".", suffix=".recovering")
    try:
        with open(src, "rb") as f, os.fdopen(fd, "wb") as o:
            result = _Recovery(f, size, src, o).run()
            o.flush()
            os.fchmod(o.fileno(), stat.S_IMODE(os.fstat(f.fileno()).st_mode))  # mkstemp made it 0600
            os.fsync(o.fileno())
        os.replace(tmp, dst)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return result


def _check_source(src):
    """File size of `src`, or RecoverError if it is missing, unreadable or not MCAP."""
    try:
        with open(src, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
            size = os.fstat(f.fileno()).st_size
    except FileNotFoundError:
        raise RecoverError(f"{src}: no such file") from None
    except OSError as e:
        raise RecoverError(f"{src}: cannot read ({e.strerror})") from None
    if not head:
        raise RecoverError(f"{src}: empty file, not an MCAP log")
    if head != MCAP_MAGIC[:len(head)] or (len(head) < len(MCAP_MAGIC) and size >= len(MCAP_MAGIC)):
        raise RecoverError(f"{src}: not an MCAP file (it starts with {head!r}, not the MCAP magic)")
    if len(head) < len(MCAP_MAGIC):
        raise RecoverError(f"{src}: only {size} bytes, cut inside the MCAP magic; nothing to recover")
    return size


class _Recovery:
    def __init__(self, f, size, src, o):
        self.f, self.size, self.src, self.o = f, size, src, o
        self.writer = None
        self.schema_ids = {}      # source schema id -> output id
        self.channel_ids = {}     # source channel id -> output id
        self.channels = {}        # source channel id -> Channel
        self.schemas = {}         # source schema id -> Schema
        self.sample_channel = None
        self.seq_of = None        # payload -> seq, for the sample channel
        self.event_channel = None
        self.event_sequence = 0
        self.pending_chunk = False
        self.chunks = 0
        self.chunk_bytes = 0      # record bytes of complete chunks that hold samples
        self.chunk_samples = 0
        self.messages = 0
        self.samples = 0
        self.last_seq = None
        self.seq_gaps = 0
        self.last_sample_time = None
        self.last_time = None

    # -- reading --------------------------------------------------------------
    def run(self):
        f = self.f
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=self.size)
        records = reader.records
        good_end = len(MCAP_MAGIC)  # end of the last intact record (the magic was checked)
        footer, footer_at, stopped, data_end = None, None, None, False
        while True:
            start = good_end
            try:
                record = next(records)
            except StopIteration:
                good_end = f.tell()          # the closing magic
                break
            except _DAMAGE as e:
                stopped = (start, e)
                break
            good_end = f.tell()
            try:
                self._take(record, start, good_end)
            except (_Damaged, *_DAMAGE) as e:
                good_end = start
                stopped = (start, e)
                break
            if isinstance(record, Footer):
                footer, footer_at = record, start
            elif isinstance(record, DataEnd):
                data_end = True         # every data record was read; only summary records follow
        if self.writer is None:
            raise RecoverError(f"{self.src}: no Header record (cut or damaged at byte {good_end}); "
                               "nothing to recover")
        if self.chunks == 0:
            raise RecoverError(f"{self.src}: no complete chunk to recover (the {self.size}-byte file is "
                               f"cut or damaged at byte {good_end}, before the end of its first chunk)")
        complete = stopped is None and footer is not None and self._footer_valid(footer, footer_at)
        lost = 0 if complete else self.size - good_end
        per_sample = self.chunk_bytes / self.chunk_samples if self.chunk_samples else 0.0
        est = int(round(lost / per_sample)) if per_sample and not data_end else 0
        self._add_event(lost, est)
        self.writer.finish()
        why = None
        if stopped is not None:
            at, e = stopped
            why = (f"the closing magic after the footer is cut off or wrong ({type(e).__name__})"
                   if footer is not None else _describe(at, e))
        elif not complete:
            why = "no valid footer" if footer is not None else "end of file before the footer"
        return {"samples": self.samples, "messages": self.messages, "chunks": self.chunks,
                "last_seq": self.last_seq, "complete": complete, "lost_bytes": lost,
                "estimated_lost_samples": est, "seq_gaps": self.seq_gaps, "stopped": why}

    def _take(self, record, start, end):
        if isinstance(record, Header):
            if self.writer is None:
                self.writer = Writer(self.o, chunk_size=1 << 62, compression=CompressionType.ZSTD)
                self.writer.start(profile=record.profile, library=record.library)
            return
        if self.writer is None:
            raise _Damaged(f"{type(record).__name__} record before the Header")
        if isinstance(record, Chunk):
            inner = breakup_chunk(record, validate_crc=True)   # CRCValidationError, ZstdError, ...
            self._check_ids(inner)                             # before any of it is written
            self._close_chunk()
            n0 = self.samples
            for r in inner:
                self._take_inner(r)
            self.pending_chunk = True
            self.chunks += 1
            if self.samples > n0:
                self.chunk_bytes += end - start
                self.chunk_samples += self.samples - n0
        elif isinstance(record, (Schema, Channel, Message)):   # Message: an unchunked file
            self._take_inner(record)
            self.pending_chunk = self.pending_chunk or isinstance(record, Message)
        elif isinstance(record, Metadata):
            self._close_chunk()
            self.writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            self._close_chunk()
            self.writer.add_attachment(record.create_time, record.log_time, record.name,
                                       record.media_type, record.data)
        # MessageIndex, DataEnd and the summary's index / statistics records are
        # rebuilt by the Writer; nothing to take from them.

    def _check_ids(self, inner):
        """_Damaged if a chunk's records refer to channels / schemas that were never declared."""
        schemas, channels = set(self.schema_ids), set(self.channel_ids)
        for r in inner:
            if isinstance(r, Schema):
                schemas.add(r.id)
            elif isinstance(r, Channel):
                if r.schema_id != 0 and r.schema_id not in schemas:
                    raise _Damaged(f"channel {r.topic} refers to unknown schema {r.schema_id}")
                channels.add(r.id)
            elif isinstance(r, Message) and r.channel_id not in channels:
                raise _Damaged(f"chunk holds a message on unknown channel {r.channel_id}")

    def _take_inner(self, r):
        w = self.writer
        if isinstance(r, Message):
            cid = self.channel_ids.get(r.channel_id)
            if cid is None:
                raise _Damaged(f"message on unknown channel {r.channel_id}")
            w.add_message(cid, r.log_time, r.data, r.publish_time, r.sequence)
            self.messages += 1
            self.last_time = r.log_time if self.last_time is None else max(self.last_time, r.log_time)
            if r.channel_id == self.sample_channel:
                self._see_sample(r)
            elif r.channel_id == self.event_channel:
                self.event_sequence = max(self.event_sequence, r.sequence + 1)
        elif isinstance(r, Schema):
            if r.id in self.schema_ids or r.id == 0:
                return                      # repeated in the summary (or invalid id 0)
            self.schema_ids[r.id] = w.register_schema(r.name, r.encoding, r.data)
            self.schemas[r.id] = r
        elif isinstance(r, Channel):
            if r.id in self.channel_ids:
                return
            if r.schema_id != 0 and r.schema_id not in self.schema_ids:
                raise _Damaged(f"channel {r.topic} refers to unknown schema {r.schema_id}")
            self.channel_ids[r.id] = w.register_channel(r.topic, r.message_encoding,
                                                        self.schema_ids.get(r.schema_id, 0), dict(r.metadata))
            self.channels[r.id] = r
            if r.topic == SAMPLE_TOPIC and self.sample_channel is None:
                self.sample_channel = r.id
                self.seq_of = _seq_decoder(self.schemas.get(r.schema_id))
            elif r.topic == EVENT_TOPIC and self.event_channel is None:
                self.event_channel = r.id

    def _see_sample(self, r):
        self.samples += 1
        self.last_sample_time = r.log_time if self.last_sample_time is None else max(self.last_sample_time,
                                                                                     r.log_time)
        if self.seq_of is None:
            return
        seq = self.seq_of(r.data)
        if seq is None:
            return
        if self.last_seq is not None and seq != self.last_seq + 1:
            self.seq_gaps += 1
        self.last_seq = seq

    def _close_chunk(self):
        """End the output chunk of the previous source chunk (keeps source chunk boundaries)."""
        if self.pending_chunk:
            self.writer.flush()
            self.pending_chunk = False

    # -- finishing ------------------------------------------------------------
    def _footer_valid(self, footer, footer_at):
        if footer.summary_crc == 0:
            return True
        lo = footer.summary_start or footer_at
        self.f.seek(lo)
        data = self.f.read(footer_at + _FOOTER_HEAD - lo)
        return zlib.crc32(data) == footer.summary_crc

    def _add_event(self, lost, est):
        w = self.writer
        if self.event_channel is None:
            from maglevd.log.format import EVENT_SCHEMA
            sid = w.register_schema("maglevd.Event", "jsonschema",
                                    json.dumps(EVENT_SCHEMA, separators=(",", ":")).encode())
            cid = w.register_channel(EVENT_TOPIC, "json", sid)
        else:
            cid = self.channel_ids[self.event_channel]
        t = self.last_sample_time if self.last_sample_time is not None else (self.last_time or 0)
        detail = json.dumps({"source": os.path.abspath(self.src), "samples": self.samples,
                             "lost_bytes": lost, "estimated_lost_samples": est})
        data = json.dumps({"t": t / 1e9, "kind": "recovered", "detail": detail}, separators=(",", ":"))
        w.add_message(cid, t, data.encode(), t, self.event_sequence & 0xFFFFFFFF)


def _describe(at, e):
    """Why reading stopped at byte `at`, in words."""
    if isinstance(e, (EndOfFile, struct.error, EOFError)):
        return f"record at byte {at} is cut off (end of file)"
    return f"record at byte {at} is damaged ({type(e).__name__}: {e})"


def _seq_decoder(schema):
    """payload -> `seq` of a protobuf sample message, read with the protobuf runtime.

    None instead of a decoder if the schema is not protobuf or defines no integer `seq`;
    the decoder gives None for a payload that does not parse (or lacks `seq`, if the
    field has presence; a proto3 `seq` that is not on the wire reads as 0).
    """
    if schema is None or schema.encoding != "protobuf":
        return None
    try:
        pool = descriptor_pool.DescriptorPool()
        for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
            pool.Add(file)          # dependencies come first in a FileDescriptorSet
        message = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))()
    except Exception:               # not a FileDescriptorSet, or it does not define schema.name
        return None
    field = message.DESCRIPTOR.fields_by_name.get("seq")
    if field is None or type(message.seq) is not int:    # repeated, float, string, message, ...
        return None

    def seq_of(data):
        try:
            message.ParseFromString(data)
        except DecodeError:
            return None
        if field.has_presence and not message.HasField("seq"):
            return None
        return message.seq

    return seq_of


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m maglevd.log.recover CUT.mcap RECOVERED.mcap", file=sys.stderr)
        return 2
    try:
        result = recover_log(argv[0], argv[1])
    except RecoverError as e:
        print(f"maglevd recover: {e}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
