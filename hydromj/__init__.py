"""hydromj: a MuJoCo testbed for an electro-hydraulic 3-DOF manipulator (Applied Sciences 2019, 9(6), 1265).

The public API a user types: ``from hydromj import Plant, PlantConfig, NominalModel, simulate,
linearize, get_scenario, RunResult``. The names load on first use (PEP 562), so importing
``hydromj`` stays cheap and no layer pulls in the ones above it.

The layers, lowest first (each may import only those before it):
foundations (this folder: ``params``, ``measurements``, ``layout``, ``_jit``), ``physics``,
``controllers``, ``scenarios``, ``sim``, ``analysis``, ``outputs``, ``studies``, ``envs``, ``cli``.
"""

from __future__ import annotations

import importlib

from .measurements import Measurements, Reference
from .params import ConfigError, PlantConfig, load_config

#: public name -> the module that defines it
_LAZY = {
    "Plant": "hydromj.physics.plant",
    "NominalModel": "hydromj.controllers.nominal",
    "make_controller": "hydromj.controllers",
    "Controller": "hydromj.controllers",
    "simulate": "hydromj.sim.simulator",
    "continuous_config": "hydromj.sim.continuous",
    "RunResult": "hydromj.sim.result",
    "get_scenario": "hydromj.scenarios",
    "Scenario": "hydromj.scenarios",
    "LinearModel": "hydromj.analysis.linearize",
    "linearize": "hydromj.analysis.linearize",
    "identify": "hydromj.analysis.identify",
}

__all__ = ["ConfigError", "PlantConfig", "load_config", "Measurements", "Reference", *_LAZY]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # once: later lookups skip this function
        return value
    raise AttributeError(f"module 'hydromj' has no attribute '{name}'")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
