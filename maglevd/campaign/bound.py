"""Is a miss the controller's or the spec's?  The least settling time any
controller could reach on the plant of each run that missed a settling limit
(sim_plant.fastest_settle: the linear program on the successively linearised
plant, every coil within what it can reach, its command limit or what the
clamp drives through its resistance, and its slew), beside what the run did.

A miss whose bound is within its limit is the controller's (some controller
meets the limit on that plant); one whose bound is not, or that has none up to
fastest_settle's horizon, is the spec's: no controller meets it there.  The
bound is an estimate to about its 1 ms step (sim_plant.fastest_settle says
why), and it leaves the current loops' lag and the sensors out.
"""
import re

from sim_plant import layout as L
from sim_plant.build import derive
from sim_plant.fastest_settle import fastest_settle
from sim_plant.static_load import reachable_currents

_SETTLING = re.compile(r"settling_(\d+)pct_s\.(\w+)$")


def settling_limits(limits):
    """(band fraction, {DOF: (metric, seconds)}) of the spec's
    'settling_<p>pct_s.<DOF> <= s' lines."""
    bands, out = set(), {}
    for lim in limits:
        m = _SETTLING.match(lim.metric)
        if m and lim.op in ("<=", "<") and not isinstance(lim.value, str):
            bands.add(int(m.group(1)) / 100.0)
            out[m.group(2)] = (lim.metric, min(lim.value, out.get(m.group(2), (None, lim.value))[1]))
    if len(bands) > 1:
        raise ValueError(f"settling limits in bands of {sorted(100 * b for b in bands)} %: the bound takes one band")
    return (bands.pop() if bands else None), out


def missed_dofs(row, seconds):
    """The DOFs whose settling limit this row missed (a NaN, never settled, is a miss)."""
    out = []
    for dof, (metric, limit) in seconds.items():
        v = row.get(metric)
        if v is None or v != v or v > limit:
            out.append(dof)
    return out


def least_settling_s(config, dofs, band):
    """fastest_settle's time for these DOFs on this run's plant, or None when none
    up to its horizon works."""
    plant = config["plant"]
    reach = reachable_currents(plant, config["controller"]["current_loop"]["current_limit"])
    derived = derive(plant)                      # the coils' R and L as the plant has them (given or from geometry)
    inductance = [derived[f"L_{name}"][0] for name in L.COIL_NAMES]
    r = fastest_settle(plant, reach, plant["amplifier_clamp"] * plant["amplifier_gain"], inductance,
                       plant["payload_mass"], dofs=tuple(dofs), band_fraction=band)
    return None if r is None else float(r[0])


def whose(bound_s, limit_s):
    """'controller' when some controller could meet the limit (the bound is within
    it), else 'spec' (a bound past it, or None: none up to the LP's horizon)."""
    return "controller" if bound_s is not None and bound_s <= limit_s else "spec"


def bound_misses(runs, rows, limits, most, on_row=None):
    """One entry per run that missed a settling limit (the first `most` by run id):
    run_id, the DOFs missed, their settling in the run, the limit, the bound and
    whose miss it is.  on_row(entry) is called as each is found (the LP takes
    seconds a run)."""
    band, seconds = settling_limits(limits)
    if not seconds:
        raise ValueError("the spec has no 'settling_<p>pct_s.<DOF> <= s' limit: nothing to bound")
    configs = {r.run_id: r.config for r in runs}
    out = []
    for row in sorted(rows, key=lambda r: r["run_id"]):
        if row.get("invalid") or configs.get(row["run_id"]) is None:
            continue
        dofs = missed_dofs(row, seconds)
        if not dofs:
            continue
        if len(out) == most:
            break
        limit = min(seconds[d][1] for d in dofs)
        bound = least_settling_s(configs[row["run_id"]], dofs, band)
        entry = {"run_id": row["run_id"], "dofs": dofs, "settling_s": {d: row[seconds[d][0]] for d in dofs},
                 "limit_s": limit, "bound_s": bound, "whose": whose(bound, limit)}
        out.append(entry)
        if on_row:
            on_row(entry)
    return out
