"""Reference trajectories beyond the paper's sinusoids: steps, minimum-jerk moves, multi-sines, chirps, splines.

Every reference is a callable ``ref(t) -> Reference`` (radians, rad/s, rad/s^2) whose velocity and
acceleration are the exact derivatives of its position (tests/test_references.py differentiates each
numerically). ``t`` may be a float or an array of shape ``(n, 1)`` / ``(n,)`` (then each field has shape
``(n, 3)``): the compiled loop evaluates a whole run at once, the Python loop one instant at a time, with
the same element-wise operations.

- :class:`Step`: a step per joint, raw or through a third-order critically damped filter
  ``(w/(s + w))^3`` (``w = 2 pi filter_hz``), whose response ``1 - e^{-wt}(1 + wt + (wt)^2/2)`` has
  continuous position, velocity and acceleration (2 % settling at ``7.52/w`` s, 10-90 % rise ``4.2/w``).
- :class:`PointToPoint`: minimum-jerk moves (``10 s^3 - 15 s^4 + 6 s^5``) through waypoints, with a dwell
  at each; :meth:`PointToPoint.phases` says when each move starts and ends (payload events use it).
- :class:`MultiSine`: ``offset + sum_i a_i sin(2 pi f_i t + phi_i)`` per joint (identification).
- :class:`Chirp`: a linear sweep ``f0 -> f1`` over ``sweep_time`` (bandwidth), then held at ``f1``.
- :class:`SplineReference`: a C2 cubic spline through ``(t, q)`` knots (clamped ends by default, or natural),
  held at the last knot after it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..measurements import Reference

__all__ = ["Trajectory", "Step", "PointToPoint", "MultiSine", "Chirp", "SplineReference", "as_joint_vector",
           "schroeder_phases"]

TWO_PI = 2.0 * math.pi


def as_joint_vector(value, name: str) -> np.ndarray:
    """A scalar (every joint) or three finite numbers, as a float array of shape (3,); ValueError otherwise."""
    try:
        v = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    except (ValueError, TypeError):
        raise ValueError(f"{name} must be a number or three numbers, got {value!r}") from None
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


class Trajectory:
    """Base of the references here: subclasses give ``_evaluate(t)`` on a flat time array -> three (k, 3)."""

    #: The compiled loop may evaluate the whole run at once (the operations are element-wise in time).
    vectorized = True

    def __call__(self, t) -> Reference:
        tt = np.asarray(t, dtype=float)
        flat = tt.reshape(-1)
        q, qd, qdd = self._evaluate(flat)
        if tt.ndim == 0:
            return Reference(q[0], qd[0], qdd[0])
        return Reference(q, qd, qdd)

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError


def _filtered_step(t: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit step at t = 0 through (w/(s+w))^3: response, its first and second derivatives (0 before 0)."""
    x = np.maximum(t, 0.0) * w
    e = np.exp(-x)
    y = 1.0 - e * (1.0 + x + 0.5 * x * x)
    yd = w * e * 0.5 * x * x
    ydd = w * w * e * (x - 0.5 * x * x)
    on = t > 0.0
    return np.where(on, y, 0.0), np.where(on, yd, 0.0), np.where(on, ydd, 0.0)


@dataclass(frozen=True)
class Step(Trajectory):
    """Each joint steps from ``initial`` to ``final`` (rad) at ``time`` (s, per joint or one for all).

    ``filter_hz`` > 0 passes the step through ``(w/(s+w))^3``, ``w = 2 pi filter_hz`` (the module
    docstring); ``filter_hz = 0`` is the raw step (velocity and acceleration zero: the impulse of the
    jump is left out, so a controller's feed-forward sees none).
    """

    initial: tuple
    final: tuple
    time: tuple | float = 1.0
    filter_hz: float = 2.0

    def __post_init__(self):
        for name in ("initial", "final", "time"):
            object.__setattr__(self, name, tuple(as_joint_vector(getattr(self, name), name)))
        if not (math.isfinite(self.filter_hz) and self.filter_hz >= 0):
            raise ValueError(f"filter_hz must be >= 0, got {self.filter_hz}")

    def _evaluate(self, t):
        a, b, t0 = np.asarray(self.initial), np.asarray(self.final), np.asarray(self.time)
        tau = t[:, None] - t0
        if self.filter_hz > 0:
            y, yd, ydd = _filtered_step(tau, TWO_PI * self.filter_hz)
        else:
            y = np.where(tau >= 0.0, 1.0, 0.0)
            yd = ydd = np.zeros_like(tau)
        h = b - a
        return a + h * y, h * yd, h * ydd


def _min_jerk(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """10 s^3 - 15 s^4 + 6 s^5 on [0, 1] and its first two derivatives in s."""
    s2 = s * s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (1.0 - 2.0 * s + s2), 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2)


@dataclass(frozen=True)
class PointToPoint(Trajectory):
    """Minimum-jerk moves through ``waypoints`` (rad, shape (m, 3)).

    The arm dwells ``dwell[0]`` s at waypoint 0, moves to waypoint 1 in ``move_times[0]`` s, dwells
    ``dwell[1]`` s, and so on; after the last dwell it stays at the last waypoint. ``dwell`` may be one
    number for every waypoint.
    """

    waypoints: tuple
    move_times: tuple
    dwell: tuple | float = 1.0

    def __post_init__(self):
        wp = np.asarray(self.waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 3 or len(wp) < 2 or not np.all(np.isfinite(wp)):
            raise ValueError(f"waypoints must be at least two finite [q1, q2, q3] rows, got {self.waypoints!r}")
        moves = np.atleast_1d(np.asarray(self.move_times, dtype=float))
        if moves.shape != (len(wp) - 1,) or not np.all(moves > 0) or not np.all(np.isfinite(moves)):
            raise ValueError(f"move_times must be {len(wp) - 1} positive numbers (one per move), got {self.move_times!r}")
        dwell = np.broadcast_to(np.asarray(self.dwell, dtype=float), (len(wp),)) if np.ndim(self.dwell) == 0 \
            else np.asarray(self.dwell, dtype=float)
        if dwell.shape != (len(wp),) or not np.all(dwell >= 0) or not np.all(np.isfinite(dwell)):
            raise ValueError(f"dwell must be one number or {len(wp)} (one per waypoint), all >= 0, got {self.dwell!r}")
        object.__setattr__(self, "waypoints", tuple(map(tuple, wp)))
        object.__setattr__(self, "move_times", tuple(moves))
        object.__setattr__(self, "dwell", tuple(dwell))

    def phases(self) -> list[tuple[float, float]]:
        """Per waypoint i, (arrival, departure) in s: the dwell at waypoint i is arrival <= t < departure."""
        out, t = [], 0.0
        for i, d in enumerate(self.dwell):
            if i:
                t += self.move_times[i - 1]
            out.append((t, t + d))
            t += d
        return out

    @property
    def total_time(self) -> float:
        """When the last dwell ends (s)."""
        return self.phases()[-1][1]

    def _evaluate(self, t):
        wp = np.asarray(self.waypoints)
        q = np.broadcast_to(wp[0], (len(t), 3)).copy()
        qd = np.zeros((len(t), 3))
        qdd = np.zeros((len(t), 3))
        ph = self.phases()
        for i, T in enumerate(self.move_times):
            start = ph[i][1]
            inside = (t >= start) & (t < start + T)
            s = np.clip((t - start) / T, 0.0, 1.0)
            p, pd, pdd = _min_jerk(s)
            h = wp[i + 1] - wp[i]
            q = np.where((t >= start)[:, None], wp[i] + h * p[:, None], q)
            qd = np.where(inside[:, None], h * (pd / T)[:, None], qd)
            qdd = np.where(inside[:, None], h * (pdd / (T * T))[:, None], qdd)
        return q, qd, qdd


def _per_joint_rows(value, rows: int, name: str) -> np.ndarray:
    """One number per component (all joints) or ``rows`` x 3, as (rows, 3)."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and a.shape == (rows,):
        a = np.repeat(a[:, None], 3, axis=1)
    elif a.ndim == 0:
        a = np.full((rows, 3), float(a))
    if a.shape != (rows, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {rows} numbers (all joints) or {rows} rows of three, got {value!r}")
    return a


def schroeder_phases(n: int) -> np.ndarray:
    """Schroeder's phases ``-pi i (i - 1) / n``, i = 1..n: a low crest factor for n equal-amplitude tones."""
    i = np.arange(1, n + 1)
    return -math.pi * i * (i - 1) / n


@dataclass(frozen=True)
class MultiSine(Trajectory):
    """``q_j(t) = offset_j + sum_i amplitudes[i][j] sin(2 pi frequencies_hz[i] t + phases[i][j])``.

    ``amplitudes`` (rad) and ``phases`` (rad) are one number per frequency (the same on every joint) or one
    row of three per frequency; ``offset`` one number or three. ``MultiSine.schroeder(...)`` gives the
    low-crest-factor phases of Schroeder's multi-sine.
    """

    frequencies_hz: tuple
    amplitudes: tuple
    phases: tuple = 0.0
    offset: tuple | float = 0.0

    def __post_init__(self):
        f = np.atleast_1d(np.asarray(self.frequencies_hz, dtype=float))
        if f.ndim != 1 or len(f) == 0 or not np.all(f > 0) or not np.all(np.isfinite(f)):
            raise ValueError(f"frequencies_hz must be positive numbers, got {self.frequencies_hz!r}")
        object.__setattr__(self, "frequencies_hz", tuple(f))
        object.__setattr__(self, "amplitudes", tuple(map(tuple, _per_joint_rows(self.amplitudes, len(f), "amplitudes"))))
        object.__setattr__(self, "phases", tuple(map(tuple, _per_joint_rows(self.phases, len(f), "phases"))))
        object.__setattr__(self, "offset", tuple(as_joint_vector(self.offset, "offset")))

    @classmethod
    def schroeder(cls, frequencies_hz, amplitude, offset=0.0) -> "MultiSine":
        """Equal amplitudes with Schroeder's phases ``-pi i (i - 1) / n`` (a low peak for the power)."""
        n = len(frequencies_hz)
        return cls(frequencies_hz, [amplitude] * n, schroeder_phases(n).tolist(), offset)

    def _evaluate(self, t):
        q = np.broadcast_to(np.asarray(self.offset), (len(t), 3)).copy()
        qd = np.zeros((len(t), 3))
        qdd = np.zeros((len(t), 3))
        for f, a, p in zip(self.frequencies_hz, self.amplitudes, self.phases):
            w = TWO_PI * f
            arg = w * t[:, None] + np.asarray(p)
            s, c = np.sin(arg), np.cos(arg)
            a = np.asarray(a)
            q += a * s
            qd += a * w * c
            qdd -= a * w * w * s
        return q, qd, qdd


@dataclass(frozen=True)
class Chirp(Trajectory):
    """``q_j = offset_j + amplitude_j sin(phi(t))``, instantaneous frequency ``f0 + (f1 - f0) t / sweep_time``.

    After ``sweep_time`` the frequency stays at ``f1``. Starts with ``start_time`` s at the offset
    (the sweep is delayed by it) so that a run's start-up transient does not overlap the sweep.
    """

    f0_hz: float
    f1_hz: float
    sweep_time: float
    amplitude: tuple | float
    offset: tuple | float = 0.0
    start_time: float = 0.0

    def __post_init__(self):
        if not (self.f0_hz > 0 and self.f1_hz > 0 and math.isfinite(self.f0_hz) and math.isfinite(self.f1_hz)):
            raise ValueError(f"chirp frequencies must be positive, got {self.f0_hz}, {self.f1_hz}")
        if not (self.sweep_time > 0 and math.isfinite(self.sweep_time)):
            raise ValueError(f"sweep_time must be positive, got {self.sweep_time}")
        if not (self.start_time >= 0 and math.isfinite(self.start_time)):
            raise ValueError(f"start_time must be >= 0, got {self.start_time}")
        object.__setattr__(self, "amplitude", tuple(as_joint_vector(self.amplitude, "amplitude")))
        object.__setattr__(self, "offset", tuple(as_joint_vector(self.offset, "offset")))

    def frequency_at(self, t):
        """The instantaneous frequency (Hz) at ``t``."""
        tau = np.clip(np.asarray(t, dtype=float) - self.start_time, 0.0, self.sweep_time)
        return self.f0_hz + (self.f1_hz - self.f0_hz) * tau / self.sweep_time

    def _evaluate(self, t):
        T, f0, f1 = self.sweep_time, self.f0_hz, self.f1_hz
        tau = t - self.start_time
        k = (f1 - f0) / T
        ts = np.clip(tau, 0.0, T)
        phi = TWO_PI * (f0 * ts + 0.5 * k * ts * ts) + TWO_PI * f1 * np.maximum(tau - T, 0.0)
        dphi = np.where(tau < T, TWO_PI * (f0 + k * ts), TWO_PI * f1)
        ddphi = np.where((tau >= 0.0) & (tau < T), TWO_PI * k, 0.0)
        on = (tau >= 0.0)[:, None]
        a = np.asarray(self.amplitude)
        s, c = np.sin(phi)[:, None], np.cos(phi)[:, None]
        q = np.asarray(self.offset) + a * s
        qd = np.where(on, a * c * dphi[:, None], 0.0)
        qdd = np.where(on, a * (c * ddphi[:, None] - s * (dphi * dphi)[:, None]), 0.0)
        return q, qd, qdd


@dataclass(frozen=True)
class SplineReference(Trajectory):
    """A cubic spline through knots ``times`` (s, increasing) and ``positions`` (rad, (m, 3)).

    Clamped ends (zero velocity at both ends, the default) or, with ``clamped=False``, natural ends (zero
    acceleration). Before the first knot
    and after the last the position is held (velocity and acceleration zero).
    """

    times: tuple
    positions: tuple
    clamped: bool = True
    _spline: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        from scipy.interpolate import CubicSpline

        t = np.asarray(self.times, dtype=float)
        q = np.asarray(self.positions, dtype=float)
        if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
            raise ValueError("spline knot times must be at least two finite, strictly increasing numbers")
        if q.shape != (len(t), 3) or not np.all(np.isfinite(q)):
            raise ValueError(f"spline knot positions must be {len(t)} finite rows of three, got shape {q.shape}")
        object.__setattr__(self, "times", tuple(t))
        object.__setattr__(self, "positions", tuple(map(tuple, q)))
        object.__setattr__(self, "_spline", CubicSpline(t, q, axis=0, bc_type="clamped" if self.clamped else "natural"))

    def _evaluate(self, t):
        return _held_piecewise(self._spline, self.times[0], self.times[-1], t)


def _held_piecewise(poly, t_first: float, t_last: float, t: np.ndarray):
    """A scipy piecewise polynomial inside [t_first, t_last], held (zero derivatives) outside."""
    tc = np.clip(t, t_first, t_last)
    inside = ((t >= t_first) & (t <= t_last))[:, None]
    q = poly(tc)
    return q, np.where(inside, poly(tc, 1), 0.0), np.where(inside, poly(tc, 2), 0.0)
