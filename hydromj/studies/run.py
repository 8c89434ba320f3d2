"""Running one case of a study, and storing what it gave.

:func:`run_case` rebuilds everything from the case (plain data), so a case gives
bit-identical results alone, in a serial sweep or on any worker. MuJoCo's
control callback is process-global: within one process, runs must be
sequential, so :func:`run_case` holds a process-wide lock.

Storage: one ``<out>/cases/<case_id>.json`` per finished case, written
atomically (a resumed study skips them); ``results.parquet`` and
``results.csv`` merge them in plan order.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import socket
import threading
import time
from pathlib import Path
from typing import Any

from ..sim.metrics import JOINT_METRICS
from ..controllers.nominal import NominalModel
from ..params import config_from_dict, to_dict
from .plan import Case, _canonical

__all__ = ["run_case", "deterministic_part", "code_fingerprint", "write_case_row", "read_case_rows",
           "merge_results", "read_results", "pending", "NONDETERMINISTIC_COLUMNS", "CASES_DIR",
           "RESULTS_PARQUET", "RESULTS_CSV"]

#: Columns that differ between identical runs (timing, placement): left out of determinism checks.
NONDETERMINISTIC_COLUMNS = ("wall_s", "worker")
CASES_DIR = "cases"
RESULTS_PARQUET = "results.parquet"
RESULTS_CSV = "results.csv"

PACKAGE_DIR = Path(__file__).resolve().parents[1]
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
    from ..controllers import make_controller
    from ..scenarios import get_scenario
    from ..sim.simulator import simulate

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
                controller = make_controller(case.controller, NominalModel.from_config(config), config.sim.controller_dt,
                                             preset=case.preset, **case.gains)
                result = simulate(controller, get_scenario(case.scenario), config, duration=case.duration,
                                  payload_schedule=schedule, seed=case.seed)
            status, message = result.status, result.message
            row["label"] = result.label  # the controller with the form that ran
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
