"""Backstepping sliding mode control (BSMC), eqs 10-21 of the paper.

Position loop (step 1), with e = q - q_d:

    s1   = de + lam1 e                                                    (10)
    x2s  = qd_d - lam1 e,   dx2s = qdd_d - lam1 de                         (11)
    x3d  = J^-1 (C0 x2s + G0 + M0 dx2s - K1 s1 - eta1 tanh(s1/psi1))     (14)

x3d is the desired *actuator* force (N m for the rotary actuators, N for the
cylinder); J x3d is the desired joint torque.

Torque loop (step 2), with x3 = A1 P1 - A2 P2 from the measured pressures:

    e3 = x3 - x3d,   s2 = e3 + lam2 z3,   z3 = int e3 dt                 (15, 19)
    u  = F2^-1 (dx3d - F1 qd - K2 s2 - lam2 e3 - J^T s1 - eta2 tanh(s2/psi2))   (21)

The cross term carries J^T: (18) leaves s1^T J e3 (J x3 is the torque), which
s2^T(-J^T s1) cancels up to the -z3^T lam2 J s1 of (24).

Discrete-time choices (docs/paper-notes.md):
- dx3d is the backward difference of x3d over the control period (zero at the
  first call). x3d depends on the measured qd, whose derivative (the
  acceleration) is not measured, so no analytic form is available.
- z3 is a forward-Euler sum: s2 at step k uses z3 = sum_{i<k} e3_i dt.
- F2 depends on sign(u) (eq 7); F2 > 0, so sign(u) = sign of the bracket in (21)
  and F2 is evaluated with that sign.

Table 2's c1 and c2 are lam1 and lam2.

The step is the kernel :func:`bsmc_step` (flat arrays, see
:mod:`hydromj.controllers.base`); its pieces are shared with ABSMC's kernel.
Gains are read at :meth:`BSMC.reset`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from ..nominal import (C_KQ1, C_KQ2, C_PR, C_PS, C_A1, C_A2, N_CONSTANTS, T_C, T_F1, T_G, T_J, T_K1, T_K2, T_M,
                       N_TERMS, nominal_terms_into, valve_gain)
from .base import X_P1, X_P2, X_Q, X_QD, X_QDDR, X_QDR, X_QR, KernelController

KERNEL_BSMC = 2

# gains: three per name in GAIN_NAMES, then dt, then the nominal model's constants
GAIN_NAMES = ("lam1", "lam2", "eta1", "eta2", "k1", "k2", "psi1", "psi2")
G_LAM1, G_LAM2, G_ETA1, G_ETA2, G_K1, G_K2, G_PSI1, G_PSI2 = (3 * i for i in range(8))
G_DT = 24
G_NOM = 25
N_GAINS = G_NOM + N_CONSTANTS
# state: z3, the previous x3d, whether a step has run
S_Z3, S_X3D_PREV, S_STARTED = 0, 3, 6
N_STATE = 7
# scratch: the nominal terms, then e, de, x2s, dx2s, dx3d and three zeros
W_E, W_DE, W_X2S, W_DX2S, W_DX3D, W_ZERO = (N_TERMS + 3 * i for i in range(6))
N_WORK = N_TERMS + 18
# signals
SIG_TAU, SIG_X3D, SIG_E3, SIG_S1, SIG_S2 = 0, 3, 6, 9, 12
SIGNALS = (("torque_desired", 3), ("force_desired", 3), ("force_error", 3), ("s1", 3), ("s2", 3))


@kernel
def position_errors(g, w, x, sig):
    """Nominal terms into ``w``; e, de, x2s, dx2s into ``w`` and s1 into ``sig`` (eqs 10, 11)."""
    nominal_terms_into(x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_QD], x[X_QD + 1], x[X_QD + 2],
                       g[G_NOM:G_NOM + N_CONSTANTS], w)
    for j in range(3):
        lam1 = g[G_LAM1 + j]
        e = x[X_Q + j] - x[X_QR + j]
        de = x[X_QD + j] - x[X_QDR + j]
        w[W_E + j] = e
        w[W_DE + j] = de
        sig[SIG_S1 + j] = de + lam1 * e
        w[W_X2S + j] = x[X_QDR + j] - lam1 * e
        w[W_DX2S + j] = x[X_QDDR + j] - lam1 * de


@kernel
def desired_force(g, s, w, x, sig, comp1, eta1):
    """tau_d = J x3d of (14)/(33) with D1hat = ``comp1``, x3d, its backward difference, e3 and s2 (15, 19).

    Writes tau_d, x3d, e3, s2 into ``sig`` and the backward difference dx3d into ``w``.
    """
    dt = g[G_DT]
    started = s[S_STARTED] != 0.0
    for j in range(3):
        r = 3 * j
        cx = w[T_C + r] * w[W_X2S] + w[T_C + r + 1] * w[W_X2S + 1] + w[T_C + r + 2] * w[W_X2S + 2]
        mx = w[T_M + r] * w[W_DX2S] + w[T_M + r + 1] * w[W_DX2S + 1] + w[T_M + r + 2] * w[W_DX2S + 2]
        s1 = sig[SIG_S1 + j]
        tau = (cx + w[T_G + j] + mx - g[G_K1 + j] * s1 + comp1[j]
               - eta1[j] * math.tanh(s1 / g[G_PSI1 + j]))
        sig[SIG_TAU + j] = tau
        x3d = tau / w[T_J + j]
        sig[SIG_X3D + j] = x3d
        w[W_DX3D + j] = (x3d - s[S_X3D_PREV + j]) / dt if started else 0.0
        s[S_X3D_PREV + j] = x3d
    c = g[G_NOM:G_NOM + N_CONSTANTS]
    for j in range(3):
        x3 = c[C_A1 + j] * x[X_P1 + j] - c[C_A2 + j] * x[X_P2 + j]
        e3 = x3 - sig[SIG_X3D + j]
        sig[SIG_E3 + j] = e3
        sig[SIG_S2 + j] = e3 + g[G_LAM2 + j] * s[S_Z3 + j]


@kernel
def valve_command(g, w, x, u, sig, comp2, eta2):
    """u of (21)/(34) with D2hat = ``comp2``: the bracket v, then v / F2 with F2 at sign(v)."""
    c = g[G_NOM:G_NOM + N_CONSTANTS]
    for j in range(3):
        s2, e3 = sig[SIG_S2 + j], sig[SIG_E3 + j]
        v = (w[W_DX3D + j] - w[T_F1 + j] * x[X_QD + j] - g[G_K2 + j] * s2 - g[G_LAM2 + j] * e3
             - w[T_J + j] * sig[SIG_S1 + j] - comp2[j] - eta2[j] * math.tanh(s2 / g[G_PSI2 + j]))
        f2 = valve_gain(w[T_K1 + j], w[T_K2 + j], c[C_KQ1 + j], c[C_KQ2 + j], x[X_P1 + j], x[X_P2 + j],
                        c[C_PS], c[C_PR], v >= 0.0)
        u[j] = v / f2


@kernel
def end_step(g, s, sig):
    """z3 += e3 dt (forward Euler) and mark the first step done."""
    dt = g[G_DT]
    for j in range(3):
        s[S_Z3 + j] = s[S_Z3 + j] + sig[SIG_E3 + j] * dt
    s[S_STARTED] = 1.0


@kernel
def bsmc_step(g, s, w, x, u, sig):
    """One BSMC step, eqs 10-21."""
    position_errors(g, w, x, sig)
    zero = w[W_ZERO:W_ZERO + 3]
    desired_force(g, s, w, x, sig, zero, g[G_ETA1:G_ETA1 + 3])
    valve_command(g, w, x, u, sig, zero, g[G_ETA2:G_ETA2 + 3])
    end_step(g, s, sig)


#: Table 2, BSMC (simulation column), verbatim.
PAPER_BSMC = {
    "lam1": (60.0, 60.0, 40.0),
    "lam2": (250.0, 1000.0, 50.0),
    "eta1": (50.0, 50.0, 50.0),
    "eta2": (100.0, 100.0, 100.0),
    "k1": (30.0, 25.0, 30.0),
    "k2": (1e3, 1e3, 5e4),
    # tanh widths (not in the paper; our choice, docs/paper-notes.md)
    "psi1": (0.05, 0.05, 0.05),      # rad/s
    "psi2": (10.0, 10.0, 100.0),     # N m, N m, N
}

#: One control update per 1e-4 s physics step.
TUNED_1E4_BSMC = dict(PAPER_BSMC, lam1=(60.0, 60.0, 60.0), k2=(1e3, 1e3, 1e4),
                      psi1=(0.02, 0.02, 0.05))

#: 10 ms control.
TUNED_10MS_BSMC = dict(PAPER_BSMC, lam1=(60.0, 60.0, 60.0), lam2=(1.0, 10.0, 80.0), k2=(1e3, 1e3, 700.0),
                       psi1=(0.05, 0.05, 0.2))

FAST_DT = 1e-3


class BSMC(KernelController):
    """Backstepping sliding mode control, eqs 10-21, Table 2."""

    name = "bsmc"
    PRESETS = {
        "tuned-1e-4": TUNED_1E4_BSMC,
        "tuned-10ms": TUNED_10MS_BSMC,
        "paper": PAPER_BSMC,
    }
    KERNEL_ID = KERNEL_BSMC
    KERNEL = bsmc_step
    SIGNALS = SIGNALS
    _N_STATE, _N_WORK = N_STATE, N_WORK

    @classmethod
    def default_preset(cls, dt: float) -> str:
        return "tuned-1e-4" if dt < FAST_DT else "tuned-10ms"

    def reset(self) -> None:
        p = self.params
        for key in GAIN_NAMES:
            p[key] = np.broadcast_to(np.asarray(p[key], dtype=float), (3,)).copy()
        self._init_buffers()
        self._g = np.concatenate([p[k] for k in GAIN_NAMES] + [np.array([self.dt]), self.nominal.consts])
        self._s = np.zeros(self._N_STATE)
        self._w = np.zeros(self._N_WORK)
        self.z3 = self._s[S_Z3:S_Z3 + 3]  # a live view

    def signals(self):
        return super().signals() if self._stepped else {}
