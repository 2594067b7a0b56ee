"""Read a maglevd MCAP log back into numpy columns.

The fixed-layout messages (maglevd.log.format) decode vectorised; the message
layouts are rebuilt from the config stored in the log's metadata, and the
schema name of each channel is checked against them, so a foreign or
mismatched file is refused with a clear LogError rather than misread.

The daemon logs each controller's state on its own topic, only while that
controller runs (maglevd.log.sample_log), so after a live switch the state is
split across several /maglev/controller/<name> channels; `common_state`
merges the fields they share back into one column per sample.
"""
import json
import os
import struct
import zlib

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader

from hal.backends import card_class
from maglevd.config.loader import complete, read_yaml
from maglevd.controllers.layout import COMMON_STATE
from maglevd.controllers.registry import controller_entry
from maglevd.controllers.table import CONTROLLERS
from maglevd.log.format import (
    TIMING_MESSAGE,
    aux_message,
    controller_message,
    controller_topic,
    log_time_ns,
    sample_message,
)

MAGIC = b"\x89MCAP0\r\n"


class LogError(ValueError):
    """A log that cannot be read as a maglevd log; the message says why."""


def _recovered_name(path):
    base, ext = os.path.splitext(path)
    return f"{base}-recovered{ext or '.mcap'}"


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
        except (McapError, ValueError, EOFError, OSError, struct.error):
            error = self._incomplete()
            self._f.close()
            raise error from None
        if self.summary is None or "maglevd.config" not in metadata:
            self._f.close()
            raise LogError(f"{path}: not a maglevd log (no maglevd.config metadata)")
        # keys added since the log was written take what the code did then (loader.complete)
        self.config = complete(read_yaml(metadata["maglevd.config"]["yaml"]))
        self.format_version = metadata["maglevd.config"].get("format_version")
        self.derived = metadata.get("maglevd.derived", {})
        self.topics = {c.topic: c for c in self.summary.channels.values()}
        hal = self.config["hal"]
        self.messages = {"/maglev/sample": sample_message(len(hal["adc_names"]), len(hal["dac_names"])),
                         "/maglev/timing": TIMING_MESSAGE}
        card = card_class(hal["backend"])
        if card.aux_topic:
            self.messages[card.aux_topic] = aux_message(card)
        for c in CONTROLLERS:          # every controller a daemon's live switch may have logged
            if c.logged:
                self.messages[controller_topic(c.name)] = controller_message(c.name, c.module.STATE)
        self.controller_topic = controller_topic(controller_entry(self.config).name)   # the configured one
        # {name: topic} of the controllers with state in this log, in table order
        self.controller_topics = {c.name: controller_topic(c.name) for c in CONTROLLERS
                                  if c.logged and controller_topic(c.name) in self.topics}

    def _incomplete(self):
        """The LogError for a file the MCAP reader refuses: no MCAP at all, or one cut
        off or damaged, which `maglevd recover` rebuilds from its complete chunks."""
        self._f.seek(0, 2)
        size = self._f.tell()
        self._f.seek(0)
        head = self._f.read(len(MAGIC))
        if head != MAGIC:
            return LogError(f"{self.path}: not a complete MCAP file (no MCAP magic at its start: not an MCAP log)")
        self._f.seek(max(size - len(MAGIC), 0))
        how = ("its summary or footer is damaged" if self._f.read() == MAGIC
               else "it ends before its summary and footer, as a log cut off by a crash does")
        return LogError(f"{self.path}: not a complete MCAP file: {how}. Rebuild it from its complete chunks "
                        f"with: maglevd recover {self.path} -o {_recovered_name(self.path)}")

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
        except LogError:
            raise
        except (ValueError, KeyError, struct.error, zlib.error):
            try:
                payloads = [m.data for _, _, m in self._reader.iter_messages(topics=[topic], log_time_order=True)]
            except (McapError, ValueError, EOFError, OSError, struct.error, zlib.error):
                raise self._damaged(f"{topic} cannot be read") from None
            buf, n = b"".join(payloads), len(payloads)
        try:
            return message.decode_payloads(buf, n)
        except ValueError as e:
            raise LogError(f"{self.path}: {topic}: {e}") from None

    def _damaged(self, what):
        return LogError(f"{self.path}: {what}: the file is damaged. Rebuild it from its intact chunks with: "
                        f"maglevd recover {self.path} -o {_recovered_name(self.path)}")

    def common_state(self, fields=("ref", "i_cmd")):
        """Fields of the common controller state (controllers.layout.COMMON_STATE) for
        every /maglev/sample sample, merged from every controller topic of the log.

        Returns {"t": the samples' t, field: [n, count] (or [n]) array ..., "controller": [n]
        name of the controller that logged the sample's state}: NaN and "" where no
        controller state was logged for a sample (`none` ran, or a controller without
        the common layout).  A daemon's log splits the state across topics at every
        live switch; each sample's state is on exactly one of them."""
        unknown = [f for f in fields if f not in COMMON_STATE.names()]
        if unknown:
            raise ValueError(f"common_state: {unknown} are not common state fields ({COMMON_STATE.names()})")
        t = self.columns("/maglev/sample")["t"]
        key = log_time_ns(t)                    # sorted: columns are in log-time order
        width = max(map(len, self.controller_topics), default=1)
        out = {"t": t, "controller": np.full(len(t), "", dtype=f"<U{width}")}
        for f in fields:
            count = COMMON_STATE.count(f)
            out[f] = np.full((len(t), count) if count > 1 else len(t), np.nan)
        n_common = len(COMMON_STATE.fields)
        for c in CONTROLLERS:
            if c.name not in self.controller_topics or c.module.STATE.fields[:n_common] != COMMON_STATE.fields:
                continue
            cols = self.columns(self.controller_topics[c.name])
            ct = log_time_ns(cols["t"])
            k = np.searchsorted(key, ct)
            ok = k < len(key)
            ok[ok] = key[k[ok]] == ct[ok]       # a state with no sample of its own is left out
            out["controller"][k[ok]] = c.name
            for f in fields:
                out[f][k[ok]] = cols[f][ok]
        return out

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
                raise self._damaged(f"the chunk at byte {ci.chunk_start_offset} fails its CRC check")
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
        """The /maglev/event messages as {t, kind, detail (a JSON string)}, in log-time order."""
        if "/maglev/event" not in self.topics:
            return []
        try:
            return [json.loads(m.data) for _, _, m in self._reader.iter_messages(topics=["/maglev/event"],
                                                                               log_time_order=True)]
        except (McapError, ValueError, EOFError, OSError, struct.error, zlib.error):
            raise self._damaged("its events cannot be read") from None
