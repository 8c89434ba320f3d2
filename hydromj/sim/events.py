"""Applying a scenario's tool wrenches to the plant: ``xfrc_applied`` of the payload body, at the tool.

The payload body sits at the tool point (its centre of mass), so a wrench there is a force at the tool
in the world frame plus a torque. Both loops of the simulator set it at the control instants (before
the step that follows), so a wrench starting at ``t`` acts from the first control instant at or after
``t`` and is held over each control period.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenarios.events import ToolWrench, wrench_at, wrench_change_times

__all__ = ["ToolLoads", "change_instants"]


def change_instants(times, n: int, ctrl_dt: float) -> list[int]:
    """Control instants 0 < k < n that are the first at or after each of ``times``."""
    out = set()
    for t in times:
        k = math.ceil(t / ctrl_dt - 1e-9)
        while k > 0 and (k - 1) * ctrl_dt >= t:
            k -= 1
        while k * ctrl_dt < t:
            k += 1
        if 0 < k < n:
            out.add(k)
    return sorted(out)


class ToolLoads:
    """The tool wrenches of ``events`` on ``plant``; ``apply(t)`` sets the one active at ``t``."""

    def __init__(self, plant, events):
        self.events = tuple(e for e in events if isinstance(e, ToolWrench))
        self.plant = plant
        self.body = plant.model.body("payload").id if self.events else -1
        self.current = np.zeros(6)

    def __bool__(self) -> bool:
        return bool(self.events)

    def apply(self, t: float) -> None:
        if not self.events:
            return
        w = wrench_at(self.events, t)
        if not np.array_equal(w, self.current):
            self.plant.data.xfrc_applied[self.body] = w
            self.current = w

    def instants(self, n: int, ctrl_dt: float) -> list[int]:
        """Control instants at which the wrench may change (the compiled loop stops there)."""
        return change_instants(wrench_change_times(self.events), n, ctrl_dt)
