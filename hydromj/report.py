"""A report of saved runs: PNG figures like the paper's Figures 4-8 and ``report.md``.

Built from run folders alone (``series.npz`` + ``metrics.json``, found
recursively under the given paths); nothing is simulated. Angles are drawn in
degrees, torques in N m, valve commands in V.

Figures (one row per joint, every controller overlaid):

=====================  ==========================================  ==============
file                   content                                     paper
=====================  ==========================================  ==============
joint_responses.png    reference and measured joint angles         Fig. 4
joint_errors.png       tracking error q - q_d                      Fig. 5
joint_errors_zoom.png  the same without runs whose error is 10x      Fig. 5
                       the best's (only drawn when some are, e.g. PID)
torque_responses.png   desired (signal ``torque_desired``) and     Fig. 6
                       actual joint torques
torque_errors.png      desired - actual torque                     Fig. 7
control_signals.png    valve commands                              Fig. 8
=====================  ==========================================  ==============

The torque figures need a controller that logs ``torque_desired``; without
one they show the actual torques only (and the torque-error figure is left out).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .simulator import METRICS_FILE, RAD2DEG, RunResult

DESIRED_TORQUE = "torque_desired"
COLORS = {"pid": "tab:blue", "bsmc": "tab:green", "absmc": "tab:red"}
PALETTE = ["tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:cyan"]
FIGURES = {
    "joint_responses": "Joint responses (Fig. 4)",
    "joint_errors": "Joint errors (Fig. 5)",
    "joint_errors_zoom": "Joint errors without the runs that dwarf the others (Fig. 5, zoomed)",
    "torque_responses": "Torque responses (Fig. 6)",
    "torque_errors": "Torque errors (Fig. 7)",
    "control_signals": "Control signals (Fig. 8)",
}
REPORT_FILE = "report.md"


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


def label_runs(folders: Sequence[Path], runs: Sequence[RunResult]) -> list[str]:
    """Controller names, with the folder name added where two runs share a controller."""
    names = [r.controller for r in runs]
    return [n if names.count(n) == 1 else f"{n} ({f.name})" for n, f in zip(names, folders)]


def _colors(runs: Sequence[RunResult]) -> list[str]:
    out, spare = [], iter(PALETTE * 10)
    seen: set[str] = set()
    for r in runs:
        c = COLORS.get(r.controller)
        out.append(next(spare) if c is None or r.controller in seen else c)
        seen.add(r.controller)
    return out


def _figure(title: str, ylabel: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.0), sharex=True, constrained_layout=True)
    fig.suptitle(title)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"joint {j + 1} {ylabel}")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig, axes


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    for ax in fig.axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper right", ncol=2)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_joint_responses(runs, labels, colors, path: Path) -> Path:
    fig, axes = _figure(FIGURES["joint_responses"], "[deg]")
    for j, ax in enumerate(axes):
        ax.plot(runs[0].time, runs[0].reference[:, j] * RAD2DEG, "k--", lw=1.2, label="reference")
        for r, lab, c in zip(runs, labels, colors):
            ax.plot(r.time, r.position[:, j] * RAD2DEG, color=c, lw=1.0, label=lab)
    return _save(fig, path)


def plot_joint_errors(runs, labels, colors, path: Path) -> Path:
    fig, axes = _figure(FIGURES["joint_errors"], "error [deg]")
    for j, ax in enumerate(axes):
        for r, lab, c in zip(runs, labels, colors):
            ax.plot(r.time, r.error[:, j] * RAD2DEG, color=c, lw=1.0, label=lab)
    return _save(fig, path)


def dwarfing_runs(runs, factor: float = 10.0) -> list[int]:
    """Indices of runs whose worst-joint RMS error is over ``factor`` times the best run's (e.g. PID)."""
    worst = [max(r.metrics()["rms_error_deg"]) if len(r.time) else np.inf for r in runs]
    best = min(worst)
    return [i for i, w in enumerate(worst) if best > 0 and w > factor * best]


def plot_joint_errors_zoom(runs, labels, colors, path: Path) -> Path | None:
    """The error figure again without the runs that dwarf the others; None when none do."""
    drop = set(dwarfing_runs(runs))
    if not drop or len(drop) == len(runs):
        return None
    keep = [i for i in range(len(runs)) if i not in drop]
    fig, axes = _figure(FIGURES["joint_errors_zoom"], "error [deg]")
    for j, ax in enumerate(axes):
        for i in keep:
            ax.plot(runs[i].time, runs[i].error[:, j] * RAD2DEG, color=colors[i], lw=1.0, label=labels[i])
    return _save(fig, path)


def _desired(r: RunResult) -> np.ndarray | None:
    d = r.signals.get(DESIRED_TORQUE)
    return d if d is not None and np.shape(d) == np.shape(r.torque) else None


def plot_torque_responses(runs, labels, colors, path: Path) -> Path:
    fig, axes = _figure(FIGURES["torque_responses"], "torque [N m]")
    for j, ax in enumerate(axes):
        for r, lab, c in zip(runs, labels, colors):
            d = _desired(r)
            if d is not None:
                ax.plot(r.time, d[:, j], color=c, lw=1.0, ls="--", label=f"{lab} desired")
            ax.plot(r.time, r.torque[:, j], color=c, lw=1.0, label=f"{lab} actual")
    return _save(fig, path)


def plot_torque_errors(runs, labels, colors, path: Path) -> Path | None:
    have = [(r, lab, c) for r, lab, c in zip(runs, labels, colors) if _desired(r) is not None]
    if not have:
        return None
    fig, axes = _figure(FIGURES["torque_errors"], "desired - actual [N m]")
    for j, ax in enumerate(axes):
        for r, lab, c in have:
            ax.plot(r.time, _desired(r)[:, j] - r.torque[:, j], color=c, lw=1.0, label=lab)
    return _save(fig, path)


def plot_control_signals(runs, labels, colors, path: Path) -> Path:
    fig, axes = _figure(FIGURES["control_signals"], "command [V]")
    for j, ax in enumerate(axes):
        for r, lab, c in zip(runs, labels, colors):
            ax.plot(r.time, r.command[:, j], color=c, lw=1.0, label=lab)
    return _save(fig, path)


PLOTS = {
    "joint_responses": plot_joint_responses,
    "joint_errors": plot_joint_errors,
    "joint_errors_zoom": plot_joint_errors_zoom,
    "torque_responses": plot_torque_responses,
    "torque_errors": plot_torque_errors,
    "control_signals": plot_control_signals,
}


def metrics_table(labels: Sequence[str], runs: Sequence[RunResult]) -> str:
    """Markdown table of the per-joint metrics (degrees, volts)."""
    lines = ["| run | status | joint | RMS error [deg] | max abs error after 1 s [deg] | RMS command [V] | peak command [V] |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for lab, r in zip(labels, runs):
        m = r.metrics()
        for j in range(3):
            lines.append(f"| {lab if j == 0 else ''} | {r.status if j == 0 else ''} | {j + 1} "
                         f"| {m['rms_error_deg'][j]:.4f} | {m['max_error_after_1s_deg'][j]:.4f} "
                         f"| {m['rms_command_V'][j]:.3f} | {m['peak_command_V'][j]:.3f} |")
    return "\n".join(lines)


def _payload_text(r: RunResult) -> str:
    sched = r.meta.get("payload_schedule") if r.meta else None
    if not sched:
        return f"{float(r.payload[0]):g} N" if len(r.payload) else "?"
    if len(sched) == 1:
        return f"{sched[0][1]:g} N"
    return ", ".join(f"{n:g} N from {t:g} s" for t, n in sched)


def build_report(paths: Iterable[str | Path], out: str | Path | None = None) -> Path:
    """Draw the figures and write ``report.md`` for the runs at or under ``paths``; returns report.md's path.

    ``out`` defaults to the first path given.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no run folder given")
    folders = find_runs(paths)
    if not folders:
        raise FileNotFoundError(f"no run folder (holding {METRICS_FILE}) under {', '.join(map(str, paths))}")
    runs = [RunResult.load(f) for f in folders]
    out = Path(out) if out is not None else paths[0]
    out.mkdir(parents=True, exist_ok=True)
    labels, colors = label_runs(folders, runs), _colors(runs)
    drawn: dict[str, Path] = {}
    for key, plot in PLOTS.items():
        p = plot(runs, labels, colors, out / f"{key}.png")
        if p is not None:
            drawn[key] = p

    doc = ["# Tracking report", ""]
    scen = sorted({r.scenario for r in runs})
    doc.append(f"Scenario{'s' if len(scen) > 1 else ''}: {', '.join(scen)}. Built from saved runs "
               "(series.npz, metrics.json); angles in degrees, errors are q - q_d.")
    doc += ["", "## Runs", "", "| run | controller | scenario | duration [s] | control period [ms] | payload | folder |",
            "|---|---|---|---:|---:|---|---|"]
    for lab, r, f in zip(labels, runs, folders):
        dt = r.meta.get("ctrl_dt") if r.meta else None
        rel = _relative(f, out)
        doc.append(f"| {lab} | {r.controller} | {r.scenario} | {r.metrics()['duration_s']:g} "
                   f"| {dt * 1e3 if dt else float('nan'):g} | {_payload_text(r)} | `{rel}` |")
    diverged = [(lab, r) for lab, r in zip(labels, runs) if r.status != "ok"]
    if diverged:
        doc += [""] + [f"- **{lab} diverged**: {r.message}" for lab, r in diverged]
    doc += ["", "## Metrics", "", metrics_table(labels, runs), "", "## Figures", ""]
    for key, p in drawn.items():
        doc += [f"### {FIGURES[key]}", "", f"![{FIGURES[key]}]({_relative(p, out)})", ""]
    if "torque_errors" not in drawn:
        doc += [f"No run logs `{DESIRED_TORQUE}`, so there is no torque-error figure "
                "and the torque figure shows actual torques only.", ""]
    report = out / REPORT_FILE
    report.write_text("\n".join(doc).rstrip() + "\n")
    return report


def _relative(path: Path, base: Path) -> str:
    try:
        return Path(path).resolve().relative_to(Path(base).resolve()).as_posix() or "."
    except ValueError:
        return str(Path(path).resolve())


def _check_loadable(folders: Sequence[Path]) -> None:
    """ValueError naming the file of the first run folder that cannot be read back."""
    import json
    import zipfile

    from .simulator import SERIES_FILE

    for folder in folders:
        metrics, series = Path(folder) / METRICS_FILE, Path(folder) / SERIES_FILE
        try:
            doc = json.loads(metrics.read_text())
            missing = [k for k in ("controller", "scenario", "status", "message", "meta") if k not in doc]
            if missing:
                raise ValueError(f"{metrics}: not a run's metrics file (no '{missing[0]}')")
        except json.JSONDecodeError as exc:
            raise ValueError(f"{metrics}: not valid JSON ({exc})") from None
        except UnicodeDecodeError:
            raise ValueError(f"{metrics}: not a text file") from None
        except TypeError:  # valid JSON but not an object
            raise ValueError(f"{metrics}: not a run's metrics file") from None
        if not series.is_file():
            raise ValueError(f"{series}: missing (a run folder holds {METRICS_FILE} and {SERIES_FILE})")
        try:
            RunResult.load(folder)
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile):  # np.load's many ways to fail
            raise ValueError(f"{series}: corrupt or not a saved series (run the simulation again)") from None


def main(argv: Sequence[str] | None = None) -> int:
    from .cli import OneLineParser, UsageError

    p = OneLineParser(prog="report.py", description="Figures like the paper's Figs. 4-8 and report.md "
                                                    "for saved runs (no simulation).")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="run folders, or folders above them (searched for metrics.json)")
    p.add_argument("--out", metavar="DIR", help="where the figures and report.md go (default: the first RUN_DIR)")
    try:
        args = p.parse_args(argv)
        out = Path(args.out) if args.out else None
        if out is not None and out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} exists and is not a folder")
        for path in map(Path, args.run_dirs):
            if not path.exists():
                raise UsageError(f"no such folder: {path}")
        folders = find_runs([Path(d) for d in args.run_dirs])
        if not folders:
            raise UsageError(f"no run folder (holding {METRICS_FILE}) under {', '.join(args.run_dirs)}")
        _check_loadable(folders)
        report = build_report(args.run_dirs, args.out)
    except (UsageError, FileNotFoundError, ValueError, KeyError) as exc:
        print(f"report.py: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"report.py: error: cannot write the report: {exc.strerror or exc}"
              + (f": {exc.filename}" if exc.filename else ""), file=sys.stderr)
        return 2
    print(f"wrote {report}")
    return 0


__all__ = ["build_report", "find_runs", "metrics_table", "main", "FIGURES"]
