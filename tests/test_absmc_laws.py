"""ABSMC's laws in numpy form (hydromj/controllers/absmc_laws.py): the Gaussian layer and the Taylor-Jacobian laws
against numerical derivatives, eq 42's regions per joint and per loop. The kernel is held to these laws in
tests/test_absmc.py."""

from __future__ import annotations

import numpy as np

from hydromj.controllers.absmc import N_NODES
from hydromj.controllers.absmc_laws import rbf_forward, rbf_rates, switching_gain_rate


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


def test_switching_gain_law_by_loop():
    """Eq 42 with the proof's cases: a loop is outside when any joint's |s| > eps, and then every joint's gain
    grows at its own rate*|s| (joint 1 inside its eps too); inside when all are, shrinking where one is >= eps0."""
    eps, eps0, rate = np.full(6, 1.0), np.full(6, 0.01), np.full(6, 10.0)
    eta = np.full(6, 5.0)
    s_abs = np.array([0.5, 2.0, 0.001, 0.5, 0.3, 0.001])   # loop 1: joint 2 outside; loop 2: all inside eps
    np.testing.assert_allclose(switching_gain_rate(eta, s_abs, eps, eps0, rate, loops=True),
                               [5.0, 20.0, 0.01, -5.0, -3.0, -0.01])
    low = np.array([0.001, 0.002, 0.003, 0.5, 0.5, 0.5])   # loop 1 all below eps0: held
    np.testing.assert_allclose(switching_gain_rate(eta, low, eps, eps0, rate, loops=True)[:3], 0.0)
