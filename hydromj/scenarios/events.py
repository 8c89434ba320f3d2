"""Events of a scenario: a wrench at the tool (step, pulse, schedule) and payload pick-up / set-down.

Plain data, no MuJoCo: :mod:`hydromj.sim.events` applies the wrenches to the plant (``xfrc_applied`` of
the tool's payload body, world frame, at its centre of mass, the tool point) at the control instants,
held over each control period (so a pulse's start and length resolve to the control period).

Payload pick-up and set-down: the plant's payload is a mass at the tool whose weight it sets (it has no
free body to grasp), so a pick-up cannot appear at a pose by itself; it is a change of the payload
schedule tied to a :class:`~hydromj.scenarios.references.PointToPoint` move's phases: at ``delay`` s into
the dwell at waypoint ``waypoint``, while the arm holds still there (:func:`payload_schedule_for`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import validate_schedule

__all__ = ["ToolWrench", "PayloadPickup", "PayloadSetDown", "payload_schedule_for", "wrench_at",
           "wrench_change_times"]


@dataclass(frozen=True)
class ToolWrench:
    """A force (N) and torque (N m), world frame, at the tool from ``start`` for ``duration`` s.

    ``duration = inf`` is a step (the default); a finite one a pulse. A schedule is several of them
    (they add up where they overlap).
    """

    start: float
    force: tuple = (0.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)
    duration: float = math.inf

    def __post_init__(self):
        if not (math.isfinite(self.start) and self.start >= 0):
            raise ValueError(f"tool wrench start must be a time >= 0, got {self.start}")
        if not (self.duration > 0):
            raise ValueError(f"tool wrench duration must be > 0 (inf for a step), got {self.duration}")
        for name in ("force", "torque"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"tool wrench {name} must be three finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))

    @property
    def end(self) -> float:
        return self.start + self.duration

    def active(self, t: float) -> bool:
        return self.start <= t < self.end


@dataclass(frozen=True)
class PayloadPickup:
    """Pick up ``newtons`` at waypoint ``waypoint`` of a point-to-point reference, ``delay`` s into its dwell."""

    waypoint: int
    newtons: float
    delay: float = 0.0


@dataclass(frozen=True)
class PayloadSetDown:
    """Set the payload down (0 N) at waypoint ``waypoint``, ``delay`` s into its dwell."""

    waypoint: int
    delay: float = 0.0


def wrench_at(events, t: float) -> np.ndarray:
    """The sum of the active tool wrenches at ``t``: [fx, fy, fz, tx, ty, tz]."""
    w = np.zeros(6)
    for e in events:
        if isinstance(e, ToolWrench) and e.active(t):
            w[:3] += e.force
            w[3:] += e.torque
    return w


def wrench_change_times(events) -> list[float]:
    """Times at which the tool wrench may change (starts and finite ends)."""
    out = set()
    for e in events:
        if isinstance(e, ToolWrench):
            out.add(e.start)
            if math.isfinite(e.end):
                out.add(e.end)
    return sorted(out)


def payload_schedule_for(reference, events, initial: float = 0.0) -> tuple[tuple[float, float], ...]:
    """The payload schedule of pick-up / set-down events on a point-to-point ``reference``.

    ``initial`` N until the first event. A delay longer than the dwell, or an event on a reference with
    no phases, is a ValueError.
    """
    picks = [e for e in events if isinstance(e, (PayloadPickup, PayloadSetDown))]
    if not picks:
        return validate_schedule([(0.0, initial)])
    phases = getattr(reference, "phases", None)
    if phases is None:
        raise ValueError("payload pick-up / set-down events need a point_to_point reference (its dwells)")
    ph = phases()
    rows = [(0.0, float(initial))]
    for e in picks:
        if not (isinstance(e.waypoint, int) and 0 <= e.waypoint < len(ph)):
            raise ValueError(f"payload event waypoint must be 0..{len(ph) - 1}, got {e.waypoint!r}")
        arrive, leave = ph[e.waypoint]
        if not (0 <= e.delay <= leave - arrive):
            raise ValueError(f"payload event delay {e.delay:g} s is outside the {leave - arrive:g} s dwell "
                             f"at waypoint {e.waypoint}")
        newtons = e.newtons if isinstance(e, PayloadPickup) else 0.0
        rows.append((arrive + e.delay, float(newtons)))
    rows.sort(key=lambda r: r[0])
    if len(rows) > 1 and rows[1][0] == 0.0:  # an event at t = 0 replaces the initial payload
        rows.pop(0)
    return validate_schedule(rows)
