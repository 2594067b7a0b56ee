"""The non-loop threads that sit on telemetry's path: libzmq's I/O thread at
SCHED_FIFO (telemetry.io_priority) and the log writer niced while it keeps up
(log.writer_nice), back to nice 0 when blocks queue behind it."""
import glob
import os
import shutil
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import zmq

from maglevd.log.writer_nice import WriterNice
from maglevd.net.telemetry import tune_io_threads

ROOT = os.geteuid() == 0


def thread_sched(pid_dir, name):
    """(policy, rt priority, nice) of the threads named `name` under /proc/<pid>/task."""
    out = []
    for t in glob.glob(f"{pid_dir}/task/*"):
        if open(f"{t}/comm").read().strip() == name:
            f = open(f"{t}/stat").read().rsplit(")", 1)[1].split()
            out.append((int(f[38]), int(f[37]), int(f[16])))
    return out


@pytest.mark.skipif(not ROOT, reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_zmq_io_thread_runs_fifo_on_the_given_cpus():
    """This context's I/O thread (others in this process, e.g. an earlier test's
    zmq.Context.instance(), keep theirs); the socket is closed whatever happens, or
    ctx.term() would wait for it forever and a failed assertion would hang the suite."""
    before = {t for t in glob.glob("/proc/self/task/*")}
    ctx = zmq.Context()
    sock = None
    try:
        applied = tune_io_threads(ctx, 7, [0])
        sock = ctx.socket(zmq.PUB)
        sock.bind("tcp://127.0.0.1:0")
        deadline = time.monotonic() + 5.0
        while True:                  # the thread names itself once it runs: poll for it
            new = [t for t in glob.glob("/proc/self/task/*") if t not in before
                   and open(f"{t}/comm").read().strip() == "ZMQbg/IO/0"]
            if new or time.monotonic() > deadline:
                break
            time.sleep(0.01)
        assert len(new) == 1, new
        f = open(f"{new[0]}/stat").read().rsplit(")", 1)[1].split()
        assert (int(f[38]), int(f[37])) == (os.SCHED_FIFO, 7)
        assert applied == "SCHED_FIFO 7 on CPUs [0]"
    finally:
        if sock is not None:
            sock.close(0)
        ctx.term()


@pytest.mark.skipif(not (ROOT and shutil.which("setpriv")), reason="needs root and setpriv to drop CAP_SYS_NICE")
def test_without_permission_it_stays_sched_other_instead_of_aborting():
    """libzmq aborts the process when pthread_setschedparam fails; the probe must
    keep it from being asked."""
    code = ("import zmq; from maglevd.net.telemetry import tune_io_threads\n"
            "ctx = zmq.Context(); print(tune_io_threads(ctx, 10, [0]))\n"
            "s = ctx.socket(zmq.PUB); s.bind('tcp://127.0.0.1:0'); s.close(0); ctx.term(); print('alive')")
    r = subprocess.run(["setpriv", "--bounding-set", "-sys_nice", sys.executable, "-c", code],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["SCHED_OTHER on CPUs [0]", "alive"]


def own_nice():
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


@pytest.mark.skipif(not ROOT, reason="coming back to nice 0 needs root or CAP_SYS_NICE")
def test_writer_is_niced_while_it_keeps_up_and_boosted_when_behind():
    seen = []

    def writer():
        nice = WriterNice(10, boost_backlog=2)
        for backlog in (0, 1, 3, 5, 1, 0, 2):
            nice.update(backlog)
            seen.append(own_nice())
        seen.append(nice.boosts)
    t = threading.Thread(target=writer)
    t.start()
    t.join()
    assert seen == [10, 10, 0, 0, 10, 10, 0, 2]


def test_relaxed_zero_leaves_the_thread_alone():
    before = own_nice()
    nice = WriterNice(0, boost_backlog=2)
    nice.update(0)
    nice.update(9)
    assert own_nice() == before and nice.boosts == 0


@pytest.mark.skipif(not ROOT, reason="coming back to nice 0 needs root or CAP_SYS_NICE")
def test_sample_log_writer_thread_runs_niced(tmp_path):
    """The real SampleLog's writer thread, seen from /proc between blocks."""
    import time
    from hal.sim_card import SimCard
    from maglevd.config.loader import defaults
    from maglevd.log.sample_log import SampleLog
    from maglevd.rt.wiring import make_loop
    loop = make_loop(defaults(), None, live_switch=True)
    layout = type(loop.layout)(10, 5, SimCard.aux_size(), loop.layout.ctrl.stop - loop.layout.ctrl.start)
    log = SampleLog(tmp_path / "n.mcap", layout, loop.channels, 20000.0, SimCard, loop.logged, 0, True,
                    block_rows=100, writer_nice=10)
    rows = log.block()
    rows[:] = 0.0
    rows[:, 0] = np.arange(100) / 20000.0
    rows[:, 1] = np.arange(100)
    rows[:, layout.ctrl.start] = 1.0
    log.submit(rows)
    deadline = time.monotonic() + 10
    while log.samples_written < 100 and time.monotonic() < deadline:
        time.sleep(0.01)
    stat = open(f"/proc/self/task/{log._thread.native_id}/stat").read().rsplit(")", 1)[1].split()
    log.close()
    assert log.samples_written == 100
    assert int(stat[16]) == 10          # nice, field 19 of stat
