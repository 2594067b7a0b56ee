import os
import subprocess
import sys

import numpy as np
import pytest

from hal.backends import make_card
from maglevd.config.loader import defaults
from maglevd.rt.wiring import make_loop

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_rows(config, n_samples, first_seq=0, loop=None):
    """Run the lockstep cycle for n samples; returns (rows, loop)."""
    if loop is None:
        card = make_card(config)
        card.open()
        loop = make_loop(config, card)
    rows = np.zeros((n_samples, loop.layout.width))
    loop.entry.run_lockstep(loop.card.device, loop.io, loop.ctrl, loop.safety, loop.buf, loop.rate_hz, first_seq, rows)
    return rows, loop


def maglevd(*args, timeout=120, **kw):
    """Run the real CLI in a subprocess."""
    return subprocess.run([sys.executable, "-m", "maglevd.cli", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=kw.pop("cwd", REPO), **kw)


@pytest.fixture
def config():
    return defaults()
