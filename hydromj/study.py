"""Studies: grids and seeded Monte Carlo over config keys and controllers (``scripts/sweep.py``).

A study file (TOML) names the controllers, the scenario and the duration, a base
plant configuration and what to vary::

    name = "robustness"
    controllers = ["pid", "bsmc", "absmc"]    # or "all"
    scenario = "exp"
    duration = 20.0                            # s (default: the scenario's)
    ctrl_dt = 0.01                             # s (default: the base config's sim.ctrl_dt)
    preset = "paper"                           # optional; a controller without it keeps its default
    seed = 0                                   # study seed (default 0)
    config = "my_rig.toml"                     # optional base config file, relative to the study file

    [plant.hydraulics]                         # optional inline plant tables over the base config
    bulk_modulus = 1.2e9

    [controller.bsmc]                          # optional base gains per controller
    k1 = [30.0, 25.0, 30.0]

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
  three joints); the cases of the other controllers do not vary with it.

Each case has a ``case_id``, a hash of everything it is run from (controller,
preset, gains, the full resolved plant configuration, payload schedule, scenario,
duration, Monte Carlo sample index and study seed), and its own ``seed``, derived
from the study seed and the case id alone: never from the order in which
workers pick cases up. :func:`run_case` rebuilds everything from the case, so a
case gives bit-identical results alone, in a serial sweep or on any worker.

MuJoCo's control callback is process-global: within one process, runs must be
sequential. :func:`run_case` holds a process-wide lock, and the local cluster
runs one thread per worker process.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import os
import socket
import threading
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, get_type_hints

import numpy as np

from .metrics import JOINT_METRICS
from .nominal import NominalModel
from .params import (ConfigError, PlantConfig, apply_overrides, config_from_dict, load_config, read_toml,
                     read_toml_section, to_dict)

#: Bump when the meaning of a case's inputs changes (it is part of every case id).
CASE_FORMAT = 1
#: Columns that differ between identical runs (timing, placement): left out of determinism checks.
NONDETERMINISTIC_COLUMNS = ("wall_s", "worker")
STUDY_KEYS = {"name", "controllers", "scenario", "duration", "ctrl_dt", "preset", "seed", "config", "plant",
              "controller", "grid", "montecarlo"}
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "choice")
DERIVED_KEYS = ("leakage_scale",)
CASES_DIR = "cases"
RESULTS_PARQUET = "results.parquet"
RESULTS_CSV = "results.csv"
SUMMARY_PNG = "summary.png"
SUMMARY_MD = "summary.md"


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


def load_study(path: str | Path, duration: float | None = None) -> Study:
    """Read and check a study file; raise :class:`ConfigError` (one line) on anything unusable."""
    path = Path(path)
    data = read_toml(path, "study file")
    try:
        study = study_from_dict(data, base_dir=path.parent, name=path.stem, duration=duration)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    study.path = path
    return study


def study_from_dict(data: dict[str, Any], base_dir: Path = Path("."), name: str = "study",
                    duration: float | None = None) -> Study:
    """Check a study given as a mapping (the parsed TOML)."""
    from .controllers import PAPER_CONTROLLERS, ControllerLoadError, canonical_name, controller_class
    from .scenarios import get_scenario

    unknown = set(data) - STUDY_KEYS
    if unknown:
        raise ConfigError(f"unknown key '{sorted(unknown)[0]}' (known: {', '.join(sorted(STUDY_KEYS))})")
    name = str(data.get("name", name))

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
    controllers = []
    for c in ctrls:
        try:
            controller_class(c)
        except ControllerLoadError as exc:
            raise ConfigError(f"controllers: {exc}") from None
        spec = canonical_name(c) if ":" not in c else c
        if spec not in controllers:
            controllers.append(spec)

    # scenario, duration, seed
    try:
        scenario = get_scenario(str(data.get("scenario", "exp")))
    except ValueError as exc:
        raise ConfigError(f"scenario: {exc}") from None
    if duration is None:
        duration = _number(data["duration"], "duration") if "duration" in data else scenario.duration
    if not duration > 0:
        raise ConfigError(f"duration: must be positive, got {duration!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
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
        if isinstance(mc_seed, bool) or not isinstance(mc_seed, int) or mc_seed < 0:
            raise ConfigError(f"montecarlo.seed: expected a non-negative integer, got {mc_seed!r}")
        if not montecarlo:
            raise ConfigError("[montecarlo] has no key to vary")
    for key, spec in montecarlo.items():
        _check_distribution(key, spec)
        if key in grid:
            raise ConfigError(f"'{key}' is both in [grid] and in [montecarlo]")

    study = Study(name, None, controllers, scenario.name, float(duration), preset, seed, base, base_gains,
                  grid, montecarlo, int(mc_n or 0), int(mc_seed))
    # every key and value of the grid is checked now, not when its case runs
    for key in study.varied_keys:
        _key_kind(key, controllers)
    plan(study)
    return study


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


def _key_kind(key: str, controllers: Iterable[str] = ()) -> tuple[str, Any]:
    """What a study key is: ("plant", dotted), ("scale", dotted), ("gain", (ctrl, param)) or ("payload", None)."""
    from .controllers import canonical_name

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
        if controllers and name not in controllers:
            raise ConfigError(f"{key}: controller '{parts[1]}' is not in the study's controllers")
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
    """A scalar given where a 3-vector is expected applies to all three joints."""
    if isinstance(like, (tuple, list)) and len(like) == 3 and isinstance(value, (int, float)) \
            and not isinstance(value, bool):
        return [value] * 3
    return value


def resolve_point(study: Study, controller: str, point: dict[str, Any]):
    """The one place that turns study keys into what a run takes.

    Returns (config, payload_schedule or None, gains, relevant point): the point
    restricted to the keys that act on this controller's run.
    """
    from .controllers import controller_class

    plant: dict[str, Any] = {}
    scales: dict[str, float] = {}
    gains = {k: v for k, v in study.base_gains.get(controller, {}).items()}
    relevant: dict[str, Any] = {}
    schedule = None
    cls = controller_class(controller)
    preset = _preset_for(study, controller)
    for key, value in point.items():
        kind, target = _key_kind(key)
        if kind == "gain":
            name, param = target
            if name != controller:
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
        else:
            plant[target] = _broadcast(value, _get_dotted(study.base, target))
        relevant[key] = value
    for dotted, factor in scales.items():
        current = plant.get(dotted, _get_dotted(study.base, dotted))
        if isinstance(current, (list, tuple)):
            plant[dotted] = [float(v) * factor for v in current]
        else:
            plant[dotted] = float(current) * factor
    config = apply_overrides(study.base, plant) if plant else study.base
    return config, schedule, gains, relevant


def _preset_for(study: Study, controller: str) -> str:
    from .controllers import controller_class

    cls = controller_class(controller)
    if study.preset is not None and study.preset in cls.PRESETS:
        return study.preset
    return cls.default_preset(study.base.sim.ctrl_dt)


# --------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class Case:
    """One run: everything it needs, in plain data (what the case id hashes)."""

    case_id: str
    seed: int
    controller: str
    scenario: str
    duration: float
    preset: str
    gains: dict[str, Any]
    config: dict[str, Any]
    payload_schedule: list | None
    point: dict[str, Any]
    sample: int | None
    study_seed: int
    error: str = ""

    def inputs(self) -> dict[str, Any]:
        return {"controller": self.controller, "scenario": self.scenario, "duration": self.duration,
                "preset": self.preset, "gains": self.gains, "config": self.config,
                "payload_schedule": self.payload_schedule, "sample": self.sample, "study_seed": self.study_seed,
                "error": self.error, "format": CASE_FORMAT}


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True, default=_jsonable)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (np.ndarray, tuple)):
        return list(obj)
    raise TypeError(f"not JSON-able: {obj!r}")


def case_seed(study_seed: int, case_id: str) -> int:
    """A case's own seed: from the study seed and the case id only (never from worker order)."""
    return int(hashlib.sha256(f"{study_seed}:{case_id}".encode()).hexdigest()[:8], 16) & 0x7FFFFFFF


def make_case(study: Study, controller: str, point: dict[str, Any], sample: int | None) -> Case:
    from .controllers import controller_class


    preset = _preset_for(study, controller)
    error = ""
    try:
        config, schedule, gains, relevant = resolve_point(study, controller, point)
    except ConfigError as exc:
        if sample is None:  # a grid value is the user's input: say so now
            raise
        # a Monte Carlo draw outside a parameter's range is recorded as a failed case, not dropped
        error = f"invalid sample: {exc}"
        config, schedule, gains, relevant = study.base, None, {}, dict(point)
    else:
        try:
            controller_class(controller)(NominalModel.from_config(config), config.sim.ctrl_dt, preset=preset, **gains)
        except (ValueError, TypeError) as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            if sample is None:
                raise ConfigError(f"{controller}: {msg}") from None
            error = f"invalid sample: {msg}"
    point_json = json.loads(_canonical(relevant))
    base = {"controller": controller, "scenario": study.scenario, "duration": study.duration, "preset": preset,
            "gains": json.loads(_canonical(gains)), "config": json.loads(_canonical(to_dict(config))),
            "payload_schedule": schedule, "sample": sample, "study_seed": study.seed,
            "error": error, "format": CASE_FORMAT}
    if error:
        base["point"] = point_json  # the config is the base one; the draw itself tells cases apart
    case_id = hashlib.sha256(_canonical(base).encode()).hexdigest()[:16]
    return Case(case_id, case_seed(study.seed, case_id), controller, study.scenario, study.duration, preset,
                base["gains"], base["config"], schedule, point_json, sample, study.seed, error)


def plan(study: Study) -> list[Case]:
    """Every case of the study, in a fixed order (controller, grid point, sample); duplicates merged."""
    keys = list(study.grid)
    points = [dict(zip(keys, combo)) for combo in itertools.product(*(study.grid[k] for k in keys))] or [{}]
    samples = sample_montecarlo(study)
    cases: list[Case] = []
    seen: set[str] = set()
    for controller in study.controllers:
        for point in points:
            for i, draw in enumerate(samples):
                case = make_case(study, controller, {**point, **draw}, i if study.montecarlo else None)
                if case.case_id not in seen:
                    seen.add(case.case_id)
                    cases.append(case)
    return cases


# --------------------------------------------------------------------------- running one case

PACKAGE_DIR = Path(__file__).resolve().parent
MODELS_DIR = PACKAGE_DIR.parent / "models"


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A hash of the code and models a run depends on (hydromj/**/*.py, models/**/*.xml).

    It is stored with every row, computed where the row was computed: a resumed
    study reruns the cases finished by other code, and a worker on a different
    checkout shows up as a different value.
    """
    h = hashlib.sha256()
    files = sorted(PACKAGE_DIR.rglob("*.py")) + sorted(MODELS_DIR.rglob("*.xml"))
    for path in files:
        if "__pycache__" in path.parts:
            continue
        h.update(str(path.relative_to(PACKAGE_DIR.parent)).encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:12]


#: MuJoCo's control callback is process-global: one run at a time per process.
_RUN_LOCK = threading.Lock()


def _base_row(case: Case) -> dict[str, Any]:
    row: dict[str, Any] = {"case_id": case.case_id, "seed": case.seed, "controller": case.controller,
                           "scenario": case.scenario, "duration": case.duration, "preset": case.preset,
                           "sample": case.sample}
    for key, value in case.point.items():
        row[key] = value if isinstance(value, (int, float, str, bool)) else json.dumps(value)
    return row


def _metric_columns() -> list[str]:
    return [f"{m}_j{j + 1}" for m in JOINT_METRICS for j in range(3)] + ["simulated_s"]


def run_case(case: Case) -> dict[str, Any]:
    """Run one case; return its row (inputs, status, message, per-joint metrics, wall time).

    Never raises for a failing run: an exception becomes status "error" with its
    message, an unstable run status "diverged" with the simulator's message.
    """
    from .controllers import make_controller
    from .scenarios import get_scenario
    from .simulator import simulate

    row = _base_row(case)
    metrics: dict[str, Any] = {c: math.nan for c in _metric_columns()}
    start = time.perf_counter()
    status, message = "error", case.error
    if not case.error:
        try:
            config = config_from_dict(case.config)
            if json.loads(_canonical(to_dict(config))) != case.config:  # pragma: no cover - a PlantConfig change
                raise RuntimeError("the configuration does not round-trip through the case")
            schedule = tuple(tuple(p) for p in case.payload_schedule) if case.payload_schedule else None
            with _RUN_LOCK:
                controller = make_controller(case.controller, NominalModel.from_config(config), config.sim.ctrl_dt,
                                             preset=case.preset, **case.gains)
                result = simulate(controller, get_scenario(case.scenario), config, duration=case.duration,
                                  payload_schedule=schedule, seed=case.seed)
            status, message = result.status, result.message
            m = result.metrics()
            for name in JOINT_METRICS:
                for j in range(3):
                    metrics[f"{name}_j{j + 1}"] = float(m[name][j])
            metrics["simulated_s"] = float(m["duration_s"])
        except Exception as exc:  # a case can fail in any way; it is recorded, not dropped
            status = "error"
            text = str(exc).splitlines()[0] if str(exc) else ""
            message = f"{type(exc).__name__}: {text}".rstrip(": ")
    row.update(status=status, message=message, **metrics)
    row["wall_s"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["code"] = code_fingerprint()
    row["inputs"] = _canonical(case.inputs())
    return row


def deterministic_part(row: dict[str, Any]) -> dict[str, Any]:
    """A row without its timing/placement columns: what must be bit-identical between runs."""
    return {k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS}


# --------------------------------------------------------------------------- storage


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_case_row(out: Path, row: dict[str, Any]) -> Path:
    """Store one finished case as ``<out>/cases/<case_id>.json`` (atomically: all or nothing)."""
    folder = out / CASES_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{row['case_id']}.json"
    _atomic_write(path, (json.dumps(row, allow_nan=True) + "\n").encode())
    return path


def read_case_rows(out: Path) -> dict[str, dict[str, Any]]:
    """The finished cases under ``<out>/cases`` by case id (half-written temporaries are ignored)."""
    rows: dict[str, dict[str, Any]] = {}
    folder = out / CASES_DIR
    if not folder.is_dir():
        return rows
    for path in sorted(folder.glob("*.json")):
        if path.name.startswith("."):
            continue
        try:
            row = json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # unreadable: the case runs again
        if isinstance(row, dict) and row.get("case_id") == path.stem:
            rows[path.stem] = row
    return rows


def merge_results(out: Path, cases: list[Case], csv: bool = True) -> list[dict[str, Any]]:
    """Write ``results.parquet`` (and ``results.csv``): one row per case, in plan order."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    done = read_case_rows(out)
    rows = [done[c.case_id] for c in cases if c.case_id in done]
    if not rows:
        return rows
    columns: list[str] = []
    for row in rows:
        for k in row:
            if k not in columns:
                columns.append(k)
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    _atomic_write(out / RESULTS_PARQUET, sink.getvalue().to_pybytes())
    if csv:
        sink = pa.BufferOutputStream()
        pacsv.write_csv(table, sink)
        _atomic_write(out / RESULTS_CSV, sink.getvalue().to_pybytes())
    return rows


def read_results(out: Path) -> list[dict[str, Any]]:
    """The merged table as a list of rows."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out) / RESULTS_PARQUET).to_pylist()


# --------------------------------------------------------------------------- executing a study


def run_cases(cases: list[Case], out: Path, *, scheduler: str | None = None, serial: bool = False,
              workers: int | None = None, on_row: Callable[[dict[str, Any]], None] | None = None,
              client=None) -> int:
    """Run ``cases``, storing each row as it finishes; return how many ran.

    ``serial``: in this process. Otherwise on Dask: ``client`` if given, else the
    scheduler at ``scheduler``, else a LocalCluster of ``workers`` (default: all
    cores) single-threaded worker processes on the loopback interface.
    """
    def finished(row):
        write_case_row(out, row)
        if on_row is not None:
            on_row(row)

    if not cases:
        return 0
    if serial:
        for case in cases:
            finished(run_case(case))
        return len(cases)

    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    own_client = client is None
    if client is None:
        if scheduler:
            client = Client(scheduler, timeout="20s")
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=min(n, len(cases)), threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
    try:
        futures = client.map(run_case, cases, key=[f"hydromj-case-{c.case_id}" for c in cases], pure=False)
        by_key = {f.key: c for f, c in zip(futures, cases)}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # the worker died (e.g. a crash in native code): record it
                case = by_key[fut.key]
                row = _base_row(case)
                text = f"task failed on the cluster: {type(exc).__name__}: {exc}".splitlines()[0]
                row.update(status="error", message=text, **{c: math.nan for c in _metric_columns()})
                row.update(wall_s=math.nan, worker="", code="", inputs=_canonical(case.inputs()))
            finished(row)
            fut.release()
    finally:
        if own_client:
            client.close()
            if cluster is not None:
                cluster.close()
    return len(cases)


def pending(cases: list[Case], out: Path, retry_errors: bool = False,
            keep_stale: bool = False) -> tuple[list[Case], int, int]:
    """(cases to run, number already done, number to rerun because other code produced them).

    A finished case is skipped when its row's code fingerprint is this
    checkout's (or ``keep_stale``), and, with ``retry_errors``, when it did not
    end in status "error".
    """
    done = read_case_rows(out)
    current = code_fingerprint()
    wanted = {c.case_id for c in cases}
    stale = {cid for cid, r in done.items() if cid in wanted and r.get("code") != current and not keep_stale}
    skip = {cid for cid, r in done.items()
            if cid not in stale and not (retry_errors and r.get("status") == "error")}
    todo = [c for c in cases if c.case_id not in skip]
    return todo, len(cases) - len(todo), len(stale)


# --------------------------------------------------------------------------- summaries


def worst_joint_rms(row: dict[str, Any]) -> float:
    return max(row[f"rms_error_after_1s_deg_j{j}"] for j in (1, 2, 3))


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def summary_markdown(study: Study, rows: list[dict[str, Any]]) -> str:
    """A markdown robustness table: worst-joint RMS error after 1 s [deg] per case ("div"/"lost"/"err" when it failed).

    With exactly two grid keys (and no Monte Carlo) it is one pivot per
    controller, the first key down and the second across; otherwise one line per case.
    """
    def cell(r):
        if r["status"] == "ok":
            return f"{worst_joint_rms(r):.3f}"
        return {"diverged": "div", "tracking lost": "lost"}.get(r["status"], "err")

    lines = [f"Study `{study.name}`: scenario {study.scenario}, {study.duration:g} s per run, control every "
             f"{study.base.sim.ctrl_dt * 1e3:g} ms; cell = worst joint's RMS tracking error after the "
             f"first second [deg] (div = diverged, lost = tracking lost, err = failed).", ""]
    keys = list(study.grid)
    if len(keys) == 2 and not study.montecarlo:
        k1, k2 = keys
        for ctrl in study.controllers:
            sub = [r for r in rows if r["controller"] == ctrl]
            table = {(_fmt(r.get(k1)), _fmt(r.get(k2))): cell(r) for r in sub}
            lines.append(f"**{ctrl}** ({k1} down, {k2} across)")
            lines.append("")
            lines.append("| " + " | ".join([f"{k1} \\ {k2}"] + [_fmt(v) for v in study.grid[k2]]) + " |")
            lines.append("|" + "---|" * (len(study.grid[k2]) + 1))
            for v1 in study.grid[k1]:
                cells = [table.get((_fmt(_as_col(v1)), _fmt(_as_col(v2))), "") for v2 in study.grid[k2]]
                lines.append("| " + " | ".join([_fmt(v1)] + cells) + " |")
            lines.append("")
        return "\n".join(lines)
    varied = study.varied_keys
    head = ["controller"] + varied + ["status", "RMS err >1s j1", "j2", "j3"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for r in rows:
        rms = [f"{r[f'rms_error_after_1s_deg_j{j}']:.3f}" for j in (1, 2, 3)]
        lines.append("| " + " | ".join([r["controller"]] + [_fmt(r.get(k, "")) for k in varied]
                                       + [r["status"]] + rms) + " |")
    return "\n".join(lines) + "\n"


def _as_col(value: Any) -> Any:
    return value if isinstance(value, (int, float, str, bool)) else json.dumps(value)


def plot_summary(study: Study, rows: list[dict[str, Any]], path: Path) -> Path:
    """RMS error per joint against each varied numeric key, one line per controller (PNG).

    A grid key's line is the mean over the other keys' values and the dashed
    line the worst case; Monte Carlo keys are scatter plots. Failed runs are
    left out of the lines and counted in the legend.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    numeric = [k for k in study.varied_keys
               if all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)
                      for r in rows if k in r and r.get(k) is not None)
               and any(r.get(k) is not None for r in rows)]
    ncol = max(1, len(numeric))
    fig, axes = plt.subplots(3, ncol, figsize=(4.2 * ncol, 8), squeeze=False, sharey="row")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ci, ctrl in enumerate(study.controllers):
        sub = [r for r in rows if r["controller"] == ctrl]
        bad = sum(r["status"] != "ok" for r in sub)
        label = ctrl + (f" ({bad} failed)" if bad else "")
        color = colors[ci % len(colors)]
        ok = [r for r in sub if r["status"] == "ok"]
        for col in range(ncol):
            for j in range(3):
                ax = axes[j, col]
                metric = f"rms_error_after_1s_deg_j{j + 1}"
                if not numeric:
                    ax.bar([ci], [np.mean([r[metric] for r in ok]) if ok else np.nan], color=color,
                           label=label if j == 0 else None)
                    continue
                key = numeric[col]
                pts = [(r[key], r[metric]) for r in ok if r.get(key) is not None]
                if key in study.grid:
                    xs = sorted({x for x, _ in pts})
                    mean = [np.mean([y for x, y in pts if x == v]) for v in xs]
                    worst = [np.max([y for x, y in pts if x == v]) for v in xs]
                    ax.plot(xs, mean, "o-", color=color, label=label if (j == 0 and col == 0) else None)
                    if any(len([1 for x, _ in pts if x == v]) > 1 for v in xs):
                        ax.plot(xs, worst, "--", color=color, alpha=0.6)
                else:
                    ax.scatter([x for x, _ in pts], [y for _, y in pts], s=12, color=color,
                               label=label if (j == 0 and col == 0) else None)
                if j == 2:
                    ax.set_xlabel(key)
    for j in range(3):
        axes[j, 0].set_ylabel(f"joint {j + 1} RMS error [deg]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{study.name}: {study.scenario}, {study.duration:g} s, ctrl_dt {study.base.sim.ctrl_dt:g} s "
                 "(solid: mean over the other keys, dashed: worst)", fontsize=9)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


__all__ = ["Study", "Case", "load_study", "study_from_dict", "plan", "make_case", "run_case", "run_cases", "pending",
           "merge_results", "read_results", "read_case_rows", "write_case_row", "deterministic_part",
           "summary_markdown", "plot_summary", "sample_montecarlo", "resolve_point", "case_seed",
           "NONDETERMINISTIC_COLUMNS", "code_fingerprint"]
