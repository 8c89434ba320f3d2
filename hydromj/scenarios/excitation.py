"""An excitation experiment for parameter identification: a multi-sine per joint, as a Scenario.

Each joint follows its own sum of sinusoids (Schroeder phases, so the peak stays near the RMS) on
frequencies no other joint uses, so each joint's response can be told apart from its neighbours'
through the coupled dynamics. Under a stabilising controller (the tuned PID) the arm sweeps:

- **speeds of both signs and many sizes**, crossing zero several times a second: the viscous
  friction (proportional to speed) and the Coulomb friction (constant, flipping with the sign)
  differ at every crossing and in every fast stretch, so they are separable;
- **valve openings of both signs**: a positive opening feeds the head chamber from supply and
  drains the rod chamber, a negative one the reverse, so the head and rod flow gains (and the
  supply pressure, through sqrt(Ps - P)) act at different instants;
- **load pressures that change with the pose and the acceleration** (gravity of the raised arm,
  inertia at up to 2 Hz): the leak v (P1 - P2) is a flow lost in proportion to the load pressure,
  which separates it from the flow gain (a flow in proportion to the opening);
- **pressure transients at every change of acceleration**: the compressibility flow V/beta dP/dt
  is what sets the bulk modulus apart; it grows with the excitation's top frequency.

The band (0.1-2 Hz) stays far below the hydraulic modes (41-899 Hz) and within what the 10 ms
controller tracks; the amplitudes keep every joint inside its range and away from the folded
upright pose (docs/identification.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..measurements import Reference
from .paper import DEG, Scenario

__all__ = ["MultiSineExcitation", "excitation_scenario", "EXCITATION_DURATION"]

#: Seconds of the default experiment: the outcome of issue 22 is judged on 20 s of it.
EXCITATION_DURATION = 30.0


@dataclass(frozen=True)
class MultiSineExcitation:
    """q_j(t) = offset_j + ramp(t) * sum_i a_ji sin(w_ji t + phi_ji) (radians), with its two derivatives.

    ``frequencies`` (Hz) and ``amplitudes`` (rad) are per joint, one tuple each; the phases are
    Schroeder's. ``ramp_time`` fades the excitation in with a smooth cubic so that the run starts
    at rest at ``offset``.
    """

    offset: tuple[float, float, float]
    frequencies: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    amplitudes: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    ramp_time: float = 1.0

    def __post_init__(self):
        for f, a in zip(self.frequencies, self.amplitudes):
            if len(f) != len(a) or not len(f):
                raise ValueError("each joint needs as many amplitudes as frequencies (at least one)")

    def _phases(self, n: int) -> np.ndarray:
        k = np.arange(1, n + 1)
        return -math.pi * k * (k - 1) / n  # Schroeder: a low crest factor for equal amplitudes

    def __call__(self, t: float) -> Reference:
        pos, vel, acc = np.array(self.offset, float), np.zeros(3), np.zeros(3)
        # smooth fade-in s(t) = 3 x^2 - 2 x^3 on [0, ramp_time]
        if self.ramp_time > 0 and t < self.ramp_time:
            x = max(t, 0.0) / self.ramp_time
            s, ds, dds = 3 * x * x - 2 * x**3, (6 * x - 6 * x * x) / self.ramp_time, (6 - 12 * x) / self.ramp_time**2
        else:
            s, ds, dds = 1.0, 0.0, 0.0
        for j in range(3):
            w = 2 * math.pi * np.asarray(self.frequencies[j], float)
            a = np.asarray(self.amplitudes[j], float)
            arg = w * t + self._phases(len(w))
            y, dy, ddy = np.sum(a * np.sin(arg)), np.sum(a * w * np.cos(arg)), -np.sum(a * w * w * np.sin(arg))
            pos[j] += s * y
            vel[j] = ds * y + s * dy
            acc[j] = dds * y + 2 * ds * dy + s * ddy
        return Reference(pos, vel, acc)


#: Frequencies (Hz) per joint: interleaved, none shared, 0.1-2 Hz.
_FREQUENCIES = ((0.1, 0.37, 0.83, 1.31, 1.9), (0.13, 0.43, 0.71, 1.19, 1.67), (0.17, 0.53, 0.97, 1.43, 2.03))
#: Amplitudes (deg) per joint and frequency: smaller at the higher frequencies (speeds stay below about 1 rad/s).
_AMPLITUDES_DEG = ((10.0, 6.0, 3.0, 2.0, 1.2), (6.0, 4.0, 2.5, 1.5, 1.0), (8.0, 4.0, 2.0, 1.5, 1.0))


def excitation_scenario(duration: float = EXCITATION_DURATION, payload: float = 0.0) -> Scenario:
    """The identification experiment: :class:`MultiSineExcitation` about (0, 20, 50) deg with ``payload`` N."""
    reference = MultiSineExcitation(
        (0.0, 20 * DEG, 50 * DEG), _FREQUENCIES,
        tuple(tuple(a * DEG for a in row) for row in _AMPLITUDES_DEG))
    return Scenario("excitation", "Identification experiment: multi-sine per joint (0.1-2 Hz), interleaved "
                    "frequencies, Schroeder phases", reference, float(duration), ((0.0, float(payload)),))
