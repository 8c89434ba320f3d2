"""The operating point a linearisation is taken about: the holding pressures and valve commands at a pose.

Kept apart from :mod:`hydromj.analysis.linearize` (the Jacobians and the discrete-to-continuous
conversion) because it is physics of the plant's equilibrium, not of the linearisation.
"""

from __future__ import annotations

import numpy as np

from ..params import PlantConfig
from ..physics import hydraulics
from ..physics.callback import callback_constants
from ..physics.plant import Plant, joint_ranges

__all__ = ["PoseOutOfRange", "check_pose", "plant_for", "operating_point"]


class PoseOutOfRange(ValueError):
    """A pose outside a limited joint's range: ``joint`` (0-2), ``angle`` and the range ``low``, ``high`` (rad),
    for a door that speaks degrees to say it in its own unit."""

    def __init__(self, joint: int, angle: float, low: float, high: float):
        self.joint, self.angle, self.low, self.high = joint, float(angle), float(low), float(high)
        super().__init__(f"pose: joint {joint + 1} at {angle:.4g} rad is outside its range [{low:.4g}, {high:.4g}] rad")


def check_pose(plant: Plant, pose: np.ndarray) -> None:
    """Refuse a pose outside a limited joint's range (:class:`PoseOutOfRange`), naming the joint and the range."""
    for j, (lo, hi) in enumerate(joint_ranges(plant.model)):
        if not lo <= pose[j] <= hi:
            raise PoseOutOfRange(j, pose[j], lo, hi)


_PLANTS: dict[PlantConfig, Plant] = {}


def plant_for(cfg: PlantConfig) -> Plant:
    """A plant of this configuration for linearising: compiled once (the MJCF compile is most of a
    linearisation's cost), reset before every use, and private to the linearisation."""
    try:
        plant = _PLANTS.get(cfg)
    except TypeError:  # an unhashable config: build one each time
        return Plant(cfg, engine="python")
    if plant is None:
        if len(_PLANTS) >= 4:
            _PLANTS.pop(next(iter(_PLANTS)))
        plant = _PLANTS[cfg] = Plant(cfg, engine="python")
    return plant


def operating_point(plant: Plant, rates, pressures, valve_commands):
    """The state and valve commands to linearise about, (x0, u0), at ``plant``'s pose: by default the
    pressures and commands that hold the pose against gravity and leakage (the valves' null offsets
    cancelled), else the given ``pressures`` and ``valve_commands``. ``rates`` gives the state's size,
    the valve limit and the null offsets."""
    x0 = np.zeros(rates.nx)
    x0[:3] = plant.joint_positions
    if pressures is None:
        rows = callback_constants(plant.model, plant.config)["rows"]
        force = plant.holding_forces()
        x0[6:9], x0[9:12] = hydraulics.hold_pressures(force, plant.config.hydraulics)  # what reset puts
        u0 = np.zeros(3)
        for j in range(3):
            hold = hydraulics.leak_holding_point(float(force[j]), rows[j])
            if hold is not None:
                x0[6 + j], x0[9 + j], u0[j] = hold
        u0 = u0 - np.asarray(rates.null_offset)  # the command that gives the holding opening
    else:
        head, rod = (np.asarray(p, dtype=float) for p in pressures)
        if head.shape != (3,) or rod.shape != (3,) or not (np.all(head > 0) and np.all(rod > 0)):
            raise ValueError("pressures must be (head, rod): three positive pressures (Pa) each")
        x0[6:9], x0[9:12] = head, rod
        u0 = np.zeros(3)
    if valve_commands is not None:
        u0 = np.asarray(valve_commands, dtype=float)
        if u0.shape != (3,) or not np.all(np.isfinite(u0)):
            raise ValueError(f"valve_commands must be three finite voltages, got {u0.tolist()}")
    limit = rates.limit
    if limit > 0 and np.any(np.abs(u0) > limit):
        raise ValueError(f"the operating point needs valve commands {np.round(u0, 4).tolist()} V, beyond "
                         f"hydraulics.valve_limit = {limit:g} V (the valve saturates there: no linear model)")
    if rates.nx == 15:
        x0[12:15] = [hydraulics.valve_opening(0.0, float(v), rates.limit, 1.0, o) for v, o in zip(u0, rates.null_offset)]
    return x0, u0
