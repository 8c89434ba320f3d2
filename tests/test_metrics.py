"""hydromj.sim.metrics: the 'after the first second' window, exactly."""

import numpy as np
import pytest

from hydromj.sim.metrics import TRANSIENT_S, run_metrics


def spike_at(k_spike: int, n: int = 201, dt: float = 0.01):
    """A 3 deg error on joint 1 at instant k_spike alone (t = k dt), nothing else."""
    t = np.arange(n) * dt
    err = np.zeros((n, 3))
    err[k_spike, 0] = np.deg2rad(3.0)
    z = np.zeros((n, 3))
    return run_metrics(t, err, z, z)


def test_the_window_starts_at_one_second_inclusive():
    """t = 1 s is in the window, t = 0.99 s is not (a window off by one instant either way fails)."""
    assert 100 * 0.01 == TRANSIENT_S  # the instant k = 100 is exactly 1 s
    assert spike_at(100)["max_error_after_1s_deg"][0] == pytest.approx(3.0)
    assert spike_at(99)["max_error_after_1s_deg"][0] == 0.0
    assert spike_at(99)["rms_error_deg"][0] > 0.0  # the whole-run figure still sees it
    m = spike_at(100)
    assert m["rms_error_after_1s_deg"][0] == pytest.approx(3.0 / np.sqrt(101))  # 101 instants from 1 s to 2 s
