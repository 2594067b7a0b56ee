"""McapLogWriter / FixedProtoMessage round trips through the real mcap reader and protobuf."""

from __future__ import annotations

import io
import json
import struct

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, Message, MessageIndex
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap_protobuf.decoder import DecoderFactory

from maglevd.log.mcap_writer import McapLogWriter
from maglevd.log.proto_layout import Field, FixedProtoMessage

SAMPLE = FixedProtoMessage(
    "maglevd.Sample",
    (
        Field("t", "double"),
        Field("tick", "fixed64"),
        Field("gap", "double[]", 5),
        Field("current", "double[]", 10),
        Field("flags", "sfixed32[]", 4),
    ),
)
COMMAND = FixedProtoMessage("maglevd.Command", (Field("u", "double[]", 5), Field("mode", "sfixed32[]", 1)))
EVENT_SCHEMA = {"type": "object", "properties": {"kind": {"type": "string"}, "k": {"type": "integer"}}}
PERIOD_NS = 50_000  # 20 kHz
BLOCK = 64
N_BLOCKS = 4


def _sample_columns(rng, n, start):
    gap = rng.standard_normal((n, 5))
    gap[0, :4] = [np.nan, -0.0, np.inf, 5e-324]  # bit-exactness of odd doubles
    return {
        "t": (start + np.arange(n)) * 5e-5,
        "tick": (start + np.arange(n)).astype(np.uint64) + np.uint64(2**63),
        "gap": gap,
        "current": rng.standard_normal((n, 10)),
        "flags": rng.integers(-(2**31), 2**31, (n, 4)),  # int64 in, <i4 on the wire
    }


def _command_columns(rng, n):
    return {"u": rng.standard_normal((n, 5)), "mode": rng.integers(-3, 4, (n, 1)).astype(np.int32)}


def _write_log(path, compression="zstd", n_blocks=N_BLOCKS, seed=0):
    """Write blocks for two proto channels and a JSON channel; return what was written."""
    rng = np.random.default_rng(seed)
    sent = {"/sample": [], "/command": [], "/event": [], "times": []}
    with McapLogWriter(path, compression=compression) as w:
        s_id = w.register_proto("/sample", SAMPLE)
        c_id = w.register_proto("/command", COMMAND)
        e_id = w.register_json("/event", "maglevd.Event", EVENT_SCHEMA)
        w.write_json(e_id, 0, {"kind": "start", "k": 0})
        for b in range(n_blocks):
            t = (b * BLOCK + np.arange(BLOCK, dtype=np.int64)) * PERIOD_NS
            sc, cc = _sample_columns(rng, BLOCK, b * BLOCK), _command_columns(rng, BLOCK)
            w.write_json(e_id, int(t[BLOCK // 2]) + 1, {"kind": "mid", "k": b})
            w.write_block(t, {s_id: sc, c_id: cc})
            sent["/sample"].append(sc)
            sent["/command"].append(cc)
            sent["times"].append(t)
        w.write_json(e_id, int(t[-1]) + 7, {"kind": "stop", "k": -1})  # flushed at close
    stats = (w.messages_written, w.chunks_written, w.bytes_written)
    sent["/event"] = [{"kind": "start", "k": 0}] + [{"kind": "mid", "k": b} for b in range(n_blocks)]
    sent["/event"].append({"kind": "stop", "k": -1})
    for key in ("/sample", "/command"):
        sent[key] = {f: np.concatenate([blk[f] for blk in sent[key]]) for f in sent[key][0]}
    sent["times"] = np.concatenate(sent["times"])
    return sent, stats


def _bits(a):
    return np.ascontiguousarray(a, dtype="<f8").view("<u8")


@pytest.fixture(scope="module")
def log_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    sent, stats = _write_log(path)
    return path, sent, stats


# --- full round trip ----------------------------------------------------------

@pytest.mark.parametrize("log_time_order", [True, False])
def test_round_trip_through_mcap_reader(log_file, log_time_order):
    path, sent, _ = log_file
    decoders = DecoderFactory()
    got = {"/sample": [], "/command": [], "/event": []}
    seqs = {"/sample": [], "/command": [], "/event": []}
    times = []
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, msg in reader.iter_messages(log_time_order=log_time_order):
            assert schema is not None and schema.id >= 1
            assert msg.publish_time == msg.log_time
            times.append(msg.log_time)
            seqs[channel.topic].append(msg.sequence)
            if channel.message_encoding == "json":
                assert schema.encoding == "jsonschema" and json.loads(schema.data) == EVENT_SCHEMA
                got["/event"].append(json.loads(msg.data))
            else:
                assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
                got[channel.topic].append(decoders.decoder_for("protobuf", schema)(msg.data))

    assert times == sorted(times)  # chunks are written in log-time order either way
    for topic, n in (("/sample", N_BLOCKS * BLOCK), ("/command", N_BLOCKS * BLOCK), ("/event", N_BLOCKS + 2)):
        assert seqs[topic] == list(range(n)), topic
    assert got["/event"] == sent["/event"]

    s, c = sent["/sample"], sent["/command"]
    dec = got["/sample"]
    assert np.array_equal(_bits([m.t for m in dec]), _bits(s["t"]))
    assert [m.tick for m in dec] == [int(x) for x in s["tick"]]
    assert np.array_equal(_bits([list(m.gap) for m in dec]), _bits(s["gap"]))
    assert np.array_equal(_bits([list(m.current) for m in dec]), _bits(s["current"]))
    assert np.array_equal(np.array([list(m.flags) for m in dec]), s["flags"].astype(np.int32))
    assert np.array_equal(_bits([list(m.u) for m in got["/command"]]), _bits(c["u"]))
    assert np.array_equal(np.array([list(m.mode) for m in got["/command"]]), c["mode"])


def test_summary_statistics_and_counters(log_file):
    path, sent, (n_msgs, n_chunks, n_bytes) = log_file
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert reader.get_header().library == "maglevd"
    st = summary.statistics
    topics = {c.id: c.topic for c in summary.channels.values()}
    counts = {topics[cid]: n for cid, n in st.channel_message_counts.items()}
    assert counts == {"/sample": N_BLOCKS * BLOCK, "/command": N_BLOCKS * BLOCK, "/event": N_BLOCKS + 2}
    assert st.message_count == n_msgs == sum(counts.values())
    assert st.chunk_count == n_chunks == len(summary.chunk_indexes) == N_BLOCKS + 1  # + close's JSON chunk
    assert (st.channel_count, st.schema_count) == (3, 3)
    assert st.message_start_time == 0
    assert st.message_end_time == int(sent["times"][-1]) + 7
    assert n_bytes == path.stat().st_size
    assert all(c.schema_id >= 1 for c in summary.channels.values())
    assert {s.name: s.encoding for s in summary.schemas.values()} == {
        "maglevd.Sample": "protobuf", "maglevd.Command": "protobuf", "maglevd.Event": "jsonschema"}


def test_non_seeking_reader_validates_data_section_crc(log_file):
    path, sent, (n_msgs, _, _) = log_file
    with open(path, "rb") as f:
        msgs = list(NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False))
    assert len(msgs) == n_msgs


def test_chunk_and_message_indexes_point_at_records(log_file):
    """The mcap Python reader ignores MessageIndexes; Foxglove uses them, so check them here."""
    path, _, _ = log_file
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    for ci in summary.chunk_indexes:
        assert data[ci.chunk_start_offset] == 0x06
        chunk_bytes = data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]
        chunk = next(StreamReader(io.BytesIO(chunk_bytes), skip_magic=True, emit_chunks=True).records)
        assert isinstance(chunk, Chunk) and len(chunk.data) == ci.compressed_size
        assert (chunk.message_start_time, chunk.message_end_time) == (ci.message_start_time, ci.message_end_time)
        stream, size = get_chunk_data_stream(chunk, validate_crc=True)
        raw = stream.read(size)
        idx_end = ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
        n_indexed = 0
        for ch_id, off in ci.message_index_offsets.items():
            mi = next(StreamReader(io.BytesIO(data[off:idx_end]), skip_magic=True).records)
            assert isinstance(mi, MessageIndex) and mi.channel_id == ch_id
            for log_time, pos in mi.records:
                opcode, _, channel_id, _, t = struct.unpack_from("<BQHIQ", raw, pos)
                assert (opcode, channel_id, t) == (0x05, ch_id, log_time)
                n_indexed += 1
        n_in_chunk = 0
        pos = 0
        while pos < len(raw):  # walk the uncompressed chunk record by record
            opcode, length = struct.unpack_from("<BQ", raw, pos)
            n_in_chunk += opcode == 0x05
            pos += 9 + length
        assert pos == len(raw) == ci.uncompressed_size
        assert n_indexed == n_in_chunk > 0


def test_payload_bytes_equal_google_protobuf_encoding():
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(SAMPLE.file_descriptor_set()).file:
        pool.Add(fd)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("maglevd.Sample"))
    rng = np.random.default_rng(1)
    cols = _sample_columns(rng, 8, 1)  # start=1: no zero scalars (proto3 would omit them)
    cols["gap"][0] = 1.5
    recs = SAMPLE.encode_records(7, 10, np.arange(8) * PERIOD_NS, cols)
    assert recs.dtype.itemsize == 31 + SAMPLE.payload_size
    raw = recs.tobytes()
    for i in range(8):
        rec = raw[i * recs.dtype.itemsize:(i + 1) * recs.dtype.itemsize]
        assert struct.unpack_from("<BQHIQQ", rec) == (5, 22 + SAMPLE.payload_size, 7, 10 + i, i * PERIOD_NS, i * PERIOD_NS)
        ref = cls(t=cols["t"][i], tick=int(cols["tick"][i]), gap=cols["gap"][i].tolist(),
                  current=cols["current"][i].tolist(), flags=cols["flags"][i].tolist())
        assert rec[31:] == ref.SerializeToString()
        one = SAMPLE.decode(rec[31:])
        assert one["tick"] == int(cols["tick"][i]) and np.array_equal(one["flags"], cols["flags"][i])
    payloads = b"".join(raw[i * recs.dtype.itemsize + 31:(i + 1) * recs.dtype.itemsize] for i in range(8))
    back = SAMPLE.decode_payloads(payloads, 8)
    for name, col in cols.items():
        assert np.array_equal(back[name], col), name


# --- metadata / attachments --------------------------------------------------

def test_metadata_and_attachment_round_trip(tmp_path):
    path = tmp_path / "meta.mcap"
    blob = bytes(range(256)) * 3
    with McapLogWriter(path, profile="maglevd-test") as w:
        sid = w.register_proto("/sample", SAMPLE)
        w.add_metadata("controller", {"gain": "1.25", "mode": "levitate"})
        w.write_block(np.arange(4) * PERIOD_NS, {sid: _sample_columns(np.random.default_rng(2), 4, 0)})
        w.add_attachment("config.yaml", "application/yaml", blob, log_time_ns=123)
        w.add_metadata("build", {"git": "abc123"})
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == "maglevd-test"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        [att] = list(reader.iter_attachments())
        st = reader.get_summary().statistics
    assert meta == {"controller": {"gain": "1.25", "mode": "levitate"}, "build": {"git": "abc123"}}
    assert (att.name, att.media_type, att.data, att.log_time) == ("config.yaml", "application/yaml", blob, 123)
    assert (st.metadata_count, st.attachment_count, st.message_count) == (2, 1, 4)


# --- crash safety ------------------------------------------------------------

def _chunk_spans(data):
    """(start, end) byte offsets of every Chunk record, found by walking the records."""
    spans, pos = [], 8
    while pos < len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x06:
            spans.append((pos, pos + 9 + length))
        if opcode == 0x0F:  # DataEnd
            break
        pos += 9 + length
    return spans


@pytest.mark.parametrize("where", ["header", "middle", "last_byte"])
def test_truncated_file_keeps_complete_chunks(tmp_path, where):
    """kill -9 mid-chunk: the StreamReader yields every message of the complete chunks,
    then raises at the cut (mcap 1.6 raises EndOfFile or struct.error, never yields a partial chunk)."""
    path = tmp_path / "full.mcap"
    sent, _ = _write_log(path, n_blocks=4)
    data = path.read_bytes()
    start, end = _chunk_spans(data)[2]
    cut = {"header": start + 20, "middle": (start + end) // 2, "last_byte": end - 1}[where]
    cut_path = tmp_path / "cut.mcap"
    cut_path.write_bytes(data[:cut])

    msgs = []
    with open(cut_path, "rb") as f, pytest.raises((EndOfFile, struct.error)):
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Message):
                msgs.append(record)
    per_chunk = 2 * BLOCK + 1  # two proto channels + one "mid" event per block
    assert len(msgs) == 1 + 2 * per_chunk  # + the "start" event in chunk 1
    by_channel = {}
    for m in msgs:
        by_channel.setdefault(m.channel_id, []).append(m)
    samples = by_channel[1]
    assert [m.sequence for m in samples] == list(range(2 * BLOCK))
    cols = SAMPLE.decode_payloads(b"".join(m.data for m in samples), len(samples))
    assert np.array_equal(_bits(cols["current"]), _bits(sent["/sample"]["current"][: 2 * BLOCK]))
    assert [m.log_time for m in samples] == sent["times"][: 2 * BLOCK].tolist()


# --- validation --------------------------------------------------------------

def _good_columns(n=3):
    return _sample_columns(np.random.default_rng(3), n, 0)


@pytest.mark.parametrize(
    "mutate, pattern",
    [
        (lambda c: c.pop("current"), r"missing.*current"),
        (lambda c: c.update(bogus=np.zeros(3)), r"unknown.*bogus"),
        (lambda c: c.update(gap=np.zeros((3, 4))), r"gap.*shape"),
        (lambda c: c.update(t=np.zeros((3, 1))), r"\bt\b.*shape"),
        (lambda c: c.update(flags=np.zeros((3, 4))), r"flags.*dtype"),
        (lambda c: c.update(flags=np.full((3, 4), 2**40)), r"flags.*range"),
    ],
)
def test_encode_records_rejects_bad_columns(mutate, pattern):
    cols = _good_columns()
    mutate(cols)
    with pytest.raises(ValueError, match=pattern):
        SAMPLE.encode_records(1, 0, np.arange(3), cols)


def test_layout_limits():
    with pytest.raises(ValueError, match="15"):
        FixedProtoMessage("a.B", tuple(Field(f"f{i}", "double") for i in range(16)))
    with pytest.raises(ValueError, match="count"):
        Field("x", "double[]", 16)  # 128-byte packed length needs a 2-byte varint
    Field("x", "sfixed32[]", 31)  # 124 bytes is fine
    with pytest.raises(ValueError, match="kind"):
        Field("x", "float")


def test_writer_validation(tmp_path):
    w = McapLogWriter(tmp_path / "v.mcap")
    sid = w.register_proto("/sample", SAMPLE)
    cid = w.register_proto("/command", COMMAND)
    t = np.arange(3) * PERIOD_NS
    with pytest.raises(ValueError, match="proto channels"):
        w.write_block(t, {99: _good_columns()})        # not a registered channel
    with pytest.raises(ValueError, match="non-decreasing"):
        w.write_block(t[::-1].copy(), {sid: _good_columns(), cid: _command_columns(np.random.default_rng(0), 3)})
    with pytest.raises(ValueError, match="JSON"):
        w.write_json(sid, 0, {})
    with pytest.raises(ValueError, match="already registered"):
        w.register_proto("/sample", SAMPLE)
    w.close()
    w.close()  # idempotent
    with pytest.raises(ValueError, match="closed"):
        w.write_block(t, {})
    with open(tmp_path / "v.mcap", "rb") as f:
        assert make_reader(f, validate_crcs=True).get_summary().statistics.message_count == 0


# --- compression -------------------------------------------------------------

@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_compressions_readable(tmp_path, compression):
    if compression == "lz4":
        pytest.importorskip("lz4.frame")
    path = tmp_path / f"{compression}.mcap"
    sent, (n_msgs, _, _) = _write_log(path, compression=compression, n_blocks=2)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        want = {"none": ""}.get(compression, compression)
        assert {ci.compression for ci in reader.get_summary().chunk_indexes} == {want}
        samples = [m for _, ch, m in reader.iter_messages(topics=["/sample"])]
    assert len(samples) == 2 * BLOCK
    cols = SAMPLE.decode_payloads(b"".join(m.data for m in samples), len(samples))
    assert np.array_equal(_bits(cols["gap"]), _bits(sent["/sample"]["gap"]))


def test_a_block_may_carry_a_subset_of_the_channels(tmp_path):
    path = tmp_path / "subset.mcap"
    w = McapLogWriter(path)
    sid = w.register_proto("/sample", SAMPLE)
    cid = w.register_proto("/command", COMMAND)
    rng = np.random.default_rng(1)
    w.write_block(np.arange(3) * PERIOD_NS, {sid: _good_columns(), cid: _command_columns(rng, 3)})
    w.write_block(np.arange(3, 6) * PERIOD_NS, {sid: _good_columns()})
    w.close()
    with open(path, "rb") as f:
        counts = make_reader(f, validate_crcs=True).get_summary().statistics.channel_message_counts
    assert counts[sid] == 6 and counts[cid] == 3
