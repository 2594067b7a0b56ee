"""`maglevd campaign worst`: search the uncertainty box of a spec's random keys for
the run that violates its limits most.

First every corner of the box (each key at its low or high end; at most
MAX_CORNERS of them, chosen at random beyond that), crossed with the grid; then
Optuna (TPE) maximising the worst violation, a batch of trials at a time on the
same Dask cluster.  The box: uniform [lo, hi], relative nominal +-fraction,
normal mean +-3 sd.  A run's violation is the largest over the spec's limits of
(how far past the limit) / |limit| (a metric that is NaN, or a failed `==`
limit, counts as 10: never settled is worse than any finite miss).
"""
import itertools
import math

import numpy as np

from maglevd.campaign.spec import make_run, run_seed
from maglevd.config.loader import ConfigError

MAX_CORNERS = 64
NAN_VIOLATION = 10.0


def box(design, base):
    """{key: (low, high)} of the random keys' distributions."""
    from maglevd.campaign.spec import _get
    rnd = design.get("random")
    if not rnd:
        raise ConfigError("campaign worst: the spec has no design.random keys to search over")
    out = {}
    for key, dist in rnd["keys"].items():
        (kind, arg), = dist.items()
        if kind == "uniform":
            out[key] = (float(arg[0]), float(arg[1]))
        elif kind == "normal":
            out[key] = (float(arg[0]) - 3 * float(arg[1]), float(arg[0]) + 3 * float(arg[1]))
        elif kind in ("relative", "delta"):
            nominal = _get(base, key)
            half = abs(nominal) * arg if kind == "relative" else arg
            out[key] = (nominal - half, nominal + half)
        else:
            raise ConfigError(f"campaign worst: {key}: unknown distribution {kind!r}")
    return out


def violation(row, limits):
    if row.get("invalid"):
        return -math.inf                      # not a run of the stage: never the worst case
    worst = -math.inf
    for lim in limits:
        v = lim.violation(row)
        if isinstance(lim.value, str):
            v = 0.0 if v <= 0 else NAN_VIOLATION
        elif v == math.inf:
            v = NAN_VIOLATION
        else:
            v = v / max(abs(lim.value), 1e-12)
        worst = max(worst, v)
    return worst


def corners(bounds, rng):
    keys = list(bounds)
    all_corners = itertools.product(*[(0, 1)] * len(keys))
    if 2 ** len(keys) > MAX_CORNERS:
        picks = {tuple(int(b) for b in rng.integers(0, 2, len(keys))) for _ in range(4 * MAX_CORNERS)}
        all_corners = sorted(picks)[:MAX_CORNERS]
    return [{k: bounds[k][c] for k, c in zip(keys, corner)} for corner in all_corners]


def search(camp, design, client, trials, batch, on_progress=None):
    """(worst row, its params, every evaluated row)."""
    import optuna

    from maglevd.campaign.runner import packed, run_packed_batch
    from maglevd.campaign.spec import _grid_points
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    bounds = box(design, camp.base)
    grid = _grid_points(design.get("grid", {}))
    rng = np.random.default_rng(camp.seed)
    evaluated = []
    next_id = [0]

    def evaluate(points):
        """Run the points on the cluster; their rows, in order (an invalid config: its row says so)."""
        rows, jobs = [], []
        for params in points:
            run = make_run(camp.base, params, next_id[0], run_seed(camp.seed, next_id[0], 0), strict=False)
            next_id[0] += 1
            if run.config is None:
                rows.append({"run_id": run.run_id, "seed": run.seed, "invalid": run.invalid,
                             **{"param:" + k: v for k, v in params.items()}})
                continue
            rows.append(None)
            jobs.append((len(rows) - 1, (run.run_id, run.seed, params, run.config)))
        futures = [(at, client.submit(run_packed_batch, packed([job]), camp.duration_s, "", "", camp.limits,
                                      pure=False, retries=2)) for at, job in jobs]
        for at, f in futures:
            rows[at] = f.result()[0]
        evaluated.extend(rows)
        if on_progress:
            on_progress(len(evaluated))
        return rows

    evaluate([dict(g, **c) for g in grid for c in corners(bounds, rng)])
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=camp.seed))
    for row in evaluated:                      # the corners seed the search
        if all(isinstance(row.get("param:" + k), (int, float)) for k in bounds):
            dist = {k: optuna.distributions.FloatDistribution(*bounds[k]) for k in bounds}
            v = violation(row, camp.limits)
            if math.isfinite(v):
                study.add_trial(optuna.trial.create_trial(params={k: row["param:" + k] for k in bounds},
                                                          distributions=dist, value=v))
    done = 0
    while done < trials:
        n = min(batch, trials - done)
        asked = [study.ask({k: optuna.distributions.FloatDistribution(*bounds[k]) for k in bounds}) for _ in range(n)]
        g = grid[done % len(grid)]
        rows = evaluate([dict(g, **t.params) for t in asked])
        for t, row in zip(asked, rows):
            v = violation(row, camp.limits)
            study.tell(t, v if math.isfinite(v) else -1e9)
        done += n
    valid = [r for r in evaluated if not r.get("invalid")]
    worst = max(valid, key=lambda r: violation(r, camp.limits)) if valid else None
    return worst, evaluated
