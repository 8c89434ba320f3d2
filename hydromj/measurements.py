"""The two records that cross the controller boundary: what the rig measures and what it should do."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Measurements:
    """What a real rig measures at a control instant.

    Joint encoders (rad, rad/s) and the two chamber-pressure sensors of each
    actuator (Pa, absolute). Index j is joint j+1.
    """

    time: float
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    head_pressures: np.ndarray
    rod_pressures: np.ndarray


@dataclass(frozen=True)
class Reference:
    """Desired joint trajectory at a control instant: position, velocity, acceleration (rad, rad/s, rad/s^2)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
