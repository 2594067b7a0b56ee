"""What a finished campaign says: yield per spec line (Clopper-Pearson interval),
the worst run per limited metric with its parameters, and which parameter matters
most (Spearman rank correlation and PRCC, the partial rank correlation with the
other keys' effect removed, of each varied key with each limited metric)."""
import math

import numpy as np

from maglevd.campaign.limits import Limit, parse_limits, yield_interval


def analyse(rows, meta):
    limits = parse_limits(meta.get("limits") or [])
    valid = [r for r in rows if not r.get("invalid")]
    out = {"runs": meta["runs"], "finished": len(rows), "invalid": len(rows) - len(valid), "limits": [],
           "worst": [], "sensitivity": []}
    passed_all = [all(lim.passes(r) for lim in limits) for r in valid]
    for lim in limits:
        n_pass = sum(lim.passes(r) for r in valid)
        y, lo, hi = yield_interval(n_pass, len(valid))
        out["limits"].append({"limit": lim.text, "passed": n_pass, "of": len(valid), "yield": y, "low": lo,
                              "high": hi})
    if limits:
        y, lo, hi = yield_interval(sum(passed_all), len(valid))
        out["yield"] = {"passed": sum(passed_all), "of": len(valid), "yield": y, "low": lo, "high": hi}
    params = [k for k in meta["keys"]]
    for lim in limits:
        if isinstance(lim.value, str) or not valid:
            continue
        worst = max(valid, key=lambda r: _finite(lim.violation(r)))
        out["worst"].append({"metric": lim.metric, "limit": lim.text, "value": worst.get(lim.metric),
                             "run_id": worst["run_id"], "seed": worst["seed"],
                             "params": {k: worst.get("param:" + k) for k in params}})
    numeric = [k for k in params if all(_is_num(r.get("param:" + k)) for r in valid)]
    for lim in limits:
        if isinstance(lim.value, str):
            continue
        y = [r.get(lim.metric) for r in valid]
        partial = _prcc([[r.get("param:" + k) for r in valid] for k in numeric], y)
        for key in params:
            rho = _spearman([r.get("param:" + key) for r in valid], y)
            if rho is not None:
                out["sensitivity"].append({"metric": lim.metric, "param": key, "spearman": rho,
                                           "prcc": partial.get(numeric.index(key)) if key in numeric else None})
    out["sensitivity"].sort(key=lambda s: -abs(s["spearman"]))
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
    for lim in rep["limits"]:
        lines.append(f"  {lim['limit']:40s} {lim['passed']:6d}/{lim['of']:<6d} {100 * lim['yield']:6.1f} % "
                     f"[{100 * lim['low']:.1f}, {100 * lim['high']:.1f}]")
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
    return "\n".join(lines)


def _fmt(v):
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.4g}"
    return str(v)


__all__ = ["analyse", "format_text", "Limit"]
