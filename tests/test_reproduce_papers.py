"""scripts/reproduce_papers.py's own logic (its figures come from the real
pipeline, which the other tests cover)."""
import importlib.util
import os

import pytest

from tests.conftest import REPO


def _script():
    spec = importlib.util.spec_from_file_location("reproduce_papers",
                                                  os.path.join(REPO, "scripts", "reproduce_papers.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("threshold", [0.3501, 0.3688, 0.3999])
def test_largest_within_finds_the_threshold_to_its_tolerance(threshold):
    """The bisection for the largest payload within 2x empty: between the sweep's
    payload that meets the target and the next that does not, it returns a
    payload that meets it, less than the tolerance below the true threshold, and
    asks only inside the bracket."""
    asked = []

    def within(m):
        asked.append(m)
        return m <= threshold
    found = _script().largest_within(within, 0.35, 0.40, 0.0025)
    assert found <= threshold < found + 0.0025
    assert all(0.35 < m < 0.40 for m in asked) and len(asked) <= 5
