"""Period-error histogram of a periodic loop (core/timing.py)."""

import random

import numpy as np
import pytest

from nnref.core.timing import PeriodErrors, ReferenceTiming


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


def test_reference_timing_latency_and_age():
    """Latency: arrival after the sensors of its step; age: first use after them (ms)."""
    timing = ReferenceTiming(keep=4)
    for k in range(10):
        t = 0.005 * k
        timing.sensors(k, t)
        timing.sensors(k, t + 0.004)       # a re-published step: its first arrival counts
        timing.reference(k, t + 0.001)     # 1 ms after the sensors of step k
        timing.reference(k, t + 0.003)     # the same reference again: not a sample
        timing.used(k, t + 0.005 + 0.0002)  # first used at the next step
    timing.used(2, 1.0)  # step 2's sensor arrival is forgotten (keep = 4): no sample
    m = timing.measurements()
    assert m['reference_latency_samples'] == 10 and m['reference_age_samples'] == 10
    assert 1.0 <= m['reference_latency_p50_ms'] <= 1.0 + 0.01 + 1e-9
    assert 5.2 <= m['reference_age_p99_ms'] <= 5.2 + 0.01 + 1e-9
    assert abs(m['reference_age_max_ms'] - 5.2) < 1e-9


def test_reference_timing_restarted_plant_starts_over():
    """Steps jumping back (a new plant run) forget the old run's arrivals."""
    timing = ReferenceTiming()
    for k in range(50):
        timing.sensors(k, float(k))
    timing.sensors(0, 100.0)
    timing.reference(0, 100.002)
    timing.reference(30, 100.003)  # step 30 of the old run: forgotten
    assert timing.latency.count == 1 and abs(timing.latency.max - 0.002) < 1e-9
    with pytest.raises(ValueError):
        ReferenceTiming(keep=0)
