"""Scenario files: a TOML scenario (reference + events + payload + duration), or a CSV trajectory.

``--scenario FILE.toml`` / ``FILE.csv`` (and ``get_scenario(path)``) read them. A TOML scenario::

    name = "pick_and_place"     # default: the file's stem
    description = "..."
    duration = 10.0             # s (default: where the reference ends, else 20)
    units = "deg"               # every angle in the file: "deg" or "rad" (no default)

    [reference]
    type = "point_to_point"     # paper | sinusoid | step | point_to_point | multisine | chirp | spline | csv
    waypoints = [[0, 20, 40], [20, 35, 55], [0, 20, 40]]
    move_times = [2.0, 2.0]     # s
    dwell = [1.0, 2.0, 3.0]     # s

    [payload]                   # newtons = N (constant, default 0) or schedule = [[t, N], ...]
    newtons = 0.0

    [[event]]                   # tool_force | payload_pickup | payload_setdown
    type = "tool_force"
    start = 6.0                 # s
    duration = 0.2              # s; left out: a step
    force = [0.0, 0.0, -50.0]   # N, world frame, at the tool
    torque = [0.0, 0.0, 0.0]    # N m

The keys of each reference type are those of its class in :mod:`.references` (``paper``: ``name = "sim"``
or ``"exp"``; ``sinusoid``: ``offset``, ``amplitude``, ``phase``, ``frequency_hz``; ``csv``: ``file``
(relative to the TOML file) and ``filter_hz``). Payload events are ``waypoint``, ``newtons``
(pick-up) and ``delay`` (s into the dwell). A bad file is one :class:`~hydromj.params.ConfigError` line
naming the file and the key. A CSV file alone is a scenario of its trajectory, payload 0, its length.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from ..params import ConfigError, read_toml, validate_schedule
from . import events as E
from . import references as R
from .paper import SCENARIOS, Scenario, SinusoidReference
from .recorded import DEFAULT_FILTER_HZ, load_csv_reference

__all__ = ["get_scenario", "load_scenario_file", "scenario_from_dict", "REFERENCE_KEYS", "EVENT_KEYS"]

DEG = math.pi / 180.0
TOP_KEYS = {"name", "description", "duration", "units", "reference", "payload", "event"}
#: Per reference type: (required keys, optional keys); angle keys are scaled by ``units``.
REFERENCE_KEYS: dict[str, tuple[set, set]] = {
    "paper": ({"name"}, set()),
    "sinusoid": ({"offset", "amplitude", "frequency_hz"}, {"phase"}),
    "step": ({"initial", "final"}, {"time", "filter_hz"}),
    "point_to_point": ({"waypoints", "move_times"}, {"dwell"}),
    "multisine": ({"frequencies_hz", "amplitudes"}, {"phases", "offset"}),
    "chirp": ({"f0_hz", "f1_hz", "sweep_time", "amplitude"}, {"offset", "start_time"}),
    "spline": ({"times", "positions"}, {"clamped"}),
    "csv": ({"file"}, {"filter_hz"}),
}
ANGLE_KEYS = {"offset", "amplitude", "phase", "initial", "final", "waypoints", "amplitudes", "phases", "positions"}
#: The angle keys that are one value per joint (a number for all three, or three numbers).
JOINT_VECTOR_KEYS = {"offset", "amplitude", "phase", "initial", "final"}
EVENT_KEYS: dict[str, tuple[set, set]] = {
    "tool_force": ({"start"}, {"duration", "force", "torque"}),
    "payload_pickup": ({"waypoint", "newtons"}, {"delay"}),
    "payload_setdown": ({"waypoint"}, {"delay"}),
}


def _check_keys(table: Any, where: str, required: set, optional: set) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{where}: must be a table")
    unknown = sorted(set(table) - required - optional - {"type"})
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: unknown key (known: {', '.join(sorted(required | optional))})")
    missing = sorted(required - set(table))
    if missing:
        raise ValueError(f"{where}.{missing[0]}: missing")


def _scaled(value, scale: float, key: str):
    try:
        import numpy as np

        return (np.asarray(value, dtype=float) * scale).tolist()
    except (ValueError, TypeError):
        raise ValueError(f"{key}: must be numbers, got {value!r}") from None


def _xyz(table: dict, key: str, where: str) -> tuple[float, float, float]:
    """A tool wrench's force (N) or torque (N m): three numbers, x, y, z in the world frame."""
    value = table.get(key, (0.0, 0.0, 0.0))
    if not (isinstance(value, (list, tuple)) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ValueError(f"{where}.{key}: must be three numbers (x, y, z), got {value!r}")
    return tuple(float(v) for v in value)


def _number(table: dict, key: str, where: str, default=None) -> float:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}.{key}: must be a number, got {value!r}")
    return float(value)


def _reference(table: Any, scale: float | None, folder: Path):
    if not isinstance(table, dict):
        raise ValueError("reference: must be a table with a 'type'")
    kind = table.get("type")
    if kind not in REFERENCE_KEYS:
        raise ValueError(f"reference.type: unknown '{kind}' (choose from: {', '.join(REFERENCE_KEYS)})")
    required, optional = REFERENCE_KEYS[kind]
    _check_keys(table, "reference", required, optional)
    args = {k: v for k, v in table.items() if k != "type"}
    if set(args) & ANGLE_KEYS:
        if scale is None:
            raise ValueError("units: missing (\"deg\" or \"rad\": the unit of every angle in the file)")
        for k in sorted(set(args) & ANGLE_KEYS):
            if k in JOINT_VECTOR_KEYS:  # checked as given: the message shows what the file says, not its radians
                R.as_joint_vector(args[k], f"reference.{k}")
            args[k] = _scaled(args[k], scale, f"reference.{k}")
    if kind == "paper":
        if args["name"] not in SCENARIOS:
            raise ValueError(f"reference.name: unknown '{args['name']}' (choose from: {', '.join(SCENARIOS)})")
        return SCENARIOS[args["name"]].reference
    if kind == "csv":
        filt = _number(args, "filter_hz", "reference", DEFAULT_FILTER_HZ)
        try:
            return load_csv_reference(folder / str(args["file"]), filter_hz=filt)
        except ConfigError as exc:  # the CSV's own line, under the key that named it
            raise ValueError(f"reference.file: {exc}") from None
    if kind == "sinusoid":
        vec = lambda k, d=0.0: tuple(R.as_joint_vector(args.get(k, d), f"reference.{k}"))  # noqa: E731
        return SinusoidReference(vec("offset"), vec("amplitude"), vec("phase"),
                                 2 * math.pi * _number(args, "frequency_hz", "reference"))
    cls = {"step": R.Step, "point_to_point": R.PointToPoint, "multisine": R.MultiSine, "chirp": R.Chirp,
           "spline": R.SplineReference}[kind]
    try:
        return cls(**args)
    except ValueError as exc:
        raise ValueError(f"reference ({kind}): {exc}") from None
    except TypeError as exc:
        raise ValueError(f"reference ({kind}): {exc}") from None


def _event(table: Any, i: int):
    where = f"event[{i}]"
    if not isinstance(table, dict) or table.get("type") not in EVENT_KEYS:
        got = table.get("type") if isinstance(table, dict) else table
        raise ValueError(f"{where}.type: unknown '{got}' (choose from: {', '.join(EVENT_KEYS)})")
    kind = table["type"]
    _check_keys(table, where, *EVENT_KEYS[kind])
    try:
        if kind == "tool_force":
            return E.ToolWrench(_number(table, "start", where), _xyz(table, "force", where),
                                _xyz(table, "torque", where), _number(table, "duration", where, math.inf))
        waypoint = table["waypoint"]
        if isinstance(waypoint, bool) or not isinstance(waypoint, int):
            raise ValueError(f"{where}.waypoint: must be an integer, got {waypoint!r}")
        delay = _number(table, "delay", where, 0.0)
        if kind == "payload_pickup":
            return E.PayloadPickup(waypoint, _number(table, "newtons", where), delay)
        return E.PayloadSetDown(waypoint, delay)
    except (ValueError, TypeError) as exc:
        text = str(exc)
        raise ValueError(text if text.startswith(where) else f"{where}: {text}") from None


def _natural_duration(ref) -> float:
    if isinstance(ref, R.PointToPoint):
        return ref.total_time
    if isinstance(ref, R.Chirp):
        return ref.start_time + ref.sweep_time
    if hasattr(ref, "times"):
        return float(ref.times[-1])
    return 20.0


def scenario_from_dict(doc: dict, name: str = "scenario", folder: Path = Path(".")) -> Scenario:
    """A Scenario from a parsed TOML document (ValueError naming the key on bad input)."""
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    if "reference" not in doc:
        raise ValueError("reference: missing (a [reference] table with a 'type')")
    units = doc.get("units")
    if units is not None and units not in ("deg", "rad"):
        raise ValueError(f"units: must be \"deg\" or \"rad\", got {units!r}")
    scale = None if units is None else (DEG if units == "deg" else 1.0)
    ref = _reference(doc["reference"], scale, folder)
    raw_events = doc.get("event", [])
    if not isinstance(raw_events, list):
        raise ValueError("event: must be an array of tables ([[event]])")
    events = [_event(e, i) for i, e in enumerate(raw_events)]
    payload = doc.get("payload", {})
    if not isinstance(payload, dict):
        raise ValueError("payload: must be a table")
    _check_keys(payload, "payload", set(), {"newtons", "schedule"})
    if "newtons" in payload and "schedule" in payload:
        raise ValueError("payload: give newtons or schedule, not both")
    picks = [e for e in events if isinstance(e, (E.PayloadPickup, E.PayloadSetDown))]
    try:
        if "schedule" in payload:
            if picks:
                raise ValueError("payload.schedule: not with payload_pickup/payload_setdown events (they make the schedule)")
            schedule = validate_schedule(payload["schedule"])
        else:
            schedule = E.payload_schedule_for(ref, picks, _number(payload, "newtons", "payload", 0.0))
    except (ValueError, TypeError) as exc:
        text = str(exc)
        raise ValueError(text if text.startswith(("payload", "event")) else f"payload: {text}") from None
    duration = _number(doc, "duration", "scenario", _natural_duration(ref)) if "duration" in doc \
        else _natural_duration(ref)
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration: must be a positive number of seconds, got {duration:g}")
    if "name" in doc and not (isinstance(doc["name"], str) and doc["name"].strip()):
        raise ValueError(f"name: must be a non-empty string, got {doc['name']!r}")
    wrenches = tuple(e for e in events if isinstance(e, E.ToolWrench))
    return Scenario(doc.get("name", name), str(doc.get("description", "")), ref, float(duration), schedule, wrenches)


def scenario_file_inputs(path) -> list[Path]:
    """The files a scenario file is read from: itself, and the CSV recording a TOML's reference names."""
    path = Path(path)
    files = [path]
    if path.suffix.lower() == ".toml":
        try:
            reference = read_toml(path, "scenario file").get("reference", {})
        except ConfigError:
            return files
        if isinstance(reference, dict) and reference.get("type") == "csv" and isinstance(reference.get("file"), str):
            files.append(path.parent / reference["file"])
    return files


def load_scenario_file(path) -> Scenario:
    """A scenario from ``path`` (``.toml`` or ``.csv``); one-line ConfigError naming the file on bad input."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        ref = load_csv_reference(path)
        return Scenario(path.stem, f"recorded trajectory {path.name}", ref, ref.duration, ((0.0, 0.0),))
    doc = read_toml(path, "scenario file")
    try:
        return scenario_from_dict(doc, path.stem, path.parent)
    except ValueError as exc:
        raise ConfigError(f"{path}: {str(exc).splitlines()[0]}") from None


def get_scenario(name) -> Scenario:
    """A scenario by name (the paper's two, then :data:`~hydromj.scenarios.library.LIBRARY`), a scenario file
    (``.toml``, ``.csv``), or a Scenario itself."""
    if isinstance(name, Scenario):
        return name
    if not isinstance(name, (str, os.PathLike)):  # every door's rule (simulate, the environment, a study)
        raise TypeError(f"scenario: expected a Scenario or a scenario's name or file, got {type(name).__name__}")
    name = os.fspath(name)
    from .library import LIBRARY

    for table in (SCENARIOS, LIBRARY):
        try:
            return table[name]
        except (KeyError, TypeError):
            pass
    if str(name).lower().endswith((".toml", ".csv")):
        return load_scenario_file(name)
    raise ValueError(f"unknown scenario '{name}' (choose from: {', '.join([*SCENARIOS, *LIBRARY])}, "
                     "or a .toml/.csv file)")
