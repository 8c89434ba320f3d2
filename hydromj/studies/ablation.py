"""Ablation studies: named controller variants (a controller and gains over its preset) run on a set of
scenarios at several control rates, tabulated as RMS error after the first second per joint.

``examples/ablation.toml`` is the study of the ABSMC's parts; ``python scripts/ablation.py FILE`` runs
it and writes the markdown table (``docs/ablation.md`` for the shipped study). A file::

    name = "absmc-ablation"
    duration = 20.0
    rates = [0.01, 1e-4]
    cases = [["sim", -1], ["exp", 0], ["exp", 20], ["exp", 40]]   # payload N; -1: the scenario's schedule

    [variants."BSMC + integral"]
    controller = "bsmc"

    [variants.BSMC]
    controller = "bsmc"
    gains = { lam_i = 0.0, ki_valve = 0.0 }

Gains are those of the controller's preset for the rate (``tuned-10ms`` / ``tuned-1e-4``) with the
variant's over them. Runs are sequential (MuJoCo's control callback is process-global) and deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..params import ConfigError, PlantConfig, read_toml

__all__ = ["Variant", "Ablation", "load_ablation", "run_ablation", "ablation_markdown"]


@dataclass(frozen=True)
class Variant:
    name: str
    controller: str
    gains: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Ablation:
    name: str
    variants: tuple[Variant, ...]
    cases: tuple[tuple[str, float], ...]
    rates: tuple[float, ...]
    duration: float


#: The longest ablation run (s): run.py's limit.
MAX_ABLATION_DURATION = 3600.0


def load_ablation(path: str | Path) -> Ablation:
    """Read and check an ablation file; a bad one is a one-line ConfigError."""
    from ..controllers import check_controller
    from ..controllers.nominal import NominalModel
    from ..params import MAX_CTRL_DT, MAX_PAYLOAD_N
    from ..scenarios import SCENARIOS

    data = read_toml(path, "ablation file")
    known = {"name", "duration", "rates", "cases", "variants"}
    unknown = set(data) - known
    if unknown:
        raise ConfigError(f"{path}: unknown key '{sorted(unknown)[0]}' (known: {', '.join(sorted(known))})")
    variants = []
    raw_variants = data.get("variants") or {}
    if not isinstance(raw_variants, dict):
        raise ConfigError(f"{path}: variants must be tables [variants.NAME], got {raw_variants!r}"[:300])
    rates = data.get("rates", [0.01])
    duration = data.get("duration", 20.0)
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)  # noqa: E731
    if not (isinstance(rates, list) and rates and all(number(r) and 0 < r <= MAX_CTRL_DT for r in rates)):
        raise ConfigError(f"{path}: rates must be a list of control periods in (0, {MAX_CTRL_DT:g}] s, got {rates!r}"[:300])
    if not (number(duration) and 1.0 < duration <= MAX_ABLATION_DURATION):
        raise ConfigError(f"{path}: rates must be positive and duration above 1 s and at most {MAX_ABLATION_DURATION:g} s, "
                          f"got {duration!r}"[:300])
    rates = tuple(float(r) for r in rates)
    for name, spec in raw_variants.items():
        if not isinstance(spec, dict) or not isinstance(spec.get("controller"), str):
            raise ConfigError(f"{path}: variants.{name} needs controller = \"...\"")
        gains = spec.get("gains", {})
        unknown = set(spec) - {"controller", "gains"}
        if unknown:
            raise ConfigError(f"{path}: variants.{name}: unknown key '{sorted(unknown)[0]}' (known: controller, gains)")
        for rate in rates:  # run.py's check of a controller and its gains, at each rate
            cfg = PlantConfig().replace(**{"sim.ctrl_dt": rate})
            try:
                check_controller(spec["controller"], NominalModel.from_config(cfg), rate, gains=gains)
            except ValueError as exc:
                raise ConfigError(f"{path}: variants.{name}: {exc}") from None
        variants.append(Variant(name, spec["controller"], dict(gains)))
    if not variants:
        raise ConfigError(f"{path}: no [variants.*] tables")
    cases = []
    raw_cases = data.get("cases", [["exp", 20]])
    if not isinstance(raw_cases, list):
        raise ConfigError(f"{path}: cases must be a list of [scenario, payload N or -1], got {raw_cases!r}"[:300])
    for item in raw_cases:
        if not (isinstance(item, list) and len(item) == 2 and item[0] in SCENARIOS and number(item[1])
                and (item[1] == -1 or 0 <= item[1] <= MAX_PAYLOAD_N)):
            raise ConfigError(f"{path}: each case is [scenario, payload N (0..{MAX_PAYLOAD_N:g}) or -1], "
                              f"got {item!r}"[:300])
        cases.append((item[0], float(item[1])))
    if "name" in data and not isinstance(data["name"], str):
        raise ConfigError(f"{path}: name must be a string, got {data['name']!r}"[:300])
    return Ablation(str(data.get("name", Path(path).stem)), tuple(variants), tuple(cases), rates, duration)


def run_ablation(study: Ablation, progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """One row per (variant, rate, case): status and the metrics after the first second."""
    from ..controllers import make_controller
    from ..controllers.nominal import NominalModel
    from ..scenarios import get_scenario
    from ..sim.simulator import simulate

    rows, total, done = [], len(study.variants) * len(study.rates) * len(study.cases), 0
    for rate in study.rates:
        cfg = PlantConfig().replace(**{"sim.ctrl_dt": rate})
        nominal = NominalModel.from_config(cfg)
        for variant in study.variants:
            for scenario, payload in study.cases:
                ctrl = make_controller(variant.controller, nominal, rate, **variant.gains)
                sched = None if payload < 0 else ((0.0, payload),)
                r = simulate(ctrl, get_scenario(scenario), cfg, duration=study.duration, payload_schedule=sched)
                m = r.metrics()
                rows.append({"variant": variant.name, "rate": rate, "scenario": scenario, "payload": payload,
                             "status": r.status, **{k: m[k] for k in ("rms_error_after_1s_deg",
                                                                      "max_error_after_1s_deg",
                                                                      "peak_command_after_1s_V",
                                                                      "command_reversal_fraction")}})
                done += 1
                if progress:
                    progress(done, total)
    return rows


def _case_label(scenario: str, payload: float) -> str:
    return f"{scenario} {payload:g} N" if payload >= 0 else scenario


#: How every table :func:`ablation_markdown` writes begins (what :func:`table_written_here` recognises).
TABLE_OPENING = "Ablation `"


def table_written_here(path: str | Path) -> bool:
    """Whether ``path`` is a table :func:`ablation_markdown` wrote (``scripts/ablation.py --out`` replaces only
    those): its first line opens with :data:`TABLE_OPENING` and names the cell it tabulates."""
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline()
    except (OSError, UnicodeDecodeError):
        return False
    return first.startswith(TABLE_OPENING) and "cell = RMS tracking error after the first second" in first


def ablation_markdown(study: Ablation, rows: list[dict[str, Any]], reference: str | None = None) -> str:
    """Per rate, a table of RMS error after 1 s (deg, joints 1/2/3) per variant and case, and each
    variant's worst ratio to ``reference`` (default: the first variant) over joints and cases."""
    reference = reference or study.variants[0].name
    out = [f"{TABLE_OPENING}{study.name}`: {study.duration:g} s runs; cell = RMS tracking error after the first "
           f"second, joints 1/2/3 (deg); ratio = the variant's largest and smallest per-joint ratio to "
           f"`{reference}` over all cases.", ""]
    for rate in study.rates:
        sub = [r for r in rows if r["rate"] == rate]
        ref = {(r["scenario"], r["payload"]): np.asarray(r["rms_error_after_1s_deg"]) for r in sub
               if r["variant"] == reference}
        out.append(f"**Control every {rate * 1e3:g} ms**")
        out.append("")
        head = ["variant"] + [_case_label(s, p) for s, p in study.cases] + ["ratio max / min"]
        out.append("| " + " | ".join(head) + " |")
        out.append("|" + "---|" * len(head))
        for variant in study.variants:
            cells, ratios = [], []
            for scenario, payload in study.cases:
                row = next(r for r in sub if r["variant"] == variant.name and r["scenario"] == scenario
                           and r["payload"] == payload)
                rms = np.asarray(row["rms_error_after_1s_deg"])
                if row["status"] != "ok":
                    cells.append(row["status"])
                    continue
                cells.append("/".join(f"{v:.3g}" for v in rms))
                base = ref.get((scenario, payload))
                if base is not None and np.all(base > 0):
                    ratios.extend((rms / base).tolist())
            ratio = f"{max(ratios):.2f} / {min(ratios):.2f}" if ratios else "n/a"
            out.append("| " + " | ".join([variant.name] + cells + [ratio]) + " |")
        out.append("")
    return "\n".join(out)
