"""Talk to a running daemon's control endpoint (used by the CLI and tests)."""
import msgpack
import zmq


class DaemonUnreachable(RuntimeError):
    pass


def request(endpoint, message, timeout_s=5.0):
    """Send one request map; returns the reply map or raises DaemonUnreachable."""
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(timeout_s * 1000))
    sock.setsockopt(zmq.SNDTIMEO, int(timeout_s * 1000))
    try:
        sock.connect(endpoint)
        sock.send(message if isinstance(message, bytes) else msgpack.packb(message))
        return msgpack.unpackb(sock.recv(), raw=False)
    except zmq.Again:
        raise DaemonUnreachable(f"no maglevd answering at {endpoint}") from None
    except zmq.ZMQError as e:
        raise DaemonUnreachable(f"{endpoint}: {e}") from None
    finally:
        sock.close(0)
