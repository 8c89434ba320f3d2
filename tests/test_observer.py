"""The measurement filter: exact on exact signals, noise reduced as its bandwidth says, on only behind real sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydromj import PlantConfig
from hydromj.controllers import controller_class
from hydromj.controllers.nominal import NominalModel
from hydromj.controllers.observer import MeasurementFilter, filter_for
from hydromj.measurements import Measurements
from hydromj.params import SensorParams

DT = 0.01


def _meas(t, q, qd, p1=None, p2=None):
    p1 = np.full(3, 50e5) if p1 is None else p1
    p2 = np.full(3, 40e5) if p2 is None else p2
    return Measurements(t, np.asarray(q, float), np.asarray(qd, float), p1, p2)


def test_a_uniformly_accelerated_motion_is_followed_exactly():
    """The trapezoid of exact velocities is the exact displacement of a constant acceleration: the
    estimate equals the true position on every step, whatever the bandwidth."""
    f = MeasurementFilter(DT, 0.25, 10.0)
    a, v0 = np.array([0.5, -1.0, 2.0]), np.array([0.1, 0.2, -0.3])
    for k in range(200):
        t = k * DT
        q, qd = v0 * t + 0.5 * a * t * t, v0 + a * t
        est = f.update(_meas(t, q, qd))
        np.testing.assert_allclose(est.joint_positions, q, rtol=0, atol=1e-12)


def test_quantisation_noise_is_reduced_by_the_first_order_factor():
    """Encoder counts of a moving joint: the estimate's error RMS is below the white-noise figure
    q/sqrt(12) sqrt(L/(2-L)) (a steady motion's count error is a sawtooth, mostly above the bandwidth)."""
    res, hz = 0.0015, 0.25
    f = MeasurementFilter(DT, hz, 10.0)
    qd = np.array([0.37, -0.21, 0.53])
    err = []
    for k in range(20000):
        t = k * DT
        q = qd * t
        est = f.update(_meas(t, np.round(q / res) * res, qd))
        if k > 2000:
            err.append(est.joint_positions - q)
    rms = np.sqrt(np.mean(np.square(err), axis=0))
    gain = 1 - math.exp(-2 * math.pi * hz * DT)
    expected = res / math.sqrt(12) * math.sqrt(gain / (2 - gain))
    assert np.all(rms < 1.3 * expected) and np.all(rms > 0)
    assert np.all(rms < 0.2 * res / math.sqrt(12))


def test_the_count_interval_keeps_the_estimate_in_the_count_and_off_the_sawtooth():
    """Joints 1-2 projected onto the encoder count's interval, joint 3 with the first-order correction,
    the same motion on all three (a sinusoid, exact velocity samples): the projected estimate lies in its
    count's interval at every sample (what the count says), its error is under a third of the first-order
    filter's, and joint 3's estimate is bit for bit the plain filter's."""
    res, hz = 0.0015, 0.25
    f = MeasurementFilter(DT, hz, 10.0, count_interval=(res, res, -1.0), dwell_hz=0.02)
    plain = MeasurementFilter(DT, hz, 10.0)
    err = []
    for k in range(6000):
        t = k * DT
        q = np.full(3, 0.5 * math.sin(1.3 * t) + 0.1)
        qd = np.full(3, 0.65 * math.cos(1.3 * t))
        enc = np.round(q / res) * res
        est = f.update(_meas(t, enc, qd)).joint_positions
        assert np.all(np.abs(est[:2] - enc[:2]) <= res / 2 * (1 + 1e-12)), (t, est - enc)
        assert est[2] == plain.update(_meas(t, enc, qd)).joint_positions[2]
        if k > 1000:
            err.append(est - q)
    rms = np.sqrt(np.mean(np.square(err), axis=0))
    assert np.all(rms[:2] < rms[2] / 3), rms  # 0.22 of it: the trapezoid's drift, held by the counts' edges


def test_pressure_noise_is_low_passed():
    f = MeasurementFilter(DT, 0.25, 10.0)
    rng = np.random.default_rng(2)
    out = []
    for k in range(5000):
        n = rng.normal(0, 1e4, 6)
        est = f.update(_meas(k * DT, np.zeros(3), np.zeros(3), 50e5 + n[:3], 40e5 + n[3:]))
        out.append(est.head_pressures - 50e5)
    a = 1 - math.exp(-2 * math.pi * 10.0 * DT)
    np.testing.assert_allclose(np.std(out[100:], axis=0), 1e4 * math.sqrt(a / (2 - a)), rtol=0.1)


def test_the_filter_is_on_only_behind_real_sensors_and_in_presets_that_ask_for_it():
    params = {"estimator": 1.0, "estimator_position_hz": 0.25, "estimator_pressure_hz": 10.0}
    assert filter_for(SensorParams(), DT, params) is None
    assert filter_for(SensorParams(encoder_resolution=0.0015), DT, params) is not None
    assert filter_for(SensorParams(encoder_resolution=0.0015), DT, dict(params, estimator=0.0)) is None
    cfg = PlantConfig().replace(**{"sensors.encoder_resolution": 0.0015})
    nominal = NominalModel.from_config(cfg)
    for name in ("pid", "bsmc", "absmc"):
        assert controller_class(name)(nominal, DT).estimator is not None
        # the count interval on joints 1-2 at the data sheet's resolution; joint 3's path unchanged
        estimator = controller_class(name)(nominal, DT).estimator
        assert estimator.count_interval.tolist() == [True, True, False]
        np.testing.assert_array_equal(estimator.half_count, [0.00075, 0.00075, 0.0])
        assert controller_class(name)(nominal, DT, preset="paper").estimator is None
        assert controller_class(name)(NominalModel.from_config(PlantConfig()), DT).estimator is None


def test_bad_bandwidths_are_refused():
    with pytest.raises(ValueError):
        MeasurementFilter(DT, 0.0, 10.0)
