"""The study file: what a study runs, read and checked (``scripts/sweep.py``; :mod:`hydromj.studies`).

A study file (TOML) names the controllers, the scenario and the duration, a base
plant configuration and what to vary::

    name = "robustness"
    controllers = ["pid", "bsmc", "absmc"]    # or "all"; a user's "file.py:Class", relative to the study file
    scenario = "exp"
    duration = 20.0                            # s (default: the scenario's)
    ctrl_dt = 0.01                             # s (default: the base config's sim.ctrl_dt)
    preset = "paper"                           # optional; a controller without it keeps its default
    seed = 0                                   # study seed (default 0)
    config = "my_rig.toml"                     # optional base config file, relative to the study file

    [plant.hydraulics]                         # optional inline plant tables over the base config
    bulk_modulus = 1.2e9

    [controller.bsmc]                          # optional base gains per controller (a user controller's
    k1 = [30.0, 25.0, 30.0]                    # table is its class's ``name``, as in run.py's config)

    [grid]                                     # cartesian product; dotted keys (quoted or as tables)
    "payload.newtons" = [0, 10, 20, 30, 40]
    leakage_scale = [0, 1, 2, 5, 10]

    [montecarlo]                               # n samples per grid point, drawn from the seed
    n = 16
    seed = 1                                   # default: the study seed
    "hydraulics.bulk_modulus" = { uniform = [0.8e9, 1.5e9] }
    "friction.viscous" = { normal = [4.0, 1.0], clip = [0.0, 10.0] }
    "leakage.enabled" = { choice = [true, false] }

The cases are controllers x grid points x Monte Carlo samples.

Keys (the one place that knows them is :func:`resolve_point`):

- ``section.field``: any PlantConfig key; a scalar given for a 3-vector field is
  applied to all three joints.
- ``payload.newtons``: a constant payload for the whole run (it replaces the
  scenario's schedule, so 0 N really is 0 N).
- ``leakage_scale``: multiplies ``hydraulics.leakage_coeff`` (x0 = no leakage).
- ``scale.section.field``: multiplies any numeric plant key of the base config.
- ``controller.<name>.<param>``: a gain of one controller (scalars broadcast to
  three joints); the cases of the other controllers do not vary with it. ``<name>``
  is the controller's table name: a paper controller's name, a user controller's
  class ``name`` (as ``[controller.<name>]`` in run.py's config).

A study is checked whole when it is read: every key, every grid value and the
controllers built with the gains of every grid point (a Monte Carlo draw that
is out of range becomes a failed case instead, see :mod:`hydromj.studies.plan`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, get_type_hints

import numpy as np

from ..controllers.nominal import NominalModel
from ..units import implausible_scale
from ..params import (ConfigError, ImplausibleValue, PlantConfig, apply_overrides, config_from_dict, load_config, read_toml,
                     read_toml_section)

__all__ = ["Study", "load_study", "study_from_dict", "sample_montecarlo", "resolve_point", "grid_points",
           "controller_error", "table_name", "STUDY_KEYS", "DISTRIBUTIONS", "DERIVED_KEYS"]

#: The most Monte Carlo samples a study takes (each is a run per controller and grid point).
MAX_MONTECARLO_N = 100_000

STUDY_KEYS = {"name", "controllers", "scenario", "duration", "ctrl_dt", "preset", "seed", "config", "plant",
              "controller", "grid", "montecarlo"}
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "choice")
DERIVED_KEYS = ("leakage_scale",)


# --------------------------------------------------------------------------- the study file


@dataclass
class Study:
    """A study file, read and checked; :func:`plan` turns it into cases."""

    name: str
    path: Path | None
    controllers: list[str]
    scenario: str
    duration: float
    preset: str | None
    seed: int
    base: PlantConfig
    base_gains: dict[str, dict[str, Any]]
    grid: dict[str, list[Any]]
    montecarlo: dict[str, dict[str, Any]]
    mc_n: int
    mc_seed: int

    @property
    def varied_keys(self) -> list[str]:
        return list(self.grid) + [k for k in self.montecarlo if k not in self.grid]


def _flatten(table: dict[str, Any], prefix: str, is_leaf: Callable[[Any], bool]) -> dict[str, Any]:
    """``{"payload": {"newtons": [..]}}`` -> ``{"payload.newtons": [..]}`` (quoted dotted keys pass through)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and not is_leaf(value):
            out.update(_flatten(value, dotted + ".", is_leaf))
        else:
            out[dotted] = value
    return out


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{what}: expected a finite number, got {value!r}")
    return float(value)


def table_name(controller: str, cls=None) -> str:
    """The name a controller's gains go under (``[controller.<name>]``, ``controller.<name>.<param>``): a paper
    controller's own, a user controller's class ``name``, as run.py reads a config file's tables. ``cls``: the
    controller's class where the caller has it (the loader executes a user's file once per version of it)."""
    from ..controllers import canonical_name, controller_class

    if ":" not in controller:
        return canonical_name(controller)
    return (cls or controller_class(controller)).name


def _relative_to(spec: str, base_dir: Path) -> str:
    """A user controller's ``file.py:Class`` with a relative file, resolved against the study file's folder,
    as its scenario and config files are (it was read from wherever sweep.py ran)."""
    target, sep, cls_name = spec.rpartition(":")
    if not sep or not target.endswith(".py") or Path(target).is_absolute():
        return spec
    return f"{(Path(base_dir) / target).resolve()}:{cls_name}"


def _seed(value, what: str) -> int:
    """simulate()'s rule for a seed (:func:`~hydromj.sim.simulator.check_seed`), as a ConfigError naming ``what``."""
    from ..sim.simulator import check_seed

    try:
        return check_seed(value)
    except ValueError as exc:
        raise ConfigError(str(exc).replace("seed:", f"{what}:", 1)) from None


class _OverrideError(ConfigError):
    """A value given over the study file's is wrong, not the file: its message does not name the file."""


def load_study(path: str | Path, duration: float | None = None, duration_name: str = "duration") -> Study:
    """Read and check a study file; raise :class:`ConfigError` (one line) on anything unusable.

    ``duration`` replaces the file's; a problem with it is said under ``duration_name`` (a command line
    passes its flag) and without the file's name, since the file is not at fault."""
    path = Path(path)
    data = read_toml(path, "study file")
    try:
        study = study_from_dict(data, base_dir=path.parent, name=path.stem, duration=duration,
                                duration_name=duration_name)
    except _OverrideError as exc:
        raise ConfigError(str(exc)) from None
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    study.path = path
    return study


def study_from_dict(data: dict[str, Any], base_dir: Path = Path("."), name: str = "study",
                    duration: float | None = None, duration_name: str = "duration") -> Study:
    """Check a study given as a mapping (the parsed TOML)."""
    from ..controllers import PAPER_CONTROLLERS, ControllerLoadError, canonical_name, controller_class
    from ..scenarios import get_scenario

    unknown = set(data) - STUDY_KEYS
    if unknown:
        raise ConfigError(f"unknown key '{sorted(unknown)[0]}' (known: {', '.join(sorted(STUDY_KEYS))})")
    name = data.get("name", name)
    from ..sim.run_folder import name_problem  # a study's name is a folder name, never a path

    problem = name_problem(name, "name")
    if problem:
        raise ConfigError(problem)

    # controllers
    ctrls = data.get("controllers")
    if ctrls is None:
        raise ConfigError("'controllers' is missing (a list such as [\"pid\", \"bsmc\", \"absmc\"], or \"all\")")
    if ctrls == "all":
        ctrls = list(PAPER_CONTROLLERS)
    if isinstance(ctrls, str):
        ctrls = [ctrls]
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls):
        raise ConfigError(f"controllers: expected a non-empty list of names, got {ctrls!r}")
    controllers, names = [], []
    for c in ctrls:
        c = _relative_to(c, base_dir)
        try:
            cls = controller_class(c)
        except ControllerLoadError as exc:
            raise ConfigError(f"controllers: {exc}") from None
        spec = canonical_name(c) if ":" not in c else c
        if spec not in controllers:
            controllers.append(spec)
            names.append(table_name(spec, cls))
    tables = dict(zip(names, controllers))  # [controller.<name>] and gain keys name a controller so
    if len(tables) < len(controllers):
        shared = next(n for n in names if names.count(n) > 1)
        raise ConfigError(f"controllers: two share the table name '{shared}' (a user controller's class "
                          "attribute name sets it: give one another name)")
    known_tables = ", ".join([*PAPER_CONTROLLERS, *(t for t in tables if t not in PAPER_CONTROLLERS)])

    # scenario, duration, seed
    scenario_key = str(data.get("scenario", "exp"))
    is_file = scenario_key.lower().endswith((".toml", ".csv"))  # a scenario file, relative to the study file
    if is_file:
        scenario_key = str((Path(base_dir) / scenario_key).resolve())
    try:
        scenario = get_scenario(scenario_key)
    except ValueError as exc:
        raise ConfigError(f"scenario: {exc}") from None
    duration_error = _OverrideError if duration is not None else ConfigError
    if duration is None:
        duration_name = "duration"
        duration = _number(data["duration"], "duration") if "duration" in data else scenario.duration
    if not duration > 0:
        raise duration_error(f"{duration_name}: must be positive, got {duration!r}")
    seed = _seed(data.get("seed", 0), "seed")
    preset = data.get("preset")
    if preset is not None and not isinstance(preset, str):
        raise ConfigError(f"preset: expected a name, got {preset!r}")

    # base configuration: file, then inline plant tables, then ctrl_dt
    base_gains: dict[str, dict[str, Any]] = {}
    config_file = data.get("config")
    if config_file is not None:
        if not isinstance(config_file, str):
            raise ConfigError(f"config: expected a file name, got {config_file!r}")
        cfg_path = Path(config_file)
        if not cfg_path.is_absolute():
            cfg_path = base_dir / cfg_path
        base = load_config(cfg_path)
        base_gains = {canonical_name(k): v for k, v in read_toml_section(cfg_path, "controller").items()}
        for k in base_gains:  # run.py's rule for the same file: every table names a controller
            if k not in tables:
                try:
                    controller_class(k)
                except ControllerLoadError:
                    raise ConfigError(f"{cfg_path}: [controller.{k}]: unknown controller (choose from: "
                                      f"{known_tables})") from None
    else:
        base = PlantConfig()
    plant = data.get("plant", {})
    if not isinstance(plant, dict):
        raise ConfigError("[plant] must be a table of plant sections")
    if plant:
        try:
            base = config_from_dict(plant, base)
        except ConfigError as exc:
            raise ConfigError(f"plant.{exc}") from None
    if "ctrl_dt" in data:
        base = apply_overrides(base, {"sim.ctrl_dt": _number(data["ctrl_dt"], "ctrl_dt")})
    gains_table = data.get("controller", {})
    if not isinstance(gains_table, dict):
        raise ConfigError("[controller] must hold one table per controller")
    for cname, table in gains_table.items():
        if not isinstance(table, dict):
            raise ConfigError(f"[controller.{cname}] must be a table")
        if canonical_name(cname) not in tables:
            try:  # as run.py: every table names a controller, used or not
                controller_class(cname)
            except ControllerLoadError:
                raise ConfigError(f"[controller.{cname}]: unknown controller (choose from: {known_tables})") from None
        base_gains[canonical_name(cname)] = {**base_gains.get(canonical_name(cname), {}), **table}

    if preset is not None and not any(preset in controller_class(c).PRESETS for c in controllers):
        raise ConfigError(f"preset: no controller of the study has a preset '{preset}'")

    # grid
    grid_raw = data.get("grid", {})
    if not isinstance(grid_raw, dict):
        raise ConfigError("[grid] must be a table of key = [values]")
    grid = _flatten(grid_raw, "", lambda v: False)
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"grid.{key}: expected a non-empty list of values, got {values!r}")

    # Monte Carlo
    mc_raw = data.get("montecarlo", {})
    if not isinstance(mc_raw, dict):
        raise ConfigError("[montecarlo] must be a table")
    mc_raw = dict(mc_raw)
    mc_n = mc_raw.pop("n", None)
    mc_seed = mc_raw.pop("seed", seed)
    montecarlo = _flatten(mc_raw, "", lambda v: any(d in v for d in DISTRIBUTIONS))
    if montecarlo or mc_n is not None:
        if isinstance(mc_n, bool) or not isinstance(mc_n, int) or mc_n < 1:
            raise ConfigError(f"montecarlo.n: expected a positive integer, got {mc_n!r}")
        if mc_n > MAX_MONTECARLO_N:
            raise ConfigError(f"montecarlo.n: at most {MAX_MONTECARLO_N} samples, got {mc_n}")
        mc_seed = _seed(mc_seed, "montecarlo.seed")
        if not montecarlo:
            raise ConfigError("[montecarlo] has no key to vary")
    for key, spec in montecarlo.items():
        _check_distribution(key, spec)
        if key in grid:
            raise ConfigError(f"'{key}' is both in [grid] and in [montecarlo]")

    from ..sim.simulator import MIN_CONTROL_PERIODS, check_duration_value

    try:  # run.py's rule (a study runs from the command line): every case would fail or mean nothing otherwise
        check_duration_value(float(duration), base.sim.ctrl_dt, what=duration_name, min_periods=MIN_CONTROL_PERIODS)
    except ValueError as exc:
        raise duration_error(str(exc)) from None
    from ..physics.plant import load_model
    from ..sim.simulator import reference_range_problem

    leaves = reference_range_problem(load_model(), scenario.reference, float(duration), base.sim.ctrl_dt)
    if leaves:  # simulate's rule, when the study is read: every case would have been an error row
        raise ConfigError(f"scenario: {leaves}")
    study = Study(name, None, controllers, scenario_key if is_file else scenario.name,
                  float(duration), preset, seed, base, base_gains,
                  grid, montecarlo, int(mc_n or 0), int(mc_seed))
    # every key and value of the grid is checked now, not when its case runs
    for key in study.varied_keys:
        _key_kind(key, tables)
    _check_grid(study)
    return study


def grid_points(study: Study) -> list[dict[str, Any]]:
    """The cartesian product of the grid, in order (one empty point without a grid)."""
    keys = list(study.grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(study.grid[k] for k in keys))] or [{}]


def controller_error(study: Study, controller: str, config: PlantConfig, gains: dict[str, Any]) -> str:
    """Why ``controller`` cannot be built with ``gains`` on ``config`` (its first line), or "" when it can."""
    from ..controllers import check_controller

    try:  # run.py's check: kinds, finite values, and the controller builds
        check_controller(controller, NominalModel.from_config(config), config.sim.controller_dt,
                         preset=_preset_for(study, controller), gains=gains)
    except ValueError as exc:
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return ""


def _check_grid(study: Study) -> None:
    """Every grid point resolves and builds each controller (ConfigError otherwise). With Monte Carlo,
    a failing point becomes a failed case instead, as a failing draw does."""
    if study.montecarlo:
        return
    for controller in study.controllers:
        for point in grid_points(study):
            config, _, gains, _ = resolve_point(study, controller, point)
            msg = controller_error(study, controller, config, gains)
            if msg:
                raise ConfigError(f"{controller}: {msg}")



def _check_distribution(key: str, spec: Any) -> None:
    where = f"montecarlo.{key}"
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: expected a distribution such as {{ uniform = [lo, hi] }}, got {spec!r}")
    kinds = [d for d in DISTRIBUTIONS if d in spec]
    extra = set(spec) - set(DISTRIBUTIONS) - {"clip"}
    if len(kinds) != 1 or extra:
        raise ConfigError(f"{where}: expected exactly one of {', '.join(DISTRIBUTIONS)} (and optionally clip)")
    kind = kinds[0]
    args = spec[kind]
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ConfigError(f"{where}: choice needs a non-empty list")
    else:
        if not isinstance(args, list) or len(args) != 2:
            raise ConfigError(f"{where}: {kind} needs two numbers")
        a, b = (_number(v, where) for v in args)
        if kind in ("uniform", "loguniform") and not a <= b:
            raise ConfigError(f"{where}: {kind} needs lo <= hi, got {args}")
        if kind == "loguniform" and not a > 0:
            raise ConfigError(f"{where}: loguniform needs lo > 0")
        if kind == "normal" and not b >= 0:
            raise ConfigError(f"{where}: normal needs a non-negative standard deviation")
    if "clip" in spec:
        clip = spec["clip"]
        if kind == "choice" or not isinstance(clip, list) or len(clip) != 2:
            raise ConfigError(f"{where}: clip needs [lo, hi] on a numeric distribution")
        lo, hi = (_number(v, where) for v in clip)
        if not lo <= hi:
            raise ConfigError(f"{where}: clip needs lo <= hi")


def sample_montecarlo(study: Study) -> list[dict[str, Any]]:
    """The study's Monte Carlo samples: one dict per sample.

    Each key draws from its own generator, seeded by (montecarlo seed, crc32 of
    the key): adding a key leaves the others' samples unchanged, and raising
    ``n`` keeps the first samples (so a resumed, larger study reuses them).
    """
    if not study.montecarlo:
        return [{}]
    columns: dict[str, list[Any]] = {}
    for key, spec in study.montecarlo.items():
        rng = np.random.default_rng([study.mc_seed, zlib.crc32(key.encode())])
        kind = next(d for d in DISTRIBUTIONS if d in spec)
        n = study.mc_n
        if kind == "choice":
            idx = rng.integers(0, len(spec["choice"]), size=n)
            values = [spec["choice"][int(i)] for i in idx]
        else:
            a, b = (float(v) for v in spec[kind])
            if kind == "uniform":
                draws = rng.uniform(a, b, size=n)
            elif kind == "loguniform":
                draws = np.exp(rng.uniform(math.log(a), math.log(b), size=n))
            else:
                draws = rng.normal(a, b, size=n)
            if "clip" in spec:
                draws = np.clip(draws, *(float(v) for v in spec["clip"]))
            values = [float(v) for v in draws]
        columns[key] = values
    return [{k: v[i] for k, v in columns.items()} for i in range(study.mc_n)]


# --------------------------------------------------------------------------- keys


def _key_kind(key: str, tables: Iterable[str] = ()) -> tuple[str, Any]:
    """What a study key is: ("plant", dotted), ("scale", dotted), ("gain", (ctrl, param)) or ("payload", None);
    a gain's controller must be one of ``tables`` (the study's controllers' table names) where given."""
    from ..controllers import canonical_name

    if key == "leakage_scale":
        return "scale", "hydraulics.leakage_coeff"
    if key == "payload.newtons":
        return "payload", None
    if key.startswith("scale."):
        dotted = key[len("scale."):]
        hint = _plant_hint(dotted, key)
        if hint not in (float, tuple[float, float, float]):
            raise ConfigError(f"{key}: only a numeric plant key can be scaled")
        return "scale", dotted
    if key.startswith("controller."):
        parts = key.split(".")
        if len(parts) != 3 or not all(parts[1:]):
            raise ConfigError(f"{key}: a gain key is controller.<name>.<parameter>")
        name = canonical_name(parts[1])
        if tables and name not in tables:
            raise ConfigError(f"{key}: controller '{parts[1]}' is not in the study's controllers "
                              f"({', '.join(tables)})")
        return "gain", (name, parts[2])
    _plant_hint(key, key)
    return "plant", key


def _plant_hint(dotted: str, key: str):
    """The type of a PlantConfig field named by a dotted key; ConfigError if there is none."""
    obj: Any = PlantConfig
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        hints = get_type_hints(obj) if dataclasses.is_dataclass(obj) else {}
        if part not in hints:
            known = ", ".join(sorted(hints)) + (", leakage_scale, scale.<key>, controller.<name>.<param>"
                                                if i == 0 else "")
            raise ConfigError(f"unknown key '{key}' (known at '{'.'.join(parts[:i]) or 'top'}': {known})")
        obj = hints[part]
    if dataclasses.is_dataclass(obj):
        raise ConfigError(f"{key}: names a whole section, not a value")
    return obj


def _get_dotted(cfg: PlantConfig, dotted: str) -> Any:
    obj: Any = cfg
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _broadcast(value: Any, like: Any) -> Any:
    """A gain given as a scalar where its preset has three values applies to all three joints (a plant key's
    scalar is broadcast by the config's own rule, ``params._coerce``)."""
    if isinstance(like, (tuple, list)) and len(like) == 3 and isinstance(value, (int, float)) \
            and not isinstance(value, bool):
        return [value] * 3
    return value


def resolve_point(study: Study, controller: str, point: dict[str, Any]):
    """The one place that turns study keys into what a run takes.

    Returns (config, payload_schedule or None, gains, relevant point): the point
    restricted to the keys that act on this controller's run.
    """
    from ..controllers import controller_class

    plant: dict[str, Any] = {}
    scales: dict[str, float] = {}
    scaled_by: dict[str, list[str]] = {}  # the study keys that scale each field, for the message
    set_by: dict[str, str] = {}  # the study key that sets a field, which a scale then multiplies
    cls = controller_class(controller)
    own = table_name(controller, cls)
    gains = {k: v for k, v in study.base_gains.get(own, {}).items()}
    relevant: dict[str, Any] = {}
    schedule = None
    preset = _preset_for(study, controller)
    for key, value in point.items():
        kind, target = _key_kind(key)
        if kind == "gain":
            name, param = target
            if name != own:
                continue
            defaults = cls.PRESETS.get(preset, {})
            gains[param] = _broadcast(value, defaults.get(param))
        elif kind == "payload":
            newtons = _number(value, key)
            if newtons < 0:
                raise ConfigError(f"{key}: must not be negative, got {value!r}")
            plant["payload.newtons"] = newtons
            plant["payload.schedule"] = []
            schedule = [[0.0, newtons]]
        elif kind == "scale":
            scales[target] = scales.get(target, 1.0) * _number(value, key)
            scaled_by.setdefault(target, []).append(key)
        else:
            plant[target] = value  # a scalar for a per-joint key: all three, by the config's own rule
            set_by[target] = key
        relevant[key] = value
    as_given = dict(plant)
    for dotted, factor in scales.items():
        current = plant.get(dotted, _get_dotted(study.base, dotted))
        if isinstance(current, (list, tuple)):
            plant[dotted] = [float(v) * factor for v in current]
        else:
            plant[dotted] = float(current) * factor
    try:
        config = apply_overrides(study.base, plant) if plant else study.base
    except ConfigError as exc:
        if as_given and any(dotted in set_by for dotted in scaled_by):
            apply_overrides(study.base, as_given)  # a value set wrong is its own error, before any scale's
        raise _scaled_error(exc, plant, scaled_by, set_by, point) from None
    return config, schedule, gains, relevant


def _scaled_error(exc: ConfigError, plant: dict[str, Any], scaled_by: dict[str, list[str]], set_by: dict[str, str],
                  point: dict[str, Any]) -> ConfigError:
    """A refused field the study scaled, said as the keys that made it, the value set and the scales (the
    config's plausibility rule asks whether a value was given in another unit; here the user gave a factor)."""
    for dotted, keys in scaled_by.items():
        keys = ([set_by[dotted]] if dotted in set_by else []) + keys
        given = ", ".join(f"{k} = {point[k]!r}" for k in keys)
        if isinstance(exc, ImplausibleValue) and exc.key == dotted:
            return ConfigError(implausible_scale(given, dotted, exc.value))
        if str(exc).startswith(f"{dotted}:"):  # the config's messages start with the key they refuse
            value = plant[dotted]
            shown = "/".join(f"{v:g}" for v in value) if isinstance(value, list) else f"{value:g}"
            return ConfigError(f"{given} makes {dotted} {shown}: {str(exc)[len(dotted) + 2:]}")
    return exc


def _preset_for(study: Study, controller: str) -> str:
    from ..controllers import controller_class

    cls = controller_class(controller)
    if study.preset is not None and study.preset in cls.PRESETS:
        return study.preset
    return cls.default_preset(study.base.sim.ctrl_dt)
