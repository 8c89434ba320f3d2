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

Keys (the one place that knows them is :func:`hydromj.studies.keys.resolve_point`):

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

import itertools
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..controllers.nominal import NominalModel
from ..params import ConfigError, PlantConfig, apply_overrides, config_from_dict, load_config, read_toml, read_toml_section
from .keys import finite_number, key_kind, preset_for, resolve_point, table_name

__all__ = ["Study", "load_study", "study_from_dict", "sample_montecarlo", "grid_points", "controller_error",
           "STUDY_KEYS", "DISTRIBUTIONS", "DERIVED_KEYS"]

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
        duration = finite_number(data["duration"], "duration") if "duration" in data else scenario.duration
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
        base = apply_overrides(base, {"sim.ctrl_dt": finite_number(data["ctrl_dt"], "ctrl_dt")})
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
        key_kind(key, tables)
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
                         preset=preset_for(study, controller), gains=gains)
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
        a, b = (finite_number(v, where) for v in args)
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
        lo, hi = (finite_number(v, where) for v in clip)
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
