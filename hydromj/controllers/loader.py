"""The controller registry and the loader of a user's own class (``file.py:Class`` or ``module:Class``).

``make_controller("absmc", nominal, dt)`` builds one by name; ``"abmsc"`` is
accepted for ``"absmc"``.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import sys
from pathlib import Path

from .absmc import ABSMC
from .base import Controller
from .bsmc import BSMC
from .pid import PID

REGISTRY: dict[str, type[Controller]] = {"pid": PID, "bsmc": BSMC, "absmc": ABSMC}
ALIASES = {"abmsc": "absmc"}

#: The paper's three, in the order tables list them.
PAPER_CONTROLLERS = ("pid", "bsmc", "absmc")


class ControllerLoadError(ValueError):
    """A controller name or path that cannot be turned into a controller class."""


def canonical_name(name: str) -> str:
    return ALIASES.get(name, name)


def controller_class(spec: str) -> type[Controller]:
    """The class for a registered name or a ``file.py:Class`` / ``module:Class`` spec."""
    name = canonical_name(spec)
    if name in REGISTRY:
        return REGISTRY[name]
    if ":" not in spec:
        known = ", ".join(sorted(set(REGISTRY) | set(ALIASES)))
        raise ControllerLoadError(f"unknown controller '{spec}' (choose from: {known}, all, or path/file.py:ClassName)")
    target, _, cls_name = spec.rpartition(":")
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_file():
            raise ControllerLoadError(f"controller file not found: {path}")
        mod_name = f"hydromj_user_{path.stem}"
        module_spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # a user's file can fail in any way; report it in one line
            raise ControllerLoadError(f"{path}: {type(exc).__name__}: {exc}") from None
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ControllerLoadError(f"cannot import controller module '{target}': {exc}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ControllerLoadError(f"'{target}' has no class '{cls_name}'")
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ControllerLoadError(f"'{spec}' is not a subclass of hydromj.controllers.Controller")
    return cls


def check_finite_gains(name: str, gains: dict) -> None:
    """ValueError naming the first gain that is a number (or holds numbers) that is not finite.

    The command lines check the gains of config files with it; :func:`make_controller` does not,
    so a test can still drive a run to a non-finite command on purpose.
    """
    for key, value in gains.items():
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isfinite(v):
                raise ValueError(f"{name}: gain '{key}' must be finite, got {value!r}")


def make_controller(spec: str, nominal, dt: float, preset: str | None = None, **gains) -> Controller:
    """Build a controller by name or spec with its preset (default: chosen by ``dt``)."""
    return controller_class(spec)(nominal, dt, preset=preset, **gains)
