"""The nominal model the controllers use: M0, C0, G0 (Appendix A), h, J (Appendix B), F1, F2 (eq 9).

It knows nothing of controllers or of MuJoCo. Joint conventions (Appendix A):
theta1 about the vertical axis, theta2 from the upward vertical, theta3 relative
to link 2; links 2 and 3 are point masses m2, m3 at their tips.

C0 is derived from the Lagrangian (Christoffel symbols of M0), not copied from
the paper, whose C11, C12 and C21 carry typos (docs/paper-notes.md).

The formulas have one home: the kernels below, pure functions over floats and
flat float64 arrays (compiled by numba where available, see :mod:`hydromj._jit`).
:func:`nominal_terms_into` evaluates M0, C0, G0, J, F1 and the chamber
stiffnesses for one state from a constants array (:func:`nominal_constants`),
:func:`valve_gain` one actuator's F2. :class:`NominalModel`'s methods and the
controllers' kernels both call them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..physics import hydraulics as _hydraulics
from .._jit import kernel
from ..layout import Layout
from ..params import ArmParams, HydraulicParams, PlantConfig, SensorParams, plant_config
from ..physics.linkage import (cylinder_jacobian, cylinder_jacobian_rate, cylinder_position,  # noqa: F401 (re-exported)
                               linkage_coordinates, linkage_length, theta3_from_cylinder)

#: Layout of the constants array (nominal_constants): scalars, then one triple per actuator.
CONSTANTS = Layout("NominalConstants", [
    ("m2", 1), ("m3", 1), ("l2", 1), ("l3", 1), ("g", 1), ("d0", 1), ("d1", 1), ("d2", 1),
    ("beta", 1), ("ps", 1), ("pr", 1),
    ("a1", 3), ("a2", 3), ("v10", 3), ("v20", 3), ("kq1", 3), ("kq2", 3), ("leak", 3)])
_C = CONSTANTS.at
C_M2, C_M3, C_L2, C_L3, C_G, C_D0, C_D1, C_D2, C_BETA, C_PS, C_PR = (
    _C.m2, _C.m3, _C.l2, _C.l3, _C.g, _C.d0, _C.d1, _C.d2, _C.beta, _C.ps, _C.pr)
C_A1, C_A2, C_V10, C_V20, C_KQ1, C_KQ2, C_LEAK = _C.a1, _C.a2, _C.v10, _C.v20, _C.kq1, _C.kq2, _C.leak
N_CONSTANTS = CONSTANTS.size

#: Layout of the terms array (nominal_terms_into): M0 and C0 row-major 3x3, then 3-vectors.
TERMS = Layout("NominalTerms", [("M", 9), ("C", 9), ("G", 3), ("J", 3), ("F1", 3), ("kappa1", 3),
                                ("kappa2", 3), ("x_a", 3)])
_T = TERMS.at
T_M, T_C, T_G, T_J, T_F1, T_K1, T_K2, T_XA = _T.M, _T.C, _T.G, _T.J, _T.F1, _T.kappa1, _T.kappa2, _T.x_a
N_TERMS = TERMS.size


def nominal_constants(arm: ArmParams, hyd: HydraulicParams) -> np.ndarray:
    """The flat float64 array of parameters the kernels read (layout ``C_*``)."""
    c = np.zeros(N_CONSTANTS)
    _, m2, m3 = arm.link_masses
    c[[C_M2, C_M3, C_L2, C_L3, C_G, C_D0, C_D1, C_D2]] = m2, m3, arm.l2, arm.l3, arm.gravity, arm.d0, arm.d1, arm.d2
    c[[C_BETA, C_PS, C_PR]] = hyd.bulk_modulus, hyd.supply_pressure, hyd.tank_pressure
    for start, values in ((C_A1, hyd.head_area), (C_A2, hyd.rod_area), (C_V10, hyd.head_volume0),
                          (C_V20, hyd.rod_volume0), (C_KQ1, hyd.flow_gain_head), (C_KQ2, hyd.flow_gain_rod),
                          (C_LEAK, hyd.leakage_coeff)):
        c[start:start + 3] = np.broadcast_to(np.asarray(values, dtype=float), (3,))
    return c


@kernel
def nominal_terms_into(q1, q2, q3, qd1, qd2, qd3, c, out):
    """Write M0, C0 (Christoffel form), G0, J (diagonal), F1 (diagonal), kappa1, kappa2, x_a into ``out``.

    ``c`` is :func:`nominal_constants`; ``out`` has ``N_TERMS`` entries, layout ``T_*``.
    kappa1 = beta A1 / V1(x_a), kappa2 = beta A2 / V2(x_a); F1 = -(kappa1 A1 + kappa2 A2) J (eq 9).
    """
    m2, m3, l2, l3, g = c[C_M2], c[C_M3], c[C_L2], c[C_L3], c[C_G]
    s2, c2 = math.sin(q2), math.cos(q2)
    s3, c3 = math.sin(q3), math.cos(q3)
    s23, c23 = math.sin(q2 + q3), math.cos(q2 + q3)
    r3 = l2 * s2 + l3 * s23  # horizontal distance of m3 from the vertical axis
    ls2 = l2 * s2
    # M0, Appendix A
    m22 = (m2 + m3) * l2 * l2 + 2.0 * m3 * l2 * l3 * c3 + m3 * l3 * l3
    m23 = m3 * l3 * l3 + m3 * l2 * l3 * c3
    out[T_M + 0] = m2 * ls2 * ls2 + m3 * r3 * r3
    out[T_M + 1] = 0.0
    out[T_M + 2] = 0.0
    out[T_M + 3] = 0.0
    out[T_M + 4] = m22
    out[T_M + 5] = m23
    out[T_M + 6] = 0.0
    out[T_M + 7] = m23
    out[T_M + 8] = m3 * l3 * l3
    # C0: h2, h3 are half the partial derivatives of m11 with respect to theta2 and theta3
    h2 = m2 * l2 * l2 * s2 * c2 + m3 * r3 * (l2 * c2 + l3 * c23)
    h3 = m3 * r3 * l3 * c23
    b = m3 * l2 * l3 * s3
    out[T_C + 0] = h2 * qd2 + h3 * qd3
    out[T_C + 1] = h2 * qd1
    out[T_C + 2] = h3 * qd1
    out[T_C + 3] = -h2 * qd1
    out[T_C + 4] = -b * qd3
    out[T_C + 5] = -b * (qd2 + qd3)
    out[T_C + 6] = -h3 * qd1
    out[T_C + 7] = b * qd2
    out[T_C + 8] = 0.0
    # G0
    g3 = -m3 * l3 * g * s23
    out[T_G + 0] = 0.0
    out[T_G + 1] = g3 - (m2 + m3) * g * l2 * s2
    out[T_G + 2] = g3
    # h(q) and J(q), eqs A5, A6
    d1, d2 = c[C_D1], c[C_D2]
    link = linkage_length(q3, d1, d2)
    out[T_J + 0] = 1.0
    out[T_J + 1] = 1.0
    out[T_J + 2] = d1 * d2 * s3 / link
    out[T_XA + 0] = q1
    out[T_XA + 1] = q2
    out[T_XA + 2] = c[C_D0] - link
    # chamber stiffnesses and F1, eq 9
    beta = c[C_BETA]
    for j in range(3):
        a1, a2, xa = c[C_A1 + j], c[C_A2 + j], out[T_XA + j]
        k1 = beta * a1 / (c[C_V10 + j] + a1 * xa)
        k2 = beta * a2 / (c[C_V20 + j] - a2 * xa)
        out[T_K1 + j] = k1
        out[T_K2 + j] = k2
        out[T_F1 + j] = -(k1 * a1 + k2 * a2) * out[T_J + j]


@kernel
def leak_command(kappa1, kappa2, kq1, kq2, a1, a2, leak, ps, pr, force):
    """The valve command (V) that supplies the internal leak (eq 48) while the actuator holds ``force``,
    from the nominal model alone: no measured pressure, so no pressure feedback.

    The chamber pressures that hold ``force`` with the valve near null share the drops across its two
    edges (equal flow through equal edges: Ps - P1 = P2 - Pr), so P1 + P2 = Ps + Pr and
    A1 P1 - A2 P2 = force give P1, P2; the leak v (P1 - P2) drains the force at (kappa1 + kappa2) v
    (P1 - P2), which the valve's F2 at those pressures replaces (eq 9 with the leak term).
    """
    p1 = (force + a2 * (ps + pr)) / (a1 + a2)
    p1 = pr if p1 < pr else (ps if p1 > ps else p1)
    p2 = ps + pr - p1
    dp = p1 - p2
    rate = (kappa1 + kappa2) * leak * dp
    return rate / valve_gain(kappa1, kappa2, kq1, kq2, p1, p2, ps, pr, dp >= 0.0)


@kernel
def valve_gain(kappa1, kappa2, kq1, kq2, p1, p2, ps, pr, positive):
    """F2 of eq 9 for one actuator: kappa1 kq1 xi1 + kappa2 kq2 xi2, xi chosen by sign(u), eq 7.

    ``positive`` is u >= 0. Square roots of negative drops are taken as zero and
    the result floored at 1e-3 of its full-drop value (Remark 1), so F2 > 0.
    """
    if positive:
        d1, d2 = ps - p1, p2 - pr
    else:
        d1, d2 = p1 - pr, ps - p2
    xi1 = math.sqrt(0.0 if d1 < 0.0 else d1)
    xi2 = math.sqrt(0.0 if d2 < 0.0 else d2)
    c1, c2 = kappa1 * kq1, kappa2 * kq2
    f2 = c1 * xi1 + c2 * xi2
    floor = 1e-3 * (c1 + c2) * math.sqrt(ps - pr)
    return floor if f2 < floor else f2


def _vec3(v) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), (3,)))


def nominal_terms(q, qd, consts: np.ndarray):
    """(M0, C0, G0, J, F1, kappa1, kappa2) at (q, qd): 3x3, 3x3 and diagonal entries, from :func:`nominal_terms_into`."""
    q, qd = _vec3(q), _vec3(qd)
    out = np.empty(N_TERMS)
    nominal_terms_into(float(q[0]), float(q[1]), float(q[2]), float(qd[0]), float(qd[1]), float(qd[2]),
                       consts, out)
    return (out[T_M:T_M + 9].reshape(3, 3), out[T_C:T_C + 9].reshape(3, 3), out[T_G:T_G + 3],
            out[T_J:T_J + 3], out[T_F1:T_F1 + 3], out[T_K1:T_K1 + 3], out[T_K2:T_K2 + 3])


_ZERO3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class NominalModel:
    """The model of Appendices A and B with the arm's nominal (unloaded) parameters.

    ``consts`` holds the parameters as the kernels read them (:func:`nominal_constants`).
    """

    arm: ArmParams
    hydraulics: HydraulicParams
    #: The sensors' data sheet (encoder counts, noise levels): what a measurement filter is designed for.
    sensors: SensorParams = SensorParams()

    def __post_init__(self):
        object.__setattr__(self, "consts", nominal_constants(self.arm, self.hydraulics))

    @classmethod
    def from_config(cls, cfg: PlantConfig) -> "NominalModel":
        """The model a controller gets: the plant's parameters scaled by ``cfg.mismatch`` (None: Table 1's)."""
        cfg = plant_config(cfg, "cfg")
        mm = cfg.mismatch
        arm = dataclasses.replace(cfg.arm, link_masses=tuple(
            m * s for m, s in zip(cfg.arm.link_masses, mm.link_mass_scale)))
        h = cfg.hydraulics
        hyd = dataclasses.replace(
            h, bulk_modulus=h.bulk_modulus * mm.bulk_modulus_scale,
            flow_gain_head=tuple(k * s for k, s in zip(h.flow_gain_head, mm.flow_gain_scale)),
            flow_gain_rod=tuple(k * s for k, s in zip(h.flow_gain_rod, mm.flow_gain_scale)),
            leakage_coeff=tuple(k * s for k, s in zip(h.leakage_coeff, mm.leakage_scale)),
            supply_pressure=h.supply_pressure * mm.supply_pressure_scale)
        return cls(arm, hyd, cfg.sensors)

    @property
    def valve_limit(self) -> float:
        """The valves' rated command (V), known to the designer; 0 means unlimited (the ideal valve)."""
        return float(self.hydraulics.valve_limit)

    def terms(self, q, qd=_ZERO3):
        """(M0, C0, G0, J, F1, kappa1, kappa2) at (q, qd), as :func:`nominal_terms`."""
        return nominal_terms(q, qd, self.consts)

    # ----------------------------------------------------------------- manipulator

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M0(q), Appendix A."""
        return self.terms(q)[0]

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C0(q, qd) from the Christoffel symbols of M0, so that Mdot - 2C is skew."""
        return self.terms(q, qd)[1]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G0(q), Appendix A."""
        return self.terms(q)[2]

    def mass_matrix_rate(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """dM0/dt = C0 + C0^T (a property of the Christoffel form)."""
        c = self.coriolis_matrix(q, qd)
        return c + c.T

    # ----------------------------------------------------------------- actuator kinematics

    def actuator_positions(self, q: np.ndarray) -> np.ndarray:
        """x_a = h(q), eq A5."""
        a = self.arm
        return np.array([q[0], q[1], cylinder_position(float(q[2]), a.d0, a.d1, a.d2)])

    def actuator_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) = dh/dq, eq A6 (diagonal)."""
        return np.diag(self.terms(q)[3])

    def actuator_jacobian_rate(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """dJ/dt."""
        return np.diag([0.0, 0.0, cylinder_jacobian_rate(q[2], qd[2], self.arm.d1, self.arm.d2)])

    # ----------------------------------------------------------------- force dynamics (eq 9)

    def _kappas(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        terms = self.terms(q)
        return terms[5], terms[6]

    def force_velocity_gain(self, q: np.ndarray) -> np.ndarray:
        """F1 of eq 9: d(A1 P1 - A2 P2)/dt = F1 qdot + F2 u; F1 = -(k1 A1 + k2 A2) J, diagonal."""
        return np.diag(self.terms(q)[4])

    def force_valve_gain(self, q: np.ndarray, p_head: np.ndarray, p_rod: np.ndarray,
                         u_sign: np.ndarray) -> np.ndarray:
        """F2 of eq 9 (diagonal entries): k1 kq1 xi1 + k2 kq2 xi2, xi chosen by sign(u), eq 7.

        Square roots of negative drops are taken as zero and the result floored
        at a small positive number (Remark 1), so F2 is always invertible
        (:func:`valve_gain`).
        """
        k1, k2 = self._kappas(q)
        c = self.consts
        p_head, p_rod, sign = _vec3(p_head), _vec3(p_rod), _vec3(u_sign)
        return np.array([valve_gain(float(k1[j]), float(k2[j]), float(c[C_KQ1 + j]), float(c[C_KQ2 + j]),
                                    float(p_head[j]), float(p_rod[j]), float(c[C_PS]), float(c[C_PR]),
                                    bool(sign[j] >= 0)) for j in range(3)])

    def actuator_forces(self, p_head: np.ndarray, p_rod: np.ndarray) -> np.ndarray:
        """x3 = A1 P1 - A2 P2 (:func:`hydromj.physics.hydraulics.actuator_forces` with the nominal areas)."""
        return _hydraulics.actuator_forces(p_head, p_rod, self.hydraulics)

    def joint_torques(self, q: np.ndarray, p_head: np.ndarray, p_rod: np.ndarray) -> np.ndarray:
        """tau = J(q) (A1 P1 - A2 P2), eq 4."""
        return self.actuator_jacobian(q) @ self.actuator_forces(p_head, p_rod)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M0^-1 (tau - C0 qd - G0), eq 1 without disturbances."""
        mass, cor, grav, *_ = self.terms(q, qd)
        return np.linalg.solve(mass, tau - cor @ qd - grav)


def hydraulic_natural_frequencies(nominal: NominalModel, q: np.ndarray) -> np.ndarray:
    """The uncoupled approximation (rad/s) of each actuator's oil-column mode at pose ``q``, valves closed.

    omega_j^2 = k_j / m_j with k_j = hydraulic_stiffness (N/m or N m/rad) and the
    actuator-space effective mass m_j = 1 / (J M0^-1 J^T)_jj: the inertia actuator
    j accelerates when the other actuators' forces are held fixed. Gravity
    stiffness and the linkage bodies are left out. Exact for joint 1 (inertially
    decoupled in M0); for the coupled joint 2-3 block it is not the plant's modes
    (it overstates the lowest by about 40 %): those are :func:`hydromj.analysis.linearize`'s
    (``scripts/modes.py``).
    """
    q = np.asarray(q, dtype=float)
    jac = nominal.actuator_jacobian(q)
    inv_mass = jac @ np.linalg.solve(nominal.mass_matrix(q), jac.T)
    k = _hydraulics.hydraulic_stiffness(nominal.actuator_positions(q), nominal.hydraulics)
    return np.sqrt(k * np.diag(inv_mass))

