"""The daemon's config section: ``daemon:`` (runtime dir, control endpoint, RT scheduling, overruns)."""
from maglevd.config.param import Param

SECTIONS = {
    "daemon": {
        "park_on_stop": Param(True, "bool", "", "on `maglevd stop` / SIGTERM, steer the carrier onto its -X stop at "
                              "safety.park_speed before the outputs go to 0 V (a controller must be running)"),
        "runtime_dir": Param(None, "str", "", "control socket, lock and pid file; null: $MAGLEVD_RUNTIME_DIR, "
                             "$XDG_RUNTIME_DIR/maglevd, /run/maglevd (root) or /tmp/maglevd-<uid>", nullable=True),
        "control_endpoint": Param(None, "str", "", "ZeroMQ REP endpoint; null: ipc://<runtime_dir>/control.sock",
                                  nullable=True),
        "allow_remote_control": Param(False, "bool", "", "permit a control endpoint that is not ipc or loopback"),
        "ring_seconds": Param(1.0, "float", "s", "sample ring between the loop and the logger", gt=0.0, max=60.0),
        "overrun_policy": Param("skip", "str", "", "after an overrun: skip the missed deadlines or catch up",
                                choices=("skip", "catch_up")),
        "fault_after_overruns": Param(20, "int", "", "consecutive overruns that raise a fault", min=1),
        "grace_s": Param(1.0, "float", "s", "start-up time in which overruns do not fault", min=0.0),
        "spin_us": Param(None, "float", "us", "sleep until this long before a deadline, then spin; null: 90 % "
                         "of the period, 50 % while the kernel's RT throttling is on (a SCHED_FIFO thread that "
                         "never sleeps is stopped by it for 50 ms a second)", min=0.0, nullable=True),
        "priority": Param(80, "int", "", "SCHED_FIFO priority of the loop thread; 0 = stay SCHED_OTHER",
                          min=0, max=99),
        "cpu": Param(-1, "int", "", "CPU the loop thread is pinned to; -1: the last one", min=-1),
        "lock_memory": Param(True, "bool", "", "mlockall before arming"),
        "rt_throttling": Param("disable", "str", "", "the kernel's RT throttling, which stops a busy SCHED_FIFO "
                               "loop for 50 ms a second: turn it off for the run (root; restored on exit), or "
                               "keep it (the loop then sleeps half of every period)", choices=("disable", "keep")),
    },
}
