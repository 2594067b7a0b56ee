"""`maglevd campaign plot`: the picture a campaign's design calls for.

    one_at_a_time   a tornado chart: the metric at -delta and +delta of each key, about nominal
    random          metric against each varied parameter (a scatter row), failing runs marked
    grid of 2 keys  a heat map of the metric over the grid (seeds averaged)
"""
import math

import numpy as np
import yaml

from maglevd.campaign.limits import meets, parse_limits


def _numeric(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def default_metric(meta):
    """The first numeric limit's metric, else X's 5 % settling time."""
    for lim in parse_limits(meta.get("limits") or []):
        if not isinstance(lim.value, str):
            return lim.metric
    return "settling_5pct_s.X"


def design_kind(spec_text):
    design = (yaml.safe_load(spec_text) or {}).get("design") or {}
    if "one_at_a_time" in design:
        return "one_at_a_time", design
    if "random" in design:
        return "random", design
    return "grid", design


def plot_campaign(rows, meta, spec_text, out_path, metric=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metric = metric or default_metric(meta)
    valid = [r for r in rows if not r.get("invalid")]
    if not valid or metric not in valid[0]:
        raise ValueError(f"no valid run has the metric {metric!r}")
    limits = parse_limits(meta.get("limits") or [])
    kind, design = design_kind(spec_text)
    keys = meta["keys"]
    if kind == "one_at_a_time":
        fig = _tornado(plt, valid, keys, list(design["one_at_a_time"]), metric)
    elif kind == "grid" and len([k for k in keys if all(_numeric(r.get("param:" + k)) for r in valid)]) == 2:
        fig = _heat_map(plt, valid, [k for k in keys if all(_numeric(r.get("param:" + k)) for r in valid)], metric)
    else:
        fig = _scatter(plt, valid, keys, metric, limits)
    fig.savefig(out_path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out_path


def _mean(values):
    v = [x for x in values if _numeric(x)]
    return float(np.mean(v)) if v else float("nan")


def _tornado(plt, rows, keys, varied, metric):
    """Bars from the nominal metric to its value at -delta and +delta of each key."""
    nominal_params = {k: rows[0].get("param:" + k) for k in varied}

    def at(key, cmp):
        sel = [r[metric] for r in rows if cmp(r.get("param:" + key), nominal_params[key])
               and all(r.get("param:" + o) == nominal_params[o] for o in varied if o != key)]
        return _mean(sel)
    nominal = _mean([r[metric] for r in rows if all(r.get("param:" + k) == nominal_params[k] for k in varied)])
    bars = [(k, at(k, lambda v, n: v < n), at(k, lambda v, n: v > n)) for k in varied]
    bars.sort(key=lambda b: max(abs(b[1] - nominal), abs(b[2] - nominal)) if _numeric(b[1]) and _numeric(b[2]) else 0)
    fig, ax = plt.subplots(figsize=(8, 1 + 0.6 * len(bars)))
    for i, (k, lo, hi) in enumerate(bars):
        ax.barh(i, lo - nominal, left=nominal, color="tab:blue", label="-delta" if i == 0 else None)
        ax.barh(i, hi - nominal, left=nominal, color="tab:orange", label="+delta" if i == 0 else None)
    ax.set_yticks(range(len(bars)), [b[0] for b in bars])
    ax.axvline(nominal, color="k", lw=1)
    ax.set_xlabel(f"{metric} (nominal {nominal:.4g})")
    ax.set_title("one at a time: the metric at -delta and +delta of each key")
    ax.legend(loc="lower right")
    return fig


def _heat_map(plt, rows, keys, metric):
    xs = sorted({r["param:" + keys[0]] for r in rows})
    ys = sorted({r["param:" + keys[1]] for r in rows})
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            grid[i, j] = _mean([r[metric] for r in rows if r["param:" + keys[0]] == x and r["param:" + keys[1]] == y])
    fig, ax = plt.subplots(figsize=(7, 5))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys])
    ax.set_xlabel(keys[0])
    ax.set_ylabel(keys[1])
    fig.colorbar(im, ax=ax, label=metric)
    return fig


def _scatter(plt, rows, keys, metric, limits):
    numeric = [k for k in keys if all(_numeric(r.get("param:" + k)) for r in rows)]
    categorical = [k for k in keys if k not in numeric]
    cols = max(len(numeric), 1)
    fig, axes = plt.subplots(1, cols, figsize=(3.2 * cols, 3.2), squeeze=False, sharey=True)
    groups = sorted({tuple(r.get("param:" + k) for k in categorical) for r in rows})
    ok = [meets(limits, r) for r in rows]
    for j, k in enumerate(numeric or [None]):
        ax = axes[0, j]
        for g in groups:
            sel = [i for i, r in enumerate(rows) if tuple(r.get("param:" + c) for c in categorical) == g]
            x = [rows[i].get("param:" + k) if k else i for i in sel]
            ax.scatter(x, [rows[i][metric] for i in sel], s=10, label=", ".join(map(str, g)) or None)
            bad = [i for i in sel if not ok[i]]
            if bad:
                ax.scatter([rows[i].get("param:" + k) if k else i for i in bad], [rows[i][metric] for i in bad],
                           s=40, facecolors="none", edgecolors="r")
        ax.set_xlabel(k or "run")
        if j == 0:
            ax.set_ylabel(metric)
    if categorical:
        axes[0, 0].legend(title=", ".join(categorical), fontsize=8)
    fig.suptitle(f"{metric} against each parameter (red circles: failing a limit)")
    return fig
