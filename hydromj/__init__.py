"""hydromj: a MuJoCo testbed for an electro-hydraulic 3-DOF manipulator (Applied Sciences 2019, 9(6), 1265)."""

from .params import ConfigError, PlantConfig, load_config
from .nominal import NominalModel
from .measurements import Measurements, Reference
from .plant import Plant
from .linearize import LinearModel, linearize

__all__ = ["ConfigError", "PlantConfig", "load_config", "NominalModel", "Plant", "Measurements", "Reference",
           "LinearModel", "linearize"]
__version__ = "0.1.0"
