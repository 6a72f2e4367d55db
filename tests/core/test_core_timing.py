"""Period-error histogram of a periodic loop (core/timing.py)."""

import random

import numpy as np
import pytest

from nnref.core.timing import PeriodErrors


def test_percentiles_match_numpy_within_one_bin():
    """p50/p99 are upper bin edges: never below the exact value, at most one bin above."""
    rng = random.Random(4)
    errors = [abs(rng.gauss(0.0, 3e-4)) for _ in range(5000)] + [0.02, 0.03]
    stats = PeriodErrors(bin_width=1e-5, limit=0.1)
    for e in errors:
        stats.add(-e if rng.random() < 0.5 else e)  # the sign does not matter
    assert stats.count == len(errors) and stats.max == max(errors)
    for q in (50.0, 99.0, 100.0):
        exact = float(np.percentile(errors, q, method='inverted_cdf'))
        assert exact <= stats.percentile(q) <= exact + 1e-5 + 1e-12, q


def test_overflow_bin_keeps_the_exact_maximum():
    """Errors above the histogram's limit still count, and the maximum stays exact."""
    stats = PeriodErrors(bin_width=1e-3, limit=0.01)
    for e in (0.5, 0.2, 0.001):
        stats.add(e)
    assert stats.percentile(99.0) == 0.5 and stats.max == 0.5
    assert stats.percentile(10.0) == 0.002  # upper edge of the bin holding 0.001


def test_empty_and_invalid():
    """No cycle yet reads 0; bad arguments are errors."""
    assert PeriodErrors().percentile(99.0) == 0.0
    with pytest.raises(ValueError):
        PeriodErrors(bin_width=0.0)
    with pytest.raises(ValueError):
        PeriodErrors().percentile(101.0)
