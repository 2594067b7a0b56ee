"""The plant's noise source (sim_plant.rng): the ziggurat's normal samples are
normal, reproducible per seed, and the same compiled and in plain Python."""
import numpy as np
import pytest
from numba import njit
from scipy import stats

from sim_plant.rng import ZIGGURAT_R, gaussian, gaussian_pair, new_rng


@njit
def _draw(state, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = gaussian(state)
    return out


def test_samples_are_standard_normal():
    x = _draw(new_rng(2026), 400_000)
    assert abs(x.mean()) < 0.01 and abs(x.std() - 1.0) < 0.01
    assert abs(stats.skew(x)) < 0.02 and abs(stats.kurtosis(x)) < 0.05
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # the tail beyond the ziggurat's base layer is drawn separately: its share must be right
    tail = np.mean(np.abs(x) > ZIGGURAT_R)
    assert tail == pytest.approx(2 * stats.norm.sf(ZIGGURAT_R), rel=0.25)
    # and so is each layer's wedge: the histogram follows the density everywhere
    counts, edges = np.histogram(x, bins=60, range=(-4.0, 4.0))
    expected = len(x) * np.diff(stats.norm.cdf(edges))
    keep = expected > 50
    assert stats.chisquare(counts[keep], expected[keep] * counts[keep].sum() / expected[keep].sum()).pvalue > 1e-4


def test_a_seed_gives_the_same_samples_and_successive_ones_are_uncorrelated():
    a, b = _draw(new_rng(7), 100_000), _draw(new_rng(7), 100_000)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _draw(new_rng(8), 100_000))
    assert abs(np.corrcoef(a[:-1], a[1:])[0, 1]) < 0.01


def test_compiled_and_plain_python_give_the_same_samples():
    plain = new_rng(11)
    expected = [gaussian.py_func(plain) for _ in range(2000)]
    assert np.array_equal(_draw(new_rng(11), 2000), expected)
    s1, s2 = new_rng(3), new_rng(3)
    assert gaussian_pair(s1) == gaussian_pair.py_func(s2)
