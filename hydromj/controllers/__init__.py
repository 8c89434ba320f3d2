"""Layer: control. The controller interface, PID, BSMC, ABSMC, the nominal model they use, and the loader.

``make_controller("absmc", nominal, dt)`` builds one by name; ``"abmsc"`` is
accepted for ``"absmc"``. ``"path/to/file.py:ClassName"`` or
``"package.module:ClassName"`` loads a user's subclass of :class:`Controller`.

A controller sees only measurements (:mod:`hydromj.measurements`) and the nominal
model (:mod:`.nominal`). This layer may import the foundations and
:mod:`hydromj.physics` (the hydraulic formulas and the linkage geometry the nominal
model shares with the plant); never the simulator, outputs, studies or command lines.
"""

from .absmc import ABSMC
from .base import Controller, FunctionController, check_finite_gains
from .bsmc import BSMC
from .loader import (ALIASES, PAPER_CONTROLLERS, REGISTRY, ControllerLoadError, canonical_name, check_controller,
                     controller_class, make_controller)
from .pid import PID

__all__ = ["Controller", "FunctionController", "PID", "BSMC", "ABSMC", "REGISTRY", "PAPER_CONTROLLERS", "ControllerLoadError", "make_controller",
           "check_finite_gains", "check_controller", "controller_class", "canonical_name", "ALIASES"]
