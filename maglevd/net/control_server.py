"""The control endpoint: ZeroMQ REP, msgpack requests, one reply each.

Requests are maps with a "cmd": ping, status, set_gains {values: {key: value}},
switch {controller: name}, reset (re-arm after a fault, once its cause is
gone), stop.  Replies are maps with "ok" and either the
result or "error" (a sentence naming what was wrong).  Anything malformed,
oversized or unknown gets an error reply; the loop is never touched by a
request that failed validation.
"""
import threading

import msgpack
import zmq

MAX_REQUEST_BYTES = 64 * 1024
COMMANDS = ("ping", "status", "set_gains", "switch", "reset", "stop")


def _error(text):
    return {"ok": False, "error": text}


def decode_request(raw):
    """The request map, or an error reply."""
    if len(raw) > MAX_REQUEST_BYTES:
        return None, _error(f"request of {len(raw)} bytes is over the {MAX_REQUEST_BYTES} byte limit")
    try:
        req = msgpack.unpackb(raw, raw=False, strict_map_key=True)
    except Exception as e:      # msgpack raises several types for bad input
        return None, _error(f"request is not valid msgpack ({type(e).__name__})")
    if not isinstance(req, dict) or not isinstance(req.get("cmd"), str):
        return None, _error("request must be a map with a string 'cmd'")
    if req["cmd"] not in COMMANDS:
        return None, _error(f"unknown command {req['cmd']!r}; expected one of {', '.join(COMMANDS)}")
    return req, None


class ControlServer(threading.Thread):
    def __init__(self, context, endpoint, daemon_api):
        super().__init__(name="maglevd-control", daemon=True)
        self.sock = context.socket(zmq.REP)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.MAXMSGSIZE, 16 * MAX_REQUEST_BYTES)   # hard cap; beyond: disconnect
        self.sock.bind(endpoint)
        self.endpoint = endpoint
        self.api = daemon_api
        self._halt = threading.Event()

    def handle(self, raw):
        req, err = decode_request(raw)
        if err:
            return err
        cmd = req["cmd"]
        try:
            if cmd == "ping":
                return {"ok": True, "pid": self.api.pid}
            if cmd == "status":
                return {"ok": True, "status": self.api.status_dict()}
            if cmd == "set_gains":
                values = req.get("values")
                if not isinstance(values, dict) or not values or not all(isinstance(k, str) for k in values):
                    return _error("set_gains needs 'values': a non-empty map of config keys to values")
                return self.api.set_gains(values)
            if cmd == "switch":
                if not isinstance(req.get("controller"), str):
                    return _error("switch needs 'controller': a controller name")
                return self.api.switch(req["controller"])
            if cmd == "reset":
                return self.api.reset()
            if cmd == "stop":
                self.api.request_stop("control request")
                return {"ok": True}
        except Exception as e:           # a bug must not take the endpoint down
            return _error(f"{cmd} failed: {type(e).__name__}: {e}")
        return _error("unreachable")

    def run(self):
        poller = zmq.Poller()
        poller.register(self.sock, zmq.POLLIN)
        while not self._halt.is_set():
            if not poller.poll(100):
                continue
            try:
                raw = self.sock.recv(zmq.NOBLOCK)
            except zmq.Again:
                continue
            reply = self.handle(raw)
            try:
                self.sock.send(msgpack.packb(reply, default=str))
            except zmq.ZMQError:
                pass
        self.sock.close(0)

    def stop(self):
        self._halt.set()
