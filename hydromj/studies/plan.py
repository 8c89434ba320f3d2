"""Planning a study: its cases, each with an id and a seed of its own.

Each case has a ``case_id``, a hash of everything it is run from (controller,
preset, gains, the full resolved plant configuration, payload schedule, scenario,
duration, Monte Carlo sample index and study seed), and its own ``seed``, derived
from the study seed and the case's plant-side inputs alone (the case id without the
controller, its preset and gains): never from the order in which workers pick cases
up. So the controllers of one grid point or draw meet the same sensor noise and
disturbances, common random numbers: their difference is the controllers', not the
noise's. :func:`run_case` rebuilds everything from the case, so a
case gives bit-identical results alone, in a serial sweep or on any worker.

A Monte Carlo draw outside a parameter's range is recorded as a failed case
(status "error", message "invalid sample: ..."), not dropped.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..params import ConfigError, to_dict
from .keys import preset_for, resolve_point
from .spec import Study, controller_error, grid_points, sample_montecarlo

__all__ = ["Case", "plan", "make_case", "case_seed", "plant_key", "CASE_FORMAT", "CONTROLLER_INPUTS"]

#: Bump when the meaning of a case's inputs changes (it is part of every case id). 2: seeds shared by the
#: controllers of a point (common random numbers).
CASE_FORMAT = 2

#: A case's inputs that belong to its controller: left out of the key its seed comes from.
CONTROLLER_INPUTS = ("controller", "preset", "gains")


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


def case_seed(study_seed: int, plant_key: str) -> int:
    """A case's seed: from the study seed and its plant-side key only (never from worker order)."""
    return int(hashlib.sha256(f"{study_seed}:{plant_key}".encode()).hexdigest()[:8], 16) & 0x7FFFFFFF


def plant_key(inputs: dict[str, Any]) -> str:
    """The hash of a case's inputs without its controller's (:data:`CONTROLLER_INPUTS`): what its seed keys on."""
    plant_side = {k: v for k, v in inputs.items() if k not in CONTROLLER_INPUTS}
    return hashlib.sha256(_canonical(plant_side).encode()).hexdigest()[:16]


def make_case(study: Study, controller: str, point: dict[str, Any], sample: int | None) -> Case:
    """The case of ``controller`` at ``point`` (grid values and Monte Carlo draw), sample index ``sample``."""
    preset = preset_for(study, controller)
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
        msg = controller_error(study, controller, config, gains)
        if msg:
            if sample is None:
                raise ConfigError(f"{controller}: {msg}")
            error = f"invalid sample: {msg}"
    point_json = json.loads(_canonical(relevant))
    base = {"controller": controller, "scenario": study.scenario, "duration": study.duration, "preset": preset,
            "gains": json.loads(_canonical(gains)), "config": json.loads(_canonical(to_dict(config))),
            "payload_schedule": schedule, "sample": sample, "study_seed": study.seed,
            "error": error, "format": CASE_FORMAT}
    if error:
        base["point"] = point_json  # the config is the base one; the draw itself tells cases apart
    if study.scenario.lower().endswith((".toml", ".csv")):  # a scenario file: its content is an input too
        from ..scenarios.files import scenario_file_inputs

        digest = hashlib.sha256()
        try:
            for path in scenario_file_inputs(study.scenario):  # the CSV a TOML names as well
                digest.update(path.read_bytes())
            base["scenario_sha256"] = digest.hexdigest()
        except OSError:
            pass
    case_id = hashlib.sha256(_canonical(base).encode()).hexdigest()[:16]
    return Case(case_id, case_seed(study.seed, plant_key(base)), controller, study.scenario, study.duration, preset,
                base["gains"], base["config"], schedule, point_json, sample, study.seed, error)



def plan(study: Study) -> list[Case]:
    """Every case of the study, in a fixed order (controller, grid point, sample); duplicates merged."""
    points = grid_points(study)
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
