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
    With ``eps_loop`` (the paper presets) the case is the loop's, as the proof's cases (44)-(46) read:
    outside when any joint's |s| > eps, inside [eps0, eps] when all are inside eps and one is >= eps0.

All adaptive states are integrated by forward Euler at the control period,
after the command of the step is formed from the current estimates.

The tuned presets (``SAMPLED_ADAPT``, docs/paper-notes.md and docs/ablation.md) run these laws on
BSMC's sampled-data loops, where the force loop is open: the position network and the switching
gains are off (the ablation found them inert there) and the torque-loop networks become a valve
offset in volts (``state_inputs = 1``: inputs the reference state q_d - q_home and qd_d, centres on a
staggered grid of that plane on joints 1-2, ``centre_grid2``), adapted on the integral action's share of the command
(``learn_on_integral``, joints 1-2: learning feed-forward, the network takes over what the integral
supplies) or on s1 (``learn_on_s1``, joint 3), only while the joint is within ``learn_error_max`` of
the reference (joint 3 also only while |qdd_d| <= ``learn_accel_max``, within its loop's reach), with
the weights projected to ``|W| <= weight_max2``. No network learns on a step whose command is at the
valve limit, nor on a joint whose estimate is projected onto an encoder count. On joints 1-2 a direction
offset b tanh(qd_d / ``direction_band``) joins D2hat: the valve offset's step at a velocity reversal, where
the friction's flip flips the leak flow (docs/results.md), learnt by :func:`learn_direction` from the
integral's share over whole windows within ``direction_window`` of a reversal, where the network (whose
inputs are smooth across it) leaves it, with ``|b| <= direction_max``.

The step is the kernel :func:`absmc_step` (BSMC's pieces plus the networks and
laws above, over flat arrays); :mod:`.absmc_laws` has the same laws in numpy form for
whole stacks (re-exported here), which the tests hold the kernel to.
Gains are read at :meth:`ABSMC.reset`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from . import bsmc as _b
from .absmc_laws import direction_offset_update, rbf_forward, rbf_rates, switching_gain_rate  # noqa: F401
from .absmc_presets import PAPER_ADAPT, PAPER_EXP_ADAPT, SAMPLED_ADAPT
from .bsmc import BSMC, PAPER_BSMC, PAPER_EXP_BSMC, TUNED_10MS_BSMC, TUNED_1E4_BSMC
from .base import FAST_DT, X
from ..layout import Layout

N_NODES = 10
#: The torque-loop networks' centres on a staggered grid of their scaled input plane (q_d - q0, qd_d): rows
#: 0.8 apart, nodes 0.8 apart in a row, spanning +-1.2 x +-0.8, so every point of the unit disc is within
#: 0.50 of a centre (``centre_grid2 = 1``; docs/paper-notes.md).
STAGGERED_GRID = np.array([(-0.8, -0.8), (0.0, -0.8), (0.8, -0.8),
                     (-1.2, 0.0), (-0.4, 0.0), (0.4, 0.0), (1.2, 0.0),
                     (-0.8, 0.8), (0.0, 0.8), (0.8, 0.8)])
KERNEL_ABSMC = 3
_R = 6                      # networks: position loop rows 0-2, torque loop rows 3-5

#: Gains after BSMC's: per-row (6) law gains and signs, input scales (6 x 3), switching-gain constants.
GAINS = Layout("AbsmcGains", [
    ("gamma_w", _R), ("lambda_w", _R), ("gamma_m", _R), ("lambda_m", _R), ("gamma_s", _R), ("lambda_s", _R),
    ("sign", _R),            # -1 in the position loop, +1 in the torque loop (docs/paper-notes.md)
    ("inv_scale", 3 * _R),   # 1/scale of each row's three inputs
    ("eps", _R), ("eps0", _R), ("eta_rate", _R), ("eta_min", _R), ("eta_max", _R),
    ("weight_max", _R),      # projection bound on |W| (inf: none)
    ("centre_max", 1), ("sigma_min", 1), ("sigma_max", 1),
    ("state_inputs", 1),     # torque-loop networks: 0 the paper's [e3, s2], 1 the reference state [q_d - q0, qd_d]
    ("learn_on_s1", 1),      # torque-loop networks adapt on s1 (the tracking error) instead of s2
    ("learn_on_integral", 3),  # ... or, per joint, on the integral action's share of the command (V): the network
                             # takes over what the integral supplies as a function of the reference state
    ("input_offset", 3),     # q0 per joint (the reference's centre) for state inputs
    ("learn_error_max", 3),  # rad: the torque-loop networks learn only while |e| is below this (a dead zone inverted:
                             # no learning from transients far off the reference); inf: always
    ("learn_after", 3),      # s: ... and only after this long (the start-up transient, while the integrators and
                             # the slow estimators settle, is not a property of the plant to learn)
    ("learn_leak_rate_max", 3),  # 1/s: ... and only while the leak-size estimator moves slower than this (its
                             # transient is the estimator's, not a property of the plant to learn)
    ("learn_speed_min", 3),  # rad/s: torque-loop networks learn only while |qd_d| is at least this (a held
                             # reference's offset is the integral's to hold; the network learns along the path)
    ("learn_accel_max", 3),  # rad/s^2: ... nor while |qdd_d| is above this (the reference outruns the loop: the error
                             # is its dynamic lag, a function of qdd_d and above, not an offset of the state)
    ("learn_error_min", 3),  # rad: ... nor while |e| is below this (a dead zone: no learning from errors the loop
                             # already holds below what learning could improve); 0: none
    ("direction_band", 3),   # rad/s: the direction offset's regressor tanh(qd_d / band) (0: no direction offset)
    ("gamma_direction", 3),  # the share of the step it measures at a reversal that it takes up (1: all of it)
    ("direction_window", 3), # rad/s: it learns only while |qd_d| is below this (at a velocity reversal) ...
    ("direction_swing_min", 3),  # s: ... of a swing, before or after the reversal, that lasted at least this long
    ("direction_max", 3),    # V: projection bound on |b| (inf: none)
    ("gamma_constant", 3),       # the torque-loop networks' constant node (output c, mu = 1): its learning rate per
                             # joint, the weights' law with mu = 1 (0: no constant node)
    ("eps_loop", 1),         # eq 42's regions: 1 per loop (||s_i|| against the box eps_i, the proof's cases), 0 per joint
], base=_b.GAINS)
#: State after BSMC's: weights (6, n), centres (6, n, 3), widths (6, n, 3), robust gains (6), D1hat, D2hat.
STATE = Layout("AbsmcState", [("weights", _R * N_NODES), ("centres", _R * N_NODES * 3),
                              ("widths", _R * N_NODES * 3), ("eta", _R), ("d1_hat", 3), ("d2_hat", 3),
                              ("elapsed", 1),  # s since the first step
                              ("constant", 3),  # the torque-loop networks' constant node c (D2hat's unit)
                              ("direction_offset", 3),  # V: b of the direction offset b tanh(qd_d / band)
                              # s the reference has moved one way, s the swing before lasted, and which way (+-1; 0
                              # before the first step)
                              ("swing", 3), ("swing_before", 3), ("swing_sign", 3),
                              # this reversal's window so far: the sum of tanh * share dt, its time, the way the
                              # reference moved on entering it (+-1; 0 before a way is known)
                              ("direction_sum", 3), ("direction_time", 3), ("direction_entry", 3),
                              ("direction_spoiled", 3)],  # 1: a step of this window failed a gate
               base=_b.STATE)
#: Scratch after BSMC's: mu (6, n) and r = (E - m)/sigma (6, n, 3) of this step.
WORK = Layout("AbsmcWork", [("mu", _R * N_NODES), ("r", _R * N_NODES * 3)], base=_b.WORK)
SIGNALS = _b.SIGNALS + (("eta1", 3), ("eta2", 3), ("w1_norm", 3), ("w2_norm", 3), ("d1_hat", 3), ("d2_hat", 3),
                        ("direction_offset", 3), ("d2_constant", 3))
SIG = Layout("AbsmcSignals", SIGNALS)
G, S, W, Y = GAINS.at, STATE.at, WORK.at, SIG.at

TUNED_10MS_ADAPT = SAMPLED_ADAPT
TUNED_1E4_ADAPT = SAMPLED_ADAPT


@kernel
def track_swings(g, s, x):
    """How long the reference has moved one way and the swing before lasted; at rest it keeps its last way."""
    for j in range(3):
        qd = x[X.qd_ref + j]
        sign = 1.0 if qd > 0.0 else (-1.0 if qd < 0.0 else s[S.swing_sign + j])
        if sign != s[S.swing_sign + j]:
            s[S.swing_before + j] = s[S.swing + j] if s[S.swing_sign + j] != 0.0 else 0.0
            s[S.swing + j] = 0.0
            s[S.swing_sign + j] = sign
        else:
            s[S.swing + j] = s[S.swing + j] + g[G.dt]


@kernel
def _within_error_gate(g, w, j):
    """Whether joint ``j``'s |e| lies within [learn_error_min, learn_error_max], where its networks learn."""
    return g[G.learn_error_min + j] <= abs(w[_b.W.e + j]) <= g[G.learn_error_max + j]


@kernel
def learn_direction(g, s, w, x, j):
    """The direction offset of joint ``j`` (:func:`direction_offset_update`), learnt once per reversal: b holds
    while |qd_d| < ``direction_window`` and the moving steps sum tanh(qd_d / band) (integral's share); leaving
    the window the other way than it entered, b takes ``gamma_direction`` times the mean, within
    +-``direction_max``. Only a whole window counts (over part of one the mean is the share's level, not its
    step): a step at the valve limit, outside the error gates, or of a swing shorter than
    ``direction_swing_min`` voids it."""
    band = g[G.direction_band + j]
    if band <= 0.0:
        return
    if abs(x[X.qd_ref + j]) >= g[G.direction_window + j]:
        entry = s[S.direction_entry + j]
        if (entry != 0.0 and s[S.swing_sign + j] != entry and s[S.direction_spoiled + j] == 0.0
                and s[S.direction_time + j] > 0.0):
            b = s[S.direction_offset + j] - g[G.gamma_direction + j] * s[S.direction_sum + j] / s[S.direction_time + j]
            s[S.direction_offset + j] = _clip(b, -g[G.direction_max + j], g[G.direction_max + j])
        s[S.direction_sum + j] = 0.0
        s[S.direction_time + j] = 0.0
        s[S.direction_entry + j] = 0.0
        s[S.direction_spoiled + j] = 0.0
        return
    if s[S.direction_entry + j] == 0.0:
        s[S.direction_entry + j] = s[S.swing_sign + j]
    swing_min = g[G.direction_swing_min + j]
    if (s[S.saturated + j] != 0.0 or not _within_error_gate(g, w, j)
            or (s[S.swing + j] < swing_min and s[S.swing_before + j] < swing_min)):
        s[S.direction_spoiled + j] = 1.0
        return
    if x[X.qd_ref + j] == 0.0:  # at rest: a dwell adds nothing to the sum and must not thin the mean
        return
    s[S.direction_sum + j] += g[G.dt] * math.tanh(x[X.qd_ref + j] / band) * w[_b.W.integral_command + j]
    s[S.direction_time + j] += g[G.dt]


@kernel
def rbf_row(g, s, w, row, a, b, c):
    """Output D of network ``row`` for raw inputs (a, b, c); its mu and r are kept in ``w`` (eqs 25-28)."""
    isc = G.inv_scale + 3 * row
    e0, e1, e2 = a * g[isc], b * g[isc + 1], c * g[isc + 2]
    out = 0.0
    for k in range(N_NODES):
        n = row * N_NODES + k
        i = 3 * n
        r0 = (e0 - s[S.centres + i]) / s[S.widths + i]
        r1 = (e1 - s[S.centres + i + 1]) / s[S.widths + i + 1]
        # the torque rows' padded third input is 0 with its centre at 0: r2 = 0 exactly, not computed
        r2 = (e2 - s[S.centres + i + 2]) / s[S.widths + i + 2] if row < 3 else 0.0
        w[W.r + i] = r0
        w[W.r + i + 1] = r1
        w[W.r + i + 2] = r2
        mu = math.exp(-(r0 * r0 + r1 * r1 + r2 * r2))
        w[W.mu + n] = mu
        out += s[S.weights + n] * mu
    return out


@kernel
def _clip(v, lo, hi):
    v = lo if v < lo else v
    return hi if v > hi else v


@kernel
def _slide(g, sig, row):
    """The sliding variable network ``row`` adapts on: s1 for rows 0-2, s2 (or s1, ``learn_on_s1``) for 3-5."""
    if row >= 3 and g[G.learn_on_s1] != 0.0:
        return sig[Y.s1 + row - 3]
    return sig[Y.s1 + row]  # s2 is stored right after s1


@kernel
def _loop_regions(g, sig, loop):
    """Eq 42's regions of loop ``loop`` (0, 1): (outside eps, inside [eps0, eps]) as 1.0/0.0."""
    out = 0.0
    above0 = 0.0
    for j in range(3):
        row = 3 * loop + j
        a = abs(_slide(g, sig, row))
        if a > g[G.eps + row]:
            out = 1.0
        if a >= g[G.eps0 + row]:
            above0 = 1.0
    return out, (1.0 - out) * above0


@kernel
def adapt(g, s, w, x, sig):
    """One forward-Euler step of (36)-(38) and (42) for all six networks, from this step's mu, r and s.

    A network whose joint's command is at the valve limit does not learn on that step (conditional
    adaptation: no wind-up of the estimates against the limit).
    """
    dt = g[G.dt]
    cmax, smin, smax = g[G.centre_max], g[G.sigma_min], g[G.sigma_max]
    out1, band1 = _loop_regions(g, sig, 0)
    out2, band2 = _loop_regions(g, sig, 1)
    for row in range(_R):
        if row >= 3:
            learn_direction(g, s, w, x, row - 3)   # before the skip: a step at the limit voids b's window
        if s[S.saturated + row % 3] != 0.0:
            continue
        if row >= 3 and not (_within_error_gate(g, w, row - 3) and s[S.elapsed] >= g[G.learn_after + row - 3]
                             and w[_b.W.leak_scale_rate + row - 3] <= g[G.learn_leak_rate_max + row - 3]
                             and abs(x[X.qd_ref + row - 3]) >= g[G.learn_speed_min + row - 3]
                             and abs(x[X.qdd_ref + row - 3]) <= g[G.learn_accel_max + row - 3]):
            continue
        sv = _slide(g, sig, row)
        ss = g[G.sign + row] * sv
        if row >= 3 and g[G.learn_on_integral + row - 3] != 0.0:
            ss = -w[_b.W.integral_command + row - 3]  # D2hat enters the command with -: it grows to -share
        gw, lw, gm, lm = g[G.gamma_w + row], g[G.lambda_w + row], g[G.gamma_m + row], g[G.lambda_m + row]
        if row >= 3:
            # normalised by the leak regime (load_estimator.leak_regime; 0 where the chambers hold their
            # oil over a period): where the leak makes the valve set a force, the offset reaches s1 through
            # the mass, and the law's integral action must shrink as the square of the valve damping does
            gw *= (1.0 - w[_b.W.leak_regime + row - 3]) ** 2
        gs, ls = g[G.gamma_s + row], g[G.lambda_s + row]
        wmax = g[G.weight_max + row]
        for k in range(N_NODES):
            n = row * N_NODES + k
            weight = s[S.weights + n]
            smu = ss * w[W.mu + n]                       # sgn s_j mu_jk
            twice = 2.0 * weight * smu
            for d in range(3 if row < 3 else 2):  # a torque row's padded third input never moves (r = 0)
                i = 3 * n + d
                r, centre, width = w[W.r + i], s[S.centres + i], s[S.widths + i]
                grad = twice * r / width                  # sgn s_j W_jk dmu_jk/dm_jkd
                d_m = gm * (grad - lm * centre)
                d_s = gs * (grad * r - ls * width)        # sgn s_j W_jk dmu_jk/dsigma_jkd
                s[S.centres + i] = _clip(centre + dt * d_m, -cmax, cmax)
                s[S.widths + i] = _clip(width + dt * d_s, smin, smax)
            s[S.weights + n] = _clip(weight + dt * (gw * (smu - lw * weight)), -wmax, wmax)
        if row >= 3 and g[G.gamma_constant + row - 3] > 0.0:  # the constant node: the weights' law with mu = 1
            gb = g[G.gamma_constant + row - 3] * (1.0 - w[_b.W.leak_regime + row - 3]) ** 2
            c0 = s[S.constant + row - 3]
            s[S.constant + row - 3] = _clip(c0 + dt * gb * (ss - lw * c0), -wmax, wmax)
        a = abs(sv)
        eta = s[S.eta + row]
        eps, eps0, rate = g[G.eps + row], g[G.eps0 + row], g[G.eta_rate + row]
        outside, band = a > eps, a >= eps0 and a <= eps
        if g[G.eps_loop] != 0.0:  # the loop's regions (eq 42 with the proof's cases)
            outside, band = (out1 if row < 3 else out2) != 0.0, (band1 if row < 3 else band2) != 0.0
        if outside:
            d_eta = rate * a
        elif band and eta > 0.0:
            d_eta = -rate * a
        else:
            d_eta = 0.0
        s[S.eta + row] = _clip(eta + dt * d_eta, g[G.eta_min + row], g[G.eta_max + row])


@kernel
def absmc_step(g, s, w, x, u, sig):
    """One ABSMC step, eqs 33-42: BSMC's loops with D1hat, D2hat and adaptive robust gains."""
    _b.position_errors(g, s, w, x, sig)
    for j in range(3):
        s[S.d1_hat + j] = rbf_row(g, s, w, j, w[_b.W.e + j], w[_b.W.de + j], sig[Y.s1 + j])
    _b.desired_force(g, s, w, x, sig, s[S.d1_hat:S.d1_hat + 3], s[S.eta:S.eta + 3])
    for j in range(3):
        if g[G.state_inputs] != 0.0:
            s[S.d2_hat + j] = rbf_row(g, s, w, 3 + j, x[X.q_ref + j] - g[G.input_offset + j], x[X.qd_ref + j], 0.0)
            if g[G.direction_band + j] > 0.0:  # the valve offset's step at a reversal (docs/results.md)
                s[S.d2_hat + j] += s[S.direction_offset + j] * math.tanh(x[X.qd_ref + j] / g[G.direction_band + j])
        else:
            s[S.d2_hat + j] = rbf_row(g, s, w, 3 + j, sig[Y.force_error + j], sig[Y.s2 + j], 0.0)
        s[S.d2_hat + j] += s[S.constant + j]  # the network's constant node
    zero = w[_b.W.zero:_b.W.zero + 3]
    if g[G.state_inputs] != 0.0:  # the 10 ms form: D2hat is a valve offset in volts
        _b.valve_command(g, s, w, x, u, sig, zero, s[S.eta + 3:S.eta + 6], s[S.d2_hat:S.d2_hat + 3])
    else:
        _b.valve_command(g, s, w, x, u, sig, s[S.d2_hat:S.d2_hat + 3], s[S.eta + 3:S.eta + 6], zero)
    track_swings(g, s, x)
    adapt(g, s, w, x, sig)
    s[S.elapsed] = s[S.elapsed] + g[G.dt]
    for j in range(3):
        sig[Y.eta1 + j] = s[S.eta + j]
        sig[Y.eta2 + j] = s[S.eta + 3 + j]
        sig[Y.d1_hat + j] = s[S.d1_hat + j]
        sig[Y.d2_hat + j] = s[S.d2_hat + j]
        sig[Y.direction_offset + j] = s[S.direction_offset + j]
        sig[Y.d2_constant + j] = s[S.constant + j]
        n1 = 0.0
        n2 = 0.0
        for k in range(N_NODES):
            w1 = s[S.weights + j * N_NODES + k]
            w2 = s[S.weights + (3 + j) * N_NODES + k]
            n1 += w1 * w1
            n2 += w2 * w2
        sig[Y.w1_norm + j] = math.sqrt(n1)
        sig[Y.w2_norm + j] = math.sqrt(n2)
    _b.end_step(g, s, w, sig)


class ABSMC(BSMC):
    """Adaptive BSMC with RBFNN approximators and switching robust gains, eqs 33-42."""

    name = "absmc"
    PRESETS = {
        "tuned-1e-4": {**TUNED_1E4_BSMC, **TUNED_1E4_ADAPT},
        "tuned-10ms": {**TUNED_10MS_BSMC, **TUNED_10MS_ADAPT},
        "paper": {**PAPER_BSMC, **PAPER_ADAPT},
        "paper-exp": {**PAPER_EXP_BSMC, **PAPER_EXP_ADAPT},
    }
    TITLE = "ABSMC"
    FORMS = {"paper": "paper form, Table 2, eta projected", "paper-exp": "paper form, Section 4.2 gains, eta projected",
             "tuned-10ms": "sampled-data: force loop open, valve-offset network and direction offset",
             "tuned-1e-4": "sampled-data: force loop closed on joints 1-2, open on joint 3, valve-offset network and "
                            "direction offset"}

    @classmethod
    def default_preset(cls, dt: float) -> str:
        return "tuned-1e-4" if dt < FAST_DT else "tuned-10ms"

    KERNEL_ID = KERNEL_ABSMC
    KERNEL = absmc_step
    SIGNALS = SIGNALS
    GAINS, STATE, WORK = GAINS, STATE, WORK

    def signal_units(self):
        # D2hat (and so its network's weights) is a valve offset in the 10 ms form, a force rate in the paper's
        force_rate = tuple(f"{u}/s" for u in _b.ACTUATOR_FORCE_UNITS)
        rate = "V" if self.params["state_inputs"] else force_rate
        return {**super().signal_units(), "eta1": "N m", "eta2": force_rate,
                "w1_norm": "N m", "w2_norm": rate, "d1_hat": "N m", "d2_hat": rate, "direction_offset": "V",
                "d2_constant": rate}

    def _gain_values(self) -> dict:
        values = super()._gain_values()
        p = self.params
        for key in ("eps1", "eps2", "kappa1", "kappa2", "eta1_min", "eta2_min", "eta1_max", "eta2_max",
                    "scale1", "scale2", "weight_max1", "weight_max2"):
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
        for key in ("gamma_w", "lambda_w", "gamma_m", "lambda_m", "gamma_s", "lambda_s", "weight_max"):
            values[key] = rows(key)
        values.update(
            sign=np.array([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0]), inv_scale=inv_scale.ravel(),
            eps=np.concatenate((p["eps1"], p["eps2"])),
            eps0=np.concatenate((p["eps1_ratio"] * p["eps1"], p["eps2_ratio"] * p["eps2"])),
            eta_rate=np.concatenate((p["kappa1"] * p["gamma_eta1"], p["kappa2"] * p["gamma_eta2"])),
            eta_min=np.maximum(np.concatenate((p["eta1_min"], p["eta2_min"])), 0.0),
            eta_max=np.concatenate((p["eta1_max"], p["eta2_max"])),
            centre_max=p["centre_max"], sigma_min=p["sigma_min"], sigma_max=p["sigma_max"],
            state_inputs=float(p["state_inputs"]), learn_on_s1=float(p["learn_on_s1"]),
            learn_on_integral=p["learn_on_integral"], learn_speed_min=p["learn_speed_min"],
            learn_accel_max=p["learn_accel_max"],
            input_offset=p["input_offset"], learn_error_max=p["learn_error_max"],
            learn_error_min=p["learn_error_min"], learn_after=p["learn_after"],
            learn_leak_rate_max=p["learn_leak_rate_max"], eps_loop=float(p["eps_loop"]),
            direction_band=p["direction_band"], gamma_direction=p["gamma_direction"],
            direction_window=p["direction_window"], direction_swing_min=p["direction_swing_min"],
            direction_max=p["direction_max"], gamma_constant=p["gamma_constant2"])
        if p["state_inputs"]:  # scale2 is (q_d - q0, qd_d, unused) for every joint's torque-loop network
            values["inv_scale"][9:] = np.tile(1.0 / np.broadcast_to(np.asarray(p["scale2"], float), (3,)), 3)
        if self.estimator is not None:
            # no learning on a joint whose estimate is projected onto a count of the encoder: the loop holds
            # it far inside the count, where the estimate's error is the estimator's choice, not the plant's
            # (docs/paper-notes.md)
            values["learn_error_min"] = np.where(self.estimator.half_count > 0.0, np.inf, values["learn_error_min"])
        return values

    def reset(self) -> None:
        super().reset()
        p, s = self.params, self._s
        # live views of the state the kernel advances
        self.weights = STATE.view(s, "weights").reshape(_R, N_NODES)
        self.centres = STATE.view(s, "centres").reshape(_R, N_NODES, 3)
        self.widths = STATE.view(s, "widths").reshape(_R, N_NODES, 3)
        eta = STATE.view(s, "eta")
        self.eta1_hat, self.eta2_hat = eta[:3], eta[3:]
        self.d1_hat, self.d2_hat = STATE.view(s, "d1_hat"), STATE.view(s, "d2_hat")
        self.direction_offset = STATE.view(s, "direction_offset")
        self.constant = STATE.view(s, "constant")  # the torque-loop networks' constant node
        span = np.linspace(-p["centre_span"], p["centre_span"], N_NODES)
        self.centres[:] = span[None, :, None]
        on_grid = np.broadcast_to(np.asarray(p["centre_grid2"], dtype=float), (3,)) != 0.0
        self.centres[3:][on_grid, :, :2] = STAGGERED_GRID[None]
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
        """Copies of every adaptive parameter: weights, centres, widths, robust gains, the direction offset and the
        torque-loop networks' constant node."""
        return {"w1": self.w1.copy(), "m1": self.m1.copy(), "sigma1": self.sigma1.copy(),
                "w2": self.w2.copy(), "m2": self.m2.copy(), "sigma2": self.sigma2.copy(),
                "eta1": self.eta1_hat.copy(), "eta2": self.eta2_hat.copy(),
                "direction_offset": self.direction_offset.copy(), "constant": self.constant.copy()}
