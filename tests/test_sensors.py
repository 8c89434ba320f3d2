"""Encoder quantisation and seeded sensor noise."""

import numpy as np

from hydromj.measurements import Measurements
from hydromj.params import SensorParams
from hydromj.physics.sensors import Sensors


def true_measurements():
    return Measurements(0.0, np.array([0.1234567, -0.5, 1.0001]), np.array([0.2, 0.0, -0.1]),
                        np.full(3, 50e5), np.full(3, 40e5))


def test_ideal_sensors_pass_the_truth_through():
    m = true_measurements()
    assert Sensors(SensorParams(), np.random.default_rng(0)).read(m) is m


def test_encoder_rounds_to_counts():
    res = 2 * np.pi / 4096
    out = Sensors(SensorParams(encoder_resolution=res), np.random.default_rng(0)).read(true_measurements())
    counts = out.joint_positions / res
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert np.all(np.abs(out.joint_positions - true_measurements().joint_positions) <= res / 2 + 1e-15)
    assert np.array_equal(out.head_pressures, true_measurements().head_pressures)


def test_pressure_noise_statistics_and_seed():
    params = SensorParams(pressure_noise=1e4)
    s1, s2 = Sensors(params, np.random.default_rng(7)), Sensors(params, np.random.default_rng(7))
    samples = np.array([s1.read(true_measurements()).head_pressures for _ in range(4000)]) - 50e5
    assert abs(samples.std() - 1e4) < 5e2 and abs(samples.mean()) < 5e2
    again = np.array([s2.read(true_measurements()).head_pressures for _ in range(4000)]) - 50e5
    assert np.array_equal(samples, again)
