"""What a finished campaign says: yield per spec line (Clopper-Pearson interval),
the worst run per limited metric with its parameters, and which parameter matters
most (Spearman rank correlation and PRCC, the partial rank correlation with the
other keys' effect removed, of each varied key with each limited metric); and
per worker the runs it did and the time they took (a slow or idle node shows)."""
import math

import numpy as np

from maglevd.campaign.limits import meets, parse_limits, yield_interval


def analyse(rows, meta):
    limits = parse_limits(meta.get("limits") or [])
    valid = [r for r in rows if not r.get("invalid")]
    out = {"runs": meta["runs"], "finished": len(rows), "invalid": len(rows) - len(valid), "limits": [],
           "worst": [], "sensitivity": []}
    passed_all = [meets(limits, r) for r in valid]
    for lim in limits:
        n_pass = sum(lim.passes(r) for r in valid)
        y, lo, hi = yield_interval(n_pass, len(valid))
        out["limits"].append({"limit": lim.text, "passed": n_pass, "of": len(valid), "yield": y, "low": lo,
                              "high": hi})
    if limits:
        y, lo, hi = yield_interval(sum(passed_all), len(valid))
        out["yield"] = {"passed": sum(passed_all), "of": len(valid), "yield": y, "low": lo, "high": hi}
        # per value of the grid's categorical keys (a robustness Monte Carlo per controller)
        groups = categorical_groups(valid, passed_all, meta)
        if groups and groups[0][0]:                 # only when the grid has categorical keys
            out["yield_by"] = []
            for group, oks in groups:
                y, lo, hi = yield_interval(sum(oks), len(oks))
                out["yield_by"].append({"group": group, "passed": sum(oks), "of": len(oks),
                                        "yield": y, "low": lo, "high": hi})
    params = [k for k in meta["keys"]]
    for lim in limits:
        if isinstance(lim.value, str) or not valid:
            continue
        worst = max(valid, key=lambda r: _finite(lim.violation(r)))
        out["worst"].append({"metric": lim.metric, "limit": lim.text, "value": worst.get(lim.metric),
                             "run_id": worst["run_id"], "seed": worst["seed"],
                             "params": {k: worst.get("param:" + k) for k in params}})
    numeric = [k for k in params if all(_is_num(r.get("param:" + k)) for r in valid)]
    ranked = set()
    for lim in limits:
        if isinstance(lim.value, str) or lim.metric in ranked:     # a two-sided limit: one ranking
            continue
        ranked.add(lim.metric)
        y = [r.get(lim.metric) for r in valid]
        partial = _prcc([[r.get("param:" + k) for r in valid] for k in numeric], y)
        for key in params:
            rho = _spearman([r.get("param:" + key) for r in valid], y)
            if rho is not None:
                out["sensitivity"].append({"metric": lim.metric, "param": key, "spearman": rho,
                                           "prcc": partial.get(numeric.index(key)) if key in numeric else None})
    out["sensitivity"].sort(key=lambda s: -abs(s["spearman"]))
    if "plant.payload_mass" in meta.get("grid_keys", []) and limits:
        out["payload_held"] = payload_held(valid, params, limits)
    if meta.get("saltelli"):
        out["sobol"] = sobol(rows, meta["saltelli"], [lim.metric for lim in limits if not isinstance(lim.value, str)])
    out["workers"] = workers(valid)
    return out


def workers(rows):
    """Per worker (the rows' `worker`, host:pid) its runs, the time they took (their
    wall_s summed) and its median run, most runs first: on a cluster a slow node's
    median stands out, an idle one has few runs."""
    by = {}
    for r in rows:
        if r.get("worker") and _is_num(r.get("wall_s")):
            by.setdefault(r["worker"], []).append(r["wall_s"])
    return [{"worker": w, "runs": len(t), "run_s": float(sum(t)), "median_run_s": float(np.median(t))}
            for w, t in sorted(by.items(), key=lambda kv: (-len(kv[1]), kv[0]))]


def categorical_groups(rows, values, meta):
    """[(group, [value per row of it])] sorted, grouping rows by the values of the
    grid's categorical keys (one group, {}, when it has none); values[i] is row i's."""
    grid = [k for k in meta.get("grid_keys", []) if not all(_is_num(r.get("param:" + k)) for r in rows)]
    groups = {}
    for r, v in zip(rows, values):
        groups.setdefault(tuple(r.get("param:" + k) for k in grid), []).append(v)
    return [(dict(zip(grid, g)), vs) for g, vs in sorted(groups.items(), key=lambda kv: str(kv[0]))]


CAPACITY_BANDS = (0.0, 0.3, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, math.inf)


def yield_by_capacity(rows, share, meta):
    """The yield per band of payload as a share of each run's own static limit
    (share: run_id -> payload / that run's capacity, sim_plant.static_load): a
    run on weak magnets and warm coils carries the same payload nearer its
    limit.  Per group of the grid's categorical keys; `all_pass_below` is the
    smallest share among the runs that missed a limit (every run below it met
    every limit)."""
    limits = parse_limits(meta.get("limits") or [])
    valid = [r for r in rows if not r.get("invalid") and r["run_id"] in share]
    out = []
    for group, runs in categorical_groups(valid, [(share[r["run_id"]], meets(limits, r)) for r in valid], meta):
        bands = []
        for lo, hi in zip(CAPACITY_BANDS[:-1], CAPACITY_BANDS[1:]):
            inside = [ok for f, ok in runs if lo <= f < hi or (hi == math.inf and f == math.inf)]
            if inside:
                bands.append({"from": lo, "to": hi, "passed": sum(inside), "of": len(inside)})
        missed = [f for f, ok in runs if not ok]
        out.append({"group": group, "bands": bands, "all_pass_below": min(missed) if missed else None,
                    "largest_share": max(f for f, _ in runs)})
    return out


def payload_held(rows, params, limits):
    """Per value of the other (categorical) keys, the largest payload at which every run
    (every seed) meets every limit, with every smaller payload meeting them too."""
    others = [k for k in params if k != "plant.payload_mass" and not all(_is_num(r.get("param:" + k)) for r in rows)]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r.get("param:" + k) for k in others), []).append(r)
    out = []
    for g, members in sorted(groups.items(), key=lambda kv: str(kv[0])):
        held = None
        for m in sorted({r["param:plant.payload_mass"] for r in members}):
            if all(meets(limits, r) for r in members if r["param:plant.payload_mass"] == m):
                held = m
            else:
                break
        out.append({"group": dict(zip(others, g)), "largest_payload_kg": held})
    return out


def sobol(rows, design, metrics):
    """First-order and total Sobol' indices with 95 % bootstrap intervals, per grid point
    and metric, from a saltelli design's A, B and AB runs (scipy.stats.sobol_indices);
    a group with an invalid run or a NaN metric is reported as such."""
    import warnings

    from scipy.stats import sobol_indices
    n, keys, grid = design["n"], design["keys"], design["grid"]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r.get("param:" + k) for k in grid), []).append(r)
    out = []
    for g, members in sorted(groups.items(), key=lambda kv: str(kv[0])):
        where = dict(zip(grid, g))
        for metric in metrics:
            entry = {"grid": where, "metric": metric}
            cell = {(r.get("design:matrix"), r.get("design:column"), r.get("design:row")): r.get(metric)
                    for r in members if not r.get("invalid")}
            try:
                f_a = np.array([cell[("A", -1, j)] for j in range(n)], dtype=float)
                f_b = np.array([cell[("B", -1, j)] for j in range(n)], dtype=float)
                f_ab = np.array([[cell[("AB", i, j)] for j in range(n)] for i in range(len(keys))], dtype=float)
            except KeyError:
                entry["error"] = "runs missing or invalid: no indices"
                out.append(entry)
                continue
            if not (np.all(np.isfinite(f_a)) and np.all(np.isfinite(f_b)) and np.all(np.isfinite(f_ab))):
                entry["error"] = f"{metric} is NaN in some runs: no indices"
                out.append(entry)
                continue
            res = sobol_indices(func={"f_A": f_a[None, :], "f_B": f_b[None, :], "f_AB": f_ab[:, None, :]}, n=n)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                boot = res.bootstrap(confidence_level=0.95, n_resamples=200)
            entry["indices"] = [{"param": k, "first": float(res.first_order[i]), "total": float(res.total_order[i]),
                                 "first_ci": [float(boot.first_order.confidence_interval.low[i]),
                                              float(boot.first_order.confidence_interval.high[i])],
                                 "total_ci": [float(boot.total_order.confidence_interval.low[i]),
                                              float(boot.total_order.confidence_interval.high[i])]}
                                for i, k in enumerate(keys)]
            out.append(entry)
    return out


def _finite(v):
    return 1e300 if v == math.inf else v


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _prcc(xs, y):
    """Partial rank correlation of each parameter with y, the others' ranks regressed
    out: {index: prcc}, for the rows where y and every x are finite."""
    from scipy.stats import rankdata
    if not xs:
        return {}
    data = np.array(xs + [y], dtype=float).T
    data = data[np.all(np.isfinite(data), axis=1)]
    n, d = data.shape[0], len(xs)
    if n < d + 3:
        return {}
    ranks = np.column_stack([rankdata(data[:, j]) for j in range(d + 1)])
    out = {}
    for j in range(d):
        others = np.column_stack([np.ones(n)] + [ranks[:, k] for k in range(d) if k != j])
        rx = ranks[:, j] - others @ np.linalg.lstsq(others, ranks[:, j], rcond=None)[0]
        ry = ranks[:, d] - others @ np.linalg.lstsq(others, ranks[:, d], rcond=None)[0]
        denom = np.sqrt(np.sum(rx ** 2) * np.sum(ry ** 2))
        if denom > 0:
            out[j] = float(np.sum(rx * ry) / denom)
    return out


def _spearman(x, y):
    """Spearman's rho of the pairs where both are finite numbers, or None."""
    from scipy.stats import spearmanr
    pairs = [(a, b) for a, b in zip(x, y) if isinstance(a, (int, float)) and isinstance(b, (int, float))
             and math.isfinite(a) and math.isfinite(b)]
    if len(pairs) < 3:
        return None
    a, b = np.array(pairs).T
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return float(spearmanr(a, b).statistic)


def format_text(rep):
    lines = [f"{rep['finished']} of {rep['runs']} runs finished, {rep['invalid']} invalid"]
    if "yield" in rep:
        y = rep["yield"]
        lines.append(f"yield (every limit): {y['passed']}/{y['of']} = {100 * y['yield']:.1f} % "
                     f"(95 % Clopper-Pearson {100 * y['low']:.1f}-{100 * y['high']:.1f} %)")
    for y in rep.get("yield_by", []):
        where = ", ".join(f"{k}={v}" for k, v in y["group"].items())
        lines.append(f"  {where:40s} {y['passed']:6d}/{y['of']:<6d} {100 * y['yield']:6.1f} % "
                     f"[{100 * y['low']:.1f}, {100 * y['high']:.1f}]  (every limit)")
    for lim in rep["limits"]:
        lines.append(f"  {lim['limit']:40s} {lim['passed']:6d}/{lim['of']:<6d} {100 * lim['yield']:6.1f} % "
                     f"[{100 * lim['low']:.1f}, {100 * lim['high']:.1f}]")
    if any(lim["limit"].startswith("settling_") and lim["passed"] < lim["of"] for lim in rep["limits"]):
        lines.append("  (runs missed a settling limit: `maglevd campaign bound DIR` tells whether any controller "
                     "could have met it on their plants)")
    if rep["worst"]:
        lines.append("worst run per limited metric:")
        for w in rep["worst"]:
            params = ", ".join(f"{k}={_fmt(v)}" for k, v in w["params"].items())
            lines.append(f"  {w['metric']:28s} {_fmt(w['value']):>12s}  run {w['run_id']} (seed {w['seed']}) {params}")
    if rep["sensitivity"]:
        lines.append("sensitivity (rank correlation of parameter vs metric, strongest first):  Spearman   PRCC")
        for s in rep["sensitivity"][:12]:
            prcc = "" if s.get("prcc") is None else f"{s['prcc']:+.3f}"
            lines.append(f"  {s['param']:28s} -> {s['metric']:28s} {s['spearman']:+.3f}   {prcc}")
    if "static_payload_limit" in rep:
        s = rep["static_payload_limit"]
        lines.append(f"static payload limit of the actuators: {s['kg']:.3f} kg ({s['coil']} at its "
                     f"{s['current_limit_A']:g} A limit; sim_plant.static_load)")
        if "initial_pose_kg" in s:
            lines.append(f"  at the base's initial pose (plant.initial): {s['initial_pose_kg']:.3f} kg "
                         f"({s['initial_pose_coil']}); a heavier payload cannot be held there and falls "
                         "until the gaps close")
    for p in rep.get("payload_held", []):
        where = ", ".join(f"{k}={v}" for k, v in p["group"].items()) or "all runs"
        kg = p["largest_payload_kg"]
        frac = ""
        if kg is not None and "static_payload_limit" in rep and rep["static_payload_limit"]["kg"] > 0:
            frac = f" = {100 * kg / rep['static_payload_limit']['kg']:.0f} % of the static limit"
        lines.append(f"largest payload held meeting every limit ({where}): "
                     + ("none" if kg is None else f"{kg:g} kg{frac}"))
    if rep.get("yield_by_capacity"):
        lines.append("every limit, by payload as a share of the run's own static limit (its magnets, its coils' "
                     "resistance against the clamp; sim_plant.static_load):")
        for c in rep["yield_by_capacity"]:
            where = ", ".join(f"{k}={v}" for k, v in c["group"].items()) or "all runs"
            bands = "  ".join(f"{_band(b)}: {b['passed']}/{b['of']}" for b in c["bands"])
            below = ("every run met every limit" if c["all_pass_below"] is None
                     else f"every run below {100 * c['all_pass_below']:.0f} % met every limit")
            lines.append(f"  {where:40s} {bands}   ({below}; the largest share {100 * c['largest_share']:.0f} %)")
    for s in rep.get("sobol", []):
        where = ", ".join(f"{k}={v}" for k, v in s["grid"].items())
        lines.append(f"Sobol' indices of {s['metric']}{' (' + where + ')' if where else ''}:"
                     + (f" {s['error']}" if "error" in s else "   first [95 %]          total [95 %]"))
        for i in s.get("indices", []):
            lines.append(f"  {i['param']:28s} {i['first']:6.3f} [{i['first_ci'][0]:.2f}, {i['first_ci'][1]:.2f}]   "
                         f"{i['total']:6.3f} [{i['total_ci'][0]:.2f}, {i['total_ci'][1]:.2f}]")
    if rep.get("workers"):
        lines.append("per worker (host:pid): runs, their time (the rows' wall_s summed), the median run")
        for w in rep["workers"]:
            lines.append(f"  {w['worker']:40s} {w['runs']:6d} runs  {w['run_s']:9.2f} s  "
                         f"{1e3 * w['median_run_s']:8.1f} ms")
    return "\n".join(lines)


def _band(b):
    return f"{100 * b['from']:.0f} % and over" if b["to"] == math.inf else f"{100 * b['from']:.0f}-{100 * b['to']:.0f} %"


def _fmt(v):
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.4g}"
    return str(v)

