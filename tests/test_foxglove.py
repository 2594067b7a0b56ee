"""The Foxglove WebSocket live view, checked with a real websocket client."""
import json
import threading

import pytest

websocket = pytest.importorskip("websocket")
pytest.importorskip("foxglove")

from maglevd.net.foxglove_bridge import FoxgloveBridge  # noqa: E402


def test_bridge_advertises_the_telemetry_and_streams_it():
    bridge = FoxgloveBridge(port=0)
    try:
        ws = websocket.create_connection(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"],
                                         timeout=5)
        first = [json.loads(ws.recv()) for _ in range(2)]
        ops = {m["op"]: m for m in first}
        assert "serverInfo" in ops and "advertise" in ops
        topics = {c["topic"]: c for c in ops["advertise"]["channels"]}
        assert {"/maglev/telemetry", "/maglev/status"} <= set(topics)
        chan = topics["/maglev/telemetry"]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": chan["id"]}]}))
        stop = threading.Event()

        def publish():
            k = 0
            while not stop.is_set():
                bridge.publish(b"maglev/sample", {"timestamp": k * 1e-3, "seq": k, "pose": {"X": 1e-6}})
                k += 1
                stop.wait(0.01)
        th = threading.Thread(target=publish)
        th.start()
        try:
            data = ws.recv()
            while isinstance(data, str):
                data = ws.recv()
        finally:
            stop.set()
            th.join()
        # binary messageData: opcode 1, subscription id, log time, then the JSON payload
        assert data[0] == 1 and int.from_bytes(data[1:5], "little") == 1
        payload = json.loads(data[13:])
        assert payload["pose"]["X"] == 1e-6 and "seq" in payload
        ws.close()
    finally:
        bridge.stop()


def test_bridge_refuses_a_non_loopback_host_unless_allowed():
    with pytest.raises(ValueError, match="allow_remote"):
        FoxgloveBridge(host="0.0.0.0", port=0)
