"""Talk to a running daemon's control endpoint (used by the CLI and tests)."""
import os
import socket

import msgpack
import zmq


class DaemonUnreachable(RuntimeError):
    pass


def request(endpoint, message, timeout_s=5.0):
    """Send one request map; returns the reply map or raises DaemonUnreachable."""
    why = nobody_listens(endpoint)
    if why:
        raise DaemonUnreachable(why)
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


def nobody_listens(endpoint):
    """Why no daemon can answer at an ipc:// endpoint, known at once: its socket file
    is missing, or nothing accepts on it (left by a daemon that was killed).  None
    otherwise (and for tcp://, where only the request itself can tell): ZeroMQ
    would wait out the whole timeout for either."""
    if not endpoint.startswith("ipc://") or endpoint.startswith("ipc://@"):     # @: the abstract namespace
        return None
    path = endpoint[len("ipc://"):]
    if not os.path.exists(path):
        return f"no maglevd at {endpoint}: {path} does not exist"
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)     # what ZeroMQ's ipc:// is
    try:
        probe.connect(path)
    except ConnectionRefusedError:
        return f"no maglevd at {endpoint}: nothing accepts on {path} (left by a daemon that was killed?)"
    except OSError:
        return None                     # not ours to judge (permissions, say): ZeroMQ's answer
    finally:
        probe.close()
    return None
