"""hydromj.controllers.nominal: M0, C0, G0 (Appendix A), h, J (Appendix B), F1, F2 (eq 9), checked from first principles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydromj import NominalModel, PlantConfig
from hydromj.physics import hydraulics
from hydromj.controllers.nominal import (cylinder_jacobian, cylinder_jacobian_rate, cylinder_position,
                             hydraulic_natural_frequencies, linkage_length, theta3_from_cylinder)
from physics_helpers import LIGHT, make_plant

CFG = PlantConfig()
NOM = NominalModel.from_config(CFG)
A = CFG.arm
H = CFG.hydraulics


def random_states(n=60, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.array([rng.uniform(-1.5, 1.5), rng.choice([-1, 1]) * rng.uniform(0.2, 1.4), rng.uniform(0.2, 2.8)])
        yield q, rng.normal(scale=1.5, size=3)


def positions(q):
    """Cartesian positions of the point masses m2 and m3 (Appendix A conventions)."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    r2, z2 = A.l2 * math.sin(q[1]), A.l1 + A.l2 * math.cos(q[1])
    r3, z3 = r2 + A.l3 * math.sin(q[1] + q[2]), z2 + A.l3 * math.cos(q[1] + q[2])
    return np.array([r2 * c1, r2 * s1, z2]), np.array([r3 * c1, r3 * s1, z3])


def jacobians(q, h=1e-6):
    jac2, jac3 = np.zeros((3, 3)), np.zeros((3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        p2a, p3a = positions(q + e)
        p2b, p3b = positions(q - e)
        jac2[:, i], jac3[:, i] = (p2a - p2b) / (2 * h), (p3a - p3b) / (2 * h)
    return jac2, jac3


def test_mass_matrix_is_the_point_mass_lagrangian():
    _, m2, m3 = A.link_masses
    for q, _ in random_states(20):
        j2, j3 = jacobians(q)
        expected = m2 * j2.T @ j2 + m3 * j3.T @ j3
        np.testing.assert_allclose(NOM.mass_matrix(q), expected, rtol=1e-7, atol=1e-8)


def test_gravity_is_the_gradient_of_the_potential():
    _, m2, m3 = A.link_masses

    def potential(q):
        p2, p3 = positions(q)
        return A.gravity * (m2 * p2[2] + m3 * p3[2])

    for q, _ in random_states(20, seed=1):
        grad = np.array([(potential(q + e) - potential(q - e)) / 2e-6 for e in np.eye(3) * 1e-6])
        np.testing.assert_allclose(NOM.gravity(q), grad, rtol=1e-6, atol=1e-7)


def test_mdot_minus_2c_is_skew_symmetric():
    """N = Mdot0 - 2 C0 with Mdot0 by central differences of M0 along qdot (not mass_matrix_rate)."""
    for q, qd in random_states():
        h = 1e-6
        mdot = (NOM.mass_matrix(q + h * qd) - NOM.mass_matrix(q - h * qd)) / (2 * h)
        n = mdot - 2 * NOM.coriolis_matrix(q, qd)
        scale = np.abs(mdot).max() + 1e-12
        assert np.abs(n + n.T).max() < 1e-7 * scale + 1e-9
        x = np.random.default_rng(7).normal(size=3)
        assert abs(x @ n @ x) < 1e-7 * scale * (x @ x) + 1e-9


def test_coriolis_vector_is_the_lagrangian_one():
    """C0 qd = Mdot qd - 1/2 d/dq (qd^T M qd) (skew symmetry alone does not pin C0 down)."""
    for q, qd in random_states(seed=2):
        h = 1e-6
        mdot = (NOM.mass_matrix(q + h * qd) - NOM.mass_matrix(q - h * qd)) / (2 * h)
        grad_ke = np.array([(qd @ NOM.mass_matrix(q + e) @ qd - qd @ NOM.mass_matrix(q - e) @ qd) / (2 * h)
                            for e in np.eye(3) * h])
        expected = mdot @ qd - 0.5 * grad_ke
        got = NOM.coriolis_matrix(q, qd) @ qd
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7 * (1 + np.abs(expected).max()))


def test_mass_matrix_rate_and_forward_dynamics():
    for q, qd in random_states(10, seed=3):
        h = 1e-6
        mdot = (NOM.mass_matrix(q + h * qd) - NOM.mass_matrix(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(NOM.mass_matrix_rate(q, qd), mdot, rtol=1e-6, atol=1e-8)
        tau = np.array([3.0, -40.0, 10.0])
        qdd = NOM.forward_dynamics(q, qd, tau)
        lhs = NOM.mass_matrix(q) @ qdd + NOM.coriolis_matrix(q, qd) @ qd + NOM.gravity(q)
        np.testing.assert_allclose(lhs, tau, rtol=1e-10, atol=1e-9)
        assert np.all(np.linalg.eigvalsh(NOM.mass_matrix(q)) > 0)


# ----------------------------------------------------------------------------- actuator kinematics


def test_cylinder_linkage_eq_a5_and_its_jacobian():
    th = np.radians(np.linspace(5, 175, 60))
    for t in th:
        # law of cosines on the triangle (barrel hinge, joint 3, rod pin): the angle at joint 3 is pi - theta3
        L = math.sqrt(A.d1**2 + A.d2**2 - 2 * A.d1 * A.d2 * math.cos(math.pi - t))
        assert linkage_length(t, A.d1, A.d2) == pytest.approx(L, rel=1e-14)
        assert cylinder_position(t, A.d0, A.d1, A.d2) == pytest.approx(A.d0 - L, rel=1e-14)  # eq A5
        h = 1e-7
        fd = (cylinder_position(t + h, A.d0, A.d1, A.d2) - cylinder_position(t - h, A.d0, A.d1, A.d2)) / (2 * h)
        assert cylinder_jacobian(t, A.d1, A.d2) == pytest.approx(fd, rel=1e-7)
        # A3 as printed: d1 d2 sin(pi - theta3) / L
        assert cylinder_jacobian(t, A.d1, A.d2) == pytest.approx(A.d1 * A.d2 * math.sin(math.pi - t) / L, rel=1e-12)
        fd_rate = (cylinder_jacobian(t + h, A.d1, A.d2) - cylinder_jacobian(t - h, A.d1, A.d2)) / (2 * h) * 0.7
        assert cylinder_jacobian_rate(t, 0.7, A.d1, A.d2) == pytest.approx(fd_rate, rel=1e-6, abs=1e-10)
        x = cylinder_position(t, A.d0, A.d1, A.d2)
        assert theta3_from_cylinder(x, A.d0, A.d1, A.d2) == pytest.approx(t, abs=1e-9)


def test_actuator_map_and_torque():
    q = np.array([0.2, -0.4, 1.1])
    qd = np.array([0.1, 0.2, -0.3])
    np.testing.assert_allclose(NOM.actuator_positions(q), [0.2, -0.4, cylinder_position(1.1, A.d0, A.d1, A.d2)])
    J = NOM.actuator_jacobian(q)
    h = 1e-7
    fd = (NOM.actuator_positions(q + h * qd) - NOM.actuator_positions(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(J @ qd, fd, rtol=1e-7)
    np.testing.assert_allclose(NOM.actuator_jacobian_rate(q, qd),
                               (NOM.actuator_jacobian(q + h * qd) - NOM.actuator_jacobian(q - h * qd)) / (2 * h),
                               rtol=1e-6, atol=1e-10)
    p1, p2 = np.array([50e5, 40e5, 30e5]), np.array([45e5, 42e5, 60e5])
    f = np.array(H.head_area) * p1 - np.array(H.rod_area) * p2
    np.testing.assert_allclose(NOM.joint_torques(q, p1, p2), J @ f)
    np.testing.assert_allclose(NOM.actuator_forces(p1, p2), hydraulics.actuator_forces(p1, p2, H))


# ----------------------------------------------------------------------------- eq 9


def test_f1_f2_are_the_force_rates_of_eqs_5_to_7():
    """d/dt (A1 P1 - A2 P2) = F1 qd + F2 u with leakage off, checked against the chamber rates."""
    q = np.array([0.1, 0.3, 0.9])
    qd = np.array([0.2, -0.1, 0.4])
    p1, p2 = np.array([55e5, 40e5, 30e5]), np.array([45e5, 60e5, 50e5])
    xa, J = NOM.actuator_positions(q), NOM.actuator_jacobian(q)
    for u in (np.array([2.0, -3.0, 0.5]), np.array([-1.0, 4.0, -0.2])):
        d1, d2 = hydraulics.pressure_rates(xa, J @ qd, p1, p2, u, H, leakage=False)
        force_rate = np.array(H.head_area) * d1 - np.array(H.rod_area) * d2
        expected = NOM.force_velocity_gain(q) @ qd + NOM.force_valve_gain(q, p1, p2, np.sign(u)) * u
        np.testing.assert_allclose(force_rate, expected, rtol=1e-9)


def test_f2_is_floored_not_zero():
    q = np.array([0.0, 0.3, 0.8])
    f2 = NOM.force_valve_gain(q, np.full(3, H.supply_pressure + 1e5), np.full(3, H.tank_pressure - 1e5), np.ones(3))
    # both square roots are of negative drops (taken as 0): F2 is the Remark 1 floor, 1e-3 of the
    # gain at full drop, k1 kq1 + k2 kq2 times sqrt(Ps - Pr)
    x = NOM.actuator_positions(q)
    a1, a2 = np.asarray(H.head_area), np.asarray(H.rod_area)
    k1 = H.bulk_modulus * a1 / (np.asarray(H.head_volume0) + a1 * x)
    k2 = H.bulk_modulus * a2 / (np.asarray(H.rod_volume0) - a2 * x)
    floor = 1e-3 * (k1 * np.asarray(H.flow_gain_head) + k2 * np.asarray(H.flow_gain_rod)) * math.sqrt(
        H.supply_pressure - H.tank_pressure)
    np.testing.assert_allclose(f2, floor, rtol=1e-12)


# ----------------------------------------------------------------------------- natural frequencies


def test_hydraulic_natural_frequencies_definition():
    q = np.array([0.1, 0.3, 0.8])
    jac, m = NOM.actuator_jacobian(q), NOM.mass_matrix(q)
    inv_mass = jac @ np.linalg.inv(m) @ jac.T
    k = hydraulics.hydraulic_stiffness(NOM.actuator_positions(q), H)
    np.testing.assert_allclose(hydraulic_natural_frequencies(NOM, q) ** 2, k * np.diag(inv_mass), rtol=1e-12)
    # joint 1 is inertially decoupled in M0, so its formula is exact: omega^2 = k1 / m11
    assert hydraulic_natural_frequencies(NOM, q)[0] ** 2 == pytest.approx(k[0] / m[0, 0], rel=1e-12)


def test_joint1_oscillates_at_the_predicted_frequency_in_the_plant():
    """Kick joint 1 of the light-linkage plant (valves closed, no leakage, no friction) and time the zero crossings."""
    plant = make_plant(light=LIGHT, **{"friction.enabled": False, "leakage.enabled": False})
    q0 = np.array([0.0, 0.3, 0.8])
    plant.reset(q0=q0, qd0=(0.05, 0.0, 0.0))
    n = 2000
    v = np.empty(n)
    for k in range(n):
        plant.step(1)
        v[k] = plant.joint_velocities[0]
    crossings = np.nonzero(np.diff(np.sign(v)) != 0)[0]
    # linear interpolation of the crossing times
    t = (crossings + v[crossings] / (v[crossings] - v[crossings + 1])) * 1e-4
    period = 2 * np.mean(np.diff(t))
    omega = hydraulic_natural_frequencies(NOM, q0)[0]
    # symplectic Euler runs fast by about (omega dt)^2 / 24 (0.15 % here)
    assert 2 * math.pi / period == pytest.approx(omega, rel=5e-3)


def test_mismatch_scales_what_the_controllers_believe():
    """config.mismatch builds the nominal model from scaled plant parameters; default is exact."""
    from hydromj.params import PlantConfig

    exact = NominalModel.from_config(PlantConfig())
    assert exact.arm == PlantConfig().arm and exact.hydraulics == PlantConfig().hydraulics
    cfg = PlantConfig().replace(**{"mismatch.link_mass_scale": [1.0, 1.2, 0.8], "mismatch.bulk_modulus_scale": 0.9,
                                   "mismatch.flow_gain_scale": [1.0, 1.1, 0.5]})
    nom = NominalModel.from_config(cfg)
    assert nom.arm.link_masses == pytest.approx((5.0, 6.0, 4.0))
    assert nom.hydraulics.bulk_modulus == pytest.approx(0.9 * 1.25e9)
    assert nom.hydraulics.flow_gain_head == pytest.approx((2.16e-8, 1.1 * 2.16e-8, 0.5 * 3.5e-8))
    assert nom.hydraulics.flow_gain_rod == pytest.approx((2.16e-8, 1.1 * 2.16e-8, 0.5 * 3.5e-8))
    q = np.array([0.2, 0.6, 0.9])
    # m33 = m3 l3^2 scales with m3 alone
    assert nom.mass_matrix(q)[2, 2] == pytest.approx(0.8 * exact.mass_matrix(q)[2, 2])

