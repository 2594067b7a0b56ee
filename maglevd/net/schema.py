"""The network outputs' config sections: ``foxglove:`` (WebSocket server) and ``telemetry:`` (ZeroMQ PUB)."""
from maglevd.config.param import Param

SECTIONS = {
    "foxglove": {
        "enabled": Param(False, "bool", "", "Foxglove WebSocket server with the telemetry (foxglove-sdk)"),
        "host": Param("127.0.0.1", "str", "", "address to listen on"),
        "port": Param(8765, "int", "", "0: any free port", min=0, max=65535),
        "allow_remote": Param(False, "bool", "", "permit a host other than loopback"),
    },
    "telemetry": {
        "enabled": Param(True, "bool", "", "ZeroMQ PUB of decimated samples"),
        "endpoint": Param("tcp://127.0.0.1:9872", "str", "", "PUB endpoint (PlotJuggler's default port)"),
        "allow_remote": Param(False, "bool", "", "permit binding other than loopback or ipc"),
        "rate_hz": Param(1000.0, "float", "Hz", "decimated sample rate", gt=0.0, max=20000.0),
        "hwm": Param(100, "int", "", "send high-water mark (messages); beyond it samples are dropped", min=1),
        "priority": Param(10, "int", "", "SCHED_FIFO priority of the publisher thread (below the loop's, on "
                          "the other CPU); 0 = SCHED_OTHER", min=0, max=98),
        "io_priority": Param(10, "int", "", "SCHED_FIFO priority of libzmq's I/O thread, which moves each "
                             "message onto the wire (kept off the loop's CPU); 0 = SCHED_OTHER", min=0, max=98),
        "packer": Param("native", "str", "", "native: samples packed and sent by a numba kernel without the GIL; "
                        "python: as dicts through msgpack (always so with foxglove.enabled)",
                        choices=("native", "python")),
    },
}
