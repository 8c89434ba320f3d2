"""A run's logged result: time series at the control instants, metadata, saving and loading.

:class:`RunResult` is what :func:`hydromj.sim.simulator.simulate` returns and what the report, the video,
the Rerun recording and the studies read; ``series.npz`` and ``metrics.json`` are its files.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .metrics import run_metrics, valve_limit_fraction

__all__ = ["RunResult", "named_runs", "wrench_text", "wrenches_text", "SERIES_FILE", "METRICS_FILE"]

SERIES_FILE = "series.npz"
METRICS_FILE = "metrics.json"


@dataclass
class RunResult:
    """Time series of one run at the control instants, plus its metadata.

    Arrays have one row per control instant k (time[k] = k*ctrl_dt): the true
    state at time[k] (what the sensors reported to the controller may differ,
    see ``config.sensors``) and the command computed from it. Units are SI.
    """

    controller: str
    scenario: str
    time: np.ndarray
    reference: np.ndarray        # q_d (n, 3), rad
    reference_velocity: np.ndarray
    position: np.ndarray         # q (n, 3), rad
    velocity: np.ndarray
    head_pressure: np.ndarray    # P1 (n, 3), Pa
    rod_pressure: np.ndarray     # P2 (n, 3), Pa
    actuator_force: np.ndarray   # A1 P1 - A2 P2 (n, 3): N m, N m, N
    torque: np.ndarray           # J F (n, 3), N m
    command: np.ndarray          # valve voltage the controller asked for (n, 3), V
    payload: np.ndarray          # (n,), N
    linkage_gap: np.ndarray | None = None  # (n,), m: rod end to its pin (NaN in runs saved without it)
    valve_opening: np.ndarray | None = None  # (n, 3), V: spool openings of the step that ended at time[k]
                                             # (the command after valve limit and spool lag; NaN if not saved)
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # controller internals
    status: str = "ok"           # "ok", "tracking lost" or "diverged" (hydromj.sim.metrics)
    message: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    SERIES = ("time", "reference", "reference_velocity", "position", "velocity", "head_pressure",
              "rod_pressure", "actuator_force", "torque", "command", "payload", "linkage_gap", "valve_opening")
    SCALAR_SERIES = ("time", "payload", "linkage_gap")

    def __post_init__(self):
        if self.linkage_gap is None:
            self.linkage_gap = np.full(len(self.time), np.nan)
        if self.valve_opening is None:
            self.valve_opening = np.full((len(self.time), 3), np.nan)

    @property
    def error(self) -> np.ndarray:
        """Tracking error q - q_d (n, 3), rad."""
        return self.position - self.reference

    def metrics(self) -> dict[str, Any]:
        """Per-joint figures of :mod:`hydromj.sim.metrics`: RMS error after the first second (the headline),
        whole-run RMS, max |error| after 1 s (deg), chatter (command and torque increments, sign
        reversals), command RMS and peaks (V), and the error's split at the reference's reversals."""
        metrics = run_metrics(self.time, self.error, self.command, self.torque, self.actuator_force,
                              self.meta.get("physics_chatter"), self.reference_velocity)
        metrics["valve_limit_fraction"] = valve_limit_fraction(self.command, self.valve_limit)
        return metrics

    @property
    def valve_limit(self) -> float:
        """The plant's valve limit (V) in this run, 0 for none (unlimited, or not recorded)."""
        try:
            return float(self.meta["config"]["hydraulics"]["valve_limit"])
        except (KeyError, TypeError, ValueError):
            return 0.0

    def to_pandas(self, wide: bool = False):
        """The run as a tidy ``pandas.DataFrame`` (time, joint, signal, value) or ``wide`` (see :mod:`hydromj.sim.frames`)."""
        from .frames import to_pandas

        return to_pandas(self, wide=wide)

    def to_parquet(self, path: str | Path, wide: bool = False) -> Path:
        """Write :meth:`to_pandas` to a Parquet file readable by pandas or pyarrow alone (see :mod:`hydromj.sim.frames`)."""
        from .frames import to_parquet

        return to_parquet(self, path, wide=wide)

    # ------------------------------------------------------------------ persistence

    def _acts(self, t: float) -> bool:
        """Whether a scenario event at ``t`` acts within the run: from the first control instant at or after it,
        on the step that follows, so one at (or after) the last logged instant meets no step of the run."""
        end = float(self.time[-1]) if len(self.time) else 0.0
        return t < end - 1e-9

    def payload_changes(self) -> tuple[list[tuple[float, float]], int]:
        """(the payload schedule's entries that act within the run, how many lie after its last instant): a
        scenario's later changes never act in a run shortened below them, and were reported as if they had."""
        sched = [(float(t), float(n)) for t, n in (self.meta.get("payload_schedule") or [])]
        acting = [p for i, p in enumerate(sched) if i == 0 or self._acts(p[0])]
        return acting, len(sched) - len(acting)

    def tool_wrenches(self) -> tuple[list[dict], int]:
        """(the scenario's tool wrenches that start within the run, how many start after its last instant):
        each as ``meta["events"]`` holds it (start, force, torque, duration; s, N, N m, world frame)."""
        wrenches = [dict(e) for e in (self.meta.get("events") or []) if "force" in e]
        acting = [e for e in wrenches if self._acts(float(e["start"]))]
        return acting, len(wrenches) - len(acting)

    def events_after_end(self) -> list[float]:
        """The start times, in order, of the scenario's payload changes and tool wrenches that the run ended
        before (the ones :meth:`payload_changes` and :meth:`tool_wrenches` count as later)."""
        changes = [float(t) for t, _ in (self.meta.get("payload_schedule") or [])[1:]]
        starts = [float(e["start"]) for e in (self.meta.get("events") or []) if "force" in e]
        return sorted(t for t in changes + starts if not self._acts(t))

    def event_times(self) -> list[tuple[float, str]]:
        """(time, what happens) of every change within the run after its start, in time order: a payload
        change ("payload 20 N") and a tool wrench's start and end ("tool force (0, 0, -100) N on" / "off")."""
        sched, _ = self.payload_changes()
        out = [(t, f"payload {n:g} N") for t, n in sched if t > 0.0]
        end = float(self.time[-1]) if len(self.time) else 0.0
        for e in self.tool_wrenches()[0]:
            what = wrench_text(e)
            if float(e["start"]) > 0.0:  # one on from the start is the run's setting (its text says so), no event
                out.append((float(e["start"]), f"{what} on"))
            stop = float(e["start"]) + float(e.get("duration", math.inf))
            if stop <= end + 1e-9:
                out.append((stop, f"{what} off"))
        return sorted(out, key=lambda p: p[0])

    @property
    def label(self) -> str:
        """The controller's name with the form that ran (``meta["label"]``), e.g. "BSMC (paper form, continuous)"."""
        return self.meta.get("label") or self.controller

    def save(self, folder: str | Path) -> Path:
        """Write ``series.npz`` (every array; controller signals as ``signal/<name>``) and ``metrics.json``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in self.SERIES}
        arrays.update({f"signal/{k}": v for k, v in self.signals.items()})
        np.savez_compressed(folder / SERIES_FILE, **arrays)
        doc = {"controller": self.controller, "label": self.label, "scenario": self.scenario, "status": self.status,
               "message": self.message, "metrics": self.metrics(), "meta": self.meta}
        (folder / METRICS_FILE).write_text(json.dumps(doc, indent=2) + "\n")
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> "RunResult":
        """Read a run saved by :meth:`save`."""
        folder = Path(folder)
        metrics = folder / METRICS_FILE
        try:
            doc = json.loads(metrics.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise ValueError(f"{metrics}: not a run's metrics file ({str(exc)[:120]})") from None
        if not isinstance(doc, dict):
            raise ValueError(f"{metrics}: not a run's metrics file (not a JSON object)")
        for key, kind in (("controller", str), ("scenario", str), ("status", str), ("message", str), ("meta", dict)):
            if not isinstance(doc.get(key), kind):
                raise ValueError(f"{metrics}: not a run's metrics file ('{key}' missing or not a {kind.__name__})")
        try:
            with np.load(folder / SERIES_FILE) as z:
                missing = [k for k in cls.SERIES if k not in z.files and k not in ("linkage_gap", "valve_opening")]
                if missing:
                    raise ValueError(f"{folder / SERIES_FILE}: not a saved series (no '{missing[0]}')")
                arrays = {k: z[k] for k in cls.SERIES if k in z.files}
                signals = {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith("signal/")}
        except (OSError, EOFError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise
            raise ValueError(f"{folder / SERIES_FILE}: corrupt or not a saved series") from None
        except (KeyError, zipfile.BadZipFile):
            raise ValueError(f"{folder / SERIES_FILE}: corrupt or not a saved series") from None
        return cls(doc["controller"], doc["scenario"], signals=signals, status=doc["status"],
                   message=doc["message"], meta=doc["meta"], **arrays)


def named_runs(results) -> list[tuple[str, RunResult]]:
    """(name, run) pairs from one RunResult, a mapping of them, or a sequence (named by controller)."""
    if isinstance(results, RunResult):
        return [(results.controller, results)]
    if isinstance(results, Mapping):
        return list(results.items())
    return [(r.controller, r) for r in results]


def wrench_text(event: Mapping) -> str:
    """A tool wrench in short: "tool force (30, 30, -100) N", "tool torque (0, 0, 5) N m", or both as
    "tool wrench (1, 0, 0) N + (0, 0, 5) N m"."""
    force, torque = (tuple(float(x) for x in event.get(k, (0.0, 0.0, 0.0))) for k in ("force", "torque"))
    has_force, has_torque = any(force) or not any(torque), any(torque)
    parts = [f"({', '.join(f'{x:g}' for x in force)}) N"] if has_force else []
    parts += [f"({', '.join(f'{x:g}' for x in torque)}) N m"] if has_torque else []
    kind = "wrench" if has_force and has_torque else ("torque" if has_torque else "force")
    return f"tool {kind} " + " + ".join(parts)


def wrenches_text(result: "RunResult") -> str:
    """The run's tool wrenches in words ("" for none): "tool force (30, 30, -100) N from 2 s", a pulse's end
    too, and a count of those starting after the run's end (a shortened run never met them)."""
    acting, later = result.tool_wrenches()
    end = float(result.time[-1]) if len(result.time) else 0.0
    parts = []
    for e in acting:
        start, duration = float(e["start"]), float(e.get("duration", math.inf))
        span = f"from {start:g} s"
        if math.isfinite(duration):  # a pulse: its end, or that the run ended first
            stop = start + duration
            span += f" to {stop:g} s" if stop <= end + 1e-9 else f", still on at the run's end (to {stop:g} s)"
        parts.append(f"{wrench_text(e)} {span}")
    text = "; ".join(parts)
    if later:
        tail = f"{later} tool wrench{'es' if later > 1 else ''} after the run's end, not applied"
        text = f"{text} ({tail})" if text else tail
    return text
