"""Adaptive backstepping sliding mode control with RBFNN approximators (ABSMC), eqs 25-42.

The BSMC of :mod:`.bsmc` with two additions in each loop:

    x3d = J^-1 (C0 x2s + G0 + M0 dx2s - K1 s1 + D1hat - eta1hat tanh(s1/psi1))          (33)
    u   = F2^-1 (dx3d - F1 qd - K2 s2 - lam2 e3 - J^T s1 - D2hat - eta2hat tanh(s2/psi2)) (34)

Networks (eqs 25-28). Loop i has one RBFNN per joint j with n = 10 Gaussian
nodes, mu_jk = exp(-sum_d (E_jd - m_jkd)^2 / sigma_jkd^2) (a width per node and
input, as the sizes 3nm of Gamma_2i, Gamma_3i in Table 2 imply), D_j = sum_k W_jk mu_jk.
Inputs (scaled by ``scale1``/``scale2``):
    position loop: E1_j = [e_j, de_j, s1_j] / scale1            (3 inputs)
    torque loop:   E2_j = [e3_j, s2_j] / scale2_j               (2 inputs)

Adaptive laws (36-38), signs from the Lyapunov argument (docs/controller-notes.md).
With e = q - q_d, D1hat enters (33) with + and D2hat enters (34) with -, so

    V1dot  contains  -s1^T (Delta1 - D1hat)  and  V2dot contains  +s2^T (Delta2 - D2hat),

and the gradient laws that cancel the W~, m~, sigma~ terms of (32) are (sgn_1 = -1, sgn_2 = +1):

    dW_jk/dt     = Gamma1i (sgn_i mu_jk s_ij)                - Gamma1i Lambda1i W_jk
    dm_jkd/dt    = Gamma2i (sgn_i W_jk dmu_jk/dm_jkd s_ij)   - Gamma2i Lambda2i m_jkd
    dsig_jkd/dt  = Gamma3i (sgn_i W_jk dmu_jk/dsig_jkd s_ij) - Gamma3i Lambda3i sig_jkd

with dmu/dm = 2 mu (E - m)/sigma^2 and dmu/dsigma = 2 mu (E - m)^2/sigma^3 at the
current estimates (the Taylor Jacobians of eq 30), and the Lambda terms as
leakage (sigma-modification). Widths are kept within [sigma_min, sigma_max] and
centres within +-centre_max (a projection, not in the paper).

Switching robust gains (42), per joint and loop:

    deta/dt = +kappa Gamma4 |s|   if |s| > eps
              -kappa Gamma4 |s|   if eps0 <= |s| <= eps  (and eta > 0)
               0                  otherwise
    clamped to 0 <= eta_min <= eta <= eta_max (eta_min = 0, eta_max = inf in the paper preset).

All adaptive states are integrated by forward Euler at the control period,
after the command of the step is formed from the current estimates.
"""

from __future__ import annotations

import numpy as np

from .bsmc import BSMC, FAST_DT, PAPER_BSMC, TUNED_10MS_BSMC, TUNED_1E4_BSMC

N_NODES = 10

#: Table 2, ABSMC (simulation column). Lambda11 "2, 2.10^-3" read as 2.2e-3 (decimal comma).
PAPER_ADAPT = {
    "gamma_w1": 2.0, "lambda_w1": 2.2e-3,
    "gamma_m1": 10.0, "lambda_m1": 1e-6,
    "gamma_s1": 1e-6, "lambda_s1": 1e-5,
    "eps1": (200e-4, 1e-4, 1e-4), "eps1_ratio": 1e-2,          # eps10 = 1e-2 eps1
    "gamma_eta1": 6e3, "kappa1": (40.0, 40.0, 28.0),
    "gamma_w2": 20e-4, "lambda_w2": 4.4e-3,
    "gamma_m2": 10.0, "lambda_m2": 1e-6,
    "gamma_s2": 1e-6, "lambda_s2": 1e-5,
    "eps2": (1.0, 1.0, 1.0), "eps2_ratio": 1e-2,
    "gamma_eta2": 6e3, "kappa2": (0.2, 0.2, 0.14),
    # not in the paper (docs/controller-notes.md)
    "eta1_min": 0.0, "eta2_min": 0.0, "eta1_max": np.inf, "eta2_max": np.inf,
    "scale1": (0.0175, 0.1, 1.0),          # e (rad), de (rad/s), s1 (rad/s) -> ~1
    "scale2": (20.0, 20.0, 500.0),         # e3 and s2 per joint (N m, N m, N)
    "centre_span": 1.0,                    # initial centres on the diagonal in [-span, span]
    "width0": 1.0,                         # initial widths (scaled units)
    "sigma_min": 0.1, "sigma_max": 10.0, "centre_max": 5.0,
}

#: One control update per 1e-4 s (docs/controller-notes.md has the sweeps behind these).
TUNED_1E4_ADAPT = dict(
    PAPER_ADAPT,
    gamma_w1=5000.0, lambda_w1=1e-3, gamma_m1=0.1, gamma_s1=0.1,
    eps1=(2e-3, 2e-3, 2e-3), kappa1=(0.1, 0.1, 0.1), eta1_max=(100.0, 100.0, 100.0),
    gamma_w2=1.0, lambda_w2=1e-3, gamma_m2=0.1, gamma_s2=0.1,
    eps2=(5.0, 5.0, 500.0), kappa2=(1e-3, 1e-3, 1e-3), eta2_max=(200.0, 200.0, 200.0),
)

#: 10 ms control: joint 3's position network nearly off, its robust gain adapting slowly.
TUNED_10MS_ADAPT = dict(
    PAPER_ADAPT,
    gamma_w1=(5000.0, 5000.0, 50.0), lambda_w1=1e-3, gamma_m1=0.1, gamma_s1=0.1,
    eps1=(2e-2, 2e-2, 0.3), kappa1=(0.0, 0.0, 0.01), eta1_max=(100.0, 100.0, 100.0),
    gamma_w2=1.0, lambda_w2=1e-3, gamma_m2=0.1, gamma_s2=0.1,
    eps2=(50.0, 50.0, 1e4), kappa2=(1e-3, 1e-3, 1e-3), eta2_max=(200.0, 200.0, 200.0),
)


def rbf_forward(inputs, centres, widths, weights):
    """Gaussian layer and outputs of a stack of networks.

    inputs (R, m), centres and widths (R, n, m), weights (R, n), one row per network.
    Returns mu (R, n), r = (inputs - centres)/widths (R, n, m), output (R,).
    """
    r = (inputs[:, None, :] - centres) / widths
    mu = np.exp(-np.sum(r * r, axis=2))
    return mu, r, np.sum(weights * mu, axis=1)


def rbf_rates(mu, r, widths, weights, centres, s_signed, gains):
    """Right-hand sides of (36)-(38) for every row: (dW, dm, dsigma).

    ``s_signed`` (R,) is the row's sliding variable times its sign (-1 in the
    position loop, +1 in the torque loop). ``gains`` = (gw, lw, gm, lm, gs, ls)
    broadcast against (R, 1) for the weights and (R, 1, 1) for centres and widths.
    dmu/dm = 2 mu (E-m)/sigma^2 = 2 mu r/sigma; dmu/dsigma = 2 mu (E-m)^2/sigma^3 = (dmu/dm) r.
    """
    gw, lw, gm, lm, gs, ls = gains
    smu = s_signed[:, None] * mu                        # sgn s_j mu_jk
    d_w = gw * (smu - lw * weights)
    g_m = (2.0 * weights * smu)[:, :, None] * r / widths    # sgn s_j W_jk dmu_jk/dm_jkd
    d_m = gm * (g_m - lm * centres)
    d_s = gs * (g_m * r - ls * widths)                  # sgn s_j W_jk dmu_jk/dsigma_jkd
    return d_w, d_m, d_s


def switching_gain_rate(eta, s_abs, eps, eps0, rate):
    """Eq 42 per joint: grow at rate*|s| outside eps, shrink inside [eps0, eps], hold below eps0."""
    grow = s_abs > eps
    shrink = (s_abs >= eps0) & (s_abs <= eps) & (eta > 0.0)   # the caller clamps to [eta_min >= 0, eta_max]
    return np.where(grow, rate * s_abs, np.where(shrink, -rate * s_abs, 0.0))


class ABSMC(BSMC):
    """Adaptive BSMC with RBFNN approximators and switching robust gains, eqs 33-42."""

    name = "absmc"
    PRESETS = {
        "tuned-1e-4": {**TUNED_1E4_BSMC, **TUNED_1E4_ADAPT},
        "tuned-10ms": {**TUNED_10MS_BSMC, **TUNED_10MS_ADAPT},
        "paper": {**PAPER_BSMC, **PAPER_ADAPT},
    }

    @classmethod
    def default_preset(cls, dt: float) -> str:
        return "tuned-1e-4" if dt < FAST_DT else "tuned-10ms"

    def reset(self) -> None:
        super().reset()
        p = self.params
        for key in ("eps1", "eps2", "kappa1", "kappa2", "eta1_min", "eta2_min", "eta1_max", "eta2_max",
                    "scale1", "scale2"):
            p[key] = np.broadcast_to(np.asarray(p[key], dtype=float), (3,)).copy()

        def rows(key):  # one gain per row of the network stack: position loop rows 0-2, torque rows 3-5
            a = np.broadcast_to(np.asarray(p[key + "1"], dtype=float), (3,))
            b = np.broadcast_to(np.asarray(p[key + "2"], dtype=float), (3,))
            return np.concatenate((a, b))

        g = [rows(k) for k in ("gamma_w", "lambda_w", "gamma_m", "lambda_m", "gamma_s", "lambda_s")]
        self._gains = (g[0][:, None], g[1][:, None], g[2][:, None, None], g[3][:, None, None],
                       g[4][:, None, None], g[5][:, None, None])
        self._signs = np.array([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0])
        # Both loops' six networks as one stack (6, n, 3). The torque loop's networks have
        # 2 inputs; their third input is held at 0 with its centre at 0, so it contributes
        # a factor exp(0) = 1 and its centre never moves (the gradient is proportional to
        # E - m = 0): the stack is exactly three 3-input and three 2-input networks.
        span = np.linspace(-p["centre_span"], p["centre_span"], N_NODES)
        self.weights = np.zeros((6, N_NODES))
        self.centres = np.tile(span[None, :, None], (6, 1, 3))
        self.centres[3:, :, 2] = 0.0
        self.widths = np.full((6, N_NODES, 3), float(p["width0"]))
        self._inputs = np.zeros((6, 3))
        self._inv_scale = np.concatenate((np.tile(1.0 / p["scale1"], (3, 1)),
                                          np.column_stack((1.0 / p["scale2"], 1.0 / p["scale2"], np.ones(3)))))
        self.eta1_hat = p["eta1"].copy()
        self.eta2_hat = p["eta2"].copy()
        self._eps = np.concatenate((p["eps1"], p["eps2"]))
        self._eps0 = np.concatenate((p["eps1_ratio"] * p["eps1"], p["eps2_ratio"] * p["eps2"]))
        self._eta_rate = np.concatenate((p["kappa1"] * p["gamma_eta1"], p["kappa2"] * p["gamma_eta2"]))
        self._eta_min = np.maximum(np.concatenate((p["eta1_min"], p["eta2_min"])), 0.0)
        self._eta_max = np.concatenate((p["eta1_max"], p["eta2_max"]))
        self._mu = self._r = None
        self.d1_hat = np.zeros(3)
        self.d2_hat = np.zeros(3)

    # views of the stack by loop
    w1 = property(lambda self: self.weights[:3])
    w2 = property(lambda self: self.weights[3:])
    m1 = property(lambda self: self.centres[:3])
    m2 = property(lambda self: self.centres[3:, :, :2])
    sigma1 = property(lambda self: self.widths[:3])
    sigma2 = property(lambda self: self.widths[3:, :, :2])

    # ------------------------------------------------------------------ hooks used by BSMC.step

    def _robust1(self):
        return self.eta1_hat

    def _robust2(self):
        return self.eta2_hat

    def _compensation1(self, e, de, s1):
        x = self._inputs
        x[:3, 0], x[:3, 1], x[:3, 2] = e, de, s1
        # evaluate the position loop's rows now; the torque rows follow in _compensation2
        mu, r, out = rbf_forward(x[:3] * self._inv_scale[:3], self.centres[:3], self.widths[:3], self.weights[:3])
        self._mu1, self._r1 = mu, r
        self.d1_hat = out
        return out

    def _compensation2(self, e3, s2):
        x = self._inputs
        x[3:, 0], x[3:, 1] = e3, s2
        mu, r, out = rbf_forward(x[3:] * self._inv_scale[3:], self.centres[3:], self.widths[3:], self.weights[3:])
        self._mu2, self._r2 = mu, r
        self.d2_hat = out
        return out

    def _adapt(self, e, de, s1, e3, s2) -> None:
        p, dt = self.params, self.dt
        s = np.concatenate((s1, s2))
        mu = np.concatenate((self._mu1, self._mu2))
        r = np.concatenate((self._r1, self._r2))
        d_w, d_m, d_s = rbf_rates(mu, r, self.widths, self.weights, self.centres, self._signs * s, self._gains)
        self.weights = self.weights + dt * d_w
        self.centres = np.minimum(np.maximum(self.centres + dt * d_m, -p["centre_max"]), p["centre_max"])
        self.widths = np.minimum(np.maximum(self.widths + dt * d_s, p["sigma_min"]), p["sigma_max"])
        eta = np.concatenate((self.eta1_hat, self.eta2_hat))
        a = np.abs(s)
        eta = np.minimum(np.maximum(eta + dt * switching_gain_rate(eta, a, self._eps, self._eps0, self._eta_rate),
                                    self._eta_min), self._eta_max)
        self.eta1_hat, self.eta2_hat = eta[:3], eta[3:]

    def signals(self):
        sig = super().signals()
        sig.update({
            "eta1": self.eta1_hat.copy(), "eta2": self.eta2_hat.copy(),
            "w1_norm": np.linalg.norm(self.w1, axis=1), "w2_norm": np.linalg.norm(self.w2, axis=1),
            "d1_hat": self.d1_hat.copy(), "d2_hat": self.d2_hat.copy(),
        })
        return sig

    def adaptive_state(self) -> dict[str, np.ndarray]:
        """Copies of every adaptive parameter: weights, centres, widths and robust gains."""
        return {"w1": self.w1.copy(), "m1": self.m1.copy(), "sigma1": self.sigma1.copy(),
                "w2": self.w2.copy(), "m2": self.m2.copy(), "sigma2": self.sigma2.copy(),
                "eta1": self.eta1_hat.copy(), "eta2": self.eta2_hat.copy()}
