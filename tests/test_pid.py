"""PID: Table 2's gains, a hand-computed command, presets."""

import numpy as np
import pytest

from hydromj.controllers import make_controller
from hydromj.controllers.pid import PID
from hydromj.measurements import Measurements, Reference
from hydromj.params import PlantConfig
from hydromj.nominal import NominalModel


NOM = NominalModel.from_config(PlantConfig())


def meas(q, qd):
    return Measurements(0.0, np.asarray(q, float), np.asarray(qd, float), np.full(3, 50e5), np.full(3, 50e5))


def test_hand_computed_commands():
    c = make_controller("pid", NOM, 0.01)
    kp, ki, kd = np.array([60, 24, 15.0]), np.array([32, 10, 8.0]), np.array([0.4, 0.2, 0.1])
    ref = Reference(np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, -0.5]), np.zeros(3))
    m = meas([0.0, 0.25, 0.3], [0.1, 0.1, 0.0])
    e = np.array([0.1, -0.05, 0.0])
    de = np.array([0.4, -0.1, -0.5])
    np.testing.assert_allclose(c.step(0.0, ref, m), kp * e + kd * de)       # integral starts at 0
    np.testing.assert_allclose(c.step(0.01, ref, m), kp * e + ki * e * 0.01 + kd * de)
    c.reset()
    np.testing.assert_allclose(c.step(0.0, ref, m), kp * e + kd * de)


@pytest.mark.parametrize("dt", [1e-4, 1e-2])
def test_paper_gains_are_the_default_at_both_rates(dt):
    c = make_controller("pid", NOM, dt)
    assert c.preset == "paper"
    for name in ("tuned-1e-4", "tuned-10ms"):   # same names as BSMC/ABSMC, same Table 2 gains
        assert PID.PRESETS[name] == PID.PRESETS["paper"]
    np.testing.assert_allclose(c.params["kp"], [60, 24, 15])


def test_unknown_gain_rejected():
    with pytest.raises(ValueError, match="unknown parameter"):
        make_controller("pid", NOM, 0.01, kq=1.0)
