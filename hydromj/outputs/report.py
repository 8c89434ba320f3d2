"""A report of saved runs: figures in the paper's manner (:mod:`hydromj.outputs.figures`) and ``report.md``.

Built from run folders alone (``series.npz`` + ``metrics.json``, found
recursively under the given paths); nothing is simulated. Runs are listed and
drawn in :mod:`hydromj.outputs.style`'s order (PID, BSMC, ABSMC, then others), the
order of the CLI's table. Angles are in degrees, torques in N m, valve
commands in V.

``report.md`` leads with the RMS error after the first second (the run starts
at rest while the reference already moves, so the first second is a start-up
transient that dominates whole-run figures), then every metric of
:data:`REPORT_METRICS` (those of :data:`hydromj.sim.metrics.JOINT_METRICS`, then the time at the valve
limit) in that order, then each figure with one
sentence saying what it shows. Figures are PNG (default), PDF or SVG.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .figures import (FIGURE_KEYS, FORMATS, PLOTS, after_1s_runs, desired_torque, joint_error_units,
                      figure_title, save_figure)
from ..sim.metrics import JOINT_METRICS, TRANSIENT_S
from ..sim.result import wrenches_text
from ..sim.simulator import METRICS_FILE, RAD2DEG, RunResult
from .style import colors_for, display_name, order_key

__all__ = ["run_differences", "build_report", "find_runs", "label_runs", "load_text", "metrics_table", "headline_table",
           "FIGURES", "METRIC_LABELS", "REPORT_METRICS", "REPORT_FILE", "REPORT_HEADING", "DEFAULT_DPI"]

DESIRED_TORQUE = "torque_desired"
#: Figure file stem -> what it shows.
FIGURES = dict(FIGURE_KEYS)
REPORT_FILE = "report.md"
#: report.md's first line: how report.py knows an earlier report of its own (and may replace it).
REPORT_HEADING = "# Tracking report"
DEFAULT_DPI = 150
#: Column heads of the metrics (those not named here show their key).
METRIC_LABELS = {
    "rms_error_after_1s_deg": "RMS error after 1 s [deg]",
    "rms_error_deg": "RMS error, whole run [deg]",
    "max_error_after_1s_deg": "max abs error after 1 s [deg]",
    "command_increment_rms_V": "command increment RMS after 1 s [V]",
    "command_reversal_fraction": "command reversals after 1 s [fraction of steps]",
    "torque_increment_rms_Nm": "torque increment RMS after 1 s [N m]",
    "torque_increment_physics_rms_Nm": "torque increment RMS per physics step after 1 s [N m]",
    "rms_command_V": "RMS command [V]",
    "peak_command_V": "peak command [V]",
    "peak_command_after_1s_V": "peak command after 1 s [V]",
    "rms_error_reversals_deg": "RMS error after 1 s, reversals' share [deg]",
    "rms_error_between_reversals_deg": "RMS error after 1 s between reversals [deg]",
    "valve_limit_fraction": "at the valve limit [fraction of control instants]",
}
#: The all-metrics table's columns: every per-joint metric of a run, the valve-limit time included (it tells
#: whether the valves rather than the controller set the tracking; run.py's table has it as "at limit").
REPORT_METRICS = (*JOINT_METRICS, "valve_limit_fraction")


def find_runs(paths: Iterable[str | Path]) -> list[Path]:
    """Every run folder (one holding ``metrics.json``) at or under ``paths``, in order, without repeats."""
    found: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise FileNotFoundError(f"no such run folder: {p}")
        candidates = [p] if (p / METRICS_FILE).is_file() else []
        candidates += sorted(m.parent for m in p.rglob(METRICS_FILE) if m.parent != p)
        for c in candidates:
            if c.resolve() not in {f.resolve() for f in found}:
                found.append(c)
    return found


def load_text(sched) -> str:
    """A payload schedule's loads in short: ``20 N``, or ``schedule 20/40 N`` (``?`` for none)."""
    return ("?" if not sched else f"{sched[0][1]:g} N" if len(sched) == 1
            else "schedule " + "/".join(f"{n:g}" for _, n in sched) + " N")


def _setup(r: RunResult) -> dict[str, str]:
    """What a run was run under, in words: scenario, duration, control period, payload."""
    meta = r.meta or {}
    sched, _ = r.payload_changes()  # what acted: a shortened run's later changes did not
    dt = meta.get("ctrl_dt")
    load = load_text(sched)
    duration = meta.get("duration")
    return {"scenario": r.scenario, "duration": f"{duration:g} s" if isinstance(duration, (int, float)) else "?",
            "control period": (f"{dt * 1e3:g} ms" if isinstance(dt, (int, float)) else "?"), "payload": load}


def run_differences(runs: Sequence[RunResult]) -> list[str]:
    """The setup keys (scenario, duration, control period, payload) in which the runs differ."""
    setups = [_setup(r) for r in runs]
    return [k for k in (setups[0] if setups else {}) if len({s[k] for s in setups}) > 1]


def label_runs(folders: Sequence[Path], runs: Sequence[RunResult]) -> list[str]:
    """Controller names with the form that ran (``RunResult.label``), with what differs between the runs
    (duration, control period, payload...) added where they were not run alike, else the folder name where
    two runs share a controller: a 5 s / 0.1 ms scheduled run is never overlaid with a 20 s / 10 ms / 20 N
    one under the same legend."""
    names = [r.label for r in runs]
    differ = run_differences(runs)
    if differ:
        out = []
        for n, r in zip(names, runs):
            setup = _setup(r)
            # a label that says its rate ("every 10 ms") does not say it again
            said = [setup[k] for k in differ if not (k == "control period" and f"every {setup[k]}" in n)]
            out.append(f"{n} ({', '.join(said)})" if said else n)
        return out
    return [n if names.count(n) == 1 else f"{n} ({f.name})" for n, f in zip(names, folders)]


def _num(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def headline_table(labels: Sequence[str], runs: Sequence[RunResult]) -> str:
    """Markdown: the RMS error after the first second per joint (deg), one line per run."""
    lines = ["| run | status | joint 1 | joint 2 | joint 3 |", "|---|---|---:|---:|---:|"]
    for lab, r in zip(labels, runs):
        v = r.metrics()["rms_error_after_1s_deg"]
        lines.append(f"| {display_name(lab)} | {r.status} | " + " | ".join(_num(x) for x in v) + " |")
    return "\n".join(lines)


def metrics_table(labels: Sequence[str], runs: Sequence[RunResult]) -> str:
    """Markdown table of every per-joint metric, in :data:`REPORT_METRICS` order."""
    head = [METRIC_LABELS.get(k, k) for k in REPORT_METRICS]
    lines = ["| run | joint | " + " | ".join(head) + " |", "|---|---:|" + "---:|" * len(head)]
    for lab, r in zip(labels, runs):
        m = r.metrics()
        for j in range(3):
            cells = " | ".join(_num(m[k][j], 4) for k in REPORT_METRICS)
            lines.append(f"| {display_name(lab) if j == 0 else ''} | {j + 1} | {cells} |")
    return "\n".join(lines)


def _payload_text(r: RunResult) -> str:
    sched, later = r.payload_changes() if r.meta else ([], 0)
    after = f" ({later} later change{'s' if later > 1 else ''} of the schedule after the run's end)" if later else ""
    if not sched:
        return f"{float(r.payload[0]):g} N" if len(r.payload) else "?"
    if len(sched) == 1:
        return f"{sched[0][1]:g} N{after}"
    return ", ".join(f"{n:g} N from {t:g} s" for t, n in sched) + after


def _per_joint(values: Sequence[float], unit: str) -> str:
    return "/".join(_num(v) for v in values) + f" {unit}"


def describe_figure(key: str, runs: Sequence[RunResult], labels: Sequence[str]) -> str:
    """One sentence saying what figure ``key`` shows for these runs (with their own numbers)."""
    names = ", ".join(display_name(lab) for lab in labels)
    if key == "joint_responses":
        return f"Reference (black, dashed) and measured joint angles of {names}, one row per joint."
    if key == "joint_errors":
        peaks = [(float(np.max(np.abs(r.error[:, j]))) * RAD2DEG, lab, j) for r, lab in zip(runs, labels)
                 for j in range(3) if len(r.time)]
        top, lab, j = max(peaks)
        return (f"Tracking error q - q_d over the whole run, start-up included: the largest, {_num(top)} deg "
                f"({display_name(lab)}, joint {j + 1}), sets the scale.")
    if key == "joint_errors_after_1s":
        keep, dropped = after_1s_runs(runs)
        units = "/".join(unit for unit, _ in joint_error_units(runs, keep))  # the figure's own, joint by joint
        rms = "; ".join(f"{display_name(labels[i])} "
                        f"{_per_joint(runs[i].metrics()['rms_error_after_1s_deg'], 'deg')}" for i in keep)
        left = (f"; {', '.join(display_name(labels[i]) for i in dropped)} left out (over 10 times the "
                "best run's error)") if dropped else ""
        return (f"The error after the first {TRANSIENT_S:g} s, each joint on its own scale (joints 1/2/3 in "
                f"{units}), so the "
                f"steady tracking can be compared (RMS, joints 1/2/3: {rms}){left}.")
    if key == "torque_responses":
        have = [display_name(lab) for r, lab in zip(runs, labels) if desired_torque(r) is not None]
        if not have:
            return f"Actual joint torques (from the chamber pressures), one panel per controller ({names})."
        return (f"Desired torque of the virtual control (dashed) against the actual torque from the chamber "
                f"pressures, one panel per controller ({names}; desired torque logged by {', '.join(have)}).")
    if key == "torque_errors":
        parts = []
        late = all(np.any(r.time >= TRANSIENT_S) for r in runs)  # the figure's y scale is the same span's
        for r, lab in zip(runs, labels):
            d = desired_torque(r)
            if d is not None:
                window = r.time >= TRANSIENT_S if late else np.ones(len(r.time), bool)
                e = (d - r.torque)[window]
                parts.append(f"{display_name(lab)} {_per_joint(np.sqrt(np.mean(e**2, axis=0)), 'N m')}")
        span = f"after the first {TRANSIENT_S:g} s" if late else "over the whole run"
        open_loop = [display_name(lab) for r, lab in zip(runs, labels)
                     if desired_torque(r) is not None and "force loop open" in (r.label or "")]
        why = (f" For {', '.join(open_loop)} the gap is by design: its sampled-data form leaves the force loop "
               "open (the valve gets the flow of the desired velocity, not a correction of this torque error), "
               "so the desired torque is a reference the plant is not driven to.") if open_loop else ""
        return (f"Desired minus actual torque, one panel per controller (RMS {span}, joints 1/2/3: "
                f"{'; '.join(parts)})."
                + why)
    if key == "control_signals":
        parts = [f"{display_name(lab)} {_per_joint(r.metrics()['command_increment_rms_V'], 'V')}"
                 for r, lab in zip(runs, labels)]
        return (f"Valve commands, one panel per controller; their step-to-step increment RMS after "
                f"{TRANSIENT_S:g} s (chatter), joints 1/2/3: {'; '.join(parts)}.")
    return FIGURES.get(key, key)


def build_report(paths: Iterable[str | Path], out: str | Path | None = None, *, fmt: str = "png",
                 dpi: float = DEFAULT_DPI) -> Path:
    """Draw the figures and write ``report.md`` for the runs at or under ``paths``; returns report.md's path.

    ``out`` defaults to the first path given; ``fmt`` is png, pdf or svg; ``dpi`` applies to png.
    """
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got '{fmt}'")
    if not (dpi > 0 and math.isfinite(dpi)):
        raise ValueError(f"dpi must be a positive number, got {dpi}")
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no run folder given")
    folders = find_runs(paths)
    if not folders:
        raise FileNotFoundError(f"no run folder (holding {METRICS_FILE}) under {', '.join(map(str, paths))}")
    loaded = [RunResult.load(f) for f in folders]
    order = sorted(range(len(loaded)), key=lambda i: order_key(loaded[i].controller))  # stable: others as found
    folders, runs = [folders[i] for i in order], [loaded[i] for i in order]
    out = Path(out) if out is not None else paths[0]
    out.mkdir(parents=True, exist_ok=True)
    labels, colors = label_runs(folders, runs), colors_for([r.controller for r in runs])
    drawn: dict[str, Path] = {}
    titles: dict[str, str] = {}
    for key, plot in PLOTS.items():
        fig = plot(runs, labels, colors)
        if fig is not None:
            titles[key] = figure_title(key, runs).replace("\n", ", ")
            drawn[key] = save_figure(fig, out / f"{key}.{fmt}", dpi)

    doc = [REPORT_HEADING, ""]
    scen = list(dict.fromkeys(r.scenario for r in runs))
    doc.append(f"Scenario{'s' if len(scen) > 1 else ''}: {', '.join(scen)}. Built from saved runs "
               "(series.npz, metrics.json); angles in degrees, errors are q - q_d.")
    doc += ["", "## Runs", "", "| run | controller | scenario | duration [s] | control period [ms] | payload | folder |",
            "|---|---|---|---:|---:|---|---|"]
    for lab, r, f in zip(labels, runs, folders):
        dt = r.meta.get("ctrl_dt") if r.meta else None
        rel = _relative(f, out)
        doc.append(f"| {display_name(lab)} | {r.controller} | {r.scenario} | {r.metrics()['duration_s']:g} "
                   f"| {dt * 1e3 if dt else float('nan'):g} | {_payload_text(r)} | `{rel}` |")
    wrenches = [(lab, wrenches_text(r)) for lab, r in zip(labels, runs) if r.meta]
    wrenches = [(lab, w) for lab, w in wrenches if w]
    if wrenches:  # a disturbance the runs were under: the figures mark its instants (dotted lines)
        doc += ["", "Tool wrenches (world frame, at the tool; the figures mark them, and the payload's changes, with "
                "dotted lines):", ""]
        if len(wrenches) == len(runs) > 1 and len({w for _, w in wrenches}) == 1:
            doc.append(f"- every run: {wrenches[0][1]}")
        else:
            doc += [f"- {display_name(lab)}: {w}" for lab, w in wrenches]
    differ = run_differences(runs)
    if differ:
        doc += ["", f"**The runs were not run alike**: they differ in {', '.join(differ)}; each run's label says "
                "its own, and the figures overlay them on one time axis."]
    failed = [(lab, r) for lab, r in zip(labels, runs) if r.status != "ok"]
    if failed:
        doc += [""] + [f"- **{display_name(lab)}: {r.status}**: {r.message}" for lab, r in failed]
    why = ("The first second is left out because a run starts at rest while the reference already moves: that "
           "start-up transient dominates any whole-run figure (the whole-run RMS is in the next table)."
           if any(reference_moves_early(r) for r in runs) else
           "The first second is left out as in every headline here; in these runs the reference holds still then, "
           "so there is no start-up transient, and what the table measures is the response to the scenario's "
           "events (the whole-run RMS is in the next table).")
    doc += ["", f"## Tracking after the first {TRANSIENT_S:g} s", "",
            f"RMS error q - q_d after the first {TRANSIENT_S:g} s [deg]. {why}", "", headline_table(labels, runs),
            "", "## All metrics", "",
            "Per joint, in the order of the command line's table; \"after 1 s\" figures leave out the start-up "
            "transient, n/a where a run is shorter.", "", metrics_table(labels, runs), "", "## Figures", ""]
    for key, p in drawn.items():
        doc += [f"### {titles[key]}", "", describe_figure(key, runs, labels), "",
                f"![{FIGURES[key]}]({_relative(p, out)})", ""]
    if "torque_errors" not in drawn:
        doc += [f"No run logs `{DESIRED_TORQUE}`, so there is no torque-error figure "
                "and the torque figure shows actual torques only.", ""]
    report = out / REPORT_FILE
    report.write_text("\n".join(doc).rstrip() + "\n")
    return report


def reference_moves_early(r: RunResult) -> bool:
    """Whether the run's reference moves within the first second (the start-up transient's cause)."""
    early = np.asarray(r.time) < TRANSIENT_S
    return bool(np.any(np.abs(np.asarray(r.reference_velocity)[early]) > 1e-9))


def _relative(path: Path, base: Path) -> str:
    try:
        return Path(path).resolve().relative_to(Path(base).resolve()).as_posix() or "."
    except ValueError:
        return str(Path(path).resolve())


