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

Discrete-time choices (docs/controller-notes.md):
- dx3d is the backward difference of x3d over the control period (zero at the
  first call). x3d depends on the measured qd, whose derivative (the
  acceleration) is not measured, so no analytic form is available.
- z3 is a forward-Euler sum: s2 at step k uses z3 = sum_{i<k} e3_i dt.
- F2 depends on sign(u) (eq 7); F2 > 0, so sign(u) = sign of the bracket in (21)
  and F2 is evaluated with that sign.

Table 2's c1 and c2 are lam1 and lam2.
"""

from __future__ import annotations

import math

import numpy as np

from ..nominal import NominalModel
from .base import Controller

#: Table 2, BSMC (simulation column), verbatim.
PAPER_BSMC = {
    "lam1": (60.0, 60.0, 40.0),
    "lam2": (250.0, 1000.0, 50.0),
    "eta1": (50.0, 50.0, 50.0),
    "eta2": (100.0, 100.0, 100.0),
    "k1": (30.0, 25.0, 30.0),
    "k2": (1e3, 1e3, 5e4),
    # tanh widths (not in the paper; our choice, docs/controller-notes.md)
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


class NominalTerms:
    """The nominal model's M0, C0, G0, J, F1 and F2 for one state, computed fast.

    Same formulas as :class:`hydromj.nominal.NominalModel` (tests/test_bsmc.py
    checks they agree to round-off), with the constant arrays precomputed and
    the trigonometry shared, so one control step costs a few tens of us.
    """

    def __init__(self, nominal: NominalModel):
        a, h = nominal.arm, nominal.hydraulics
        _, self.m2, self.m3 = (float(v) for v in a.link_masses)
        self.l2, self.l3, self.g = float(a.l2), float(a.l3), float(a.gravity)
        self.d0, self.d1, self.d2 = float(a.d0), float(a.d1), float(a.d2)
        self.a1 = np.asarray(h.head_area, dtype=float)
        self.a2 = np.asarray(h.rod_area, dtype=float)
        self.v10 = np.asarray(h.head_volume0, dtype=float)
        self.v20 = np.asarray(h.rod_volume0, dtype=float)
        self.beta = float(h.bulk_modulus)
        self.kq1 = np.asarray(h.flow_gain_head, dtype=float)
        self.kq2 = np.asarray(h.flow_gain_rod, dtype=float)
        self.ps, self.pr = float(h.supply_pressure), float(h.tank_pressure)
        self._sqrt_ds = math.sqrt(self.ps - self.pr)

    def evaluate(self, q: np.ndarray, qd: np.ndarray):
        """Return M0 (3x3), C0 (3x3), G0, J (diagonal entries), F1 (diagonal entries), k1, k2."""
        m2, m3, l2, l3, g = self.m2, self.m3, self.l2, self.l3, self.g
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        s3, c3 = math.sin(q[2]), math.cos(q[2])
        s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
        r3 = l2 * s2 + l3 * s23
        m11 = m2 * (l2 * s2) ** 2 + m3 * r3 * r3
        m22 = (m2 + m3) * l2 * l2 + 2.0 * m3 * l2 * l3 * c3 + m3 * l3 * l3
        m23 = m3 * l3 * l3 + m3 * l2 * l3 * c3
        m33 = m3 * l3 * l3
        mass = np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, m33]])
        h2 = m2 * l2 * l2 * s2 * c2 + m3 * r3 * (l2 * c2 + l3 * c23)
        h3 = m3 * r3 * l3 * c23
        b = m3 * l2 * l3 * s3
        qd1, qd2, qd3 = float(qd[0]), float(qd[1]), float(qd[2])
        cor = np.array([[h2 * qd2 + h3 * qd3, h2 * qd1, h3 * qd1],
                        [-h2 * qd1, -b * qd3, -b * (qd2 + qd3)],
                        [-h3 * qd1, b * qd2, 0.0]])
        g3 = -m3 * l3 * g * s23
        grav = np.array([0.0, g3 - (m2 + m3) * g * l2 * s2, g3])
        d1, d2 = self.d1, self.d2
        link = math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * c3)
        jac = np.array([1.0, 1.0, d1 * d2 * s3 / link])
        xa = np.array([q[0], q[1], self.d0 - link])
        k1 = self.beta * self.a1 / (self.v10 + self.a1 * xa)
        k2 = self.beta * self.a2 / (self.v20 - self.a2 * xa)
        f1 = -(k1 * self.a1 + k2 * self.a2) * jac
        return mass, cor, grav, jac, f1, k1, k2

    def valve_gain(self, k1, k2, p1, p2, positive):
        """F2 (diagonal entries) for the sign pattern ``positive`` (u >= 0), eq 7 and Remark 1."""
        xi1 = np.sqrt(np.maximum(np.where(positive, self.ps - p1, p1 - self.pr), 0.0))
        xi2 = np.sqrt(np.maximum(np.where(positive, p2 - self.pr, self.ps - p2), 0.0))
        c1, c2 = k1 * self.kq1, k2 * self.kq2
        return np.maximum(c1 * xi1 + c2 * xi2, 1e-3 * (c1 + c2) * self._sqrt_ds)


class BSMC(Controller):
    """Backstepping sliding mode control, eqs 10-21, Table 2."""

    name = "bsmc"
    PRESETS = {
        "tuned-1e-4": TUNED_1E4_BSMC,
        "tuned-10ms": TUNED_10MS_BSMC,
        "paper": PAPER_BSMC,
    }

    @classmethod
    def default_preset(cls, dt: float) -> str:
        return "tuned-1e-4" if dt < FAST_DT else "tuned-10ms"

    # ------------------------------------------------------------------ setup

    def reset(self) -> None:
        p = self.params
        for key in ("lam1", "lam2", "eta1", "eta2", "k1", "k2", "psi1", "psi2"):
            p[key] = np.broadcast_to(np.asarray(p[key], dtype=float), (3,)).copy()
        self._terms = NominalTerms(self.nominal)
        self._a1, self._a2 = self._terms.a1, self._terms.a2
        self.z3 = np.zeros(3)
        self._x3d_prev: np.ndarray | None = None
        self._sig: dict[str, np.ndarray] = {}

    # ------------------------------------------------------------------ the two loops

    def _robust1(self) -> np.ndarray:
        """The robust gain eta1 of (14) at this step (ABSMC adapts it)."""
        return self.params["eta1"]

    def _robust2(self) -> np.ndarray:
        return self.params["eta2"]

    def _compensation1(self, e, de, s1) -> np.ndarray:
        """D1-hat of (33), added to the desired torque; zero for BSMC."""
        return 0.0

    def _compensation2(self, e3, s2) -> np.ndarray:
        """D2-hat of (34), subtracted in the control; zero for BSMC."""
        return 0.0

    def _adapt(self, e, de, s1, e3, s2) -> None:
        """Advance adaptive states by one period (ABSMC)."""

    def position_loop(self, ref, q, qd, mass, cor, grav):
        """Return (e, de, s1, tau_d) with tau_d = J x3d the desired joint torque, eq 14/33."""
        p = self.params
        e = q - ref.position
        de = qd - ref.velocity
        s1 = de + p["lam1"] * e
        x2s = ref.velocity - p["lam1"] * e
        dx2s = ref.acceleration - p["lam1"] * de
        tau_d = (cor @ x2s + grav + mass @ dx2s
                 - p["k1"] * s1 + self._compensation1(e, de, s1) - self._robust1() * np.tanh(s1 / p["psi1"]))
        return e, de, s1, tau_d

    def step(self, t, reference, measurements):
        p = self.params
        q = np.asarray(measurements.joint_positions, dtype=float)
        qd = np.asarray(measurements.joint_velocities, dtype=float)
        p1 = np.asarray(measurements.head_pressures, dtype=float)
        p2 = np.asarray(measurements.rod_pressures, dtype=float)

        mass, cor, grav, jac, f1, k1, k2 = self._terms.evaluate(q, qd)
        e, de, s1, tau_d = self.position_loop(reference, q, qd, mass, cor, grav)
        x3d = tau_d / jac
        dx3d = np.zeros(3) if self._x3d_prev is None else (x3d - self._x3d_prev) / self.dt
        self._x3d_prev = x3d

        x3 = self._a1 * p1 - self._a2 * p2
        e3 = x3 - x3d
        s2 = e3 + p["lam2"] * self.z3
        v = (dx3d - f1 * qd - p["k2"] * s2 - p["lam2"] * e3 - jac * s1
             - self._compensation2(e3, s2) - self._robust2() * np.tanh(s2 / p["psi2"]))
        f2 = self._terms.valve_gain(k1, k2, p1, p2, v >= 0.0)
        u = v / f2

        self._sig = {"torque_desired": tau_d, "force_desired": x3d, "force_error": e3, "s1": s1, "s2": s2}
        self._adapt(e, de, s1, e3, s2)
        self.z3 = self.z3 + e3 * self.dt
        return u

    def signals(self):
        return dict(self._sig)

