"""Read a maglevd MCAP log back into numpy columns.

The fixed-layout messages (maglevd.log_format) decode vectorised; the message
layouts are rebuilt from the config stored in the log's metadata, and the
schema name of each channel is checked against them, so a foreign or
mismatched file is refused with a clear LogError rather than misread.
"""
import json

from mcap.exceptions import McapError
from mcap.reader import make_reader

from maglevd.config import read_yaml
from maglevd.controllers.registry import controller_module
from maglevd.log_format import (
    TIMING_MESSAGE, TRUTH_MESSAGE, controller_message, controller_topic, sample_message,
)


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
        module = controller_module(self.config)
        name = module.__name__.rsplit(".", 1)[-1]
        hal = self.config["hal"]
        self.messages = {"/maglev/sample": sample_message(len(hal["adc_names"]), len(hal["dac_names"])),
                         "/sim/truth": TRUTH_MESSAGE, "/maglev/timing": TIMING_MESSAGE,
                         controller_topic(name): controller_message(name, module.STATE)}
        self.controller_topic = controller_topic(name)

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
        payloads = [m.data for _, _, m in self._reader.iter_messages(topics=[topic], log_time_order=True)]
        try:
            return message.decode_payloads(b"".join(payloads), len(payloads))
        except ValueError as e:
            raise LogError(f"{self.path}: {topic}: {e}") from None

    def events(self):
        if "/maglev/event" not in self.topics:
            return []
        return [json.loads(m.data) for _, _, m in self._reader.iter_messages(topics=["/maglev/event"])]
