"""hydromj.cli.bench: what the timing script divides by (its timings themselves are printed, never asserted)."""

from __future__ import annotations

from hydromj.cli.bench import Baseline


def test_the_baseline_is_the_fastest_measurement_so_far():
    """A new user's try: a baseline measured while other processes ran read a full run as 0.77x bare stepping;
    each call measures again and the fastest measurement of the process is the one divided by."""
    measurements = iter([3.0e-6, 1.0e-6, 2.0e-6])
    baseline = Baseline(lambda: next(measurements))
    assert [baseline(), baseline(), baseline()] == [3.0e-6, 1.0e-6, 1.0e-6]
    assert baseline.measured == [3.0e-6, 1.0e-6, 2.0e-6]
