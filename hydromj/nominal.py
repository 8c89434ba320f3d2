"""The nominal model the controllers use: M0, C0, G0 (Appendix A), h, J (Appendix B), F1, F2 (eq 9).

It knows nothing of controllers or of MuJoCo. Joint conventions (Appendix A):
theta1 about the vertical axis, theta2 from the upward vertical, theta3 relative
to link 2; links 2 and 3 are point masses m2, m3 at their tips.

C0 is derived from the Lagrangian (Christoffel symbols of M0), not copied from
the paper, whose C11, C12 and C21 carry typos (docs/paper-notes.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import hydraulics as _hydraulics
from .params import ArmParams, HydraulicParams, PlantConfig


def linkage_length(theta3: float, d1: float, d2: float) -> float:
    """Distance between the cylinder's hinges, sqrt(d1^2 + d2^2 - 2 d1 d2 cos(pi - theta3))."""
    return math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(theta3))


def cylinder_position(theta3: float, d0: float, d1: float, d2: float) -> float:
    """x3a = d0 - L(theta3), eq A5 (A2 has a sign typo on d0)."""
    return d0 - linkage_length(theta3, d1, d2)


def cylinder_jacobian(theta3: float, d1: float, d2: float) -> float:
    """J3 = d x3a / d theta3 = d1 d2 sin(theta3) / L, eq A3/A6."""
    return d1 * d2 * math.sin(theta3) / linkage_length(theta3, d1, d2)


def cylinder_jacobian_rate(theta3: float, dtheta3: float, d1: float, d2: float) -> float:
    """dJ3/dt."""
    L = linkage_length(theta3, d1, d2)
    dL = -d1 * d2 * math.sin(theta3) / L  # dL/dtheta3
    dj = d1 * d2 * (math.cos(theta3) * L - math.sin(theta3) * dL) / (L * L)
    return dj * dtheta3


def theta3_from_cylinder(x3a: float, d0: float, d1: float, d2: float) -> float:
    """Inverse of eq A5 on theta3 in [0, pi]."""
    L = d0 - x3a
    c = (L * L - d1 * d1 - d2 * d2) / (2.0 * d1 * d2)
    return math.acos(max(-1.0, min(1.0, c)))


@dataclass(frozen=True)
class NominalModel:
    """The model of Appendices A and B with the arm's nominal (unloaded) parameters."""

    arm: ArmParams
    hydraulics: HydraulicParams

    @classmethod
    def from_config(cls, cfg: PlantConfig) -> "NominalModel":
        """The model a controller gets: the plant's parameters scaled by ``cfg.mismatch``."""
        mm = cfg.mismatch
        arm = dataclasses.replace(cfg.arm, link_masses=tuple(
            m * s for m, s in zip(cfg.arm.link_masses, mm.link_mass_scale)))
        h = cfg.hydraulics
        hyd = dataclasses.replace(
            h, bulk_modulus=h.bulk_modulus * mm.bulk_modulus_scale,
            flow_gain_head=tuple(k * s for k, s in zip(h.flow_gain_head, mm.flow_gain_scale)),
            flow_gain_rod=tuple(k * s for k, s in zip(h.flow_gain_rod, mm.flow_gain_scale)))
        return cls(arm, hyd)

    # ----------------------------------------------------------------- manipulator

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M0(q), Appendix A."""
        _, m2, m3 = self.arm.link_masses
        l2, l3 = self.arm.l2, self.arm.l3
        s2, c3 = math.sin(q[1]), math.cos(q[2])
        s23 = math.sin(q[1] + q[2])
        r3 = l2 * s2 + l3 * s23  # horizontal distance of m3 from the vertical axis
        m11 = m2 * (l2 * s2) ** 2 + m3 * r3 * r3
        m22 = (m2 + m3) * l2 * l2 + 2.0 * m3 * l2 * l3 * c3 + m3 * l3 * l3
        m23 = m3 * l3 * l3 + m3 * l2 * l3 * c3
        m33 = m3 * l3 * l3
        return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, m33]])

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C0(q, qd) from the Christoffel symbols of M0, so that Mdot - 2C is skew."""
        _, m2, m3 = self.arm.link_masses
        l2, l3 = self.arm.l2, self.arm.l3
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        s3 = math.sin(q[2])
        s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
        r3 = l2 * s2 + l3 * s23
        # half the partial derivatives of m11 with respect to theta2 and theta3
        h2 = m2 * l2 * l2 * s2 * c2 + m3 * r3 * (l2 * c2 + l3 * c23)
        h3 = m3 * r3 * l3 * c23
        b = m3 * l2 * l3 * s3
        qd1, qd2, qd3 = qd
        return np.array([
            [h2 * qd2 + h3 * qd3, h2 * qd1, h3 * qd1],
            [-h2 * qd1, -b * qd3, -b * (qd2 + qd3)],
            [-h3 * qd1, b * qd2, 0.0],
        ])

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G0(q), Appendix A."""
        _, m2, m3 = self.arm.link_masses
        l2, l3, g = self.arm.l2, self.arm.l3, self.arm.gravity
        s2, s23 = math.sin(q[1]), math.sin(q[1] + q[2])
        g3 = -m3 * l3 * g * s23
        return np.array([0.0, g3 - (m2 + m3) * g * l2 * s2, g3])

    def mass_matrix_rate(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """dM0/dt = C0 + C0^T (a property of the Christoffel form)."""
        c = self.coriolis_matrix(q, qd)
        return c + c.T

    # ----------------------------------------------------------------- actuator kinematics

    def actuator_positions(self, q: np.ndarray) -> np.ndarray:
        """x_a = h(q), eq A5."""
        a = self.arm
        return np.array([q[0], q[1], cylinder_position(q[2], a.d0, a.d1, a.d2)])

    def actuator_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) = dh/dq, eq A6 (diagonal)."""
        return np.diag([1.0, 1.0, cylinder_jacobian(q[2], self.arm.d1, self.arm.d2)])

    def actuator_jacobian_rate(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """dJ/dt."""
        return np.diag([0.0, 0.0, cylinder_jacobian_rate(q[2], qd[2], self.arm.d1, self.arm.d2)])

    # ----------------------------------------------------------------- force dynamics (eq 9)

    def _kappas(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = self.hydraulics
        x = self.actuator_positions(q)
        v1 = np.asarray(h.head_volume0) + np.asarray(h.head_area) * x
        v2 = np.asarray(h.rod_volume0) - np.asarray(h.rod_area) * x
        return h.bulk_modulus * np.asarray(h.head_area) / v1, h.bulk_modulus * np.asarray(h.rod_area) / v2

    def force_velocity_gain(self, q: np.ndarray) -> np.ndarray:
        """F1 of eq 9: d(A1 P1 - A2 P2)/dt = F1 qdot + F2 u; F1 = -(k1 A1 + k2 A2) J, diagonal."""
        h = self.hydraulics
        k1, k2 = self._kappas(q)
        stiff = k1 * np.asarray(h.head_area) + k2 * np.asarray(h.rod_area)
        return -np.diag(stiff) @ self.actuator_jacobian(q)

    def force_valve_gain(self, q: np.ndarray, p_head: np.ndarray, p_rod: np.ndarray,
                         u_sign: np.ndarray) -> np.ndarray:
        """F2 of eq 9 (diagonal entries): k1 kq1 xi1 + k2 kq2 xi2, xi chosen by sign(u), eq 7.

        Square roots of negative drops are taken as zero and the result floored
        at a small positive number (Remark 1), so F2 is always invertible.
        """
        h = self.hydraulics
        k1, k2 = self._kappas(q)
        ps, pr = h.supply_pressure, h.tank_pressure
        p_head, p_rod = np.asarray(p_head), np.asarray(p_rod)
        pos = np.asarray(u_sign) >= 0
        xi1 = np.sqrt(np.maximum(np.where(pos, ps - p_head, p_head - pr), 0.0))
        xi2 = np.sqrt(np.maximum(np.where(pos, p_rod - pr, ps - p_rod), 0.0))
        f2 = k1 * np.asarray(h.flow_gain_head) * xi1 + k2 * np.asarray(h.flow_gain_rod) * xi2
        floor = 1e-3 * (k1 * np.asarray(h.flow_gain_head) + k2 * np.asarray(h.flow_gain_rod)) * math.sqrt(ps - pr)
        return np.maximum(f2, floor)

    def actuator_forces(self, p_head: np.ndarray, p_rod: np.ndarray) -> np.ndarray:
        """x3 = A1 P1 - A2 P2."""
        h = self.hydraulics
        return np.asarray(h.head_area) * p_head - np.asarray(h.rod_area) * p_rod

    def joint_torques(self, q: np.ndarray, p_head: np.ndarray, p_rod: np.ndarray) -> np.ndarray:
        """tau = J(q) (A1 P1 - A2 P2), eq 4."""
        return self.actuator_jacobian(q) @ self.actuator_forces(p_head, p_rod)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M0^-1 (tau - C0 qd - G0), eq 1 without disturbances."""
        return np.linalg.solve(self.mass_matrix(q), tau - self.coriolis_matrix(q, qd) @ qd - self.gravity(q))


def hydraulic_natural_frequencies(nominal: NominalModel, q: np.ndarray) -> np.ndarray:
    """Natural frequency (rad/s) of each actuator's oil column at pose ``q``, valves closed.

    omega_j^2 = k_j / m_j with k_j = hydraulic_stiffness (N/m or N m/rad) and the
    actuator-space effective mass m_j = 1 / (J M0^-1 J^T)_jj: the inertia actuator
    j accelerates when the other actuators' forces are held fixed. Gravity
    stiffness and the linkage bodies are left out.
    """
    q = np.asarray(q, dtype=float)
    jac = nominal.actuator_jacobian(q)
    inv_mass = jac @ np.linalg.solve(nominal.mass_matrix(q), jac.T)
    k = _hydraulics.hydraulic_stiffness(nominal.actuator_positions(q), nominal.hydraulics)
    return np.sqrt(k * np.diag(inv_mass))
