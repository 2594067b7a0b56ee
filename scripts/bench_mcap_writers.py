"""Benchmark MCAP writers on the same 200k messages of a 10-field sample message.

Rows: mcap Writer + json.dumps per message; mcap Writer + google.protobuf encode per
message; foxglove-sdk open_mcap + Channel.log with per-message protobuf encode;
McapLogWriter.write_block (blocks of 2000), also with faster compression.  "pre-encoded" rows feed bytes prepared
outside the timed region, to isolate the writer's own per-message cost.
Each row is the median wall time of 5 repetitions, including open and close.

    python scripts/bench_mcap_writers.py [--messages 200000] [--reps 5]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402

from maglevd.log.mcap_writer import McapLogWriter  # noqa: E402
from maglevd.log.proto_layout import Field, FixedProtoMessage  # noqa: E402

SAMPLE = FixedProtoMessage(
    "maglevd.Sample",
    (
        Field("t", "double"),
        Field("tick", "fixed64"),
        Field("pos", "double[]", 5),
        Field("vel", "double[]", 5),
        Field("gap", "double[]", 5),
        Field("ref", "double[]", 5),
        Field("current", "double[]", 10),
        Field("voltage", "double[]", 10),
        Field("status", "sfixed32[]", 4),
        Field("fault", "sfixed32[]", 1),
    ),
)
TOPIC = "/maglev/sample"
BLOCK = 2000


def make_data(n: int, kind: str):
    """sensor: 16-bit-ADC-quantised sinusoids + noise; random: N(0,1) doubles (incompressible)."""
    rng = np.random.default_rng(0)
    t = np.arange(n, dtype=np.int64) * 50_000 + 1
    cols = {"t": t * 1e-9, "tick": np.arange(1, n + 1, dtype=np.uint64)}
    lsb = 1e-3 * 10.0 / 65536
    for f in SAMPLE.fields[2:]:
        if f.kind == "double[]" and kind == "random":
            cols[f.name] = rng.standard_normal((n, f.count))
        elif f.kind == "double[]":
            clean = 1e-3 * np.sin(2 * np.pi * 5 * t[:, None] * 1e-9 + np.arange(f.count))
            cols[f.name] = np.round((clean + rng.normal(0, 3 * lsb, clean.shape)) / lsb) * lsb
        elif kind == "random":
            cols[f.name] = rng.integers(1, 1000, (n, f.count)).astype(np.int32)
        else:
            cols[f.name] = np.broadcast_to(np.arange(1, f.count + 1, dtype=np.int32), (n, f.count)).copy()
    rows = [dict(zip(cols, vals)) for vals in zip(*(c.tolist() for c in cols.values()))]
    return t, cols, rows


def proto_class():
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(SAMPLE.file_descriptor_set()).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(SAMPLE.full_name))


def bench_mcap_json(path, t, cols, rows, _):
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(library="bench")
        sid = w.register_schema("maglevd.Sample", "jsonschema", json.dumps({"type": "object"}).encode())
        cid = w.register_channel(TOPIC, "json", sid)
        for seq, (ts, row) in enumerate(zip(t.tolist(), rows)):
            w.add_message(cid, ts, json.dumps(row).encode(), ts, seq)
        w.finish()


def _mcap_proto(path, t, payloads):
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(library="bench")
        sid = w.register_schema(SAMPLE.full_name, "protobuf", SAMPLE.file_descriptor_set())
        cid = w.register_channel(TOPIC, "protobuf", sid)
        for seq, (ts, data) in enumerate(zip(t.tolist(), payloads)):
            w.add_message(cid, ts, data, ts, seq)
        w.finish()


def bench_mcap_proto(path, t, cols, rows, cls):
    _mcap_proto(path, t, (cls(**row).SerializeToString() for row in rows))


def bench_mcap_proto_pre(path, t, cols, rows, cls, pre):
    _mcap_proto(path, t, pre)


def _foxglove(path, t, payloads):
    import foxglove

    ctx = foxglove.Context()
    schema = foxglove.Schema(name=SAMPLE.full_name, encoding="protobuf", data=SAMPLE.file_descriptor_set())
    ch = foxglove.Channel(TOPIC, schema=schema, message_encoding="protobuf", context=ctx)
    with foxglove.open_mcap(path, allow_overwrite=True, context=ctx):
        for ts, data in zip(t.tolist(), payloads):
            ch.log(data, log_time=ts)
    ch.close()


def bench_foxglove(path, t, cols, rows, cls):
    _foxglove(path, t, (cls(**row).SerializeToString() for row in rows))


def bench_foxglove_pre(path, t, cols, rows, cls, pre):
    _foxglove(path, t, pre)


def bench_ours(path, t, cols, rows, _, compression="zstd", level=None):
    with McapLogWriter(path, compression=compression, compression_level=level) as w:
        cid = w.register_proto(TOPIC, SAMPLE)
        for i in range(0, len(t), BLOCK):
            w.write_block(t[i:i + BLOCK], {cid: {k: v[i:i + BLOCK] for k, v in cols.items()}})


def count_messages(path) -> int:
    with open(path, "rb") as f:
        return make_reader(f, validate_crcs=True).get_summary().statistics.message_count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--data", choices=["sensor", "random"], default="sensor")
    args = ap.parse_args()

    t, cols, rows = make_data(args.messages, args.data)
    cls = proto_class()
    pre = [cls(**row).SerializeToString() for row in rows]
    ours_payload = SAMPLE.encode_records(1, 0, t[:1], {k: v[:1] for k, v in cols.items()}).tobytes()[31:]
    assert ours_payload == pre[0], "fixed layout differs from google.protobuf encoding"

    cases = [
        ("mcap Writer, json.dumps per msg", bench_mcap_json, ()),
        ("mcap Writer, protobuf encode per msg", bench_mcap_proto, ()),
        ("mcap Writer, pre-encoded protobuf", bench_mcap_proto_pre, (pre,)),
        ("foxglove-sdk, protobuf encode per msg", bench_foxglove, ()),
        ("foxglove-sdk, pre-encoded protobuf", bench_foxglove_pre, (pre,)),
        (f"McapLogWriter.write_block({BLOCK})", bench_ours, ()),
        ("  same, zstd level 1", bench_ours, ("zstd", 1)),
        ("  same, lz4", bench_ours, ("lz4",)),
        ("  same, no compression", bench_ours, ("none",)),
    ]
    print(f"{args.messages} messages of {SAMPLE.full_name} "
          f"({len(SAMPLE.fields)} fields, {SAMPLE.payload_size} B payload), "
          f"{args.data} data, median of {args.reps} reps, zstd level 3 unless noted\n")
    print(f"{'writer':40s} {'msg/s':>12s} {'median s':>9s} {'MB file':>8s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn, extra in cases:
            path = str(Path(tmp) / "bench.mcap")
            times = []
            for _ in range(args.reps):
                t0 = time.perf_counter()
                fn(path, t, cols, rows, cls, *extra)
                times.append(time.perf_counter() - t0)
            assert count_messages(path) == args.messages, name
            med = float(np.median(times))
            size = Path(path).stat().st_size / 1e6
            print(f"{name:40s} {args.messages / med:12,.0f} {med:9.3f} {size:8.1f}")


if __name__ == "__main__":
    main()
