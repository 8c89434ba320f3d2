"""The joint-3 linkage geometry (Appendix A, eqs A3-A6): the cylinder's length, position and Jacobian in theta3.

One home for the geometry both sides need: the plant places the MJCF barrel and
slide with it, the nominal model builds J and F1 from it. Pure functions over
floats (numba kernels where available); no MuJoCo, no controllers.
"""

from __future__ import annotations

import math

from .._jit import kernel
from ..params import ArmParams


@kernel
def linkage_length(theta3: float, d1: float, d2: float) -> float:
    """Distance between the cylinder's hinges, sqrt(d1^2 + d2^2 - 2 d1 d2 cos(pi - theta3))."""
    return math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(theta3))


@kernel
def cylinder_position(theta3: float, d0: float, d1: float, d2: float) -> float:
    """x3a = d0 - L(theta3), eq A5 (A2 has a sign typo on d0)."""
    return d0 - linkage_length(theta3, d1, d2)


@kernel
def cylinder_jacobian(theta3: float, d1: float, d2: float) -> float:
    """J3 = d x3a / d theta3 = d1 d2 sin(theta3) / L, eq A3/A6."""
    return d1 * d2 * math.sin(theta3) / linkage_length(theta3, d1, d2)


def cylinder_jacobian_rate(theta3: float, dtheta3: float, d1: float, d2: float) -> float:
    """dJ3/dt."""
    L = linkage_length(theta3, d1, d2)
    dL = -d1 * d2 * math.sin(theta3) / L  # dL/dtheta3
    dj = d1 * d2 * (math.cos(theta3) * L - math.sin(theta3) * dL) / (L * L)
    return dj * dtheta3


def linkage_coordinates(theta3: float, dtheta3: float, arm: ArmParams) -> tuple[float, float, float, float]:
    """The cylinder linkage at theta3: barrel angle phi on link 2, slide position x3a, and their rates.

    phi = atan2(d2 sin th3, d1 + d2 cos th3) is the barrel's angle from link 2's axis
    at its hinge (d1 below joint 3); x3a is eq A5.
    """
    d0, d1, d2 = arm.d0, arm.d1, arm.d2
    L = linkage_length(theta3, d1, d2)
    phi = math.atan2(d2 * math.sin(theta3), d1 + d2 * math.cos(theta3))
    dphi = (d1 * d2 * math.cos(theta3) + d2 * d2) / (L * L)
    return phi, cylinder_position(theta3, d0, d1, d2), dphi * dtheta3, cylinder_jacobian(theta3, d1, d2) * dtheta3


def theta3_from_cylinder(x3a: float, d0: float, d1: float, d2: float) -> float:
    """Inverse of eq A5 on theta3 in [0, pi]."""
    L = d0 - x3a
    c = (L * L - d1 * d1 - d2 * d2) / (2.0 * d1 * d2)
    return math.acos(max(-1.0, min(1.0, c)))
