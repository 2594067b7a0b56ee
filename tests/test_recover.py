"""maglevd.log.recover: rebuilding a complete log from one cut off at an arbitrary byte."""
import hashlib
import json
import os
import random
import struct
from dataclasses import dataclass

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from maglevd.config.loader import defaults
from maglevd.log.reader import Log
from maglevd.log.recover import RecoverError, _seq_decoder, recover_log
from maglevd.tools.offline_sim import run_sim
from tests.conftest import maglevd

SAMPLE, TRUTH, EVENT = "/maglev/sample", "/sim/truth", "/maglev/event"
_CHUNK_HEAD = 1 + 8 + 8 + 8 + 8 + 4      # opcode, length, start, end, uncompressed size, crc
_FOOTER = 1 + 8 + 8 + 8 + 4              # opcode, length, summary_start, summary_offset_start, crc


@dataclass
class ChunkInfo:
    start: int          # offset of the Chunk record
    end: int            # end of the Chunk record
    index_end: int      # end of its MessageIndex records
    samples: int        # /maglev/sample messages in it
    messages: int       # messages of every channel in it


@dataclass
class Original:
    path: str
    data: bytes
    chunks: list
    sample_channel: int
    columns: dict       # topic -> {field: array}, every message
    events: list
    summary_start: int
    footer_at: int


def _index_count(f, offset):
    """Entries of the MessageIndex record at `offset`."""
    f.seek(offset)
    opcode, _, _, entries = struct.unpack("<BQHI", f.read(15))
    assert opcode == 0x07
    return entries // 16


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    config = defaults()
    config["loop"]["rate_hz"] = 10000.0
    config["log"]["chunk_samples"] = 500
    path = str(tmp_path_factory.mktemp("recover") / "full.mcap")
    result = run_sim(config, 0.5, path, progress=False)
    assert result.samples == 5000
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        sample_channel = next(c.id for c in summary.channels.values() if c.topic == SAMPLE)
        chunks = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            counts = {ch: _index_count(f, off) for ch, off in ci.message_index_offsets.items()}
            end = ci.chunk_start_offset + ci.chunk_length
            chunks.append(ChunkInfo(ci.chunk_start_offset, end, end + ci.message_index_length,
                                    counts.get(sample_channel, 0), sum(counts.values())))
    data = open(path, "rb").read()
    footer_at = len(data) - 8 - _FOOTER
    opcode, _, summary_start, _, _ = struct.unpack("<BQQQI", data[footer_at:footer_at + _FOOTER])
    assert opcode == 0x02
    with Log(path) as log:
        columns = {SAMPLE: log.columns(SAMPLE), TRUTH: log.columns(TRUTH)}
        events = log.events()
    assert len(chunks) >= 10 and sum(c.samples for c in chunks) == 5000
    assert np.array_equal(columns[SAMPLE]["seq"], np.arange(5000))
    return Original(path, data, chunks, sample_channel, columns, events, summary_start, footer_at)


def _cut(original, tmp_path, at, name="cut.mcap"):
    path = tmp_path / name
    path.write_bytes(original.data[:at])
    return path


def _complete_before(original, at):
    return [c for c in original.chunks if c.end <= at]


def _messages(path, topic):
    with open(path, "rb") as f:
        return [(m.log_time, m.publish_time, m.sequence, m.data)
                for _, _, m in make_reader(f).iter_messages(topics=[topic], log_time_order=False)]


def _check_recovered(original, src, out, result, done):
    """The recovered file holds exactly the first chunks `done` of the original."""
    n = sum(c.samples for c in done)
    assert result["chunks"] == len(done)
    assert result["samples"] == n
    assert result["messages"] == sum(c.messages for c in done)
    assert result["last_seq"] == n - 1
    assert result["seq_gaps"] == 0
    with Log(out) as log:
        sample = log.columns(SAMPLE)
        truth = log.columns(TRUTH)
        events = log.events()
        summary = log.summary
    assert np.array_equal(sample["seq"], np.arange(n))
    for topic, got in ((SAMPLE, sample), (TRUTH, truth)):
        want = original.columns[topic]
        assert set(got) == set(want)
        for k in want:
            assert np.array_equal(got[k], want[k][:n]), (topic, k)
    # one output chunk per source chunk, same ids, topics and schemas
    assert len(summary.chunk_indexes) == len(done)
    with open(original.path, "rb") as f:
        reader = make_reader(f)
        o_summary = reader.get_summary()
        o_metadata = [(m.name, m.metadata) for m in reader.iter_metadata()]
        o_attachments = [(a.name, a.media_type, a.log_time, a.create_time, a.data) for a in reader.iter_attachments()]
    assert {i: (c.topic, c.message_encoding, c.schema_id, c.metadata) for i, c in summary.channels.items()} == \
        {i: (c.topic, c.message_encoding, c.schema_id, c.metadata) for i, c in o_summary.channels.items()}
    assert {i: (s.name, s.encoding, s.data) for i, s in summary.schemas.items()} == \
        {i: (s.name, s.encoding, s.data) for i, s in o_summary.schemas.items()}
    with open(out, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert [(m.name, m.metadata) for m in reader.iter_metadata()] == o_metadata
        assert [(a.name, a.media_type, a.log_time, a.create_time, a.data)
                for a in reader.iter_attachments()] == o_attachments
    # log_time, publish_time, sequence and payload of every message kept
    for topic in (SAMPLE, TRUTH):
        assert _messages(out, topic) == _messages(original.path, topic)[:n]
    # the recovered event, at the last sample's time, after the original events that survived
    assert events[-1]["kind"] == "recovered"
    assert events[-1]["t"] == pytest.approx(sample["t"][-1], abs=1e-9)
    detail = json.loads(events[-1]["detail"])
    assert detail == {"source": os.path.abspath(src), "samples": n, "lost_bytes": result["lost_bytes"],
                      "estimated_lost_samples": result["estimated_lost_samples"]}
    assert events[:-1] == original.events[:len(events) - 1]
    last_event = _messages(out, EVENT)[-1]
    assert last_event[0] == last_event[1] == _messages(out, SAMPLE)[-1][0]


def _named_cuts(original):
    c = original.chunks
    return {
        "chunk_header_of_3rd_chunk": c[2].start + 20,
        "chunk_header_just_started": c[4].start + 1,
        "compressed_data_starts": c[6].start + _CHUNK_HEAD + 4 + 4 + 8 + 1,
        "mid_chunk": (c[5].start + c[5].end) // 2,
        "chunk_one_byte_short": c[7].end - 1,
        "exactly_at_chunk_end": c[3].end,
        "inside_message_index": c[2].end + 30,
        "inside_second_message_index": c[8].end + (c[8].index_end - c[8].end) // 2 + 3,
        "exactly_after_message_index": c[1].index_end,
        "last_chunk_mid": (c[-1].start + c[-1].end) // 2,
        "inside_data_end": c[-1].index_end + 5,
        "inside_summary": original.summary_start + 100,
        "just_before_footer": original.footer_at,
        "inside_footer": original.footer_at + 12,
        "inside_closing_magic": len(original.data) - 3,
    }


@pytest.mark.parametrize("name", ["chunk_header_of_3rd_chunk", "chunk_header_just_started", "compressed_data_starts",
                                  "mid_chunk", "chunk_one_byte_short", "exactly_at_chunk_end",
                                  "inside_message_index", "inside_second_message_index",
                                  "exactly_after_message_index", "last_chunk_mid", "inside_data_end",
                                  "inside_summary", "just_before_footer", "inside_footer", "inside_closing_magic"])
def test_cut_at_named_position(original, tmp_path, name):
    at = _named_cuts(original)[name]
    _recover_cut_and_check(original, tmp_path, at)


def test_cut_at_random_positions(original, tmp_path):
    rng = random.Random(20240613)
    first_end = original.chunks[0].end
    cuts = sorted(rng.randrange(first_end, len(original.data)) for _ in range(12))
    for at in cuts:
        _recover_cut_and_check(original, tmp_path, at)


def _recover_cut_and_check(original, tmp_path, at):
    src = _cut(original, tmp_path, at)
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    out = tmp_path / "recovered.mcap"
    with pytest.raises(Exception):        # the cut file is what the reader refuses
        Log(src)
    result = recover_log(src, out)
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before, "the source was modified"
    done = _complete_before(original, at)
    _check_recovered(original, src, out, result, done)
    assert result["complete"] is False
    last = done[-1]
    assert 0 <= result["lost_bytes"] <= at - last.end
    nxt = next((c for c in original.chunks if c.start >= last.end), None)
    if nxt is not None and at >= nxt.start:
        # cut inside the next chunk: everything from its start is lost, and the
        # estimate is about the fraction of that chunk's samples
        assert result["lost_bytes"] == at - nxt.start
        expected = nxt.samples * (at - nxt.start) / (nxt.end - nxt.start)
        assert abs(result["estimated_lost_samples"] - expected) <= 0.03 * nxt.samples + 1
    if at >= last.index_end and (nxt is None or at <= nxt.start):
        assert result["lost_bytes"] <= at - last.index_end
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".recovering")]


def test_complete_file_is_rewritten(original, tmp_path):
    out = tmp_path / "again.mcap"
    result = recover_log(original.path, out)
    assert result["complete"] is True
    assert result["lost_bytes"] == 0 and result["estimated_lost_samples"] == 0
    assert result["stopped"] is None
    assert os.stat(out).st_mode == os.stat(original.path).st_mode
    _check_recovered(original, original.path, out, result, original.chunks)
    with Log(out) as log:
        events = log.events()
    assert events[:-1] == original.events and events[-1]["kind"] == "recovered"
    # and a recovered file recovers to the same samples again
    again = recover_log(out, tmp_path / "again2.mcap")
    assert again["complete"] is True and again["samples"] == 5000


def test_report_opens_a_recovered_log(original, tmp_path):
    src = _cut(original, tmp_path, (original.chunks[6].start + original.chunks[6].end) // 2)
    out = tmp_path / "recovered.mcap"
    assert recover_log(src, out)["samples"] == 3000
    r = maglevd("report", str(out), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["samples"] == 3000


def test_damaged_chunk_stops_the_recovery(original, tmp_path):
    c = original.chunks
    data = bytearray(original.data)
    data[c[4].start + _CHUNK_HEAD - 2] ^= 0xFF           # the uncompressed CRC of the 5th chunk
    src = tmp_path / "bad_crc.mcap"
    src.write_bytes(bytes(data))
    out = tmp_path / "out.mcap"
    result = recover_log(src, out)
    _check_recovered(original, src, out, result, c[:4])
    assert result["complete"] is False
    assert result["lost_bytes"] == len(data) - c[4].start
    assert "damaged" in result["stopped"] and str(c[4].start) in result["stopped"]

    data = bytearray(original.data)
    data[(c[6].start + c[6].end) // 2] ^= 0x55            # inside the compressed data of the 7th
    src.write_bytes(bytes(data))
    result = recover_log(src, out)
    _check_recovered(original, src, out, result, c[:6])


@pytest.mark.parametrize("where", ["after_magic", "inside_header", "inside_metadata", "before_first_chunk",
                                   "first_chunk_header", "mid_first_chunk", "first_chunk_one_byte_short"])
def test_cut_before_first_complete_chunk(original, tmp_path, where):
    first = original.chunks[0]
    at = {"after_magic": 8, "inside_header": 12, "inside_metadata": first.start // 2,
          "before_first_chunk": first.start, "first_chunk_header": first.start + 10,
          "mid_first_chunk": (first.start + first.end) // 2, "first_chunk_one_byte_short": first.end - 1}[where]
    src = _cut(original, tmp_path, at)
    out = tmp_path / "out.mcap"
    with pytest.raises(RecoverError, match="no complete chunk|no Header") as e:
        recover_log(src, out)
    assert str(src) in str(e.value)
    assert not out.exists()
    assert os.listdir(tmp_path) == [src.name]            # no temporary file left behind


def test_not_an_mcap_file(tmp_path):
    src = tmp_path / "notes.mcap"
    src.write_text("these are not the samples you are looking for\n" * 10)
    with pytest.raises(RecoverError, match="not an MCAP file"):
        recover_log(src, tmp_path / "out.mcap")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(RecoverError, match="empty file"):
        recover_log(empty, tmp_path / "out.mcap")
    short = tmp_path / "short.mcap"
    short.write_bytes(b"\x89MC")
    with pytest.raises(RecoverError, match="inside the MCAP magic"):
        recover_log(short, tmp_path / "out.mcap")
    assert not (tmp_path / "out.mcap").exists()


def test_missing_file(tmp_path):
    with pytest.raises(RecoverError, match="no such file") as e:
        recover_log(tmp_path / "nope.mcap", tmp_path / "out.mcap")
    assert "nope.mcap" in str(e.value)
    assert isinstance(e.value, ValueError)


def test_output_must_not_be_the_source(original, tmp_path):
    src = _cut(original, tmp_path, original.chunks[3].end)
    before = src.read_bytes()
    with pytest.raises(RecoverError, match="must not be the file"):
        recover_log(src, src)
    assert src.read_bytes() == before


def test_existing_output_is_replaced(original, tmp_path):
    src = _cut(original, tmp_path, original.chunks[2].end + 7)
    out = tmp_path / "out.mcap"
    out.write_bytes(b"old contents")
    result = recover_log(src, out)
    assert result["samples"] == 1500
    with Log(out) as log:
        assert len(log.columns(SAMPLE)["seq"]) == 1500


def _sample_schema_and_messages(original):
    with open(original.path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channel = summary.channels[original.sample_channel]
        messages = [m for _, _, m in reader.iter_messages(topics=[SAMPLE], log_time_order=False)]
    return summary.schemas[channel.schema_id], channel, messages


def test_seq_is_read_by_the_protobuf_runtime(original):
    schema, _, messages = _sample_schema_and_messages(original)
    seq_of = _seq_decoder(schema)
    logged = original.columns[SAMPLE]["seq"]
    for i in (0, 1, 499, 500, 2777, len(messages) - 1):
        assert seq_of(messages[i].data) == logged[i] == i
    assert seq_of(b"\x0a\x05abc") is None                    # cut inside a length-delimited field
    assert _seq_decoder(None) is None
    json_schema = type(schema)(id=schema.id, name=schema.name, encoding="jsonschema", data=b"{}")
    assert _seq_decoder(json_schema) is None


def test_seq_gap_inside_a_chunk_is_counted(original, tmp_path):
    schema, channel, messages = _sample_schema_and_messages(original)
    src = tmp_path / "gap.mcap"
    with open(src, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(schema.name, schema.encoding, schema.data)
        cid = w.register_channel(SAMPLE, channel.message_encoding, sid)
        for m in messages[:100] + messages[103:200]:       # samples 100..102 missing, mid-chunk
            w.add_message(cid, m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()
    result = recover_log(src, tmp_path / "out.mcap")
    assert result["chunks"] == 1 and result["complete"] is True
    assert result["samples"] == 197 and result["last_seq"] == 199 and result["seq_gaps"] == 1
