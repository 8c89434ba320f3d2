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

Adaptive laws (36-38), signs from the Lyapunov argument (docs/paper-notes.md).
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

The step is the kernel :func:`absmc_step` (BSMC's pieces plus the networks and
laws above, over flat arrays); :func:`rbf_forward`, :func:`rbf_rates` and
:func:`switching_gain_rate` are the same laws in numpy form for whole stacks.
Gains are read at :meth:`ABSMC.reset`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from . import bsmc as _b
from .bsmc import BSMC, FAST_DT, PAPER_BSMC, TUNED_10MS_BSMC, TUNED_1E4_BSMC

N_NODES = 10
KERNEL_ABSMC = 3
_R = 6                      # networks: position loop rows 0-2, torque loop rows 3-5
_NW, _NM = _R * N_NODES, _R * N_NODES * 3

# gains after BSMC's: per-row (6) law gains and signs, input scales (6 x 3), switching-gain
# constants (6 each), then centre_max, sigma_min, sigma_max
_G0 = _b.N_GAINS
G_GW, G_LW, G_GM, G_LM, G_GS, G_LS, G_SIGN = (_G0 + _R * i for i in range(7))
G_INV_SCALE = _G0 + 7 * _R
G_EPS, G_EPS0, G_ETA_RATE, G_ETA_MIN, G_ETA_MAX = (G_INV_SCALE + 3 * _R + _R * i for i in range(5))
G_CENTRE_MAX = G_ETA_MAX + _R
G_SIGMA_MIN, G_SIGMA_MAX = G_CENTRE_MAX + 1, G_CENTRE_MAX + 2
N_GAINS = G_CENTRE_MAX + 3
# state after BSMC's: weights (6, n), centres (6, n, 3), widths (6, n, 3), robust gains (6), D1hat, D2hat
S_W = _b.N_STATE
S_M = S_W + _NW
S_SIGMA = S_M + _NM
S_ETA = S_SIGMA + _NM
S_D1, S_D2 = S_ETA + _R, S_ETA + _R + 3
N_STATE = S_D2 + 3
# scratch after BSMC's: mu (6, n) and r = (E - m)/sigma (6, n, 3) of this step
W_MU = _b.N_WORK
W_R = W_MU + _NW
N_WORK = W_R + _NM
# signals after BSMC's
SIG_ETA1, SIG_ETA2, SIG_W1_NORM, SIG_W2_NORM, SIG_D1, SIG_D2 = (len(_b.SIGNALS) * 3 + 3 * i for i in range(6))
SIGNALS = _b.SIGNALS + (("eta1", 3), ("eta2", 3), ("w1_norm", 3), ("w2_norm", 3), ("d1_hat", 3), ("d2_hat", 3))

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
    # not in the paper (docs/paper-notes.md)
    "eta1_min": 0.0, "eta2_min": 0.0, "eta1_max": np.inf, "eta2_max": np.inf,
    "scale1": (0.0175, 0.1, 1.0),          # e (rad), de (rad/s), s1 (rad/s) -> ~1
    "scale2": (20.0, 20.0, 500.0),         # e3 and s2 per joint (N m, N m, N)
    "centre_span": 1.0,                    # initial centres on the diagonal in [-span, span]
    "width0": 1.0,                         # initial widths (scaled units)
    "sigma_min": 0.1, "sigma_max": 10.0, "centre_max": 5.0,
}

#: One control update per 1e-4 s (docs/paper-notes.md has the sweeps behind these).
TUNED_1E4_ADAPT = dict(
    PAPER_ADAPT,
    # joint 3's position network slow, as at 10 ms: at 5000 its output swung by ~200 N m between
    # consecutive 1e-4 s steps and the backward-differenced dx3d drove 600-800 V command spikes
    gamma_w1=(5000.0, 5000.0, 50.0), lambda_w1=1e-3, gamma_m1=0.1, gamma_s1=0.1,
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


@kernel
def rbf_row(g, s, w, row, a, b, c):
    """Output D of network ``row`` for raw inputs (a, b, c); its mu and r are kept in ``w`` (eqs 25-28)."""
    isc = G_INV_SCALE + 3 * row
    e0, e1, e2 = a * g[isc], b * g[isc + 1], c * g[isc + 2]
    out = 0.0
    for k in range(N_NODES):
        n = row * N_NODES + k
        i = 3 * n
        r0 = (e0 - s[S_M + i]) / s[S_SIGMA + i]
        r1 = (e1 - s[S_M + i + 1]) / s[S_SIGMA + i + 1]
        r2 = (e2 - s[S_M + i + 2]) / s[S_SIGMA + i + 2]
        w[W_R + i] = r0
        w[W_R + i + 1] = r1
        w[W_R + i + 2] = r2
        mu = math.exp(-(r0 * r0 + r1 * r1 + r2 * r2))
        w[W_MU + n] = mu
        out += s[S_W + n] * mu
    return out


@kernel
def _clip(v, lo, hi):
    v = lo if v < lo else v
    return hi if v > hi else v


@kernel
def adapt(g, s, w, sig):
    """One forward-Euler step of (36)-(38) and (42) for all six networks, from this step's mu, r and s."""
    dt = g[_b.G_DT]
    cmax, smin, smax = g[G_CENTRE_MAX], g[G_SIGMA_MIN], g[G_SIGMA_MAX]
    for row in range(_R):
        sv = sig[_b.SIG_S1 + row]  # s1 for rows 0-2, s2 (stored right after s1) for rows 3-5
        ss = g[G_SIGN + row] * sv
        gw, lw, gm, lm = g[G_GW + row], g[G_LW + row], g[G_GM + row], g[G_LM + row]
        gs, ls = g[G_GS + row], g[G_LS + row]
        for k in range(N_NODES):
            n = row * N_NODES + k
            weight = s[S_W + n]
            smu = ss * w[W_MU + n]                       # sgn s_j mu_jk
            twice = 2.0 * weight * smu
            for d in range(3):
                i = 3 * n + d
                r, centre, width = w[W_R + i], s[S_M + i], s[S_SIGMA + i]
                grad = twice * r / width                  # sgn s_j W_jk dmu_jk/dm_jkd
                d_m = gm * (grad - lm * centre)
                d_s = gs * (grad * r - ls * width)        # sgn s_j W_jk dmu_jk/dsigma_jkd
                s[S_M + i] = _clip(centre + dt * d_m, -cmax, cmax)
                s[S_SIGMA + i] = _clip(width + dt * d_s, smin, smax)
            s[S_W + n] = weight + dt * (gw * (smu - lw * weight))
        a = abs(sv)
        eta = s[S_ETA + row]
        eps, eps0, rate = g[G_EPS + row], g[G_EPS0 + row], g[G_ETA_RATE + row]
        if a > eps:
            d_eta = rate * a
        elif a >= eps0 and a <= eps and eta > 0.0:
            d_eta = -rate * a
        else:
            d_eta = 0.0
        s[S_ETA + row] = _clip(eta + dt * d_eta, g[G_ETA_MIN + row], g[G_ETA_MAX + row])


@kernel
def absmc_step(g, s, w, x, u, sig):
    """One ABSMC step, eqs 33-42: BSMC's loops with D1hat, D2hat and adaptive robust gains."""
    _b.position_errors(g, w, x, sig)
    for j in range(3):
        s[S_D1 + j] = rbf_row(g, s, w, j, w[_b.W_E + j], w[_b.W_DE + j], sig[_b.SIG_S1 + j])
    _b.desired_force(g, s, w, x, sig, s[S_D1:S_D1 + 3], s[S_ETA:S_ETA + 3])
    for j in range(3):
        s[S_D2 + j] = rbf_row(g, s, w, 3 + j, sig[_b.SIG_E3 + j], sig[_b.SIG_S2 + j], 0.0)
    _b.valve_command(g, w, x, u, sig, s[S_D2:S_D2 + 3], s[S_ETA + 3:S_ETA + 6])
    adapt(g, s, w, sig)
    for j in range(3):
        sig[SIG_ETA1 + j] = s[S_ETA + j]
        sig[SIG_ETA2 + j] = s[S_ETA + 3 + j]
        sig[SIG_D1 + j] = s[S_D1 + j]
        sig[SIG_D2 + j] = s[S_D2 + j]
        n1 = 0.0
        n2 = 0.0
        for k in range(N_NODES):
            w1 = s[S_W + j * N_NODES + k]
            w2 = s[S_W + (3 + j) * N_NODES + k]
            n1 += w1 * w1
            n2 += w2 * w2
        sig[SIG_W1_NORM + j] = math.sqrt(n1)
        sig[SIG_W2_NORM + j] = math.sqrt(n2)
    _b.end_step(g, s, sig)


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

    KERNEL_ID = KERNEL_ABSMC
    KERNEL = absmc_step
    SIGNALS = SIGNALS
    _N_STATE, _N_WORK = N_STATE, N_WORK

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

        # Both loops' six networks as one stack (6, n, 3). The torque loop's networks have
        # 2 inputs; their third input is held at 0 with its centre at 0, so it contributes
        # a factor exp(0) = 1 and its centre never moves (the gradient is proportional to
        # E - m = 0): the stack is exactly three 3-input and three 2-input networks.
        inv_scale = np.concatenate((np.tile(1.0 / p["scale1"], (3, 1)),
                                    np.column_stack((1.0 / p["scale2"], 1.0 / p["scale2"], np.ones(3)))))
        extra = [rows(k) for k in ("gamma_w", "lambda_w", "gamma_m", "lambda_m", "gamma_s", "lambda_s")]
        extra += [np.array([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0]), inv_scale.ravel(),
                  np.concatenate((p["eps1"], p["eps2"])),
                  np.concatenate((p["eps1_ratio"] * p["eps1"], p["eps2_ratio"] * p["eps2"])),
                  np.concatenate((p["kappa1"] * p["gamma_eta1"], p["kappa2"] * p["gamma_eta2"])),
                  np.maximum(np.concatenate((p["eta1_min"], p["eta2_min"])), 0.0),
                  np.concatenate((p["eta1_max"], p["eta2_max"])),
                  np.array([p["centre_max"], p["sigma_min"], p["sigma_max"]], dtype=float)]
        self._g = np.concatenate([self._g] + [np.ravel(np.asarray(e, dtype=float)) for e in extra])
        assert self._g.size == N_GAINS
        s = self._s
        # live views of the state the kernel advances
        self.weights = s[S_W:S_M].reshape(_R, N_NODES)
        self.centres = s[S_M:S_SIGMA].reshape(_R, N_NODES, 3)
        self.widths = s[S_SIGMA:S_ETA].reshape(_R, N_NODES, 3)
        self.eta1_hat, self.eta2_hat = s[S_ETA:S_ETA + 3], s[S_ETA + 3:S_ETA + 6]
        self.d1_hat, self.d2_hat = s[S_D1:S_D1 + 3], s[S_D2:S_D2 + 3]
        span = np.linspace(-p["centre_span"], p["centre_span"], N_NODES)
        self.centres[:] = span[None, :, None]
        self.centres[3:, :, 2] = 0.0
        self.widths[:] = float(p["width0"])
        self.eta1_hat[:] = p["eta1"]
        self.eta2_hat[:] = p["eta2"]

    # views of the stack by loop
    w1 = property(lambda self: self.weights[:3])
    w2 = property(lambda self: self.weights[3:])
    m1 = property(lambda self: self.centres[:3])
    m2 = property(lambda self: self.centres[3:, :, :2])
    sigma1 = property(lambda self: self.widths[:3])
    sigma2 = property(lambda self: self.widths[3:, :, :2])

    def adaptive_state(self) -> dict[str, np.ndarray]:
        """Copies of every adaptive parameter: weights, centres, widths and robust gains."""
        return {"w1": self.w1.copy(), "m1": self.m1.copy(), "sigma1": self.sigma1.copy(),
                "w2": self.w2.copy(), "m2": self.m2.copy(), "sigma2": self.sigma2.copy(),
                "eta1": self.eta1_hat.copy(), "eta2": self.eta2_hat.copy()}
