"""Figures of saved runs in the paper's manner (Section 4): one row per joint, one panel per controller.

=======================  =============================================  ===========  =============
key                      content                                        ``sim``      ``exp``
=======================  =============================================  ===========  =============
joint_responses          reference and measured joint angles, overlaid  Fig. 4       Fig. 10
joint_errors             tracking error q - q_d, whole run, overlaid    Fig. 5       Fig. 11 / 13
joint_errors_after_1s    the same after the first second, on its own    Fig. 5       Fig. 11 / 13
                         scale (without runs that dwarf the others)
torque_responses         desired (signal ``torque_desired``) and        Fig. 6       --
                         actual torques, one panel per controller
torque_errors            desired - actual torque, one panel each        Fig. 7       --
control_signals          valve commands, one panel per controller       Fig. 8       Fig. 12 / 14
=======================  =============================================  ===========  =============

In ``exp`` the paper's figures without load are Figs. 10-12 and with its
20 N load Figs. 13 (errors) and 14 (control efforts); its Section 4.2 has no
torque figures. Controllers are drawn in :mod:`hydromj.outputs.style`'s order and
colours; where they are overlaid, the later ones (ABSMC last) are drawn on
top with thinner lines so the earlier ones still show around them. Legends
sit outside the axes, below the panels. Every function returns a matplotlib
``Figure`` (or None when it does not apply); :func:`save_figure` writes it.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np

from ..sim.metrics import TRANSIENT_S
from ..sim.simulator import RAD2DEG, RunResult
from .style import REFERENCE_COLOR, display_name

__all__ = ["FIGURE_KEYS", "FORMATS", "paper_figure", "figure_title", "dwarfing_runs", "plot_joint_responses",
           "plot_joint_errors", "plot_joint_errors_after_1s", "plot_torque_responses", "plot_torque_errors",
           "plot_control_signals", "save_figure", "PLOTS", "DESIRED_TORQUE", "error_unit", "joint_error_units",
           "after_1s_runs", "distinct_references", "run_events", "mark_events"]

DESIRED_TORQUE = "torque_desired"
FORMATS = ("png", "pdf", "svg")
#: What each figure shows (the start of its title).
FIGURE_KEYS = {
    "joint_responses": "Joint responses",
    "joint_errors": "Joint errors",
    "joint_errors_after_1s": f"Joint errors after the first {TRANSIENT_S:g} s",
    "torque_responses": "Torque responses",
    "torque_errors": "Torque errors",
    "control_signals": "Control signals",
}
#: The paper's figure numbers: scenario -> key -> number (exp: (without load, with load)).
PAPER_FIGURES = {
    "sim": {"joint_responses": 4, "joint_errors": 5, "joint_errors_after_1s": 5, "torque_responses": 6,
            "torque_errors": 7, "control_signals": 8},
    "exp": {"joint_responses": (10, None), "joint_errors": (11, 13), "joint_errors_after_1s": (11, 13),
            "control_signals": (12, 14)},
}
PANEL_LETTERS = "abcdefghijklmnopqrstuvwxyz"


# ---------------------------------------------------------------------------- titles

def _loaded(runs: Sequence[RunResult]) -> bool:
    return any(len(r.payload) and float(np.max(np.abs(r.payload))) > 0.0 for r in runs)


def paper_figure(key: str, scenario: str, loaded: bool) -> str:
    """Which of the paper's figures ``key`` corresponds to, as a phrase (``"cf. the paper's Fig. 13 ..."``)."""
    table = PAPER_FIGURES.get(scenario)
    if table is None:
        return "no counterpart in the paper"
    if scenario == "sim":
        return f"cf. the paper's Fig. {table[key]} (Section 4.1, simulation)"
    if key not in table:
        return "not in the paper's Section 4.2 (cf. Fig. " + str(PAPER_FIGURES["sim"][key]) + " for the simulation)"
    without, with_ = table[key]
    if loaded and with_ is not None:
        return f"cf. the paper's Fig. {with_} (Section 4.2, experiment with load)"
    if loaded:
        return f"cf. the paper's Fig. {without} (Section 4.2, experiment; the paper's is without load)"
    return f"cf. the paper's Fig. {without} (Section 4.2, experiment without load)"


def figure_title(key: str, runs: Sequence[RunResult]) -> str:
    """Two lines: what the figure shows, and the paper's figure for the runs' scenario."""
    scen = {r.scenario for r in runs}
    where = paper_figure(key, scen.pop(), _loaded(runs)) if len(scen) == 1 else "scenarios mixed"
    return f"{FIGURE_KEYS[key]}\n{where}"


# ---------------------------------------------------------------------------- layout

def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _overlay_figure(key: str, runs, ylabel: str, note: str = ""):
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.5), sharex=True, layout="constrained")
    # the note names controllers with their forms: wrapped to the figure's width, not cut off at its edges
    note = "\n".join(textwrap.wrap(note, 95)) if note else ""
    fig.suptitle(figure_title(key, runs) + (f"\n{note}" if note else ""), fontsize=11)
    for j, ax in enumerate(axes):
        ax.set_ylabel(f"joint {j + 1}\n{ylabel}")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig, axes


def _panel_figure(key: str, runs, names: Sequence[str], ylabel: str):
    """Rows: joints; columns: one per controller, titled (a) NAME, (b) NAME, ... like the paper's subfigures."""
    plt = _pyplot()
    n = len(names)
    fig, axes = plt.subplots(3, n, figsize=(2.9 * n + 1.6, 7.5), sharex=True, sharey="row", squeeze=False,
                             layout="constrained")
    fig.suptitle(figure_title(key, runs), fontsize=11)
    for c, name in enumerate(names):
        # a controller named with its form runs to 95 characters: wrapped to its column (2.9 in of 10 pt text,
        # about 34 characters), not run into the next panel's title or off the figure's edge
        title = f"({PANEL_LETTERS[c % 26]}) {name}"
        axes[0, c].set_title("\n".join(textwrap.wrap(title, 34)), fontsize=10)
        axes[-1, c].set_xlabel("time [s]")
        for j in range(3):
            axes[j, c].grid(True, alpha=0.3)
    for j in range(3):
        axes[j, 0].set_ylabel(f"joint {j + 1}\n{ylabel}")
    return fig, axes


def _legend_below(fig, handles=None, labels=None) -> None:
    """One legend for the figure, outside the panels (never over a curve)."""
    if handles is None:
        seen: dict[str, object] = {}
        for ax in fig.axes:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(lab, h)
        labels, handles = list(seen), list(seen.values())
    if handles:
        labels = [textwrap.fill(str(lab), 100) for lab in labels]  # a longer one was cut at both edges
        # as many columns (at most 4) as the longest names fit side by side in about 110 characters (a controller
        # named with its form runs to 95): the legend is centred, so a row wider than the figure is cut off at both
        # ends
        longest = sorted((max(map(len, str(lab).splitlines())) + 6 for lab in labels), reverse=True)
        ncol = max([1] + [n for n in range(1, min(len(handles), 4) + 1) if sum(longest[:n]) <= 116])
        fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize=8, frameon=False)


def _widths(n: int) -> list[float]:
    """Line widths for n overlaid runs: the first widest, so later (thinner, on top) lines leave it visible."""
    return [1.0 + 0.5 * (n - 1 - i) for i in range(n)]


def error_unit(max_abs_deg: float) -> tuple[str, float]:
    """(unit, factor from degrees): millidegrees below 0.1 deg, degrees above."""
    return ("m°", 1e3) if max_abs_deg < 0.1 else ("°", 1.0)


def save_figure(fig, path: str | Path, dpi: float = 150) -> Path:
    """Write ``fig`` (format from the suffix: png, pdf or svg) and close it."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got '{fmt}'")
    fig.savefig(path, dpi=dpi, format=fmt)
    _pyplot().close(fig)
    return path


#: How an event's instant (a payload change, a tool wrench's start or end) is drawn across every panel.
EVENT_STYLE = {"color": "0.45", "lw": 0.7, "ls": (0, (1, 2)), "zorder": 0.5}


def run_events(runs) -> list[tuple[float, str]]:
    """The distinct (time, what) of the runs' events (``RunResult.event_times``), in time order."""
    seen: dict[tuple[float, str], None] = {}
    for r in runs:
        for t, what in (r.event_times() if r.meta else []):
            seen.setdefault((round(t, 9), what), None)
    return sorted(seen, key=lambda p: p[0])


def mark_events(fig, runs, per_column: bool = False) -> int:
    """Draw the runs' events as dotted vertical lines on every panel of ``fig``, the first line labelled with
    them all (time and what) for the legend below; an event outside a panel's time span (the after-1 s
    figure's first second) is left off it. ``per_column``: the panels are one column per run (row-major in
    ``fig.axes``), and each column shows its own run's events only. Returns how many were named."""
    events = run_events(runs)
    lo0, hi0 = fig.axes[0].get_xlim() if fig.axes else (0.0, 0.0)
    named = [(t, what) for t, what in events if lo0 <= t <= hi0]
    label = "events (dotted): " + "; ".join(f"{what} at {t:g} s" for t, what in named)
    labelled = False
    for k, ax in enumerate(fig.axes):
        lo, hi = ax.get_xlim()
        own = run_events([runs[k % len(runs)]]) if per_column and runs else events
        for t, _ in own:
            if lo <= t <= hi:
                ax.axvline(t, **EVENT_STYLE, label=None if labelled else label)
                labelled = True
        ax.set_xlim(lo, hi)  # a line at the edge does not widen the span
    return len(named) if labelled else 0


# ---------------------------------------------------------------------------- overlaid figures

def _plot_overlaid(name, runs, labels, colors, ylabel, series, reference=False):
    """Every run's ``series(run)`` (rad, drawn in degrees), one row per joint, the reference dashed if asked."""
    fig, axes = _overlay_figure(name, runs, ylabel)
    widths = _widths(len(runs))
    for j, ax in enumerate(axes):
        for r, lab, c, w in zip(runs, labels, colors, widths):
            ax.plot(r.time, series(r)[:, j] * RAD2DEG, color=c, lw=w, label=display_name(lab))
        if reference:
            drawn = distinct_references(runs)
            for (i, name), ls in zip(drawn, REFERENCE_STYLES):
                ax.plot(runs[i].time, runs[i].reference[:, j] * RAD2DEG, color=REFERENCE_COLOR, ls=ls, lw=0.9,
                        label="reference" if len(drawn) == 1 else f"reference ({name})")
    mark_events(fig, runs)
    _legend_below(fig)
    return fig


#: Line styles of the references drawn in one figure (runs of different scenarios), in order.
REFERENCE_STYLES = ("--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)))


def distinct_references(runs) -> list[tuple[int, str]]:
    """(index of the first run, its scenario) for each distinct reference among ``runs`` (at most
    len(REFERENCE_STYLES)): runs of different scenarios track different references, and each is drawn."""
    out: list[tuple[int, str]] = []
    for i, r in enumerate(runs):
        same = any(np.array_equal(r.time, runs[k].time) and np.array_equal(r.reference, runs[k].reference)
                   for k, _ in out)
        if not same and len(out) < len(REFERENCE_STYLES):
            out.append((i, r.scenario))
    return out


def plot_joint_responses(runs, labels, colors):
    """Reference (black, dashed) and every run's joint angles, one row per joint."""
    return _plot_overlaid("joint_responses", runs, labels, colors, "angle [°]", lambda r: r.position,
                          reference=True)


def plot_joint_errors(runs, labels, colors):
    """Every run's tracking error q - q_d over the whole run, start-up included."""
    return _plot_overlaid("joint_errors", runs, labels, colors, "error [°]", lambda r: r.error)


def _late_rms(r: RunResult) -> float:
    """Worst joint's RMS error after the transient (the whole run's when it is shorter)."""
    if not len(r.time):
        return math.inf
    m = r.metrics()
    vals = m["rms_error_after_1s_deg"] if m["after_1s"] else m["rms_error_deg"]
    return max(vals)


def dwarfing_runs(runs, factor: float = 10.0) -> list[int]:
    """Indices of runs whose worst-joint RMS error after 1 s is over ``factor`` times the best run's."""
    worst = [_late_rms(r) for r in runs]
    best = min(worst) if worst else math.inf
    return [i for i, w in enumerate(worst) if 0 < best < math.inf and w > factor * best]


def after_1s_runs(runs) -> tuple[list[int], list[int]]:
    """(indices drawn, indices left out because they dwarf the others) of the after-1 s error figure; both
    empty when no run lasts past the first second."""
    long_enough = [i for i, r in enumerate(runs) if np.sum(r.time >= TRANSIENT_S) >= 2]
    if not long_enough:
        return [], []
    drop = set(dwarfing_runs(runs))
    keep = [i for i in long_enough if i not in drop] or long_enough
    return keep, sorted(drop - set(keep))


def joint_error_units(runs, keep) -> list[tuple[str, float]]:
    """Each joint's (unit, factor from degrees) in the after-1 s error figure: its own, so that m° chosen from
    joints 1-2 does not read joint 3 in thousands, nor ° from joint 3 joints 1-2 as 0.0015 °."""
    late = [r.time >= TRANSIENT_S for r in runs]
    return [error_unit(max(float(np.max(np.abs(runs[i].error[late[i], j]))) * RAD2DEG for i in keep))
            for j in range(3)]


def plot_joint_errors_after_1s(runs, labels, colors):
    """The errors after the first second, each joint on its own scale (m° when small), without the runs
    that dwarf the others (named in the title); None when no run lasts past the first second."""
    keep, dropped = after_1s_runs(runs)
    if not keep:
        return None
    late = [r.time >= TRANSIENT_S for r in runs]
    units = joint_error_units(runs, keep)
    note = ""
    if dropped:
        best = min(_late_rms(runs[i]) for i in keep)
        left = ", ".join(f"{display_name(labels[i])} (x{_late_rms(runs[i]) / best:.0f})" for i in dropped)
        note = f"left out (worst-joint RMS after {TRANSIENT_S:g} s, times the best run's): {left}"
    fig, axes = _overlay_figure("joint_errors_after_1s", runs, "error", note)
    widths = _widths(len(keep))
    for j, ax in enumerate(axes):
        unit, factor = units[j]
        ax.set_ylabel(f"joint {j + 1}\nerror [{unit}]")
        for i, w in zip(keep, widths):
            r, m = runs[i], late[i]
            ax.plot(r.time[m], r.error[m, j] * RAD2DEG * factor, color=colors[i], lw=w,
                    label=display_name(labels[i]))
        ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    mark_events(fig, [runs[i] for i in keep])
    _legend_below(fig)
    return fig


# ---------------------------------------------------------------------------- one panel per controller

def desired_torque(r: RunResult) -> np.ndarray | None:
    """The controller's desired (virtual) torque, if it logs one of the torque's shape."""
    d = r.signals.get(DESIRED_TORQUE)
    return d if d is not None and np.shape(d) == np.shape(r.torque) else None


def plot_torque_responses(runs, labels, colors):
    """Desired (black, dashed) and actual torque (the controller's colour), one column per controller."""
    names = [display_name(lab) for lab in labels]
    fig, axes = _panel_figure("torque_responses", runs, names, "torque [N m]")
    handles = {}
    for c, (r, name, col) in enumerate(zip(runs, names, colors)):
        d = desired_torque(r)
        for j in range(3):
            ax = axes[j, c]
            (h,) = ax.plot(r.time, r.torque[:, j], color=col, lw=1.6)
            handles.setdefault(f"{name} actual", h)
            if d is not None:
                (hd,) = ax.plot(r.time, d[:, j], color=REFERENCE_COLOR, ls="--", lw=0.8)
                handles.setdefault("desired (virtual control)", hd)
    handles["desired (virtual control)"] = handles.pop("desired (virtual control)", None)  # last
    open_loop = any("force loop open" in (r.label or "") for r in runs)  # the form that ran says so
    _steady_scale(fig, axes, runs, lambda r: [r.torque] + ([desired_torque(r)] if desired_torque(r) is not None else []),
                  "force loop open at 10 ms: actual follows the valve flow, not the desired" if open_loop else "")
    if mark_events(fig, runs, per_column=True):
        for ax in fig.axes:  # the labelled line sits in the first column that has an event
            for h, lab in zip(*ax.get_legend_handles_labels()):
                if lab.startswith("events (dotted)"):
                    handles.setdefault(lab, h)
    handles = {k: h for k, h in handles.items() if h is not None}
    _legend_below(fig, list(handles.values()), list(handles))
    return fig


def _steady_scale(fig, axes, runs, series, why: str = "") -> None:
    """Each row's y scale from the values after the first second, so that the start-up spike (-80..+55 N m
    against +-5 N m steady) does not flatten the rest; the title says it is clipped (and ``why`` when the
    desired and actual curves part)."""
    if not all(np.sum(r.time >= TRANSIENT_S) >= 2 for r in runs):
        return
    clipped = False
    for j in range(axes.shape[0]):
        values = [s[r.time >= TRANSIENT_S, j] for r in runs for s in series(r)]
        lo, hi = min(float(np.min(v)) for v in values), max(float(np.max(v)) for v in values)
        whole = [s[:, j] for r in runs for s in series(r)]
        if not (np.isfinite(lo) and np.isfinite(hi)):
            continue
        pad = 0.1 * (hi - lo) if hi > lo else max(abs(hi), 1e-9) * 0.1
        axes[j, 0].set_ylim(lo - pad, hi + pad)  # the row shares its y axis
        clipped = clipped or any(float(np.min(w)) < lo - pad or float(np.max(w)) > hi + pad for w in whole)
    if clipped:
        fig.suptitle(fig._suptitle.get_text() + f"\ny scale: after the first {TRANSIENT_S:g} s (start-up off scale)"
                     + (f"\n{why}" if why else ""), fontsize=11)


def plot_torque_errors(runs, labels, colors):
    """Desired - actual torque, one column per controller that logs a desired torque; None if none does."""
    have = [i for i, r in enumerate(runs) if desired_torque(r) is not None]
    if not have:
        return None
    names = [display_name(labels[i]) for i in have]
    fig, axes = _panel_figure("torque_errors", [runs[i] for i in have], names, "desired - actual [N m]")
    for c, i in enumerate(have):
        r = runs[i]
        err = desired_torque(r) - r.torque
        for j in range(3):
            axes[j, c].plot(r.time, err[:, j], color=colors[i], lw=1.0)
    _steady_scale(fig, axes, [runs[i] for i in have], lambda r: [desired_torque(r) - r.torque])
    if mark_events(fig, [runs[i] for i in have], per_column=True):
        _legend_below(fig)
    return fig


def plot_control_signals(runs, labels, colors):
    """Valve commands, one column per controller."""
    names = [display_name(lab) for lab in labels]
    fig, axes = _panel_figure("control_signals", runs, names, "command [V]")
    for c, (r, col) in enumerate(zip(runs, colors)):
        for j in range(3):
            axes[j, c].plot(r.time, r.command[:, j], color=col, lw=0.9)
    if mark_events(fig, runs, per_column=True):
        _legend_below(fig)
    return fig


PLOTS = {
    "joint_responses": plot_joint_responses,
    "joint_errors": plot_joint_errors,
    "joint_errors_after_1s": plot_joint_errors_after_1s,
    "torque_responses": plot_torque_responses,
    "torque_errors": plot_torque_errors,
    "control_signals": plot_control_signals,
}
