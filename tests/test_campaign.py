"""Campaigns: the spec's expansion, limits and yield, and real campaigns on Dask (an
embedded LocalCluster, and a `dask scheduler` + `dask worker` started here)."""
import glob
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from maglevd.campaign.limits import parse_limits, yield_interval
from maglevd.campaign.results import ResultStore
from maglevd.campaign.spec import load_campaign, run_seed
from maglevd.config.loader import ConfigError
from tests.conftest import REPO, free_port, maglevd

DEFAULT = os.path.join(REPO, "configs", "default.yaml")


# a plant integrated 16 times finer than the default: runs slow enough (about 0.3 s of wall
# each) that an interrupt or a killed worker lands mid-campaign, on a fast host too
SLOW_PLANT = ["sim.substeps=16", "sim.magnetics=per_stage"]


def write_spec(tmp_path, design, spec=(), duration=0.05, name="spec.yaml", slow=False, **extra):
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"base": DEFAULT, "set": ["plant.initial.X=5.0e-4", "loop.rate_hz=10000"]
                                    + (SLOW_PLANT if slow else []),
                                    "duration_s": duration, "seed": 11, "design": design, "spec": list(spec),
                                    **extra}))
    return str(path)


# -- the spec ---------------------------------------------------------------------------
def test_grid_crossed_with_random_and_seeds(tmp_path):
    camp = load_campaign(write_spec(tmp_path, {
        "grid": {"controller.type": ["pid", "adaptive"]},
        "random": {"n": 8, "sampler": "sobol", "keys": {"plant.magnet_br": {"relative": 0.1},
                                                        "plant.sensor_offsets[2]": {"normal": [0.0, 1e-6]}}},
        "seeds": 3}))
    assert len(camp.runs) == 2 * 8 * 3
    assert camp.keys == ["controller.type", "plant.magnet_br", "plant.sensor_offsets[2]"]
    assert [r.run_id for r in camp.runs] == list(range(48))
    assert {r.params["controller.type"] for r in camp.runs[:24]} == {"pid"}
    for r in camp.runs:
        assert 0.9 <= r.params["plant.magnet_br"] <= 1.1
        assert r.config["plant"]["magnet_br"] == r.params["plant.magnet_br"]
        assert r.config["plant"]["sensor_offsets"][2] == r.params["plant.sensor_offsets[2]"]
        assert r.config["sim"]["seed"] == r.seed == run_seed(11, r.run_id, r.run_id % 3)
    assert len({r.seed for r in camp.runs}) == 48
    again = load_campaign(write_spec(tmp_path, {"grid": {"controller.type": ["pid", "adaptive"]}, "random": {
        "n": 8, "sampler": "sobol", "keys": {"plant.magnet_br": {"relative": 0.1},
                                             "plant.sensor_offsets[2]": {"normal": [0.0, 1e-6]}}}, "seeds": 3},
        name="again.yaml"))
    assert [r.params for r in again.runs] == [r.params for r in camp.runs]        # deterministic


def test_one_at_a_time_is_nominal_then_minus_and_plus_delta(tmp_path):
    camp = load_campaign(write_spec(tmp_path, {"one_at_a_time": {"plant.magnet_br": {"relative": 0.1},
                                                                 "plant.payload_mass": {"delta": 0.05}}}),
                         ["plant.payload_mass=0.1"])
    points = [v for r in camp.runs for v in (r.params["plant.magnet_br"], r.params["plant.payload_mass"])]
    assert points == pytest.approx([1.0, 0.1, 0.9, 0.1, 1.1, 0.1, 1.0, 0.05, 1.0, 0.15])
    # from the default payload 0 kg, -0.05 kg is below the schema's bound: one at a time is
    # strict (a design point you chose), so the spec is refused
    with pytest.raises(ConfigError, match="plant.payload_mass"):
        load_campaign(write_spec(tmp_path, {"one_at_a_time": {"plant.payload_mass": {"delta": 0.05}}}, name="x.yaml"))


def test_a_random_sample_out_of_bounds_is_an_invalid_run_not_an_error(tmp_path):
    camp = load_campaign(write_spec(tmp_path, {"random": {"n": 40, "sampler": "monte_carlo", "keys": {
        "plant.payload_mass": {"normal": [0.0, 0.1]}}}}))
    invalid = [r for r in camp.runs if r.config is None]
    assert invalid and len(invalid) < 40
    assert all(r.params["plant.payload_mass"] < 0 and "plant.payload_mass" in r.invalid for r in invalid)


@pytest.mark.parametrize("design, message", [
    ({"grid": {"plant.no_such_key": [1, 2]}}, "plant.no_such_key"),
    ({"grid": {"plant.payload_mass": [0.1, -1.0]}}, "plant.payload_mass"),
    ({"random": {"n": 3, "keys": {"plant.coil_resistance": {"relative": 0.2}}}},
     "plant.coil_resistance: relative needs a numeric nominal value, the base has None (null: derived from other keys"),
    ({"random": {"n": 3, "sampler": "halton", "keys": {"plant.magnet_br": {"relative": 0.2}}}},
     "design.random.sampler: one of ['lhs', 'sobol', 'monte_carlo', 'saltelli'], got 'halton'"),
    ({"random": {"n": 3, "keys": {"plant.magnet_br": {"triangular": 0.2}}}}, "unknown distribution 'triangular'"),
])
def test_a_bad_spec_exits_2_naming_the_key(tmp_path, design, message):
    r = maglevd("campaign", "run", write_spec(tmp_path, design), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "out" / "results").exists() or not os.listdir(tmp_path / "out" / "results")


def test_the_report_gives_each_workers_runs_and_their_time():
    from maglevd.campaign.analysis import analyse, format_text
    done = [("b:2", 0.02), ("a:1", 0.01), ("a:1", 0.03), ("a:1", 0.02)]
    rows = [{"run_id": k, "seed": k, "invalid": "", "worker": w, "wall_s": t} for k, (w, t) in enumerate(done)]
    rows.append({"run_id": 4, "seed": 4, "invalid": "the simulated stage: bad", "worker": "c:3", "wall_s": 0.001})
    rep = analyse(rows, {"runs": 5, "keys": [], "limits": []})
    assert [(w["worker"], w["runs"]) for w in rep["workers"]] == [("a:1", 3), ("b:2", 1)]   # most runs first
    assert rep["workers"][0]["run_s"] == pytest.approx(0.06) and rep["workers"][0]["median_run_s"] == pytest.approx(0.02)
    text = format_text(rep)
    assert "a:1" in text and "3 runs" in text and "c:3" not in text      # an invalid run ran nothing


def test_limits_and_the_clopper_pearson_interval():
    lims = parse_limits(["settling_5pct_s.X <= 0.05", "fault == none", "overshoot_pct.Z < 10"])
    row = {"settling_5pct_s.X": 0.04, "fault": "none", "overshoot_pct.Z": float("nan")}
    assert [lim.passes(row) for lim in lims] == [True, True, False]        # NaN fails a numeric limit
    assert lims[0].violation(row) == pytest.approx(-0.01)
    y, lo, hi = yield_interval(0, 10)
    assert (y, lo) == (0.0, 0.0) and hi == pytest.approx(0.30850, abs=1e-4)     # the exact binomial bound
    y, lo, hi = yield_interval(95, 100)
    assert lo == pytest.approx(0.88716, abs=1e-4) and hi == pytest.approx(0.98357, abs=1e-4)
    with pytest.raises(ConfigError, match="expected 'metric op value'"):
        parse_limits(["settling within 5 %"])


# -- campaigns on Dask ------------------------------------------------------------------
SMALL = {"grid": {"controller.type": ["pid", "adaptive"]},
         "random": {"n": 3, "sampler": "lhs", "keys": {"plant.magnet_br": {"relative": 0.05},
                                                      "plant.payload_mass": {"uniform": [0.0, 0.1]}}}}
LIMITS = ["fault == none", "settling_5pct_s.X <= 0.04", "resolution_rms.X <= 5.0e-6"]


@pytest.mark.parametrize("n_runs, n_threads", [(400, 2), (7, 2), (1, 4), (1000, 8), (0, 2)])
def test_guided_batches_cover_every_run_once_in_order_and_shrink(n_runs, n_threads):
    from maglevd.campaign.runner import MAX_BATCH, MIN_BATCH, guided_batches
    runs = list(range(n_runs))
    batches = list(guided_batches(runs, n_threads))
    assert [len(b) for b in guided_batches(runs, lambda: n_threads)] == [len(b) for b in batches]
    assert [r for b in batches for r in b] == runs
    sizes = [len(b) for b in batches]
    assert all(0 < s <= MAX_BATCH for s in sizes)
    assert sizes == sorted(sizes, reverse=True)                 # the short ones last
    assert all(s >= MIN_BATCH for s in sizes[:-1])               # only the very last may be a remainder
    if n_runs >= 2 * n_threads * MAX_BATCH:                    # plenty left: full tasks first
        assert sizes[0] == MAX_BATCH and sizes[-2] == MIN_BATCH


def test_the_compile_lock_makes_a_second_process_wait_for_the_first(tmp_path, monkeypatch):
    """hal.kernel_cache.compile_lock: while one holder compiles, another asking for the
    same name waits (flock: open file descriptions conflict between threads too), one
    asking for another name does not."""
    import threading
    from hal import kernel_cache
    monkeypatch.setattr(kernel_cache, "cache_dir", lambda: str(tmp_path))
    got = {}

    def take(name, key):
        with kernel_cache.compile_lock(name):
            got[key] = True

    with kernel_cache.compile_lock("pid-sim"):
        same = threading.Thread(target=take, args=("pid-sim", "same"))
        other = threading.Thread(target=take, args=("adaptive-sim", "other"))
        same.start()
        other.start()
        other.join(10)
        same.join(0.3)
        assert got == {"other": True}              # the same name is still waiting
    same.join(10)
    assert got == {"other": True, "same": True}


def test_a_campaign_on_the_embedded_cluster_and_rerun_bit_exact(tmp_path):
    spec = write_spec(tmp_path, SMALL, LIMITS)
    out = tmp_path / "out"
    r = maglevd("campaign", "run", spec, "--out", str(out), "--workers", "2", "--batch", "2", timeout=600)
    assert r.returncode == 0, r.stderr
    assert "embedded LocalCluster, 2 worker process(es)" in r.stderr
    store = ResultStore(str(out))
    rows = store.rows()
    assert [row["run_id"] for row in rows] == list(range(6))
    assert all(not row["invalid"] and row["samples"] == 500 for row in rows)
    assert {row["param:controller.type"] for row in rows} == {"pid", "adaptive"}
    assert len({row["worker"] for row in rows}) >= 1
    assert store.meta["git_revision"] and store.meta["versions"]["dask"] != "not installed"
    import pyarrow.parquet as pq
    part = next(p for p in (out / "results").iterdir() if p.suffix == ".parquet")
    assert json.loads(pq.read_schema(part).metadata[b"maglevd.campaign"])["limits"] == LIMITS
    r = maglevd("campaign", "report", str(out))
    assert r.returncode == 0 and "6 of 6 runs finished, 0 invalid" in r.stdout and "Clopper-Pearson" in r.stdout
    assert "6/6" in r.stdout.split("settling_5pct_s.X <= 0.04")[1].split("\n")[0]    # all settled: no pointer
    assert "campaign bound" not in r.stdout                                            # to campaign bound
    rep = json.loads(maglevd("campaign", "report", str(out), "--json").stdout)
    assert [lim["limit"] for lim in rep["limits"]] == LIMITS
    assert sum(w["runs"] for w in rep["workers"]) == 6                     # every run, by the worker that ran it
    assert {w["worker"] for w in rep["workers"]} == {row["worker"] for row in rows}
    # any row again, bit-exactly, as `maglevd sim` + `maglevd report` compute it
    r = maglevd("campaign", "rerun", str(out), "4", "--out", str(tmp_path / "run4.mcap"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads(r.stdout)["matches_stored_row"] is True
    rep = json.loads(maglevd("report", str(tmp_path / "run4.mcap"), "--json").stdout)
    assert rep["dof"]["X"]["settling_5pct_s"] == rows[4]["settling_5pct_s.X"]
    assert rep["coils"]["I1"]["rest_rms_voltage_V"] == rows[4]["rest_rms_voltage_V.I1"]


def test_an_interrupted_campaign_resumes_without_repeating_finished_runs(tmp_path):
    spec = write_spec(tmp_path, {"grid": {"plant.payload_mass": [0.0, 0.05, 0.1, 0.15]}, "seeds": 5},
                      duration=2.0, slow=True)      # 20 runs of about 0.25 s wall each: time to interrupt
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=REPO)
    p = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "campaign", "run", spec, "--out", str(out),
                          "--workers", "1", "--batch", "1"], env=env, cwd=REPO, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline:
        if len(finished_parts(out)) >= 1:          # parts are written at most once a second
            break
        time.sleep(0.02)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130, err
    done_before = ResultStore(str(out)).done_ids()
    assert 1 <= len(done_before) < 20, err          # what finished before the interrupt was written
    r = maglevd("campaign", "run", spec, "--out", str(out), "--workers", "1")
    assert r.returncode == 2 and "--resume continues it" in r.stderr
    r = maglevd("campaign", "run", spec, "--out", str(out), "--workers", "1", "--resume", timeout=600)
    assert r.returncode == 0, r.stderr
    rows = ResultStore(str(out)).rows()
    assert [row["run_id"] for row in rows] == list(range(20))                # each run exactly once


def test_a_second_campaign_of_the_same_controllers_does_not_warm_the_workers_up_again(tmp_path):
    """runner.register_warm_up: the warm-up is registered once per client for what it
    compiles (the workers would otherwise set it up again, ~0.1 s a campaign):
    not again for the same spec or another payload and seeds, again when the
    controller changes; the rows are the same."""
    from maglevd.campaign.runner import close_client, open_client, run_campaign
    spec = write_spec(tmp_path, {"grid": {"plant.payload_mass": [0.0, 0.05]}}, duration=0.02)
    heavier = write_spec(tmp_path, {"grid": {"plant.payload_mass": [0.1]}, "seeds": 2}, duration=0.02,
                         name="heavier.yaml")
    other = write_spec(tmp_path, {"grid": {"controller.type": ["pid"]}}, duration=0.02, name="other.yaml")
    client, _ = open_client(None, 1)
    registered = []
    register = client.register_plugin
    client.register_plugin = lambda plugin, *a, **k: (registered.append(plugin.configs[0]["controller"]["type"]),
                                                      register(plugin, *a, **k))[1]
    try:
        client.wait_for_workers(1)
        rows = []
        for k, path in enumerate((spec, spec, heavier, other)):
            store = ResultStore(str(tmp_path / f"out{k}"), load_campaign(path))
            run_campaign(load_campaign(path), store, client)
            rows.append(store.rows())
    finally:
        close_client(client)
    assert registered == ["adaptive", "pid"], registered
    strip = lambda rs: [{k: v for k, v in r.items() if k not in ("wall_s", "worker")} for r in rs]   # noqa: E731
    assert json.dumps(strip(rows[0]), sort_keys=True) == json.dumps(strip(rows[1]), sort_keys=True)  # NaN == NaN


def finished_parts(out):
    """The part files a campaign has finished (a part being written is hidden: .part-*)."""
    results = out / "results"
    return [n for n in os.listdir(results) if n.endswith(".parquet") and not n.startswith(".")] \
        if results.exists() else []


@pytest.fixture
def dask_cluster(tmp_path):
    """A real `dask scheduler` and two `dask worker` processes on 127.0.0.1."""
    port = free_port()
    env = dict(os.environ, PYTHONPATH=REPO)
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              env=env, cwd=str(tmp_path), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    address = f"tcp://127.0.0.1:{port}"
    workers = []
    for _ in range(2):
        w = subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-nanny",
                              "--no-dashboard", "--host", "127.0.0.1"], env=env, cwd=str(tmp_path),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(w)
        workers.append(w)
    from distributed import Client
    with Client(address, timeout=60) as c:
        c.wait_for_workers(2, timeout=120)
    yield address, workers
    for proc in procs:
        proc.kill()
        proc.wait()


def test_a_campaign_on_a_real_scheduler_survives_a_killed_worker(tmp_path, dask_cluster):
    address, workers = dask_cluster
    spec = write_spec(tmp_path, {"grid": {"plant.payload_mass": [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.12, 0.14]},
                                 "seeds": 2}, duration=3.0, slow=True)   # 16 runs of ~0.4 s wall: the kill lands mid-way
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=REPO)
    p = subprocess.Popen([sys.executable, "-m", "maglevd.cli", "campaign", "run", spec, "--out", str(out),
                          "--scheduler", address, "--batch", "1"], env=env, cwd=REPO, stderr=subprocess.PIPE,
                         text=True)
    deadline = time.time() + 300
    while time.time() < deadline and not finished_parts(out):
        time.sleep(0.02)
    finished = ResultStore(str(out)).done_ids()
    workers[0].kill()                                  # mid-campaign: its running task is retried elsewhere
    err = p.communicate(timeout=600)[1]
    assert p.returncode == 0, err
    assert f"scheduler {address}" in err
    rows = ResultStore(str(out)).rows()
    assert [row["run_id"] for row in rows] == list(range(16))
    assert finished <= {row["run_id"] for row in rows}
    assert len(finished) < 16                          # the worker was killed before the end


def test_plots_for_each_kind_of_design(tmp_path):
    """A tornado chart from a one-at-a-time campaign, a heat map from a 2-D grid, the
    scatter row from a random one (stored rows written here, the real plotting code)."""
    from maglevd.campaign.plot import design_kind, plot_campaign
    from maglevd.campaign.spec import load_campaign
    for name, design in (("oat", {"one_at_a_time": {"plant.magnet_br": {"relative": 0.1},
                                                    "plant.sensor_noise": {"relative": 0.5}}}),
                         ("grid", {"grid": {"plant.magnet_br": [0.9, 1.0, 1.1], "plant.payload_mass": [0.0, 0.1]}}),
                         ("random", {"grid": {"controller.type": ["pid", "adaptive"]},
                                     "random": {"n": 6, "keys": {"plant.magnet_br": {"relative": 0.1}}}})):
        spec = write_spec(tmp_path, design, ["settling_5pct_s.X <= 0.05"], name=f"{name}.yaml")
        camp = load_campaign(spec)
        store = ResultStore(str(tmp_path / name), camp)
        store.write([{"run_id": r.run_id, "seed": r.seed, "invalid": "", "settling_5pct_s.X": 0.03 + 0.01 * i,
                      **{"param:" + k: v for k, v in r.params.items()}} for i, r in enumerate(camp.runs)])
        out = tmp_path / f"{name}.png"
        plot_campaign(store.rows(), store.meta, camp.text, str(out))
        assert out.stat().st_size > 5000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert design_kind(camp.text)[0] == {"oat": "one_at_a_time", "grid": "grid", "random": "random"}[name]
    r = maglevd("campaign", "plot", str(tmp_path / "oat"), "-o", str(tmp_path / "oat.png"))
    assert r.returncode == 2 and "exists; not overwritten" in r.stderr
    r = maglevd("campaign", "plot", str(tmp_path / "oat"), "-o", str(tmp_path / "t.png"), "--metric", "nope")
    assert r.returncode == 2 and "no valid run has the metric 'nope'" in r.stderr


def test_worst_case_search_corners_then_optuna(tmp_path):
    spec = write_spec(tmp_path, {"random": {"n": 4, "keys": {"plant.magnet_br": {"relative": 0.1},
                                                             "plant.payload_mass": {"uniform": [0.0, 0.2]}}}},
                      ["fault == none", "settling_5pct_s.X <= 0.02"])
    r = maglevd("campaign", "worst", spec, "--trials", "2", "--workers", "1", "--json", timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["evaluated"] == 4 + 2                          # 2^2 corners, then the trials
    assert 0.9 - 1e-9 <= out["params"]["plant.magnet_br"] <= 1.1 + 1e-9
    assert 0.0 <= out["params"]["plant.payload_mass"] <= 0.2
    assert set(out["metrics"]) == {"fault", "settling_5pct_s.X"}
    r = maglevd("campaign", "worst", write_spec(tmp_path, {"grid": {"plant.magnet_br": [1.0]}}, ["fault == none"],
                                                name="g.yaml"))
    assert r.returncode == 2 and "no design.random keys to search over" in r.stderr


def test_prcc_separates_a_strong_parameter_from_a_weak_one():
    """y depends strongly on a, weakly on b, not on c: the ranking says so."""
    import numpy as np
    from maglevd.campaign.analysis import _prcc
    rng = np.random.default_rng(1)
    a, b, c = rng.random(200), rng.random(200), rng.random(200)
    y = 5 * a + 0.5 * b + 0.05 * rng.standard_normal(200)
    p = _prcc([list(a), list(b), list(c)], list(y))
    assert p[0] > 0.95 and 0.3 < p[1] < 0.95 and abs(p[2]) < 0.2


def test_saltelli_design_and_sobol_indices(tmp_path):
    """The saltelli sampler's n (d + 2) runs, and indices that find a known function's
    structure (metric = 4 x0 + x1: S_x0 = 16/17, S_x1 = 1/17, S_x2 = 0)."""
    from maglevd.campaign.analysis import analyse
    spec = write_spec(tmp_path, {"random": {"n": 128, "sampler": "saltelli", "keys": {
        "plant.magnet_br": {"uniform": [0.9, 1.1]}, "plant.payload_mass": {"uniform": [0.0, 0.2]},
        "plant.sensor_noise": {"uniform": [4e-7, 6e-7]}}}}, ["settling_5pct_s.X <= 1"])
    camp = load_campaign(spec)
    assert len(camp.runs) == 128 * 5
    assert [r.tags["design:matrix"] for r in camp.runs[::128]] == ["A", "B", "AB", "AB", "AB"]
    store = ResultStore(str(tmp_path / "s"), camp)
    rows = []
    for r in camp.runs:
        x0 = (r.params["plant.magnet_br"] - 0.9) / 0.2
        x1 = r.params["plant.payload_mass"] / 0.2
        rows.append({"run_id": r.run_id, "seed": r.seed, "invalid": "", "settling_5pct_s.X": 4 * x0 + x1, **r.tags,
                     **{"param:" + k: v for k, v in r.params.items()}})
    store.write(rows)
    rep = analyse(store.rows(), store.meta)
    (entry,) = rep["sobol"]
    first = {i["param"]: i["first"] for i in entry["indices"]}
    assert first["plant.magnet_br"] == pytest.approx(16 / 17, abs=0.03)
    assert first["plant.payload_mass"] == pytest.approx(1 / 17, abs=0.02)
    assert abs(first["plant.sensor_noise"]) < 0.01
    with pytest.raises(ConfigError, match="saltelli sampler needs one seed per point"):
        load_campaign(write_spec(tmp_path, {"random": {"n": 4, "sampler": "saltelli", "keys": {
            "plant.magnet_br": {"relative": 0.1}}}, "seeds": 2}, name="bad.yaml"))


def test_the_static_payload_limit_is_where_a_coil_reaches_its_current_limit(config):
    import numpy as np
    from sim_plant.static_load import holding_currents, static_payload_limit
    limit = config["controller"]["current_loop"]["current_limit"]
    assert np.allclose(holding_currents(config["plant"], 0.0), 0.0, atol=1e-9)   # the magnets float it alone
    kg, coil, currents = static_payload_limit(config["plant"], limit)
    assert coil == "IA" and 0.3 < kg < 0.6
    assert abs(currents[2]) == pytest.approx(limit[2], rel=1e-3)                # IA at its 2.7 A
    assert np.all(np.abs(holding_currents(config["plant"], kg * 0.99)) < limit)
    assert not np.all(np.abs(holding_currents(config["plant"], kg * 1.01)) <= limit)


def test_from_the_table2_offsets_less_is_held_than_at_the_operating_point():
    """At paper 000's Table II initial pose the magnets' gaps are larger and IA's
    2.7 A holds less: 0.4 kg (90 % of the operating point's limit) needs more
    than IA can give there, which is why that payload falls from those offsets."""
    import numpy as np
    from maglevd.config.loader import load
    from sim_plant.static_load import holding_currents, limits_at_rest_and_start, payload_capacity, static_payload_limit
    c = load(f"{REPO}/configs/table2.yaml")
    plant, limit = c["plant"], c["controller"]["current_loop"]["current_limit"]
    pose = [plant["initial"][n] for n in ("X", "theta", "Z", "phi", "psi")]
    nominal, _, _ = static_payload_limit(plant, limit)
    there, coil, currents = static_payload_limit(plant, limit, pose=pose)
    assert limits_at_rest_and_start(plant, limit) == ((nominal, "IA"), (there, coil))
    assert coil == "IA" and abs(currents[2]) == pytest.approx(limit[2], rel=1e-3)
    assert 0.3 < there < 0.9 * nominal
    assert payload_capacity(plant, limit, pose=pose)[0] == pytest.approx(there, abs=2e-4)
    assert abs(holding_currents(plant, 0.9 * nominal, pose)[2]) > limit[2]
    assert np.all(np.abs(holding_currents(plant, 0.9 * nominal)) < limit)


def test_the_closed_form_capacity_is_the_bisection_and_warm_coils_lower_it(config):
    """payload_capacity (two solves: the holding currents are affine in a centred
    payload) gives the bisection's limit; coils 25 % more resistive let the clamp
    drive IA only 45 V / 20 ohm = 2.25 A, and the capacity falls with it."""
    import copy
    from sim_plant.static_load import payload_capacity, reachable_currents, static_payload_limit
    limit = config["controller"]["current_loop"]["current_limit"]
    for br in (0.8, 1.0, 1.2):
        plant = dict(config["plant"], magnet_br=br)
        kg, coil = payload_capacity(plant, limit)
        assert coil == "IA" and kg == pytest.approx(static_payload_limit(plant, limit)[0], abs=2e-4)
    assert list(reachable_currents(config["plant"], limit)) == limit          # nominal coils: the command limit
    warm = copy.deepcopy(config["plant"])
    warm["coil_resistance"] = [47.09 * 1.25, 47.09 * 1.25, 16.03 * 1.25, 8.017 * 1.25, 8.017 * 1.25]
    reach = reachable_currents(warm, limit)
    assert reach == pytest.approx([min(i, 5.0 * 9.0 / r) for i, r in zip(limit, warm["coil_resistance"])])
    assert reach[2] == pytest.approx(2.2458, abs=1e-4)
    assert payload_capacity(warm, reach)[0] < payload_capacity(config["plant"], limit)[0] - 0.02


def test_the_yield_by_share_of_each_runs_own_capacity():
    from maglevd.campaign.analysis import format_text, yield_by_capacity
    meta = {"limits": ["settling_2pct_s.Z <= 0.05"], "grid_keys": ["controller.type"]}
    rows = [{"run_id": k, "param:controller.type": c, "settling_2pct_s.Z": z, "invalid": ""}
            for k, (c, z) in enumerate([("pid", 0.03), ("pid", 0.04), ("pid", 0.07), ("adaptive", 0.03),
                                        ("adaptive", 0.03), ("adaptive", 0.09)])]
    share = {0: 0.1, 1: 0.55, 2: 0.65, 3: 0.2, 4: 0.95, 5: float("inf")}     # 5: a plant that holds nothing
    out = {tuple(g["group"].values())[0]: g for g in yield_by_capacity(rows, share, meta)}
    assert out["pid"]["all_pass_below"] == 0.65 and out["adaptive"]["all_pass_below"] == float("inf")
    assert out["adaptive"]["bands"][-1] == {"from": 1.0, "to": float("inf"), "passed": 0, "of": 1}
    assert [(b["from"], b["passed"], b["of"]) for b in out["pid"]["bands"]] == [(0.0, 1, 1), (0.5, 1, 1), (0.6, 0, 1)]
    text = format_text({"runs": 5, "finished": 5, "invalid": 0, "limits": [], "worst": [], "sensitivity": [],
                        "yield_by_capacity": list(out.values())})
    assert "every run below 65 % met every limit" in text and "90-100 %: 1/1" in text


def test_a_missing_empty_or_broken_spec_is_one_line_and_exit_2(tmp_path):
    for text, expect in ((None, "cannot read the campaign spec"), ("", "a campaign spec is a mapping"),
                         ("design: [\n", "not valid YAML"), ("keep_logs: true\n", "unknown key 'keep_logs'")):
        path = tmp_path / "s.yaml"
        if text is None:
            path.unlink(missing_ok=True)
        else:
            path.write_text(text)
        r = maglevd("campaign", "run", str(path), "--out", str(tmp_path / "o"))
        assert r.returncode == 2 and expect in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_keep_failing_writes_the_log_of_every_failing_run_only(tmp_path):
    spec = write_spec(tmp_path, {"grid": {"plant.payload_mass": [0.0, 0.05, 0.1]}},
                      ["resolution_rms.X <= 1.0", "settling_5pct_s.X <= 1.0e-9"])    # the second: every run fails
    out = tmp_path / "out"
    r = maglevd("campaign", "run", spec, "--out", str(out), "--workers", "1", "--keep-failing", timeout=600)
    assert r.returncode == 0, r.stderr
    rows = ResultStore(str(out)).rows()
    logs = sorted(p.name for p in (out / "logs").iterdir())
    assert logs == [f"run-{row['run_id']}.mcap" for row in rows]
    rep = json.loads(maglevd("report", str(out / "logs" / logs[1]), "--json").stdout)
    assert rep["dof"]["X"]["resolution_rms"] == rows[1]["resolution_rms.X"]          # the same run, bit-exact


def test_bound_tells_the_controllers_misses_from_the_specs(tmp_path):
    """maglevd campaign bound: a run that missed X's settling limit gets the LP's least
    settling time on its plant (sim_plant.fastest_settle, X alone, the limit's band);
    within the limit the miss is the controller's, past it the spec's.  The campaign's
    directory is made as `campaign run` makes it, its one row written by hand (the
    bound reads the row's settling and the run's config; no simulation needed)."""
    from maglevd.campaign.bound import bound_misses, settling_limits, whose
    spec = write_spec(tmp_path, {"grid": {"plant.payload_mass": [0.1]}}, ["settling_5pct_s.X <= 1.0e-9"])
    camp = load_campaign(spec)
    out = tmp_path / "out"
    ResultStore(str(out), camp).write([{"run_id": 0, "seed": camp.runs[0].seed, "invalid": "", "worker": "test",
                                        "param:plant.payload_mass": 0.1, "settling_5pct_s.X": float("nan")}])
    r = maglevd("campaign", "bound", str(out), "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    (entry,) = got["runs"]
    assert entry["dofs"] == ["X"] and entry["whose"] == "spec" and got["spec"] == 1
    assert entry["settling_s"] == {"X": None}               # never settled (NaN): a miss, and strict JSON
    assert 1.0e-9 < entry["bound_s"] < 0.05                 # the LP moves X within its 5 % band, not at once
    # within the limit the controller's miss; no bound up to the LP's horizon, the spec's
    assert whose(entry["bound_s"], 0.5) == "controller" and whose(None, 0.5) == "spec"
    assert whose(entry["bound_s"], entry["bound_s"]) == "controller"
    settled = [dict(ResultStore(str(out)).rows()[0], **{"settling_5pct_s.X": 0.9})]
    assert bound_misses(camp.runs, settled, parse_limits(["settling_5pct_s.X <= 1.0"]), 5) == []
    with pytest.raises(ValueError, match="one band"):
        settling_limits(parse_limits(["settling_5pct_s.X <= 0.1", "settling_2pct_s.Z <= 0.1"]))
    r = maglevd("campaign", "bound", str(out), "--runs", "0")
    assert r.returncode == 2 and "--runs" in r.stderr
    r = maglevd("campaign", "report", str(out))                  # the report points at it
    assert r.returncode == 0 and "maglevd campaign bound DIR" in r.stdout, r.stdout + r.stderr


def test_the_yield_per_controller_and_the_payload_held_per_controller():
    from maglevd.campaign.analysis import analyse
    meta = {"runs": 8, "keys": ["controller.type", "plant.payload_mass"],
            "grid_keys": ["controller.type", "plant.payload_mass"], "limits": ["fault == none"]}
    rows = []
    for i, (ctl, kg, fault) in enumerate([("pid", 0.0, "none"), ("pid", 0.1, "none"), ("pid", 0.2, "sensor_range"),
                                          ("pid", 0.3, "none"), ("adaptive", 0.0, "none"),
                                          ("adaptive", 0.1, "none"), ("adaptive", 0.2, "none"),
                                          ("adaptive", 0.3, "travel")]):
        rows.append({"run_id": i, "seed": i, "invalid": "", "fault": fault, "param:controller.type": ctl,
                     "param:plant.payload_mass": kg})
    rep = analyse(rows, meta)
    by = {y["group"]["controller.type"]: (y["passed"], y["of"]) for y in rep["yield_by"]}
    assert by == {"pid": (3, 4), "adaptive": (3, 4)}
    held = {p["group"]["controller.type"]: p["largest_payload_kg"] for p in rep["payload_held"]}
    assert held == {"pid": 0.1, "adaptive": 0.2}          # pid's 0.3 kg pass does not count past its 0.2 kg fault


def test_the_embedded_clusters_workers_keep_glibcs_adaptive_malloc(monkeypatch):
    """Dask's nannies set MALLOC_TRIM_THRESHOLD_ (in their workers and in this
    process's environment): a fixed threshold turns glibc's adaptive mmap
    threshold off, and every array over 128 kB is faulted in afresh.  The
    embedded cluster unsets it (runner.CLUSTER_CONFIG), for its workers and for
    anything this process starts later."""
    import os
    from maglevd.campaign.runner import close_client, open_client
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    before = None
    client, _ = open_client(None, 1)
    try:
        client.wait_for_workers(1)
        seen = client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
        assert list(seen.values()) == [before], seen
        assert os.environ.get("MALLOC_TRIM_THRESHOLD_") == before
    finally:
        close_client(client)


def test_closing_the_embedded_cluster_quietens_its_workers_then_closes_client_and_cluster():
    """runner.close_client: distributed logs a worker heartbeat its own shutdown
    cuts off as an ERROR with a traceback (dask/distributed#9032), after a
    campaign that finished; the workers' logger goes to CRITICAL first (it was
    not), then the client and the embedded cluster close."""
    import logging
    from maglevd.campaign.runner import close_client, open_client
    client, _ = open_client(None, 1)
    client.wait_for_workers(1)
    before = client.run(lambda: logging.getLogger("distributed.worker").getEffectiveLevel())
    assert all(level < logging.CRITICAL for level in before.values()), before
    quietened = []
    run = client.run
    client.run = lambda fn, *a, **k: quietened.append((fn.__name__, run(fn, *a, **k))) or quietened[-1][1]
    close_client(client)
    assert quietened == [("_quiet_worker_log", {w: logging.CRITICAL for w in before})], quietened
    assert client.status == "closed" and client.cluster.status.name == "closed"


@pytest.mark.parametrize("spec", sorted(glob.glob(os.path.join(REPO, "configs", "campaigns", "*.yaml"))),
                         ids=os.path.basename)
def test_every_shipped_campaign_spec_expands_to_valid_runs(spec):
    """The example specs in configs/campaigns are what the README tells people to
    run: each expands, every run validated as `maglevd sim` would (an unknown or
    out-of-bounds key would stop it with exit 2), and none of them is invalid."""
    camp = load_campaign(spec)
    assert camp.runs and all(r.config is not None for r in camp.runs), \
        [r.invalid for r in camp.runs if r.config is None][:3]
