"""Fixed-layout protobuf messages encoded and decoded with numpy.

A proto3 message whose fields are all fixed-width and always present has a
constant wire encoding, so N messages are one numpy structured array.  Field
numbers are 1..n in declaration order; every key is one byte (n <= 15) and every
packed length is a one-byte varint (<= 127 bytes).  Per field, on the wire:

    double      key=(num<<3)|1  f8                      9 bytes
    fixed64     key=(num<<3)|1  u8                      9 bytes
    sfixed32[c] key=(num<<3)|2  len=4c  c x i4          2 + 4c bytes
    double[c]   key=(num<<3)|2  len=8c  c x f8          2 + 8c bytes

All multi-byte values are little-endian.  `record_dtype` prepends the 31-byte
MCAP Message record header (spec: https://mcap.dev/spec#message-op0x05):

    opcode u1 (=0x05) | record_length <u8 (=22+payload) | channel_id <u2 |
    sequence <u4 | log_time <u8 | publish_time <u8 | payload

Constant bytes (opcode, length, keys, packed lengths) are u1/<u8 fields filled
from a template row; header fields are named with a leading underscore so they
cannot clash with proto field names, which may not start with one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from google.protobuf import descriptor_pb2

__all__ = ["Field", "FixedProtoMessage", "MESSAGE_HEADER_SIZE"]

MESSAGE_HEADER_SIZE = 31  # opcode + record length + Message fields before data
_OPCODE_MESSAGE = 0x05

_SCALAR = {"double": "<f8", "fixed64": "<u8"}
_ARRAY = {"sfixed32[]": "<i4", "double[]": "<f8"}
_PROTO_TYPE = {
    "double": descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
    "fixed64": descriptor_pb2.FieldDescriptorProto.TYPE_FIXED64,
    "sfixed32[]": descriptor_pb2.FieldDescriptorProto.TYPE_SFIXED32,
    "double[]": descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
}
_HEADER = [
    ("_opcode", "u1"),
    ("_record_length", "<u8"),
    ("_channel_id", "<u2"),
    ("_sequence", "<u4"),
    ("_log_time", "<u8"),
    ("_publish_time", "<u8"),
]
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class Field:
    """One fixed-width field; array kinds carry a fixed element `count`."""

    name: str
    kind: str
    count: int = 1

    def __post_init__(self) -> None:
        if not _IDENT.match(self.name):
            raise ValueError(f"field {self.name!r}: not a valid proto field name")
        if self.kind in _SCALAR:
            if self.count != 1:
                raise ValueError(f"field {self.name!r}: scalar kind needs count=1")
        elif self.kind in _ARRAY:
            item = np.dtype(_ARRAY[self.kind]).itemsize
            if not 1 <= self.count * item <= 127:
                raise ValueError(
                    f"field {self.name!r}: count {self.count} must be >= 1 and keep "
                    f"the packed length <= 127 bytes (one-byte varint)"
                )
        else:
            raise ValueError(f"field {self.name!r}: unknown kind {self.kind!r}")

    @property
    def is_array(self) -> bool:
        return self.kind in _ARRAY

    @property
    def value_dtype(self) -> np.dtype:
        return np.dtype(_ARRAY[self.kind] if self.is_array else _SCALAR[self.kind])


@dataclass(frozen=True)
class FixedProtoMessage:
    """A proto3 message with a constant wire layout (see module docstring)."""

    full_name: str
    fields: tuple[Field, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "fields", tuple(self.fields))
        parts = self.full_name.split(".")
        if not all(_IDENT.match(p) for p in parts):
            raise ValueError(f"bad message full name {self.full_name!r}")
        if not 1 <= len(self.fields) <= 15:
            raise ValueError("need 1..15 fields so every key is one byte")
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate field names in {names}")

        payload: list[tuple] = []
        template: dict[str, int] = {}
        for num, f in enumerate(self.fields, start=1):
            wire_type = 2 if f.is_array else 1
            payload.append((f"_key_{f.name}", "u1"))
            template[f"_key_{f.name}"] = (num << 3) | wire_type
            if f.is_array:
                payload.append((f"_len_{f.name}", "u1"))
                template[f"_len_{f.name}"] = f.count * f.value_dtype.itemsize
                payload.append((f.name, f.value_dtype, (f.count,)))
            else:
                payload.append((f.name, f.value_dtype))
        payload_dtype = np.dtype(payload)  # list form => packed, no alignment
        record_dtype = np.dtype(_HEADER + payload)
        assert record_dtype.itemsize == MESSAGE_HEADER_SIZE + payload_dtype.itemsize

        row = np.zeros((), record_dtype)
        row["_opcode"] = _OPCODE_MESSAGE
        row["_record_length"] = record_dtype.itemsize - 9
        for k, v in template.items():
            row[k] = v
        object.__setattr__(self, "_payload_dtype", payload_dtype)
        object.__setattr__(self, "_record_dtype", record_dtype)
        object.__setattr__(self, "_template", row)
        object.__setattr__(self, "_key_bytes", template)

    # -- layout -------------------------------------------------------------
    @property
    def package(self) -> str:
        return self.full_name.rpartition(".")[0]

    @property
    def name(self) -> str:
        return self.full_name.rpartition(".")[2]

    @property
    def payload_size(self) -> int:
        return self._payload_dtype.itemsize

    @property
    def payload_dtype(self) -> np.dtype:
        return self._payload_dtype

    @property
    def record_dtype(self) -> np.dtype:
        return self._record_dtype

    @property
    def record_size(self) -> int:
        return self._record_dtype.itemsize

    def file_descriptor_set(self) -> bytes:
        """Serialized google.protobuf.FileDescriptorSet holding this message."""
        fdp = descriptor_pb2.FileDescriptorProto(
            name=self.full_name.replace(".", "/") + ".proto",
            package=self.package,
            syntax="proto3",
        )
        msg = fdp.message_type.add(name=self.name)
        for num, f in enumerate(self.fields, start=1):
            fd = msg.field.add(name=f.name, number=num, type=_PROTO_TYPE[f.kind])
            if f.is_array:
                fd.label = descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED
                fd.options.packed = True
            else:
                fd.label = descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL
        return descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()

    # -- encode -------------------------------------------------------------
    def _column(self, f: Field, col, n: int) -> np.ndarray:
        """Check shape and convert one column to the field's wire dtype."""
        arr = np.asarray(col)
        want = (n, f.count) if f.is_array else (n,)
        if arr.shape != want:
            raise ValueError(
                f"{self.full_name}.{f.name}: column shape {arr.shape}, expected {want}"
            )
        dst = f.value_dtype
        ok_kinds = "biuf" if dst.kind == "f" else "biu"
        if arr.dtype.kind not in ok_kinds:
            raise ValueError(
                f"{self.full_name}.{f.name}: dtype {arr.dtype} cannot be stored as {f.kind}"
            )
        if dst.kind != "f" and arr.size and not np.can_cast(arr.dtype, dst, "safe"):
            info = np.iinfo(dst)
            if arr.min() < info.min or arr.max() > info.max:
                raise ValueError(f"{self.full_name}.{f.name}: values out of range for {f.kind}")
        return arr

    def encode_records(
        self,
        channel_id: int,
        first_sequence: int,
        log_time_ns: np.ndarray,
        columns: dict[str, np.ndarray],
        *,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Complete MCAP Message records (header + payload), one row per message.

        Sequence numbers are first_sequence + i modulo 2**32; publish_time = log_time.
        `out` (optional) is a length-N array of `record_dtype` (may be a strided view)
        to fill instead of allocating.
        """
        t = np.asarray(log_time_ns)
        if t.ndim != 1 or t.dtype.kind not in "iu":
            raise ValueError("log_time_ns must be a 1-D integer array")
        n = t.shape[0]
        missing = [f.name for f in self.fields if f.name not in columns]
        extra = sorted(set(columns) - {f.name for f in self.fields})
        if missing:
            raise ValueError(f"{self.full_name}: missing column(s) {missing}")
        if extra:
            raise ValueError(f"{self.full_name}: unknown column(s) {extra}")
        cols = [(f, self._column(f, columns[f.name], n)) for f in self.fields]

        rec = np.empty(n, self._record_dtype) if out is None else out
        if rec.dtype != self._record_dtype or rec.shape != (n,):
            raise ValueError("out has the wrong dtype or shape")
        rec[...] = self._template
        rec["_channel_id"] = channel_id
        seq = np.arange(first_sequence, first_sequence + n, dtype=np.uint64)
        rec["_sequence"] = seq & np.uint64(0xFFFFFFFF)
        rec["_log_time"] = t
        rec["_publish_time"] = t
        for f, arr in cols:
            rec[f.name] = arr
        return rec

    # -- decode -------------------------------------------------------------
    def decode_payloads(self, buf: bytes, n: int) -> dict[str, np.ndarray]:
        """Decode n concatenated payloads (n * payload_size bytes) into columns."""
        if len(buf) != n * self.payload_size:
            raise ValueError(
                f"{self.full_name}: got {len(buf)} bytes, expected {n} x {self.payload_size}"
            )
        arr = np.frombuffer(buf, dtype=self._payload_dtype, count=n)
        for k, v in self._key_bytes.items():
            if n and not np.all(arr[k] == v):
                raise ValueError(f"{self.full_name}: unexpected wire byte in {k[1:]}")
        return {f.name: arr[f.name].copy() for f in self.fields}

    def decode(self, payload: bytes) -> dict:
        """Decode one payload: scalars as Python numbers, arrays as 1-D numpy arrays."""
        cols = self.decode_payloads(payload, 1)
        return {
            f.name: cols[f.name][0] if f.is_array else cols[f.name][0].item()
            for f in self.fields
        }
