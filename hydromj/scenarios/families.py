"""Families of references drawn at random: a learned policy trained on many trajectories, not one.

A family is any object with ``draw(rng) -> reference``; the Gymnasium environment draws one per episode
(``randomize={"reference": family}``) from its seeded ``np_random``, so the same seed gives the same
episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .references import PointToPoint, as_joint_vector

__all__ = ["RandomPointToPoint"]

DEG = math.pi / 180.0


@dataclass(frozen=True)
class RandomPointToPoint:
    """Minimum-jerk moves through ``moves + 1`` waypoints drawn uniformly in ``low``..``high`` (rad, per joint).

    Each move lasts a time drawn from ``move_time`` (s) and each dwell one from ``dwell`` (s). The defaults
    stay inside the paper's workspace (joint 1 +-30 deg, joint 2 0..40 deg, joint 3 20..70 deg).
    """

    low: tuple = (-30 * DEG, 0.0, 20 * DEG)
    high: tuple = (30 * DEG, 40 * DEG, 70 * DEG)
    moves: int = 4
    move_time: tuple = (1.0, 3.0)
    dwell: tuple = (0.3, 1.5)

    def __post_init__(self):
        lo, hi = as_joint_vector(self.low, "low"), as_joint_vector(self.high, "high")
        if not np.all(lo <= hi):
            raise ValueError(f"need low <= high per joint, got {self.low!r}, {self.high!r}")
        if not (isinstance(self.moves, int) and self.moves >= 1):
            raise ValueError(f"moves must be a positive integer, got {self.moves!r}")
        for name in ("move_time", "dwell"):
            a, b = (float(v) for v in getattr(self, name))
            if not (0 <= a <= b and math.isfinite(b)) or (name == "move_time" and a <= 0):
                raise ValueError(f"{name} must be a (low, high) range of seconds, got {getattr(self, name)!r}")
        object.__setattr__(self, "low", tuple(lo))
        object.__setattr__(self, "high", tuple(hi))

    def draw(self, rng: np.random.Generator) -> PointToPoint:
        wp = rng.uniform(self.low, self.high, (self.moves + 1, 3))
        moves = rng.uniform(*self.move_time, self.moves)
        dwell = rng.uniform(*self.dwell, self.moves + 1)
        return PointToPoint(wp, moves, dwell)
