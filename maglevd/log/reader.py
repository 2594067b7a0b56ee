"""Read a maglevd MCAP log back into numpy columns.

The fixed-layout messages (maglevd.log.format) decode vectorised; the message
layouts are rebuilt from the config stored in the log's metadata, and the
schema name of each channel is checked against them, so a foreign or
mismatched file is refused with a clear LogError rather than misread.
"""
import json
import struct
import zlib

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from hal.backends import card_class
from maglevd.config.loader import read_yaml
from maglevd.controllers.registry import controller_entry
from maglevd.log.format import TIMING_MESSAGE, aux_message, controller_message, controller_topic, sample_message


class LogError(ValueError):
    """A log that cannot be read as a maglevd log; the message says why."""


class Log:
    def __init__(self, path):
        self.path = str(path)
        try:
            self._f = open(path, "rb")
        except OSError as e:
            raise LogError(f"{path}: cannot open ({e.strerror})") from None
        try:
            self._reader = make_reader(self._f, validate_crcs=True)
            self.summary = self._reader.get_summary()
            metadata = {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}
        except (McapError, ValueError, EOFError, OSError) as e:
            raise LogError(f"{path}: not a complete MCAP file ({e}); a log cut off by a crash "
                           "can be rebuilt from its complete chunks") from None
        if self.summary is None or "maglevd.config" not in metadata:
            raise LogError(f"{path}: not a maglevd log (no maglevd.config metadata)")
        self.config = read_yaml(metadata["maglevd.config"]["yaml"])
        self.format_version = metadata["maglevd.config"].get("format_version")
        self.derived = metadata.get("maglevd.derived", {})
        self.topics = {c.topic: c for c in self.summary.channels.values()}
        entry = controller_entry(self.config)
        hal = self.config["hal"]
        self.messages = {"/maglev/sample": sample_message(len(hal["adc_names"]), len(hal["dac_names"])),
                         "/maglev/timing": TIMING_MESSAGE,
                         controller_topic(entry.name): controller_message(entry.name, entry.module.STATE)}
        card = card_class(hal["backend"])
        if card.aux_topic:
            self.messages[card.aux_topic] = aux_message(card)
        self.controller_topic = controller_topic(entry.name)

    def close(self):
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def rate_hz(self):
        return self.config["loop"]["rate_hz"]

    def has(self, topic):
        return topic in self.topics

    def columns(self, topic):
        """Every message of a fixed-layout topic as {field: array} (log-time order)."""
        if topic not in self.topics:
            raise LogError(f"{self.path}: no topic {topic} in this log (it has {sorted(self.topics)})")
        message = self.messages.get(topic)
        channel = self.topics[topic]
        schema = self.summary.schemas.get(channel.schema_id)
        if message is None or schema is None or schema.name != message.full_name:
            raise LogError(f"{self.path}: {topic} is not a {message.full_name if message else 'known'} "
                           "channel of this maglevd version")
        try:
            buf, n = self._payloads_fast(channel.id, message.payload_size)
        except (ValueError, KeyError, struct.error, zlib.error):
            payloads = [m.data for _, _, m in self._reader.iter_messages(topics=[topic], log_time_order=True)]
            buf, n = b"".join(payloads), len(payloads)
        try:
            return message.decode_payloads(buf, n)
        except ValueError as e:
            raise LogError(f"{self.path}: {topic}: {e}") from None

    def _payloads_fast(self, channel_id, payload_size):
        """All payloads of a fixed-size channel, gathered chunk by chunk with numpy
        through the MessageIndex records (CRCs checked), in log-time order."""
        import zstandard
        parts, times = [], []
        f = self._f
        for ci in self.summary.chunk_indexes:
            off = ci.message_index_offsets.get(channel_id)
            if off is None:
                continue
            f.seek(off)
            head = f.read(15)
            if head[0] != 0x07 or struct.unpack_from("<H", head, 9)[0] != channel_id:
                raise ValueError("not a message index")
            n_bytes = struct.unpack_from("<I", head, 11)[0]
            entries = np.frombuffer(f.read(n_bytes), dtype="<u8").reshape(-1, 2)
            f.seek(ci.chunk_start_offset)
            raw = f.read(ci.chunk_length)
            _, _, size, crc = struct.unpack_from("<QQQI", raw, 9)
            clen = struct.unpack_from("<I", raw, 37)[0]
            compression = raw[41:41 + clen].decode()
            rlen = struct.unpack_from("<Q", raw, 41 + clen)[0]
            records = raw[49 + clen:49 + clen + rlen]
            if compression == "zstd":
                data = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
            elif compression == "lz4":
                import lz4.frame
                data = lz4.frame.decompress(records)
            elif compression == "":
                data = records
            else:
                raise ValueError(compression)
            if crc and zlib.crc32(data) != crc:
                raise LogError(f"{self.path}: a chunk fails its CRC check: the file is damaged")
            chunk = np.frombuffer(data, dtype=np.uint8)
            starts = entries[:, 1].astype(np.int64) + 31         # Message record header, then the payload
            parts.append(chunk[starts[:, None] + np.arange(payload_size)])
            times.append(entries[:, 0])
        if not parts:
            return b"", 0
        rows = np.concatenate(parts)
        order = np.argsort(np.concatenate(times), kind="stable")
        return rows[order].tobytes(), len(order)

    def events(self):
        if "/maglev/event" not in self.topics:
            return []
        return [json.loads(m.data) for _, _, m in self._reader.iter_messages(topics=["/maglev/event"])]
