"""PID: Table 2's gains, a hand-computed command, presets."""

import numpy as np
import pytest

from hydromj.controllers import make_controller
from hydromj.controllers.pid import PID
from hydromj.measurements import Measurements, Reference
from hydromj.params import PlantConfig
from hydromj.controllers.nominal import NominalModel


NOM = NominalModel.from_config(PlantConfig())


def meas(q, qd):
    return Measurements(0.0, np.asarray(q, float), np.asarray(qd, float), np.full(3, 50e5), np.full(3, 50e5))


def test_hand_computed_commands():
    c = make_controller("pid", NOM, 0.01, preset="paper")
    kp, ki, kd = np.array([60, 24, 15.0]), np.array([32, 10, 8.0]), np.array([0.4, 0.2, 0.1])
    ref = Reference(np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, -0.5]), np.zeros(3))
    m = meas([0.0, 0.25, 0.3], [0.1, 0.1, 0.0])
    e = np.array([0.1, -0.05, 0.0])
    de = np.array([0.4, -0.1, -0.5])
    np.testing.assert_allclose(c.step(0.0, ref, m), kp * e + kd * de)       # integral starts at 0
    np.testing.assert_allclose(c.step(0.01, ref, m), kp * e + ki * e * 0.01 + kd * de)
    c.reset()
    np.testing.assert_allclose(c.step(0.0, ref, m), kp * e + kd * de)


def test_tuned_feedforward_is_the_flow_for_the_reference_velocity():
    """u_ff solves eq 9 for zero force rate: F1 qd_d + F2 u_ff = 0, F2 at the sign of the flow."""
    c = make_controller("pid", NOM, 0.01)
    assert c.preset == "tuned-10ms"
    ref = Reference(np.array([0.1, 0.2, 0.9]), np.array([0.3, -0.2, 0.1]), np.zeros(3))
    m = meas(ref.position, ref.velocity)          # on the reference: only the feed-forward acts
    u = c.step(0.0, ref, m)
    q = m.joint_positions
    f1 = np.diag(NOM.force_velocity_gain(q))
    f2 = NOM.force_valve_gain(q, m.head_pressures, m.rod_pressures, np.sign(u))
    np.testing.assert_allclose(f1 * ref.velocity + f2 * u, 0.0, atol=1e-6 * np.abs(f2 * u).max())
    np.testing.assert_allclose(c.signals()["feedforward"], u)


def test_integral_holds_while_the_command_is_at_the_limit():
    """Conditional integration: no wind-up against u_max, integration resumes once inside it."""
    c = make_controller("pid", NOM, 0.01, preset="paper", u_max=1.0)
    ref = Reference(np.array([0.5, 0.0, 0.0]), np.zeros(3), np.zeros(3))
    far = meas([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])       # 0.5 rad error on joint 1: 30 V asked
    for k in range(50):
        u = c.step(0.01 * k, ref, far)
        assert abs(u[0]) <= 1.0
    assert c.integral[0] == 0.0                         # never integrated while pushing the limit
    near = meas([0.5 - 1e-3, 0.0, 0.0], [0.0, 0.0, 0.0])
    c.step(0.5, ref, near)
    assert c.integral[0] == pytest.approx(1e-3 * 0.01)


def test_valve_limit_of_the_rig_reaches_the_command_limit():
    nom = NominalModel.from_config(PlantConfig().replace(**{"hydraulics.valve_limit": 5.0}))
    c = make_controller("pid", nom, 0.01)
    ref = Reference(np.array([0.5, 0.5, 0.5]), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(np.abs(c.step(0.0, ref, meas([0, 0, 0], [0, 0, 0]))), 5.0)


@pytest.mark.parametrize("dt", [1e-4, 1e-2])
def test_tuned_is_the_default_and_paper_is_table2(dt):
    c = make_controller("pid", NOM, dt)
    assert c.preset == ("tuned-1e-4" if dt < 1e-3 else "tuned-10ms")
    np.testing.assert_allclose(PID.PRESETS["paper"]["kp"], [60, 24, 15])
    np.testing.assert_allclose(PID.PRESETS["paper"]["ki"], [32, 10, 8])
    np.testing.assert_allclose(PID.PRESETS["paper"]["kd"], [0.4, 0.2, 0.1])


def test_unknown_gain_rejected():
    with pytest.raises(ValueError, match="unknown parameter"):
        make_controller("pid", NOM, 0.01, kq=1.0)
