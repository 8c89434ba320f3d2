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


def test_the_error_split_at_the_reference_reversals():
    """A sinusoidal reference of period 10 s reverses at 2.5, 7.5, 12.5, 17.5 s; an error of 1 deg within
    [t_r - 0.05, t_r + 0.35] (inside the 0.5 s windows) and 0.1 deg elsewhere leaves 0.1 deg between the
    reversals, the windows hold the spikes, and the parts recompose the RMS after 1 s."""
    from hydromj.sim.metrics import reversal_split

    t = np.arange(0.0, 20.0, 0.01)
    velocity = np.cos(2 * np.pi * t / 10.0)
    reversals = np.array([2.5, 7.5, 12.5, 17.5])
    near = np.any((t[:, None] >= reversals - 0.05) & (t[:, None] <= reversals + 0.35), axis=1)  # within the windows
    e = np.where(near, 1.0, 0.1)
    err = np.deg2rad(np.column_stack([e, 2 * e, 0 * e]))
    z = np.zeros((len(t), 3))
    m = run_metrics(t, err, z, z, reference_velocity=np.column_stack([velocity, velocity, velocity]))
    late = t >= TRANSIENT_S
    spikes = near[late].mean()
    _, _, fraction = reversal_split(t, np.rad2deg(err), np.column_stack([velocity] * 3), late)
    np.testing.assert_allclose(fraction, 4 * 0.51 / 19.0, atol=3e-3)  # 0.5 s windows, both ends
    np.testing.assert_allclose(m["rms_error_between_reversals_deg"], [0.1, 0.2, 0.0], rtol=1e-12, atol=1e-15)
    share = np.sqrt(spikes + 0.01 * (fraction[0] - spikes))   # 1 deg on the spikes, 0.1 deg beside them
    np.testing.assert_allclose(m["rms_error_reversals_deg"], share * np.array([1.0, 2.0, 0.0]), rtol=1e-12)
    np.testing.assert_allclose(np.square(m["rms_error_after_1s_deg"]),
                               (1 - np.asarray(fraction)) * np.square(m["rms_error_between_reversals_deg"])
                               + np.square(m["rms_error_reversals_deg"]), rtol=1e-12)
    still = run_metrics(t, err, z, z, reference_velocity=z)     # a still reference has no reversal
    np.testing.assert_allclose(still["rms_error_between_reversals_deg"], still["rms_error_after_1s_deg"], rtol=1e-12)
    assert still["rms_error_reversals_deg"] == [0.0, 0.0, 0.0]
    assert np.isnan(run_metrics(t, err, z, z)["rms_error_reversals_deg"]).all()   # no reference velocity given
