"""libzmq's zmq_send, and poll/read, callable from numba without the GIL.

pyzmq has already loaded a libzmq into the process (its bundled copy, or the
system's).  ``load()`` finds that very file in /proc/self/maps and loads it
again with llvmlite's ``load_library_permanently``: dlopen of a loaded file
returns the same instance, so a socket made by pyzmq (``sock.underlying``)
can be handed to a kernel.  The kernels name the symbols (numba
``ExternalFunction``), so they stay cacheable.  A socket is not thread-safe:
whichever thread calls the kernel must be the only user of the socket.
"""
from numba import types

ZMQ_DONTWAIT = 1
ZMQ_SNDMORE = 2
POLLIN = 1

# int zmq_send(void *socket, const void *buf, size_t len, int flags)
zmq_send = types.ExternalFunction("zmq_send", types.int32(types.intp, types.intp, types.intp, types.int32))
# int poll(struct pollfd *fds, nfds_t nfds, int timeout_ms); ssize_t read(int fd, void *buf, size_t n)
poll = types.ExternalFunction("poll", types.int32(types.intp, types.intp, types.int32))
read = types.ExternalFunction("read", types.intp(types.intp, types.intp, types.intp))

_loaded = None


def loaded_libzmq():
    """Path of the libzmq file mapped into this process (after importing zmq), or None."""
    import zmq  # noqa: F401  (maps the library)
    with open("/proc/self/maps") as f:
        for line in f:
            path = line.rsplit(None, 1)[-1]
            if "libzmq" in path.rsplit("/", 1)[-1] and path.startswith("/"):
                return path
    return None


def load():
    """Make zmq_send resolvable by the kernels; returns the library's path, or None
    when pyzmq's libzmq cannot be found (then callers keep the Python path)."""
    global _loaded
    if _loaded is None:
        path = loaded_libzmq()
        if path is None:
            _loaded = ""
        else:
            import llvmlite.binding as llvm
            llvm.load_library_permanently(path)
            _loaded = path
    return _loaded or None
