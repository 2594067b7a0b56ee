"""A campaign spec and its expansion into runs.

    base: configs/default.yaml          # a config file, relative to the spec (none: the defaults)
    set: [controller.type=pid]          # --set style overrides of the base
    duration_s: 0.5                     # simulated seconds per run
    seed: 1                             # the campaign's seed: every run's sim.seed derives from it
    design:
      grid:                             # Cartesian product of the lists
        controller.type: [pid, adaptive]
      random:                           # or one_at_a_time:, crossed with the grid
        n: 200
        sampler: lhs                    # lhs | sobol | monte_carlo (scipy.stats.qmc) | saltelli:
                                        # n (d + 2) runs (Saltelli's A, B, AB), for Sobol' indices
        keys:
          plant.payload_mass: {uniform: [0.0, 0.5]}
          plant.magnet_br: {relative: 0.10}           # nominal +-10 %, uniform
          plant.sensor_offsets[0]: {normal: [0.0, 2.0e-6]}
      one_at_a_time:                    # nominal, then each key at nominal -delta and +delta
        plant.magnet_br: {relative: 0.10}
        plant.payload_mass: {delta: 0.2}
      seeds: 3                          # each design point with this many noise seeds
    spec:                               # pass/fail per run (maglevd.campaign.limits)
      - settling_5pct_s.Z <= 0.05
      - fault == none

`plant.*` keys change the simulated stage only: the controller keeps its
nominal design (the default gains are designed for the nominal plant) unless
`controller.*` keys are varied; that is what robustness means here.
"""
import hashlib
import os
import pickle
from dataclasses import dataclass, field

import numpy as np
import yaml

from maglevd.config.loader import ConfigError, apply_override, check_relations, load

SAMPLERS = ("lhs", "sobol", "monte_carlo", "saltelli")
TOP_KEYS = {"base", "set", "duration_s", "seed", "design", "spec"}
DESIGN_KEYS = {"grid", "random", "one_at_a_time", "seeds"}


@dataclass
class Run:
    run_id: int
    params: dict                 # dotted key -> value (the design's columns)
    seed: int                    # sim.seed
    config: dict | None = None   # validated; None when invalid
    invalid: str = ""            # why the sample is not a valid config
    tags: dict = field(default_factory=dict)    # design columns stored with the row (saltelli: matrix, column, row)


@dataclass
class Campaign:
    source: str
    text: str                    # the spec file, stored with the results
    base: dict                   # the validated base config
    duration_s: float
    seed: int
    keys: list                   # the varied keys, in column order
    runs: list = field(default_factory=list)
    limits: list = field(default_factory=list)
    spec_dir: str = ""           # where `base:` was found from
    saltelli: dict | None = None  # {n, keys} of a saltelli design (maglevd.campaign.analysis: Sobol' indices)
    overrides: list = field(default_factory=list)    # --set given to `campaign run`
    grid_keys: list = field(default_factory=list)    # the keys of design.grid


def run_seed(campaign_seed, run_id, replica):
    """sim.seed of a run: a hash of the campaign seed, the design point and the
    replica, so that a run's seed never depends on how many runs there are."""
    h = hashlib.blake2b(f"{campaign_seed}/{run_id}/{replica}".encode(), digest_size=4).digest()
    return int.from_bytes(h, "little") & 0x7FFFFFFF


def _get(config, key):
    """The value of a dotted key (with an optional [i] list index) in a config."""
    name, index = _split_index(key)
    node = config
    for part in name.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"design: {key}: no such config key")
        node = node[part]
    if index is not None:
        if not isinstance(node, list) or not 0 <= index < len(node):
            raise ConfigError(f"design: {key}: {name} has no element {index}")
        return node[index]
    return node


def _split_index(key):
    if key.endswith("]") and "[" in key:
        name, idx = key[:-1].split("[", 1)
        try:
            return name, int(idx)
        except ValueError:
            raise ConfigError(f"design: {key}: the index must be an integer") from None
    return key, None


def apply_param(config, key, value, source):
    """Set a design key in a validated config, validating the value like --set does."""
    name, index = _split_index(key)
    if index is None:
        apply_override(config, name, value, source)
        return
    current = list(_get(config, name))
    current[index] = value
    apply_override(config, name, current, source)


def _distribution(key, dist, nominal):
    """(ppf: u in [0,1) -> value, delta for one-at-a-time) of a key's distribution."""
    from scipy import stats
    if not isinstance(dist, dict) or len(dist) != 1:
        raise ConfigError(f"design: {key}: expected one of {{uniform: [lo, hi]}}, {{normal: [mean, sd]}}, "
                          f"{{relative: fraction}}, {{delta: amount}}, got {dist!r}")
    (kind, arg), = dist.items()
    if kind in ("relative", "delta"):
        if not isinstance(nominal, (int, float)) or isinstance(nominal, bool):
            raise ConfigError(f"design: {key}: {kind} needs a numeric nominal value, the base has {nominal!r}"
                              + (" (null: derived from other keys, or the controller's own; vary those, "
                                 "or set the key in the base)" if nominal is None else ""))
        if not isinstance(arg, (int, float)) or arg <= 0:
            raise ConfigError(f"design: {key}: {kind} must be a positive number, got {arg!r}")
        half = abs(nominal) * arg if kind == "relative" else arg
        return (lambda u: nominal - half + 2 * half * u), half
    if kind == "uniform":
        lo, hi = _pair(key, kind, arg)
        return (lambda u: lo + (hi - lo) * u), (hi - lo) / 2
    if kind == "normal":
        mean, sd = _pair(key, kind, arg)
        return (lambda u: float(stats.norm.ppf(u, mean, sd))), sd
    raise ConfigError(f"design: {key}: unknown distribution {kind!r} (uniform, normal, relative, delta)")


def _pair(key, kind, arg):
    if not (isinstance(arg, list) and len(arg) == 2 and all(isinstance(v, (int, float)) for v in arg)):
        raise ConfigError(f"design: {key}: {kind} needs [a, b], got {arg!r}")
    return float(arg[0]), float(arg[1])


def _unit_samples(sampler, n, d, seed):
    from scipy.stats import qmc
    if sampler == "monte_carlo":
        return np.random.default_rng(seed).random((n, d))
    if sampler == "lhs":
        return qmc.LatinHypercube(d=d, seed=seed).random(n)
    return qmc.Sobol(d=d, scramble=True, seed=seed).random(n)


def _grid_points(grid):
    if not isinstance(grid, dict):
        raise ConfigError(f"design.grid: expected a mapping of key: [values], got {grid!r}")
    points = [{}]
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"design.grid.{key}: expected a non-empty list of values, got {values!r}")
        points = [dict(p, **{key: v}) for p in points for v in values]
    return points


def load_campaign(path, overrides=(), relative_to=None):
    """The campaign a spec file describes, every run expanded and validated:
    ConfigError (exit 2) names an unknown key, a bad value in the grid or one at a
    time, a bad distribution; a random sample outside a key's bounds is a run
    marked invalid.  relative_to: the directory `base:` is relative to (default:
    the spec's; a stored campaign.yaml names the original one)."""
    from maglevd.campaign.limits import parse_limits
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the campaign spec ({e.strerror})") from None
    try:
        spec = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({e})") from None
    if not isinstance(spec, dict):
        raise ConfigError(f"{path}: a campaign spec is a mapping (README, \"Campaigns\"), got {spec!r}")
    unknown = set(spec) - TOP_KEYS
    if unknown:
        raise ConfigError(f"{path}: unknown key {sorted(unknown)[0]!r}; expected {sorted(TOP_KEYS)}")
    base_path = spec.get("base")
    if base_path is not None:
        base_path = os.path.join(relative_to or os.path.dirname(os.path.abspath(path)), base_path)
    base = load(base_path, list(spec.get("set") or []) + list(overrides))
    duration = spec.get("duration_s", 0.5)
    if not isinstance(duration, (int, float)) or not duration > 0:
        raise ConfigError(f"{path}: duration_s: a positive number of seconds, got {duration!r}")
    seed = spec.get("seed", 0)
    if not isinstance(seed, int):
        raise ConfigError(f"{path}: seed: an integer, got {seed!r}")
    design = spec.get("design") or {}
    if not isinstance(design, dict) or set(design) - DESIGN_KEYS:
        raise ConfigError(f"{path}: design: expected keys among {sorted(DESIGN_KEYS)}, got {design!r}")
    if "random" in design and "one_at_a_time" in design:
        raise ConfigError(f"{path}: design: random and one_at_a_time are alternatives; cross either with grid")
    grid = _grid_points(design.get("grid", {}))
    varied, strict, tags = _varied_points(design, base, seed)
    replicas = design.get("seeds", 1)
    if not isinstance(replicas, int) or replicas < 1:
        raise ConfigError(f"{path}: design.seeds: a positive integer, got {replicas!r}")
    if tags and replicas != 1:
        raise ConfigError(f"{path}: design.seeds: the saltelli sampler needs one seed per point (the noise would "
                          "be read as a parameter's effect)")
    keys = list(design.get("grid", {})) + [k for k in (varied[0] if varied else {}) if k not in design.get("grid", {})]
    camp = Campaign(str(path), text, base, float(duration), seed, keys, limits=parse_limits(spec.get("spec") or []),
                    spec_dir=relative_to or os.path.dirname(os.path.abspath(path)), overrides=list(overrides))
    camp.grid_keys = list(design.get("grid", {}))
    if tags:
        camp.saltelli = {"n": design["random"]["n"], "keys": list(design["random"]["keys"]),
                         "grid": list(design.get("grid", {}))}
    run_id = 0
    for g in grid:
        for i, v in enumerate(varied):
            for r in range(replicas):
                params = dict(g, **v)
                run = make_run(base, params, run_id, run_seed(seed, run_id, r), strict)
                run.tags = dict(tags[i]) if tags else {}
                camp.runs.append(run)
                run_id += 1
    return camp


def _varied_points(design, base, seed):
    """The points of random or one_at_a_time ([{}] when neither), and whether
    their values must validate (one at a time: yes; random samples: a bad one is
    an invalid run)."""
    if "random" in design:
        rnd = design["random"]
        if not isinstance(rnd, dict) or "keys" not in rnd or "n" not in rnd:
            raise ConfigError(f"design.random: needs n: and keys:, got {rnd!r}")
        n, sampler = rnd["n"], rnd.get("sampler", "lhs")
        if not isinstance(n, int) or n < 1:
            raise ConfigError(f"design.random.n: a positive integer, got {n!r}")
        if sampler not in SAMPLERS:
            raise ConfigError(f"design.random.sampler: one of {list(SAMPLERS)}, got {sampler!r}")
        keys = list(rnd["keys"])
        ppfs = [_distribution(k, rnd["keys"][k], _get(base, k))[0] for k in keys]
        if sampler == "saltelli":
            return _saltelli(keys, ppfs, n, seed)
        u = _unit_samples(sampler, n, len(keys), seed)
        return [{k: float(ppf(u[i, j])) for j, (k, ppf) in enumerate(zip(keys, ppfs))} for i in range(n)], False, None
    if "one_at_a_time" in design:
        oat = design["one_at_a_time"]
        points = [{k: _get(base, k) for k in oat}]
        for k, dist in oat.items():
            nominal = _get(base, k)
            _, half = _distribution(k, dist, nominal)
            for sign in (-1, 1):
                points.append(dict(points[0], **{k: nominal + sign * half}))
        return points, True, None
    return [{}], True, None


def _saltelli(keys, ppfs, n, seed):
    """Saltelli's matrices as scipy.stats.sobol_indices builds them: A and B from one
    scrambled Sobol' sequence of 2d dimensions, AB_i = A with column i from B."""
    from scipy.stats import qmc
    d = len(keys)
    u = qmc.Sobol(d=2 * d, scramble=True, seed=seed).random(n)
    a, b = u[:, :d], u[:, d:]
    points, tags = [], []
    for name, m, col in [("A", a, -1), ("B", b, -1)] + [("AB", np.where(np.arange(d) == i, b, a), i) for i in range(d)]:
        for j in range(n):
            points.append({k: float(ppf(m[j, c])) for c, (k, ppf) in enumerate(zip(keys, ppfs))})
            tags.append({"design:matrix": name, "design:column": col, "design:row": j})
    return points, False, tags


def make_run(base, params, run_id, seed, strict):
    """The Run of a design point: the base config with params and sim.seed applied and
    validated; strict: a bad value raises ConfigError, else the run is marked invalid."""
    # a pickle round trip: the same copy of plain data as copy.deepcopy, in C (400 runs of
    # the default config: 0.7 s of deepcopy's Python before a campaign could start)
    config = pickle.loads(pickle.dumps(base, protocol=pickle.HIGHEST_PROTOCOL))
    try:
        for key, value in params.items():
            apply_param(config, key, value, f"design: {key}")
        apply_override(config, "sim.seed", seed, "sim.seed")
        check_relations(config, f"run {run_id}")
    except ConfigError as e:
        if strict:
            raise
        return Run(run_id, params, seed, None, str(e))
    return Run(run_id, params, seed, config)
