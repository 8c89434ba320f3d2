"""ABSMC against eqs 25-42: networks, Taylor Jacobians, signs of the adaptive laws, switching gains."""

import dataclasses

import numpy as np
import pytest

from hydromj.controllers import make_controller
from hydromj.controllers.absmc import ABSMC, N_NODES, rbf_forward, rbf_rates, switching_gain_rate
from hydromj.controllers.bsmc import BSMC
from hydromj.measurements import Measurements, Reference
from hydromj.params import PlantConfig, SimParams
from hydromj.scenarios import get_scenario
from hydromj.simulator import simulate
from hydromj.nominal import NominalModel

CFG = PlantConfig()
NOM = NominalModel.from_config(CFG)
M0 = Measurements(0.0, np.array([0.1, 0.5, 0.9]), np.array([0.2, -0.1, 0.3]),
                  np.array([40e5, 45e5, 55e5]), np.array([35e5, 40e5, 30e5]))
REF = Reference(np.array([0.12, 0.48, 0.95]), np.array([0.25, -0.05, 0.2]), np.array([0.5, -0.3, 0.1]))
FROZEN = dict(gamma_w1=0.0, gamma_m1=0.0, gamma_s1=0.0, gamma_w2=0.0, gamma_m2=0.0, gamma_s2=0.0,
              kappa1=(0.0, 0.0, 0.0), kappa2=(0.0, 0.0, 0.0))


def test_paper_preset_holds_table2():
    p = ABSMC.PRESETS["paper"]
    assert (p["gamma_w1"], p["lambda_w1"], p["gamma_m1"], p["lambda_m1"], p["gamma_s1"], p["lambda_s1"]) == \
        (2.0, 2.2e-3, 10.0, 1e-6, 1e-6, 1e-5)
    assert (p["gamma_w2"], p["lambda_w2"], p["gamma_m2"], p["lambda_m2"], p["gamma_s2"], p["lambda_s2"]) == \
        (2e-3, 4.4e-3, 10.0, 1e-6, 1e-6, 1e-5)
    assert p["eps1"] == (0.02, 1e-4, 1e-4) and p["eps2"] == (1.0, 1.0, 1.0)
    assert p["eps1_ratio"] == p["eps2_ratio"] == 1e-2
    assert p["gamma_eta1"] == p["gamma_eta2"] == 6e3
    assert p["kappa1"] == (40.0, 40.0, 28.0) and p["kappa2"] == (0.2, 0.2, 0.14)
    for k in ("lam1", "lam2", "k1", "k2", "eta1", "eta2"):   # Remark 3: inherited from BSMC
        assert p[k] == BSMC.PRESETS["paper"][k]


@pytest.mark.parametrize("preset", ["paper", "tuned-1e-4", "tuned-10ms"])
def test_zero_weights_first_step_equals_bsmc(preset):
    """Remark 5: weights start at zero, so the first command is BSMC's with the same gains."""
    a = make_controller("absmc", NOM, 1e-3, preset=preset)
    b = make_controller("bsmc", NOM, 1e-3, preset=preset,
                        **{k: ABSMC.PRESETS[preset][k] for k in BSMC.PRESETS[preset]})
    np.testing.assert_allclose(a.step(0.0, REF, M0), b.step(0.0, REF, M0), rtol=1e-12)
    np.testing.assert_allclose(a.signals()["d1_hat"], 0.0)
    assert a.w1.shape == (3, N_NODES) and a.m1.shape == (3, N_NODES, 3) and a.m2.shape == (3, N_NODES, 2)


def test_network_and_taylor_jacobians_by_hand():
    rng = np.random.default_rng(0)
    R, n, m = 3, N_NODES, 3
    x = rng.normal(size=(R, m))
    c = rng.normal(size=(R, n, m))
    w = rng.uniform(0.5, 2.0, size=(R, n, m))
    W = rng.normal(size=(R, n))
    mu, r, out = rbf_forward(x, c, w, W)
    s = rng.normal(size=R)
    gains = (2.0, 0.1, 3.0, 0.01, 0.5, 0.02)
    d_w, d_m, d_s = rbf_rates(mu, r, w, W, c, -s, gains)
    h = 1e-6
    for j in range(R):
        for k in range(n):
            mu_jk = np.exp(-np.sum((x[j] - c[j, k]) ** 2 / w[j, k] ** 2))
            assert np.isclose(mu[j, k], mu_jk, rtol=1e-12)
            # W rate: -Gamma1 (mu s) - Gamma1 Lambda1 W  (position loop, sign -1)
            assert np.isclose(d_w[j, k], 2.0 * (-mu_jk * s[j] - 0.1 * W[j, k]), rtol=1e-10)
            for d in range(m):
                # numerical d mu / d m and d mu / d sigma
                cp = c[j, k].copy(); cp[d] += h
                wp = w[j, k].copy(); wp[d] += h
                dmu_dm = (np.exp(-np.sum((x[j] - cp) ** 2 / w[j, k] ** 2)) - mu_jk) / h
                dmu_ds = (np.exp(-np.sum((x[j] - c[j, k]) ** 2 / wp ** 2)) - mu_jk) / h
                assert np.isclose(d_m[j, k, d], 3.0 * (-s[j] * W[j, k] * dmu_dm - 0.01 * c[j, k, d]),
                                  rtol=1e-4, atol=1e-7)
                assert np.isclose(d_s[j, k, d], 0.5 * (-s[j] * W[j, k] * dmu_ds - 0.02 * w[j, k, d]),
                                  rtol=1e-4, atol=1e-7)
        assert np.isclose(out[j], W[j] @ mu[j])


def test_switching_gain_law():
    eps, eps0, rate = np.full(4, 1.0), np.full(4, 0.01), np.full(4, 10.0)
    s_abs = np.array([2.0, 0.5, 0.001, 0.5])
    eta = np.array([5.0, 5.0, 5.0, 0.0])
    np.testing.assert_allclose(switching_gain_rate(eta, s_abs, eps, eps0, rate), [20.0, -5.0, 0.0, 0.0])


def test_robust_gains_grow_outside_shrink_inside_never_negative():
    kw = dict(FROZEN, kappa1=(1.0, 1.0, 1.0), kappa2=(1.0, 1.0, 1.0), gamma_eta1=1.0, gamma_eta2=1e-3,
              eps1=(1e-6, 10.0, 10.0), eps2=(1e-6, 1e9, 1e9), eps1_ratio=1e-9, eps2_ratio=1e-9,
              eta1=(5.0, 5.0, 1e-3), eta2=(5.0, 5.0, 1e-3))
    c = make_controller("absmc", NOM, 0.01, preset="paper", **kw)
    c.step(0.0, REF, M0)
    s1, s2 = np.abs(c.signals()["s1"]), np.abs(c.signals()["s2"])
    eta1, eta2 = c.signals()["eta1"], c.signals()["eta2"]
    assert np.isclose(eta1[0], 5.0 + 0.01 * s1[0]) and np.isclose(eta2[0], 5.0 + 1e-5 * s2[0])   # grow
    assert np.isclose(eta1[1], 5.0 - 0.01 * s1[1]) and np.isclose(eta2[1], 5.0 - 1e-5 * s2[1])   # shrink
    for _ in range(200):
        c.step(0.0, REF, M0)
    assert c.signals()["eta1"][2] == 0.0 and c.signals()["eta2"][2] == 0.0                       # clamped


def test_weights_move_to_cancel_a_disturbance():
    """A joint that lags (s1 < 0: the arm needs more torque) makes D1hat grow positive (added in 33);
    a force above its demand (s2 > 0) makes D2hat grow positive (subtracted in 34)."""
    lag = Reference(M0.joint_positions + 0.01, M0.joint_velocities + 0.05, np.zeros(3))
    c = make_controller("absmc", NOM, 1e-3, preset="paper", **dict(FROZEN, gamma_w1=100.0))
    for _ in range(20):
        c.step(0.0, lag, M0)
    sig = c.signals()
    assert np.all(sig["s1"] < 0) and np.all(sig["d1_hat"] > 0)
    # torque loop alone (position network frozen, so x3d and the sign of s2 stay fixed)
    c = make_controller("absmc", NOM, 1e-3, preset="paper", **dict(FROZEN, gamma_w2=100.0), scale2=(1e5, 1e5, 1e6))
    c.step(0.0, lag, M0)
    s2_first = c.signals()["s2"]
    for _ in range(20):
        c.step(0.0, lag, M0)
    sig = c.signals()
    assert np.all(np.sign(sig["s2"]) == np.sign(s2_first))
    assert np.all(np.sign(sig["d2_hat"]) == np.sign(s2_first)) and np.all(np.abs(sig["d2_hat"]) > 0)


def test_payload_makes_d1hat_track_the_extra_gravity_torque():
    cfg = dataclasses.replace(CFG, sim=SimParams(ctrl_dt=1e-2))
    out = {}
    for newtons in (0.0, 40.0):
        c = make_controller("absmc", NominalModel.from_config(cfg), 1e-2)
        r = simulate(c, get_scenario("exp"), cfg, duration=3.0, payload_schedule=((0.0, newtons),))
        assert r.status == "ok", r.message
        late = r.time >= 1.5
        q = r.position[late]
        out[newtons] = (r.signals["d1_hat"][late, 1].mean(),
                        (-newtons * (0.5 * np.sin(q[:, 1]) + 0.2 * np.sin(q[:, 1] + q[:, 2]))).mean())
    delta_hat = out[40.0][0] - out[0.0][0]
    delta_true = out[40.0][1]           # the tool load's gravity torque about joint 2 (G0's sign)
    assert delta_true < 0 and 0.5 * delta_true > delta_hat > 1.5 * delta_true


def test_signals_and_adaptive_state():
    c = make_controller("absmc", NOM, 1e-3)
    c.step(0.0, REF, M0)
    sig = c.signals()
    for k in ("eta1", "eta2", "w1_norm", "w2_norm", "d1_hat", "d2_hat", "torque_desired", "force_desired", "s1", "s2"):
        assert sig[k].shape == (3,)
    st = c.adaptive_state()
    assert st["m1"].shape == (3, N_NODES, 3) and st["sigma2"].shape == (3, N_NODES, 2)
    assert np.all(st["m2"] == c.centres[3:, :, :2])
    assert np.all(c.centres[3:, :, 2] == 0.0)    # the padded third input of the torque networks stays inert


@pytest.mark.parametrize("dt", [1e-2])
def test_paper_preset_diverges_cleanly(dt):
    cfg = dataclasses.replace(CFG, sim=SimParams(ctrl_dt=dt))
    c = make_controller("absmc", NominalModel.from_config(cfg), dt, preset="paper")
    r = simulate(c, get_scenario("sim"), cfg, duration=1.0)
    assert r.status == "diverged" and "joint" in r.message
