"""The controller registry and the loader of a user's own class (``file.py:Class`` or ``module:Class``).

``make_controller("absmc", nominal, dt)`` builds one by name; ``"abmsc"`` is
accepted for ``"absmc"``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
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
    if not target or not cls_name.isidentifier() or target.startswith("."):
        raise ControllerLoadError(f"--ctrl '{spec[:80]}': expected path/file.py:ClassName or package.module:ClassName")
    if target.endswith(".py"):
        module = _user_module(Path(target))
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ControllerLoadError(f"cannot import controller module '{target}': {exc}") from None
        except (Exception, SystemExit) as exc:
            raise ControllerLoadError(f"controller module '{target}': {type(exc).__name__}: {_first_line(exc)}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ControllerLoadError(f"'{target}' has no class '{cls_name}'")
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ControllerLoadError(f"'{spec}' is not a subclass of hydromj.controllers.Controller")
    check_class_attributes(cls, spec)
    return cls


#: A user's files as loaded: resolved path -> (digest of the file's bytes, module). A file is executed once while
#: its content is unchanged, however many doors ask for its class (a study asks per case and per table name), so
#: its classes keep one identity and its module-level code runs once; an edited file is executed afresh (by
#: content, not modification time, whose granularity two quick edits of one size can share).
_USER_MODULES: dict[Path, tuple[str, object]] = {}


def _user_module(path: Path):
    """The module of a user's controller file, executed at most once per version of the file."""
    if not path.is_file():
        raise ControllerLoadError(f"controller file not found: {path}")
    resolved = path.resolve()
    try:
        version = hashlib.sha1(resolved.read_bytes()).hexdigest()
    except OSError as exc:
        raise ControllerLoadError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    cached = _USER_MODULES.get(resolved)
    if cached is not None and cached[0] == version:
        return cached[1]
    # one module name per file, not per file name: two folders' ctrl.py must not replace each other's module
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:8]
    mod_name = f"hydromj_user_{path.stem}_{digest}"
    module_spec = importlib.util.spec_from_file_location(mod_name, path)  # __file__ as given (a link stays one)
    module = importlib.util.module_from_spec(module_spec)
    previous = sys.modules.get(mod_name)
    sys.modules[mod_name] = module
    try:
        module_spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # a user's file can fail in any way (sys.exit too): one line
        # the last version that loaded keeps its module: restored to it, the file's cached classes still pickle
        if previous is None:
            sys.modules.pop(mod_name, None)
        else:
            sys.modules[mod_name] = previous
        raise ControllerLoadError(f"{path}: {type(exc).__name__}: {_first_line(exc)}") from None
    _USER_MODULES[resolved] = (version, module)
    return module


def _first_line(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text if len(text) <= 200 else text[:200] + "..."


def check_class_attributes(cls: type[Controller], spec: str) -> None:
    """ControllerLoadError unless ``name`` is a plain name and ``PRESETS`` a non-empty table of tables."""
    name = cls.__dict__.get("name", getattr(cls, "name", None))
    if not (isinstance(name, str) and name and name.replace("-", "_").isidentifier()):
        raise ControllerLoadError(f"'{spec}': the class attribute 'name' must be a plain name "
                                  f"(letters, digits, _ or -), got {name!r}"[:300])
    presets = getattr(cls, "PRESETS", None)
    if not (isinstance(presets, dict) and presets and all(isinstance(k, str) and isinstance(v, dict)
                                                          for k, v in presets.items())):
        raise ControllerLoadError(f"'{spec}': the class attribute 'PRESETS' must map preset names to tables "
                                  f"of gains, got {presets!r}"[:300])


def check_controller(spec: str, nominal, dt: float, preset: str | None = None, gains=None,
                     where: str = "") -> type[Controller]:
    """The one check of a controller and its gains, for every door (run, sweep, ablation, endurance, API).

    ControllerLoadError (a ValueError; one line, prefixed with ``where``) unless ``spec`` loads, the
    gains are a table of finite values of the right kinds (:func:`hydromj.controllers.base.check_gain`)
    and the controller builds with them: whatever a user's ``__init__`` or ``reset`` raises (even
    ``sys.exit``) is reported, not passed through.
    """
    gains = {} if gains is None else gains
    try:
        cls = controller_class(spec)
        if not isinstance(gains, dict):
            raise ControllerLoadError(f"[controller.{canonical_name(spec)}] must be a table of gains, got {gains!r}"[:300])
        try:  # the constructor checks the gains' kinds and finiteness (base.check_gain), as at every door
            cls(nominal, dt, preset=preset, **gains)
        except (ValueError, TypeError) as exc:
            raise ControllerLoadError(_first_line(exc) or type(exc).__name__) from None
        except (Exception, SystemExit) as exc:
            raise ControllerLoadError(f"{cls.name}: building it raised {type(exc).__name__}: {_first_line(exc)}") from None
    except ControllerLoadError as exc:
        raise ControllerLoadError(f"{where}{exc}") from None
    return cls


def make_controller(spec: str, nominal, dt: float, preset: str | None = None, **gains) -> Controller:
    """Build a controller by name or spec with its preset (default: chosen by ``dt``)."""
    return controller_class(spec)(nominal, dt, preset=preset, **gains)
