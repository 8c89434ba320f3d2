"""The paper's two test cases as scenarios: reference trajectory, payload, duration.

``sim`` is Section 4.1: x_d = [30 sin(0.4 pi t), 20 (1 + sin(0.4 pi t + pi/2)),
50 + 30 sin(0.4 pi t + pi)] degrees with a payload that changes during the run
(Figure 3 is unreadable; the schedule below is our choice, docs/paper-notes.md).
``exp`` is Section 4.2: x_d = [30 sin(0.628 t), 20 (1 + cos(0.628 t)),
20 (2 - sin(0.628 t))] degrees, payload 0 or 20 N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..measurements import Reference
from ..params import validate_schedule

DEG = math.pi / 180.0


@dataclass(frozen=True)
class SinusoidReference:
    """q_j(t) = offset_j + amplitude_j sin(omega t + phase_j), all in radians."""

    offset: tuple[float, float, float]
    amplitude: tuple[float, float, float]
    phase: tuple[float, float, float]
    omega: float

    def __call__(self, t: float) -> Reference:
        arg = self.omega * t + np.asarray(self.phase)
        a = np.asarray(self.amplitude)
        s, c = np.sin(arg), np.cos(arg)
        return Reference(np.asarray(self.offset) + a * s, a * self.omega * c, -a * self.omega**2 * s)


@dataclass(frozen=True)
class Scenario:
    """A reference trajectory with the payload it is run under and its default duration (s)."""

    name: str
    description: str
    reference: SinusoidReference  # or any callable t -> Reference (hydromj.scenarios.references)
    duration: float
    payload_schedule: tuple[tuple[float, float], ...]
    #: Tool wrenches (:class:`~hydromj.scenarios.events.ToolWrench`), applied by the simulator.
    events: tuple = ()


#: Our reading of Figure 3: steps up and down through the 20 N design point.
SIM_PAYLOAD_SCHEDULE = ((0.0, 20.0), (4.0, 40.0), (8.0, 0.0), (12.0, 30.0), (16.0, 20.0))

SCENARIOS: dict[str, Scenario] = {
    "sim": Scenario(
        "sim",
        "Section 4.1 simulation: 0.2 Hz sinusoids, friction, leakage, payload stepping 20/40/0/30/20 N",
        SinusoidReference((0.0, 20 * DEG, 50 * DEG), (30 * DEG, 20 * DEG, 30 * DEG),
                          (0.0, math.pi / 2, math.pi), 0.4 * math.pi),
        20.0,
        SIM_PAYLOAD_SCHEDULE,
    ),
    "exp": Scenario(
        "exp",
        "Section 4.2 experiment: 0.1 Hz sinusoids, friction, leakage, constant payload (0 N unless --payload)",
        SinusoidReference((0.0, 20 * DEG, 40 * DEG), (30 * DEG, 20 * DEG, 20 * DEG),
                          (0.0, math.pi / 2, math.pi), 0.628),
        20.0,
        ((0.0, 0.0),),
    ),
}


def parse_payload_schedule(text: str) -> tuple[tuple[float, float], ...]:
    """Parse ``"0:0,5:20,10:40"`` (time_s:newtons pairs) into a schedule."""
    pairs = []
    for item in (text.split(",") if text.strip() else []):  # "" is an empty schedule, not the scenario's
        try:
            t, n = (float(v) for v in item.split(":"))
        except ValueError:
            raise ValueError(f"payload schedule item '{item}' is not time:newtons") from None
        pairs.append((t, n))
    return validate_schedule(pairs)
