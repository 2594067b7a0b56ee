"""Live view in Foxglove: a Foxglove WebSocket server (foxglove-sdk) beside the
ZeroMQ publisher, carrying the same decimated telemetry as JSON.

Off by default (`foxglove.enabled`), loopback only unless `foxglove.allow_remote`.
In Foxglove: Open connection -> Foxglove WebSocket -> ws://127.0.0.1:8765;
topics /maglev/telemetry and /maglev/status.
"""

SAMPLE_SCHEMA = {
    "type": "object", "title": "maglevd.Telemetry",
    "properties": {k: {"type": "object"} for k in ("pose", "ref", "error", "i", "i_cmd", "dac_v", "timing")}
    | {"timestamp": {"type": "number"}, "seq": {"type": "integer"}},
}
STATUS_SCHEMA = {"type": "object", "title": "maglevd.Status"}


class FoxgloveBridge:
    def __init__(self, host="127.0.0.1", port=8765, allow_remote=False):
        if host not in ("127.0.0.1", "localhost", "::1") and not allow_remote:
            raise ValueError(f"foxglove.host {host}: not loopback; set foxglove.allow_remote: true to expose it")
        try:
            import foxglove
        except ImportError:
            raise ValueError("foxglove.enabled needs the foxglove-sdk package: pip install foxglove-sdk") from None
        self._ctx = foxglove.Context()
        self.server = foxglove.start_server(name="maglevd", host=host, port=port, context=self._ctx)
        self.port = self.server.port
        self.sample = foxglove.Channel("/maglev/telemetry", schema=SAMPLE_SCHEMA, context=self._ctx)
        self.status = foxglove.Channel("/maglev/status", schema=STATUS_SCHEMA, context=self._ctx)

    def publish(self, topic, payload):
        log_time = int(payload.get("timestamp", 0.0) * 1e9)
        channel = self.sample if topic == b"maglev/sample" else self.status
        channel.log(payload, log_time=log_time)

    def stop(self):
        self.server.stop()
