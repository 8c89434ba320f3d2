"""The scorecard's response metrics on signals whose answer is known by construction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lsim

from hydromj.analysis.response import (bandwidth, disturbance_response, frequency_response, phase_lag_deg,
                                       settling_time, step_response)
from hydromj.scenarios import Chirp


def test_first_order_step_response():
    """y = 1 - exp(-t/tau): rise time tau ln 9, no overshoot, 2 % settling tau ln 50."""
    tau, dt = 0.2, 1e-4
    t = np.arange(0, 3, dt)
    y = np.where(t >= 0.5, 1 - np.exp(-(t - 0.5) / tau), 0.0)
    m = step_response(t, 2.0 + 3.0 * y, 0.5, 2.0, 5.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9), abs=2 * dt)
    assert m["overshoot_pct"] == 0.0
    assert m["settling_time_s"] == pytest.approx(tau * math.log(50), abs=2 * dt)


def test_second_order_overshoot():
    """An underdamped second-order step: overshoot exp(-zeta pi / sqrt(1 - zeta^2))."""
    zeta, wn = 0.3, 10.0
    t = np.linspace(0, 5, 50001)
    _, y, _ = lsim(([wn ** 2], [1, 2 * zeta * wn, wn ** 2]), np.ones_like(t), t)
    m = step_response(t, -y, 0.0, 0.0, -1.0)  # a step down works the same
    assert m["overshoot_pct"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-3)


def test_settling_that_never_happens_is_nan():
    t = np.linspace(0, 1, 11)
    assert math.isnan(settling_time(t, np.ones(11), 0.5))
    assert settling_time(t, np.zeros(11), 0.5) == 0.0


def test_disturbance_peak_and_recovery():
    """A deviation 0.3 t exp(-t/0.1) after t0 = 1: peak 0.3 * 0.1 / e at 0.1 s; back below 10 % of it later."""
    t = np.arange(0, 3, 1e-4)
    s = np.maximum(t - 1.0, 0)
    e = 0.01 + 0.3 * s * np.exp(-s / 0.1)
    m = disturbance_response(t, e, 1.0)
    assert m["peak_deviation"] == pytest.approx(0.3 * 0.1 / math.e, rel=1e-6)
    # solve s exp(-s / 0.1) = 0.1 * peak / 0.3 on the falling side
    from scipy.optimize import brentq

    s_rec = brentq(lambda x: x * math.exp(-x / 0.1) - 0.1 * 0.1 / math.e, 0.1, 2.0)
    assert m["recovery_time_s"] == pytest.approx(s_rec, abs=2e-4)


def test_phase_of_a_sinusoid_of_known_phase():
    t = np.arange(0, 10, 0.01)  # whole periods of 1 Hz
    r = np.sin(2 * np.pi * t)
    y = 0.6 * np.sin(2 * np.pi * t - 0.4) + 0.3
    h = frequency_response(t, r, y, [1.0])[0]
    assert abs(h) == pytest.approx(0.6, rel=1e-9)
    assert phase_lag_deg(h) == pytest.approx(math.degrees(0.4), rel=1e-9)


def test_first_order_bandwidth_and_lag_from_a_chirp():
    """A first-order lag 1/(tau s + 1) driven by the benchmark's kind of chirp: -3 dB at 1/(2 pi tau), lag at
    1 Hz atan(2 pi tau)."""
    tau, dt = 0.05, 0.01
    chirp = Chirp(0.2, 10.0, 20.0, 0.01, start_time=1.0)
    t = np.arange(0, 21.0 + 1e-9, dt)
    r = chirp(t).position[:, 0]
    _, y, _ = lsim(([1.0], [tau, 1.0]), r, t)
    f = np.geomspace(0.3, 9.0, 60)
    h = frequency_response(t, r, y, f)
    assert bandwidth(f, h) == pytest.approx(1 / (2 * math.pi * tau), rel=0.05)
    assert phase_lag_deg(frequency_response(t, r, y, [1.0])[0]) == pytest.approx(
        math.degrees(math.atan(2 * math.pi * tau)), abs=1.0)
    assert math.isnan(bandwidth(f, np.ones(len(f))))  # flat: above the highest frequency
