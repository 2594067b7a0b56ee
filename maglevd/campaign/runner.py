"""A campaign on dask.distributed: batches of runs as tasks, rows stored as they arrive.

By default an embedded LocalCluster (one single-threaded worker process per core;
nothing to start by hand); `scheduler=ADDRESS` uses a running cluster (`dask
scheduler` + `dask worker`, dask-jobqueue, Kubernetes).  A worker plugin
compiles (or loads from the cache) the kernels once per worker before its first
task.  Each task is a batch of runs, so per-task overhead stays small, and the
batches shrink towards the end, so the workers finish together; tasks of
a lost worker are retried (`retries`).  The loop's kernels release the GIL, so a
running task never starves the worker's heartbeat.
"""
import itertools
import logging
import math
import os
import pickle
import socket
import time

import dask
from distributed import Client, LocalCluster, WorkerPlugin, as_completed

from maglevd.campaign.limits import meets

FLUSH_S = 1.0           # finished rows are written as one Parquet part at most this often
# the embedded cluster: no statistical profiler in the workers (it takes the GIL
# from the running task every 10 ms to walk its stack), and every process's event
# loop ticking every 0.5 s instead of 20 ms, the nannies' memory monitor every 1 s
# instead of 0.1 s: on 2 cores the client, scheduler and nannies share them with
# the workers (measured: 1.43x -> 1.73x one process; the client's CPU 0.31 -> 0.18 s)
CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "500ms",
                  "distributed.worker.memory.monitor-interval": "1s",
                  # Dask's nannies set MALLOC_TRIM_THRESHOLD_=65536 for their workers (and in this
                  # process's own environment, inherited by anything it starts later).  A fixed
                  # threshold also turns off glibc's adaptive mmap threshold: every array over 128 kB
                  # is then a fresh mapping, faulted in page by page (6x the page faults; two
                  # processes ran at 1.78x one instead of 1.97x).  None unsets it.
                  "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}
# runs per task (guided_batches): large while plenty is left, few at the end.  400 runs on
# 2 workers: 64, 64, 64, 52, 39 ... 4, 3 (median of 8 interleaved campaigns 2.63 s, against
# 2.82 s at 50 a task and 2.84 s at 25)
MAX_BATCH = 64
MIN_BATCH = 4
TASKS_AHEAD = 2            # tasks submitted per worker thread at a time: one running, one waiting


class WarmUp(WorkerPlugin):
    """Compile the kernels a campaign needs once per worker, before its first task."""
    name = "maglevd-warm-up"

    def __init__(self, configs):
        self.configs = configs                   # one per distinct controller the campaign runs

    def key(self):
        """What this warm-up compiles (per config the controller, the card backend and
        the plant's fidelity: the kernels and their entry module), for telling one
        already registered that would compile the same; a payload, a seed or a gain
        changes none of it."""
        from maglevd.controllers.registry import controller_entry
        return tuple((controller_entry(c).name, c["hal"]["backend"], c["sim"]["substeps"], c["sim"]["magnetics"])
                     for c in self.configs)

    def setup(self, worker):
        """Each worker begins with another controller (by its index) and holds the
        host's compile lock of each while it compiles it: on a cold cache two
        workers compile two controllers side by side, then each loads the other's
        from the cache, instead of both compiling both (a cold pid + adaptive
        campaign on 2 workers: docs/campaign_speed.md)."""
        import gc
        from hal.kernel_cache import compile_lock
        from maglevd.campaign.run_one import run_config
        todo = list(zip(self.configs, self.key()))
        first = _worker_index(worker) % max(len(todo), 1)
        for config, what in todo[first:] + todo[:first]:
            with compile_lock("-".join(map(str, what))):  # the cycle's kernels and the figures' (run_figures)
                run_config(config, 20 / config["loop"]["rate_hz"])   # an invalid sample: a row, not an error
        # the worker's ~150 000 objects (Dask, numba, the configs) out of the collector's
        # reach: a full collection walked them all, about 50 ms a campaign in each worker
        gc.collect()
        gc.freeze()

    def teardown(self, worker):
        """Replaced by the next campaign's (or removed): what was frozen is collectable again."""
        import gc
        gc.unfreeze()


def _worker_index(worker):
    """A LocalCluster's workers are named 0, 1, ...; others (`dask worker`) by their address."""
    import zlib
    return worker.name if isinstance(worker.name, int) else zlib.crc32(str(worker.address).encode())


def register_warm_up(client, warm_up):
    """Register the warm-up on the cluster, unless this client registered one last
    that compiles the same (WarmUp.key: another campaign of the same controllers
    on a warm cluster; the workers would set it up again, ~0.1 s of the campaign
    for nothing).  A worker that joins later gets the registered one from Dask.
    Another client's warm-up registered in between is not seen: the workers then
    compile on their first task instead, slower but no less correct."""
    key = warm_up.key()
    if getattr(client, "maglevd_warm_up", None) != key:
        client.register_plugin(warm_up)
        client.maglevd_warm_up = key


def run_batch(batch, duration_s, log_dir, keep, limits):
    """Run (run_id, seed, params, config) tuples; returns their rows.  keep: 'all',
    'failing' or ''; failing runs are simulated again into an MCAP (bit-exact)."""
    from maglevd.campaign.run_one import run_config
    rows = []
    host = socket.gethostname()
    for run_id, seed, params, config in batch:
        row = run_config(config, duration_s)
        row.update({"run_id": run_id, "seed": seed, "worker": f"{host}:{os.getpid()}"})
        row.update({"param:" + k: v for k, v in params.items()})
        failing = not row["invalid"] and limits and not meets(limits, row)
        if log_dir and not row["invalid"] and (keep == "all" or (keep == "failing" and failing)):
            from maglevd.tools.offline_sim import run_sim
            run_sim(config, duration_s, os.path.join(log_dir, f"run-{run_id}.mcap"), progress=False)
        rows.append(row)
    return rows


def packed(batch):
    """A batch as one pickle: Client.submit walks list, tuple and dict arguments
    looking for futures, and walking every run's whole config was 10 % of a core
    in the client process (py-spy), taken from the workers beside it."""
    return pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL)


def run_packed_batch(batch_pickle, duration_s, log_dir, keep, limits):
    """run_batch on a batch made by packed()."""
    return run_batch(pickle.loads(batch_pickle), duration_s, log_dir, keep, limits)


def warm_configs(runs):
    """One config per distinct controller among the runs: what WarmUp compiles."""
    seen, out = set(), []
    for r in runs:
        if r.config is not None and r.config["controller"]["type"] not in seen:
            seen.add(r.config["controller"]["type"])
            out.append(r.config)
    return out


def open_client(scheduler=None, workers=None):
    """(client, what it is): a running cluster's, or an embedded LocalCluster's."""
    if scheduler:
        client = Client(scheduler, timeout=30)
        return client, f"scheduler {scheduler}"
    import importlib.util
    n = workers or os.cpu_count() or 1
    has_dashboard = importlib.util.find_spec("bokeh") is not None       # the dashboard needs bokeh
    with dask.config.set(CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, silence_logs=40,
                               dashboard_address="127.0.0.1:0" if has_dashboard else None)
        client = Client(cluster)
    client.has_dashboard = has_dashboard
    return client, f"embedded LocalCluster, {n} worker process(es)"


def _quiet_worker_log():
    """In a worker: its logger to CRITICAL; the level it has now."""
    log = logging.getLogger("distributed.worker")
    log.setLevel(logging.CRITICAL)
    return log.level


def close_client(client):
    """Close the client, and the embedded cluster with it (a running cluster is
    left running).  The embedded workers' logs are quietened first: distributed
    logs a heartbeat that its own shutdown cuts off as an ERROR with a traceback
    (dask/distributed#9032), which then followed one campaign in about thirty
    that had finished cleanly."""
    cluster = getattr(client, "cluster", None)
    if cluster is not None:
        try:
            client.run(_quiet_worker_log)
        except Exception:       # noqa: BLE001 - a worker already gone has nothing to say
            pass
    client.close()
    if cluster is not None:
        cluster.close()


def guided_batches(runs, n_threads):
    """Guided self-scheduling: each task a 1/(2 x worker threads) share of the runs
    still unsubmitted (at most MAX_BATCH, at least MIN_BATCH but for the remainder
    at the end).  Large tasks while there is plenty left, small ones at the end,
    so the workers finish together.  n_threads: a number, or a callable giving the
    cluster's threads at each batch (a cluster that is still growing)."""
    threads = n_threads if callable(n_threads) else (lambda: n_threads)
    k = 0
    while k < len(runs):
        b = min(MAX_BATCH, max(MIN_BATCH, -(-(len(runs) - k) // (2 * max(1, threads())))))
        yield runs[k:k + b]
        k += b


class _Slots:
    """How many tasks to keep submitted: TASKS_AHEAD per worker thread of the
    cluster, looked up again every second (an autoscaling cluster's workers come
    and go; the lookup is a round trip to the scheduler)."""

    def __init__(self, client):
        self.client, self.threads, self.at = client, 1, -math.inf
        self.target()

    def target(self):
        if time.monotonic() - self.at >= 1.0:
            self.at = time.monotonic()
            try:
                self.threads = max(1, sum(self.client.nthreads().values()))
            except (OSError, TimeoutError):          # the scheduler briefly unreachable: keep the last count
                pass
        return TASKS_AHEAD * self.threads

    def current(self):
        """The worker threads as last looked up (at most a second old)."""
        self.target()
        return self.threads


def run_campaign(camp, store, client, batch_size=None, keep="", on_rows=None, resume=False, retries=2):
    """Submit every run not stored yet; store rows as batches finish.  on_rows(n_done,
    n_failed_or_invalid) after each; returns (done, failed, invalid) counts.
    batch_size None: guided_batches for the cluster's worker threads."""
    done_ids = store.done_ids() if resume else set()
    todo = [r for r in camp.runs if r.run_id not in done_ids]
    invalid = [r for r in todo if r.config is None]
    tags = {r.run_id: r.tags for r in camp.runs}
    if invalid:
        store.write([{"run_id": r.run_id, "seed": r.seed, "invalid": r.invalid, **r.tags,
                      **{"param:" + k: v for k, v in r.params.items()}} for r in invalid])
    valid = [r for r in todo if r.config is not None]
    log_dir = os.path.join(store.dir, "logs") if keep else ""
    if log_dir:
        os.makedirs(log_dir, exist_ok=True)
    register_warm_up(client, WarmUp(warm_configs(valid)))
    slots = _Slots(client)
    if batch_size is None:
        batches = guided_batches(valid, slots.current)
    else:
        batches = iter([valid[i:i + batch_size] for i in range(0, len(valid), batch_size)])

    def submit(batch):
        return client.submit(run_packed_batch, packed([(r.run_id, r.seed, r.params, r.config) for r in batch]),
                             camp.duration_s, log_dir, keep, camp.limits, retries=retries, pure=False)
    # a few tasks ahead per worker thread, the next submitted as one finishes: the
    # scheduler then places each on the worker that has the fewest, and no worker is left
    # holding a queue of tasks while the other has run out (all submitted at once, one
    # worker finished 70-200 ms before the other)
    futures = [submit(b) for b in itertools.islice(batches, slots.target())]
    running = as_completed(futures)
    n_done, n_failed = len(done_ids) + len(invalid), len(invalid)
    if on_rows:
        on_rows(n_done, n_failed)
    pending, flushed_at = [], time.monotonic()
    try:
        for fut in running:
            for batch in itertools.islice(batches, max(0, slots.target() - running.count())):
                futures.append(submit(batch))
                running.add(futures[-1])
            rows = fut.result()
            for row in rows:
                row.update(tags[row["run_id"]])
            pending += rows
            if time.monotonic() - flushed_at >= FLUSH_S:     # one Parquet part a second, not one a batch
                store.write(pending)
                pending, flushed_at = [], time.monotonic()
            n_done += len(rows)
            n_failed += sum(1 for row in rows if row["invalid"] or (camp.limits and not meets(camp.limits, row)))
            if on_rows:
                on_rows(n_done, n_failed)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    finally:
        store.write(pending)                                # finished rows are never lost, interrupted or not
    return n_done, n_failed, len(invalid)


def dashboard(client):
    """The Dask dashboard's address, or None (bokeh not installed, or a remote
    scheduler's that may have none)."""
    if not getattr(client, "has_dashboard", True):
        return None
    try:
        return client.dashboard_link
    except (AttributeError, KeyError, ValueError):
        return None
