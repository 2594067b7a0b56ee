"""`maglevd campaign run | report | plot | worst | bound | rerun`: many simulated runs over a design, on Dask."""
import json
import os
import sys

from maglevd.cli.common import EXIT_INTERRUPTED, fail, refuse_existing
from maglevd.config.loader import ConfigError
from maglevd.tools.progress import RunsProgress


def cmd_run(args):
    from maglevd.campaign.spec import load_campaign
    try:
        camp = load_campaign(args.spec, args.set or [])
        if args.batch is not None and args.batch < 1:
            raise ConfigError(f"--batch: a positive number of runs per task, got {args.batch}")
        if args.workers is not None and args.workers < 1:
            raise ConfigError(f"--workers: a positive number, got {args.workers}")
        from maglevd.campaign.results import ResultStore
        store = ResultStore(args.out, camp, resume=args.resume)
    except (ConfigError, FileExistsError, ValueError, OSError) as e:
        return fail(e)
    from maglevd.campaign.runner import close_client, dashboard, open_client, run_campaign
    keep = "all" if args.keep_logs else "failing" if args.keep_failing else ""
    client, what = open_client(args.scheduler, args.workers)
    link = dashboard(client)
    print(f"maglevd campaign: {len(camp.runs)} runs of {camp.duration_s} s on {what}"
          + (f"; dashboard {link}" if link else ""), file=sys.stderr, flush=True)
    bar = RunsProgress(len(camp.runs), "campaign")
    try:
        done, failed, invalid = run_campaign(camp, store, client, args.batch, keep, bar, args.resume)
    except KeyboardInterrupt:
        bar.close()
        print(f"maglevd campaign: interrupted; every finished run is in {args.out} (--resume continues)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        bar.close()
        close_client(client)
    print(f"maglevd campaign: {done} runs in {args.out} ({failed} failed a limit or were invalid, "
          f"{invalid} invalid)", file=sys.stderr)
    return 0


def cmd_report(args):
    from maglevd.campaign.analysis import analyse, format_text
    from maglevd.campaign.results import ResultStore
    try:
        store = ResultStore(args.dir)
    except (OSError, ValueError) as e:
        return fail(f"{args.dir}: not a campaign directory ({e})")
    rows = store.rows()
    rep = analyse(rows, store.meta)
    if "plant.payload_mass" in store.meta["keys"]:            # the figure to compare the payloads with
        from maglevd.campaign.analysis import yield_by_capacity
        camp = _campaign(args.dir, store.meta)
        rep["static_payload_limit"] = _static_limit(camp)
        if store.meta.get("limits"):
            rep["yield_by_capacity"] = yield_by_capacity(rows, _capacity_shares(camp), store.meta)
    if args.json:
        from maglevd.tools.report import report_json
        print(report_json(rep))
    else:
        print(format_text(rep))
    return 0


def cmd_plot(args):
    from maglevd.campaign.plot import plot_campaign
    from maglevd.campaign.results import ResultStore
    try:
        store = ResultStore(args.dir)
        with open(os.path.join(args.dir, "campaign.yaml")) as f:
            spec_text = f.read()
    except (OSError, ValueError) as e:
        return fail(f"{args.dir}: not a campaign directory ({e})")
    refused = refuse_existing(args.output, None, args.force, "-o")
    if refused is not None:
        return refused
    try:
        print(f"maglevd campaign plot: {plot_campaign(store.rows(), store.meta, spec_text, args.output, args.metric)}")
    except ValueError as e:
        return fail(e)
    return 0


def cmd_worst(args):
    import yaml

    from maglevd.campaign.spec import load_campaign
    try:
        if os.path.isdir(args.source):
            from maglevd.campaign.results import ResultStore
            meta = ResultStore(args.source).meta
            path = os.path.join(args.source, "campaign.yaml")
            camp = load_campaign(path, meta.get("overrides", []), relative_to=meta.get("spec_dir"))
        else:
            path = args.source
            camp = load_campaign(path, args.set or [])
        if not camp.limits:
            raise ConfigError(f"{path}: campaign worst needs spec: limits to violate")
        design = (yaml.safe_load(camp.text) or {}).get("design") or {}
        from maglevd.campaign.worst import box
        box(design, camp.base)
        if args.trials < 0:
            raise ConfigError(f"--trials: a number >= 0, got {args.trials}")
    except (ConfigError, OSError, ValueError) as e:
        return fail(e)
    from maglevd.campaign.runner import close_client, open_client
    from maglevd.campaign.worst import search, violation
    client, what = open_client(args.scheduler, args.workers)
    print(f"maglevd campaign worst: corners, then {args.trials} Optuna trials on {what}", file=sys.stderr, flush=True)
    try:
        worst, evaluated = search(camp, design, client, args.trials, args.batch or len(client.nthreads()) or 1)
    finally:
        close_client(client)
    if worst is None:
        return fail("no valid run was found in the box")
    params = {k.removeprefix("param:"): v for k, v in worst.items() if k.startswith("param:")}
    out = {"evaluated": len(evaluated), "worst_violation": violation(worst, camp.limits), "params": params,
           "seed": worst["seed"], "failed": [lim.text for lim in camp.limits if not lim.passes(worst)],
           "metrics": {lim.metric: worst.get(lim.metric) for lim in camp.limits}}
    if args.json:
        from maglevd.tools.report import report_json
        print(report_json(out))
    else:
        print(f"worst of {out['evaluated']} runs: violation {out['worst_violation']:.3g} (relative to the limit)")
        for k, v in params.items():
            print(f"  {k} = {v}")
        print(f"  sim.seed = {out['seed']}")
        for lim in camp.limits:
            print(f"  {'FAIL' if not lim.passes(worst) else 'ok  '} {lim.text}   ({lim.metric} = {worst.get(lim.metric)})")
    return 0


def _campaign(directory, meta):
    from maglevd.campaign.spec import load_campaign
    return load_campaign(os.path.join(directory, "campaign.yaml"), meta.get("overrides", []),
                         relative_to=meta.get("spec_dir"))


def _capacity_shares(camp):
    """run_id -> its payload over its own plant's static limit, with each coil's
    current limit or what the clamp drives through its resistance, if less."""
    import numpy as np
    from sim_plant.static_load import payload_capacity, reachable_currents
    out = {}
    for r in camp.runs:
        if r.config is None:
            continue
        plant = r.config["plant"]
        try:
            kg, _ = payload_capacity(plant, reachable_currents(plant, r.config["controller"]["current_loop"]
                                                               ["current_limit"]))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            continue                                    # a plant that cannot be built: an invalid row
        out[r.run_id] = plant["payload_mass"] / kg if kg > 0 else float("inf")
    return out


def _static_limit(camp):
    """The actuators' static payload limit for the campaign's base plant, at the
    operating point and (when the base starts elsewhere) at its initial pose."""
    from hal.stage_names import COIL_NAMES
    from sim_plant.static_load import limits_at_rest_and_start
    limit = camp.base["controller"]["current_loop"]["current_limit"]
    (kg, coil), at_start = limits_at_rest_and_start(camp.base["plant"], limit)
    out = {"kg": kg, "coil": coil, "current_limit_A": limit[COIL_NAMES.index(coil)] if coil else None}
    if at_start is not None:
        out["initial_pose_kg"], out["initial_pose_coil"] = at_start
    return out


def cmd_bound(args):
    """Per run that missed a settling limit: the least settling time any controller
    could reach on its plant (maglevd.campaign.bound), and whose miss it is."""
    from maglevd.campaign.bound import bound_misses
    from maglevd.campaign.results import ResultStore
    try:
        if args.runs < 1:
            raise ConfigError(f"--runs: a positive number, got {args.runs}")
        store = ResultStore(args.dir)
        camp = _campaign(args.dir, store.meta)
    except (ConfigError, OSError, ValueError) as e:
        return fail(f"{args.dir}: {e}")
    if not args.json:
        print("least settling time any controller could reach on each plant that missed a settling limit "
              "(sim_plant.fastest_settle: LP on the linearised plant, each coil within its limit or what the "
              "clamp drives through its resistance; about a 1 ms step), seconds:")
        print(f"{'run':>6s}  {'missed':14s} {'settling in the run':28s} {'limit':>6s} {'bound':>7s}  whose")

    def line(e):
        settled = ", ".join(f"{d} {v:.4f}" for d, v in e["settling_s"].items())
        bound = "none" if e["bound_s"] is None else f"{e['bound_s']:.4f}"
        print(f"{e['run_id']:6d}  {','.join(e['dofs']):14s} {settled:28s} {e['limit_s']:6.3f} {bound:>7s}  "
              f"{'the controller' if e['whose'] == 'controller' else 'the spec'}", flush=True)
    try:
        entries = bound_misses(camp.runs, store.rows(), camp.limits, args.runs, None if args.json else line)
    except ValueError as e:
        return fail(f"{args.dir}: {e}")
    ours = sum(e["whose"] == "controller" for e in entries)
    if args.json:
        from maglevd.tools.report import report_json          # strict: a run that never settled is null, not NaN
        print(report_json({"runs": entries, "controller": ours, "spec": len(entries) - ours}))
    else:
        print(f"{len(entries)} run(s) bounded: {ours} could meet their limit (the controller's miss), "
              f"{len(entries) - ours} could not with any controller (the spec's)")
    return 0


def cmd_rerun(args):
    """One run again, bit-exactly, into an MCAP; prints its metrics beside the stored row."""
    from maglevd.campaign.results import ResultStore
    from maglevd.campaign.spec import load_campaign
    try:
        store = ResultStore(args.dir)
        camp = load_campaign(os.path.join(args.dir, "campaign.yaml"), store.meta.get("overrides", []),
                             relative_to=store.meta.get("spec_dir"))
    except (ConfigError, OSError, ValueError) as e:
        return fail(e)
    runs = {r.run_id: r for r in camp.runs}
    if args.run_id not in runs:
        return fail(f"run {args.run_id}: the campaign has runs 0..{len(camp.runs) - 1}")
    run = runs[args.run_id]
    if run.config is None:
        return fail(f"run {args.run_id} is invalid: {run.invalid}")
    refused = refuse_existing(args.out, None, args.force, "--out")
    if refused is not None:
        return refused
    from maglevd.campaign.run_one import metrics_from_log
    from maglevd.tools.offline_sim import run_sim
    run_sim(run.config, camp.duration_s, args.out, progress=False)
    row = metrics_from_log(args.out)
    stored = next((r for r in store.rows() if r["run_id"] == args.run_id), None)
    same = stored is not None and all(_same(stored.get(k), v) for k, v in row.items())
    print(json.dumps({"run_id": args.run_id, "out": args.out, "matches_stored_row": same,
                      "params": run.params, "seed": run.seed}, indent=2))
    return 0 if same or stored is None else 1


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    return a == b


def register(sub):
    p = sub.add_parser("campaign", help="many simulated runs over a design of config keys, on Dask")
    c = p.add_subparsers(dest="campaign_command", required=True)
    q = c.add_parser("run", help="run a campaign spec (README, \"Campaigns\")")
    q.add_argument("spec", help="campaign spec (YAML)")
    q.add_argument("--out", required=True, help="results directory (Parquet)")
    q.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key of the base config")
    q.add_argument("--scheduler", help="a running Dask scheduler's address (default: an embedded LocalCluster)")
    q.add_argument("--workers", type=int, help="worker processes of the embedded cluster (default: the cores)")
    q.add_argument("--batch", type=int, help="runs per task (default: a shrinking share of what is left, 64 down to 4 runs)")
    q.add_argument("--resume", action="store_true", help="continue a campaign in --out, skipping finished runs")
    q.add_argument("--keep-logs", action="store_true", help="an MCAP of every run in OUT/logs")
    q.add_argument("--keep-failing", action="store_true", help="an MCAP of every run that fails a limit")
    q.set_defaults(func=cmd_run)
    q = c.add_parser("report", help="yield, worst cases and sensitivity of a campaign's results")
    q.add_argument("dir")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_report)
    q = c.add_parser("plot", help="tornado chart (one at a time), metric vs parameters (random), heat map (2-D grid)")
    q.add_argument("dir")
    q.add_argument("-o", "--output", required=True, help="PNG file")
    q.add_argument("--metric", help="result column to plot (default: the first numeric limit's)")
    q.add_argument("--force", action="store_true", help="overwrite -o")
    q.set_defaults(func=cmd_plot)
    q = c.add_parser("worst", help="worst-case search: the box's corners, then Optuna, on the same cluster")
    q.add_argument("source", help="a campaign spec, or a campaign's results directory")
    q.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a key of the base config")
    q.add_argument("--trials", type=int, default=32, help="Optuna trials after the corners (default 32)")
    q.add_argument("--batch", type=int, help="trials per round (default: the workers)")
    q.add_argument("--scheduler", help="a running Dask scheduler's address (default: an embedded LocalCluster)")
    q.add_argument("--workers", type=int, help="worker processes of the embedded cluster (default: the cores)")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_worst)
    q = c.add_parser("bound", help="per run that missed a settling limit: the least settling time any "
                                   "controller could reach on its plant (an LP), and whose miss it is")
    q.add_argument("dir")
    q.add_argument("--runs", type=int, default=20, help="bound at most this many runs, by run id (default 20; "
                                                       "seconds each)")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_bound)
    q = c.add_parser("rerun", help="re-run one run bit-exactly into an MCAP and compare its metrics")
    q.add_argument("dir")
    q.add_argument("run_id", type=int)
    q.add_argument("--out", required=True, help="output MCAP")
    q.add_argument("--force", action="store_true", help="overwrite --out")
    q.set_defaults(func=cmd_rerun)

