"""Is an endpoint free?  Checked before the daemon compiles or arms anything, so
a busy port is a one-line error at once, not a traceback after the warm-up."""
import socket

import zmq


class EndpointBusy(ValueError):
    """An endpoint another program (often another maglevd) is bound to."""


def check_bindable(endpoint, key):
    """Bind a throwaway ZeroMQ socket to endpoint and close it; EndpointBusy
    naming the config key if that fails."""
    sock = zmq.Context.instance().socket(zmq.PUB)
    sock.setsockopt(zmq.LINGER, 0)
    try:
        sock.bind(endpoint)
    except zmq.ZMQError as e:
        raise EndpointBusy(f"{key} {endpoint}: cannot bind ({e.strerror}); another maglevd or program is using "
                           f"it: stop it or set {key} to a free address") from None
    finally:
        sock.close(0)


def check_tcp_port(host, port, key):
    """The same for a plain TCP listener (the Foxglove WebSocket); port 0 is always free."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            raise EndpointBusy(f"{key} {port} on {host}: cannot bind ({e.strerror}); another program is using "
                               f"it: stop it or set {key} to a free port") from None
