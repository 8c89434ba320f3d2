"""Gymnasium environments of the hydraulic arm, registered on import.

``import hydromj.envs`` (or ``gymnasium.register_envs(hydromj.envs)``) registers

- ``hydromj/HydroArm-v0``: :class:`HydroArmEnv` on the Section 4.2 trajectory (``scenario="exp"``),
- ``hydromj/HydroArmExp-v0`` and ``hydromj/HydroArmSim-v0``: the same per scenario (4.2 and 4.1),

each with ``max_episode_steps`` for the scenario's 20 s at 10 ms. Nothing here sets up rendering.

Layer: environments. May import every layer below it (down to outputs, for ``rgb_array``);
never studies or command lines.
"""

from __future__ import annotations

import math

from gymnasium.envs.registration import register, registry

from ..params import PlantConfig
from ..scenarios import SCENARIOS
from .hydro_arm import BASES, DEFAULT_MAX_VOLTAGE, OBS_INDEX, OBSERVATION, HydroArmEnv
from .randomization import RANDOMIZABLE

__all__ = ["HydroArmEnv", "ENV_IDS", "BASES", "DEFAULT_MAX_VOLTAGE", "OBSERVATION", "OBS_INDEX", "RANDOMIZABLE"]

ENTRY_POINT = "hydromj.envs.hydro_arm:HydroArmEnv"


def _steps(scenario: str) -> int:
    """Env steps of a scenario's duration at the default control period (instants minus one)."""
    return int(math.floor(SCENARIOS[scenario].duration / PlantConfig().sim.ctrl_dt + 1e-9))


#: id -> scenario
ENV_IDS = {"hydromj/HydroArm-v0": "exp", "hydromj/HydroArmExp-v0": "exp", "hydromj/HydroArmSim-v0": "sim"}

for _id, _scenario in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point=ENTRY_POINT, max_episode_steps=_steps(_scenario),
                 kwargs={"scenario": _scenario})
