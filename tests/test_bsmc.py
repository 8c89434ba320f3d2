"""BSMC against eqs 10-21 on hand-computed cases; the nominal kernels; presets; the paper preset."""

import dataclasses

import numpy as np
import pytest

from hydromj.controllers import make_controller
from hydromj.controllers.bsmc import BSMC
from hydromj.measurements import Measurements, Reference
from hydromj.controllers.nominal import nominal_terms
from hydromj.params import PlantConfig, SimParams
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate
from hydromj.controllers.nominal import NominalModel

CFG = PlantConfig()
NOM = NominalModel.from_config(CFG)


def state(k=0):
    q = np.array([0.1, 0.5, 0.9]) + 0.01 * k
    qd = np.array([0.2, -0.1, 0.3]) - 0.02 * k
    p1 = np.array([40e5, 45e5, 55e5]) + 1e4 * k
    p2 = np.array([35e5, 40e5, 30e5]) - 1e4 * k
    return Measurements(0.0, q, qd, p1, p2)


REF = Reference(np.array([0.12, 0.48, 0.95]), np.array([0.25, -0.05, 0.2]), np.array([0.5, -0.3, 0.1]))


def _p(p, key):
    return np.broadcast_to(np.asarray(p[key], dtype=float), (3,))


def expected_command(p, m, ref, dx3d, z3, z1=np.zeros(3), x3d_used=None):
    """Eqs 10, 11, 14, 15, 19, 21 (with the integral surface and its valve-channel form, the velocity weight kappa_v, the cross-term
    weight, the F2 floor and the command limit) with numpy and NominalModel, independently of the controller.

    ``x3d_used``: the command filter's output where the preset filters x3d (None: the raw x3d).
    Returns u, tau_d (of the x3d used), raw x3d, e3, s1, s2.
    """
    q, qd = m.joint_positions, m.joint_velocities
    lam1, lam2, lam_i = _p(p, "lam1"), _p(p, "lam2"), _p(p, "lam_i")
    e, de = q - ref.position, qd - ref.velocity
    s1 = de + lam1 * e + lam_i * z1
    x2s, dx2s = ref.velocity - lam1 * e - lam_i * z1, ref.acceleration - lam1 * de - lam_i * e
    tau = (NOM.coriolis_matrix(q, qd) @ x2s + NOM.gravity(q) + NOM.mass_matrix(q) @ dx2s
           - _p(p, "k1") * s1 - _p(p, "eta1") * np.tanh(s1 / _p(p, "psi1")))
    J = NOM.actuator_jacobian(q)
    x3d = np.linalg.solve(J, tau)
    used = x3d if x3d_used is None else x3d_used
    x3 = NOM.actuator_forces(m.head_pressures, m.rod_pressures)
    e3 = x3 - used
    s2 = e3 + lam2 * z3
    velocity = x2s + _p(p, "kappa_v") * s1
    v = (dx3d - NOM.force_velocity_gain(q) @ velocity - _p(p, "k2") * s2 - lam2 * e3
         - p["cross_term"] * J.T @ s1 - _p(p, "eta2") * np.tanh(s2 / _p(p, "psi2")))
    f2 = NOM.force_valve_gain(q, m.head_pressures, m.rod_pressures, np.sign(v))
    h, k1, k2 = CFG.hydraulics, *NOM.terms(q)[5:7]
    full = (k1 * np.asarray(h.flow_gain_head) + k2 * np.asarray(h.flow_gain_rod)) * np.sqrt(h.supply_pressure - h.tank_pressure)
    f2 = np.maximum(f2, _p(p, "f2_floor") * full)
    u = v / f2 - _p(p, "ki_valve") * z1
    # the leak feed-forward: the leak flow (eq 48) of the force the reference needs, at the pressures that
    # hold it with the drops shared equally by the valve's edges (P1 + P2 = Ps + Pr)
    force = np.linalg.solve(J, NOM.coriolis_matrix(q, qd) @ ref.velocity + NOM.gravity(q)
                            + NOM.mass_matrix(q) @ ref.acceleration)
    a1, a2 = np.asarray(h.head_area), np.asarray(h.rod_area)
    p1 = np.clip((force + a2 * (h.supply_pressure + h.tank_pressure)) / (a1 + a2), h.tank_pressure, h.supply_pressure)
    p2 = h.supply_pressure + h.tank_pressure - p1
    drain = (k1 + k2) * np.asarray(h.leakage_coeff) * (p1 - p2)
    u = u + _p(p, "leak_ff") * drain / NOM.force_valve_gain(q, p1, p2, np.sign(p1 - p2))
    u = np.clip(u, -_p(p, "u_max"), _p(p, "u_max"))
    return u, J @ used, x3d, e3, s1, s2


@pytest.mark.parametrize("preset", ["paper", "tuned-1e-4", "tuned-10ms"])
def test_hand_computed_first_and_second_step(preset):
    from hydromj.controllers.bsmc import command_filter

    dt = 1e-3
    # the leak-size estimator off (the nominal leak believed): from the second step it scales joint 3's
    # leak feed-forward by the flow balance it reads (tests/test_load_estimator.py tests it through the plant)
    c = make_controller("bsmc", NOM, dt, preset=preset, leak_scale_tau=0.0)
    p = BSMC.PRESETS[preset]
    filtered = np.all(_p(p, "x3d_filter_hz") > 0)
    m0, m1 = state(0), state(1)
    _, _, raw0, *_ = expected_command(p, m0, REF, np.zeros(3), np.zeros(3))
    u0, tau0, _, e30, s10, s20 = expected_command(p, m0, REF, np.zeros(3), np.zeros(3), x3d_used=raw0)
    np.testing.assert_allclose(c.step(0.0, REF, m0), u0, rtol=1e-10)
    sig = c.signals()
    np.testing.assert_allclose(sig["torque_desired"], tau0, rtol=1e-10)
    np.testing.assert_allclose(sig["force_desired"], raw0, rtol=1e-10)
    np.testing.assert_allclose(sig["s1"], s10, rtol=1e-10)
    np.testing.assert_allclose(sig["s2"], s20, rtol=1e-10)
    # second step: z3 and z1 are Euler sums of the first e3 and e; dx3d is the backward difference of
    # the raw x3d, or the command filter's rate (its state advanced from rest at the first x3d)
    z3, z1 = e30 * dt, (m0.joint_positions - REF.position) * dt
    if filtered:
        def advance(used, rate, raw):
            out_u, out_r = np.zeros(3), np.zeros(3)
            for j in range(3):
                phi, gamma = command_filter(float(_p(p, "x3d_filter_hz")[j]), dt)
                out_u[j], out_r[j] = phi @ np.array([used[j], rate[j]]) + gamma * raw[j]
            return out_u, out_r

        used1, rate1 = advance(raw0, np.zeros(3), raw0)   # started at rest on its input: still at rest
        u1, _, raw1, e31, *_ = expected_command(p, m1, REF, rate1, z3, z1, x3d_used=used1)
        np.testing.assert_allclose(c.step(dt, REF, m1), u1, rtol=1e-9)
        # third step: the filter has seen a new input, its rate is what dx3d now is
        used2, rate2 = advance(used1, rate1, raw1)
        assert np.all(np.abs(rate2) > 0)
        m2 = state(2)
        z3b, z1b = z3 + e31 * dt, z1 + (m1.joint_positions - REF.position) * dt
        u2, *_ = expected_command(p, m2, REF, rate2, z3b, z1b, x3d_used=used2)
        np.testing.assert_allclose(c.step(2 * dt, REF, m2), u2, rtol=1e-9)
        c.reset()
        np.testing.assert_allclose(c.step(0.0, REF, m0), u0, rtol=1e-10)
        return
    else:
        _, _, raw1, *_ = expected_command(p, m1, REF, np.zeros(3), z3, z1)
        u1, *_ = expected_command(p, m1, REF, (raw1 - raw0) / dt, z3, z1)
    np.testing.assert_allclose(c.step(dt, REF, m1), u1, rtol=1e-9)
    c.reset()
    np.testing.assert_allclose(c.step(0.0, REF, m0), u0, rtol=1e-10)


def test_command_filter_is_exact_for_a_held_input():
    """The ZOH discretisation equals solve_ivp of x'' = w^2 (u - x) - 2 w x' over one step."""
    from scipy.integrate import solve_ivp
    from hydromj.controllers.bsmc import command_filter

    hz, dt, u = 10.0, 0.01, 3.0
    phi, gamma = command_filter(hz, dt)
    w = 2 * np.pi * hz
    sol = solve_ivp(lambda t, y: [y[1], w * w * (u - y[0]) - 2 * w * y[1]], (0, dt), [1.0, -2.0],
                    rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(phi @ [1.0, -2.0] + gamma * u, sol.y[:, -1], rtol=1e-8)


def test_cross_term_carries_jacobian_transpose():
    """(21) as printed has -s1; the controller uses -J^T s1, which differs on joint 3 only."""
    c = make_controller("bsmc", NOM, 1e-3, preset="paper")
    m = state(0)
    u = c.step(0.0, REF, m)
    q = m.joint_positions
    J3 = NOM.actuator_jacobian(q)[2, 2]
    assert 0.0 < J3 < 0.05
    s1 = c.signals()["s1"]
    f2 = NOM.force_valve_gain(q, m.head_pressures, m.rod_pressures, np.sign(u))
    u_printed = u[2] + (J3 - 1.0) * s1[2] / f2[2]   # what "- s1" in place of "- J^T s1" would give
    assert abs(u_printed - u[2]) > 1e-12
    u_exp, *_ = expected_command(BSMC.PRESETS["paper"], m, REF, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(u, u_exp, rtol=1e-10)


def appendix_terms(q, qd):
    """M0, C0, G0, J, F1 and F2 written out independently of hydromj.controllers.nominal (Appendix A/B, eq 9)."""
    a, h = CFG.arm, CFG.hydraulics
    _, m2, m3 = a.link_masses
    l2, l3, g = a.l2, a.l3, a.gravity
    s2, c2, s3, c3 = np.sin(q[1]), np.cos(q[1]), np.sin(q[2]), np.cos(q[2])
    s23, c23 = np.sin(q[1] + q[2]), np.cos(q[1] + q[2])
    r3 = l2 * s2 + l3 * s23
    m22 = (m2 + m3) * l2**2 + 2 * m3 * l2 * l3 * c3 + m3 * l3**2
    m23 = m3 * l3**2 + m3 * l2 * l3 * c3
    M = np.array([[m2 * (l2 * s2) ** 2 + m3 * r3**2, 0, 0], [0, m22, m23], [0, m23, m3 * l3**2]])
    h2 = m2 * l2**2 * s2 * c2 + m3 * r3 * (l2 * c2 + l3 * c23)
    h3, b = m3 * r3 * l3 * c23, m3 * l2 * l3 * s3
    C = np.array([[h2 * qd[1] + h3 * qd[2], h2 * qd[0], h3 * qd[0]],
                  [-h2 * qd[0], -b * qd[2], -b * (qd[1] + qd[2])], [-h3 * qd[0], b * qd[1], 0.0]])
    G = np.array([0.0, -m3 * l3 * g * s23 - (m2 + m3) * g * l2 * s2, -m3 * l3 * g * s23])
    L = np.sqrt(a.d1**2 + a.d2**2 + 2 * a.d1 * a.d2 * c3)
    J = np.array([1.0, 1.0, a.d1 * a.d2 * s3 / L])
    xa = np.array([q[0], q[1], a.d0 - L])
    A1, A2 = np.asarray(h.head_area), np.asarray(h.rod_area)
    k1 = h.bulk_modulus * A1 / (np.asarray(h.head_volume0) + A1 * xa)
    k2 = h.bulk_modulus * A2 / (np.asarray(h.rod_volume0) - A2 * xa)
    return M, C, G, J, -(k1 * A1 + k2 * A2) * J, k1, k2


def test_nominal_kernels_match_the_appendix():
    rng = np.random.default_rng(1)
    h = CFG.hydraulics
    for _ in range(20):
        q = rng.uniform([-1, 0.05, 0.2], [1, 1.2, 1.5])
        qd = rng.uniform(-1, 1, 3)
        p1, p2 = rng.uniform(3e5, 100e5, 3), rng.uniform(3e5, 100e5, 3)
        sign = rng.choice([-1.0, 1.0], 3)
        got = nominal_terms(q, qd, NOM.consts)
        for a, b in zip(got, appendix_terms(q, qd)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
        k1, k2 = got[5], got[6]
        pos = sign >= 0
        xi1 = np.sqrt(np.maximum(np.where(pos, h.supply_pressure - p1, p1 - h.tank_pressure), 0.0))
        xi2 = np.sqrt(np.maximum(np.where(pos, p2 - h.tank_pressure, h.supply_pressure - p2), 0.0))
        f2 = k1 * np.asarray(h.flow_gain_head) * xi1 + k2 * np.asarray(h.flow_gain_rod) * xi2
        np.testing.assert_allclose(NOM.force_valve_gain(q, p1, p2, sign), f2, rtol=1e-12)
        np.testing.assert_allclose(NOM.mass_matrix(q), got[0], rtol=0, atol=0)


def test_default_preset_by_rate():
    assert make_controller("bsmc", NOM, 1e-4).preset == "tuned-1e-4"
    assert make_controller("bsmc", NOM, 1e-2).preset == "tuned-10ms"
    assert BSMC.PRESETS["paper"]["k2"] == (1e3, 1e3, 5e4)
    assert BSMC.PRESETS["paper"]["lam1"] == (60.0, 60.0, 40.0)      # Table 2's c1
    assert BSMC.PRESETS["paper"]["lam2"] == (250.0, 1000.0, 50.0)   # Table 2's c2


def test_paper_gains_end_in_a_clean_divergence_report_at_10ms():
    cfg = CFG
    c = make_controller("bsmc", NominalModel.from_config(cfg), cfg.sim.ctrl_dt, preset="paper")
    r = simulate(c, get_scenario("sim"), cfg, duration=2.0)
    assert r.status == "diverged"
    assert "joint" in r.message and "t =" in r.message
    assert len(r.time) > 1 and np.all(np.isfinite(r.position))


def test_tuned_runs_are_stable_and_log_signals():
    cfg = dataclasses.replace(CFG, sim=SimParams(ctrl_dt=1e-2))
    c = make_controller("bsmc", NominalModel.from_config(cfg), cfg.sim.ctrl_dt)
    r = simulate(c, get_scenario("exp"), cfg, duration=2.0, payload_schedule=((0.0, 20.0),))
    assert r.status == "ok", r.message
    for name in ("torque_desired", "force_desired", "s1", "s2"):
        assert r.signals[name].shape == (len(r.time), 3)
    assert max(r.metrics()["rms_error_deg"]) < 0.5


def test_the_label_names_gains_changed_from_the_preset():
    """A k2 sweep on the 10 ms preset is not "force loop open" any more: the label says which gains differ
    from the preset's (a value equal to the preset's is no change)."""
    from hydromj.controllers import make_controller

    assert "gains changed" not in make_controller("bsmc", NOM, 0.01).label()
    changed = make_controller("bsmc", NOM, 0.01, k2=(100.0, 100.0, 0.0)).label()
    assert changed == "BSMC (sampled-data: force loop open, gains changed: k2, every 10 ms)"
    preset_k2 = make_controller("bsmc", NOM, 0.01).params["k2"]
    assert "gains changed" not in make_controller("bsmc", NOM, 0.01, k2=tuple(preset_k2)).label()
