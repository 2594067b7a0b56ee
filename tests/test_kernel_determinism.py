"""A run's samples do not depend on whether its kernels were just compiled or
loaded from numba's cache.  With LLVM free to reassociate the plant's sums
(fastmath 'reassoc', sim_plant/plant_jit.py) they did: the same config and seed
differed in the last bit from the second sample on, and in 5 of the 500 runs of
configs/campaigns/robustness.yaml in their figures at rest, so a campaign row
compiled fresh on one worker was not what `maglevd campaign rerun` gave from
the cache.  The plant is the only fastmath code (the controllers are strict
IEEE), and any controller's cycle carries the whole plant inlined into it, so
the cycle compiled here is the one with 0 V on every coil (`controller.type:
none`) from the Table II offsets with a payload on weak magnets: the carrier
falls and rolls onto its stops through every term of the plant.  The test
takes about 19 s (a fresh compile, then a load from the cache); with the
adaptive law's cycle it took 31 s for the same plant code.  With 'reassoc'
put back into the plant's fastmath flags it fails (checked)."""
import json
import os
import subprocess
import sys

from tests.conftest import REPO

SCRIPT = r"""
import hashlib, json, sys
import hal
import numpy as np
from maglevd.config.loader import load
from maglevd.campaign.run_one import simulate
out = {}
for controller in ("none",):
    config = load("configs/table2.yaml", ["controller.type=" + controller, "plant.payload_mass=0.2",
                                          "plant.magnet_br=1.1"])
    rows, loop = simulate(config, 0.1)
    t = loop.layout.timing
    rows[:, t.start:t.start + 2] = 0.0          # wall-clock lateness and execution time
    hits = sum(loop.entry.run_lockstep.stats.cache_hits.values())
    out[controller] = [hashlib.sha1(rows.tobytes()).hexdigest(), hits]
print(json.dumps(out))
"""


def _run(env):
    p = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, cwd=REPO,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_the_same_run_gives_the_same_samples_compiled_fresh_and_loaded_from_the_cache(tmp_path):
    env = dict(os.environ, MAGLEVD_KERNEL_CACHE_BASE=str(tmp_path / "cache"), PYTHONPATH=REPO)
    env.pop("NUMBA_CACHE_DIR", None)
    fresh = _run(env)
    cached = _run(env)
    for controller in ("none",):
        assert fresh[controller][1] == 0, "the first process should have compiled"
        assert cached[controller][1] > 0, "the second process should have loaded the kernels from the cache"
        assert fresh[controller][0] == cached[controller][0], controller
