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
from .references import schroeder_phases

__all__ = ["MultiSineExcitation", "excitation_scenario", "smooth_triangle", "FRICTION_SWEEPS", "EXCITATION_DURATION"]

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
    #: Speed sweeps per joint: (amplitude rad, period s) pairs, each a smooth triangle wave (see
    #: :func:`smooth_triangle`) added to the joint's multi-sine; none by default.
    sweeps: tuple[tuple[tuple[float, float], ...], ...] = ((), (), ())

    def __post_init__(self):
        for f, a in zip(self.frequencies, self.amplitudes):
            if len(f) != len(a) or not len(f):
                raise ValueError("each joint needs as many amplitudes as frequencies (at least one)")
        if len(self.sweeps) != 3 or any(not (a >= 0 and T > 0) for row in self.sweeps for a, T in row):
            raise ValueError("sweeps: three tuples (one a joint) of (amplitude >= 0 rad, period > 0 s) pairs")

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
            arg = w * t + schroeder_phases(len(w))
            y, dy, ddy = np.sum(a * np.sin(arg)), np.sum(a * w * np.cos(arg)), -np.sum(a * w * w * np.sin(arg))
            for amplitude, period in self.sweeps[j]:
                ty, tdy, tddy = smooth_triangle(t, period)
                y, dy, ddy = y + amplitude * ty, dy + amplitude * tdy, ddy + amplitude * tddy
            pos[j] += s * y
            vel[j] = ds * y + s * dy
            acc[j] = dds * y + 2 * ds * dy + s * ddy
        return Reference(pos, vel, acc)


#: How close a sweep comes to a sharp triangle (1 would be sharp): its speed stays within 10 % of the
#: plateau's over 55 % of each half period and its reversal takes about a tenth of the period.
TRIANGLE_SHARPNESS = 0.98


def smooth_triangle(t: float, period: float, sharpness: float = TRIANGLE_SHARPNESS) -> tuple[float, float, float]:
    """A smooth triangle wave of unit amplitude, asin(k sin wt) / asin(k), and its two time derivatives.

    Between its reversals the speed is nearly constant (a dwell at constant velocity, where friction is
    all the load the inertia does not take); it starts at 0 rising, like sin.
    """
    k, w = sharpness, 2 * math.pi / period
    norm = 1.0 / math.asin(k)
    g, dg, ddg = k * math.sin(w * t), k * w * math.cos(w * t), -k * w * w * math.sin(w * t)
    root = math.sqrt(1.0 - g * g)
    return norm * math.asin(g), norm * dg / root, norm * (ddg / root + dg * dg * g / root**3)


#: Frequencies (Hz) per joint: interleaved, none shared, 0.1-2 Hz.
_FREQUENCIES = ((0.1, 0.37, 0.83, 1.31, 1.9), (0.13, 0.43, 0.71, 1.19, 1.67), (0.17, 0.53, 0.97, 1.43, 2.03))
#: Amplitudes (deg) per joint and frequency: smaller at the higher frequencies (speeds stay below about 1 rad/s).
_AMPLITUDES_DEG = ((10.0, 6.0, 3.0, 2.0, 1.2), (6.0, 4.0, 2.5, 1.5, 1.0), (8.0, 4.0, 2.0, 1.5, 1.0))


#: The speed sweeps of the friction-weighted experiment, (amplitude rad, period s) per joint: on joints 1
#: and 2, whose friction shows only as a load pressure of a few kPa (docs/identification.md), two smooth
#: triangles each, whose plateaus (about 4.5 A / T: 0.59 and 0.35 rad/s on joint 1) add and cancel into
#: four speed levels, so that speed-proportional (viscous) and constant (Coulomb) friction take different
#: shares of the load at each; joint 3's friction is already well determined (its cylinder's short
#: lever makes it a large pressure).
FRICTION_SWEEPS = (((0.52, 4.0), (0.10, 1.3)), ((0.40, 3.4), (0.08, 1.1)), ())
#: With the sweeps, joints 1 and 2's multi-sines are scaled by this: the sum stays inside the ranges
#: and below about 1.3 rad/s.
SWEPT_MULTISINE_SCALE = 0.5


def excitation_scenario(duration: float = EXCITATION_DURATION, payload: float = 0.0,
                        speed_sweeps: bool = False) -> Scenario:
    """The identification experiment: :class:`MultiSineExcitation` about (0, 20, 50) deg with ``payload`` N.

    ``speed_sweeps`` adds :data:`FRICTION_SWEEPS` (and halves joints 1-2's multi-sines): the
    friction-weighted variant, with dwells at several constant speeds.
    """
    scale = (SWEPT_MULTISINE_SCALE, SWEPT_MULTISINE_SCALE, 1.0) if speed_sweeps else (1.0, 1.0, 1.0)
    reference = MultiSineExcitation(
        (0.0, 20 * DEG, 50 * DEG), _FREQUENCIES,
        tuple(tuple(a * DEG * k for a in row) for row, k in zip(_AMPLITUDES_DEG, scale)),
        sweeps=FRICTION_SWEEPS if speed_sweeps else ((), (), ()))
    if speed_sweeps:
        return Scenario("excitation-sweeps", "Identification experiment, friction-weighted: multi-sine per joint "
                        "(0.1-2 Hz) plus constant-speed sweeps on joints 1-2", reference, float(duration),
                        ((0.0, float(payload)),))
    return Scenario("excitation", "Identification experiment: multi-sine per joint (0.1-2 Hz), interleaved "
                    "frequencies, Schroeder phases", reference, float(duration), ((0.0, float(payload)),))
