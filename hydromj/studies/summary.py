"""Summaries of a study's results: a markdown robustness table and ``summary.png``.

Beside :mod:`hydromj.outputs.report` (the figures of single runs): these draw the
merged results table of :mod:`hydromj.studies.run`, in :mod:`hydromj.outputs.style`'s
order and colours of the controllers.
"""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from .spec import Study
from ..outputs.style import colors_for, display_name, order_key, ordered_names

__all__ = ["summary_markdown", "plot_summary", "summary_figure", "worst_joint_rms", "spans_decades", "draw_means_markdown", "SUMMARY_PNG", "SUMMARY_MD"]

SUMMARY_PNG = "summary.png"
SUMMARY_MD = "summary.md"


def worst_joint_rms(row: dict[str, Any]) -> float:
    return max(row[f"rms_error_after_1s_deg_j{j}"] for j in (1, 2, 3))


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def summary_markdown(study: Study, rows: list[dict[str, Any]]) -> str:
    """A markdown robustness table of the RMS error after 1 s [deg], three significant digits.

    With exactly two grid keys (and no Monte Carlo) it is one pivot per controller, the first key down and the
    second across, each cell the worst joint's ("div"/"lost"/"err" when the run failed); otherwise one line per
    case with the three joints' errors and the run's status.
    """
    def cell(r):
        if r["status"] == "ok":
            return f"{worst_joint_rms(r):.3g}"  # significant digits: BSMC's joints sit at 1e-4 deg
        return {"diverged": "div", "tracking lost": "lost"}.get(r["status"], "err")

    keys = list(study.grid)
    pivot = len(keys) == 2 and not study.montecarlo
    what = ("cell = worst joint's RMS tracking error after the first second [deg] (div = diverged, lost = tracking "
            "lost, err = failed)" if pivot else "RMS tracking error after the first second per joint [deg]")
    lines = [f"Study `{study.name}`: scenario {study.scenario}, {study.duration:g} s per run, control every "
             f"{study.base.sim.ctrl_dt * 1e3:g} ms; {what}.", ""]
    if pivot:
        k1, k2 = keys
        for ctrl in ordered_names(study.controllers):
            sub = [r for r in rows if r["controller"] == ctrl]
            table = {(_fmt(r.get(k1)), _fmt(r.get(k2))): cell(r) for r in sub}
            named = next((r["label"] for r in sub if r.get("label")), ctrl)  # the controller with its form
            lines.append(f"**{named}** ({k1} down, {k2} across)")
            lines.append("")
            lines.append("| " + " | ".join([f"{k1} \\ {k2}"] + [_fmt(v) for v in study.grid[k2]]) + " |")
            lines.append("|" + "---|" * (len(study.grid[k2]) + 1))
            for v1 in study.grid[k1]:
                cells = [table.get((_fmt(_as_col(v1)), _fmt(_as_col(v2))), "") for v2 in study.grid[k2]]
                lines.append("| " + " | ".join([_fmt(v1)] + cells) + " |")
            lines.append("")
        return "\n".join(lines)
    varied = study.varied_keys
    draws = bool(study.montecarlo)
    rows = sorted(rows, key=lambda r: order_key(r["controller"]))  # stable: plan order within a controller
    head = ["controller"] + (["draw"] if draws else []) + varied + ["status", "RMS err >1s j1", "j2", "j3"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for r in rows:
        rms = [f"{r[f'rms_error_after_1s_deg_j{j}']:.3g}" for j in (1, 2, 3)]
        draw = [_fmt(r.get("sample", ""))] if draws else []  # which draw: a row is found again by it
        lines.append("| " + " | ".join([r.get("label") or r["controller"]] + draw + [_fmt(r.get(k, "")) for k in varied]
                                       + [r["status"]] + rms) + " |")
    if draws and study.mc_n > 1:
        lines += ["", *draw_means_markdown(study, rows)]
    return "\n".join(lines) + "\n"


def draw_means_markdown(study: Study, rows: list[dict[str, Any]]) -> list[str]:
    """Lines of a markdown table over a Monte Carlo study's draws: per controller and grid point, how many draws
    ran ok, and the mean and the worst over them of each joint's RMS error after 1 s [deg]."""
    keys = list(study.grid)
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:  # rows come in plan order: controller, grid point, draw
        point = tuple("" if r.get(k) is None else _fmt(_as_col(r.get(k))) for k in keys)  # "" as the main table
        groups.setdefault((r["controller"],) + point, []).append(r)
    head = ["controller"] + keys + ["draws ok", "mean j1", "j2", "j3", "worst j1", "j2", "j3"]
    drawn = "; ".join(f"`{k}` " + ", ".join(f"{kind} {_fmt(v) if not isinstance(v, list) else v}"
                                            for kind, v in spec.items()) for k, spec in study.montecarlo.items())
    lines = [f"Over the {study.mc_n} draws of each point ({drawn}, in the key's SI unit; a drawn value applies to "
             "every joint the key has): the mean and the worst RMS tracking error after the first second per joint "
             "[deg], of the draws that ran ok (a metric that is not a number, e.g. of a run too short to have one, "
             "is left out of its joint's).", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (ctrl, *point), sub in groups.items():
        ok = [r for r in sub if r["status"] == "ok"]
        vals = np.array([[r[f"rms_error_after_1s_deg_j{j}"] for j in (1, 2, 3)] for r in ok], float).reshape(-1, 3)
        finite = np.isfinite(vals)
        stats = []
        for agg in (np.mean, np.max):
            stats += [f"{agg(vals[finite[:, j], j]):.3g}" if finite[:, j].any() else "n/a" for j in range(3)]
        named = next((r["label"] for r in sub if r.get("label")), ctrl)
        lines.append("| " + " | ".join([named, *point, f"{len(ok)}/{len(sub)}", *stats]) + " |")
    return lines


def _as_col(value: Any) -> Any:
    return value if isinstance(value, (int, float, str, bool)) else json.dumps(value)


def spans_decades(values, decades: float = 1.0) -> bool:
    """Whether the positive finite ``values`` span at least ``decades`` powers of ten (then a log axis
    shows them all; a linear one flattens the small ones to zero)."""
    v = np.asarray([x for x in values if isinstance(x, (int, float)) and np.isfinite(x) and x > 0], float)
    return len(v) >= 2 and float(np.log10(v.max() / v.min())) >= decades


def plot_summary(study: Study, rows: list[dict[str, Any]], path: Path) -> Path:
    """Draw :func:`summary_figure` into ``path`` (PNG, written atomically)."""
    import matplotlib.pyplot as plt

    fig = summary_figure(study, rows)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def summary_figure(study: Study, rows: list[dict[str, Any]]):
    """RMS error per joint against each varied numeric key, one line per controller (PNG).

    A grid key's line is the mean over the other keys' values and the dashed
    line the worst case; Monte Carlo keys are scatter plots. Failed runs are
    left out of the lines and counted in the legend. Controllers come in
    :mod:`hydromj.outputs.style`'s order and colours; a joint's axis is logarithmic
    where its values span a decade or more (PID against the sliding-mode
    controllers, typically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    numeric = [k for k in study.varied_keys
               if all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)
                      for r in rows if k in r and r.get(k) is not None)
               and any(r.get(k) is not None for r in rows)
               and len({r.get(k) for r in rows if r.get(k) is not None}) > 1]  # a key held at one value has no axis
    ncol = max(1, len(numeric))
    fig, axes = plt.subplots(3, ncol, figsize=(4.2 * ncol + 1.0, 8.5), squeeze=False, sharey="row",
                             layout="constrained")
    drawn: set[str] = set()  # what the caption must explain
    controllers = ordered_names(study.controllers)
    colors = colors_for(controllers)
    for ci, ctrl in enumerate(controllers):
        sub = [r for r in rows if r["controller"] == ctrl]
        bad = sum(r["status"] != "ok" for r in sub)
        named = next((r["label"] for r in sub if r.get("label")), display_name(ctrl))  # with the form that ran
        label = named + (f" ({bad} failed)" if bad else "")
        color = colors[ci]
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
                    drawn.add("mean")
                    if any(len([1 for x, _ in pts if x == v]) > 1 for v in xs):
                        ax.plot(xs, worst, "--", color=color, alpha=0.6)
                        drawn.add("worst")
                else:
                    ax.scatter([x for x, _ in pts], [y for _, y in pts], s=12, color=color,
                               label=label if (j == 0 and col == 0) else None)
                    drawn.add("draws")
                if j == 2:
                    ax.set_xlabel(key)
    for j in range(3):
        axes[j, 0].set_ylabel(f"joint {j + 1} RMS error after 1 s [deg]")
        shown = [r[f"rms_error_after_1s_deg_j{j + 1}"] for r in rows if r["status"] == "ok"]
        if spans_decades(shown):
            axes[j, 0].set_yscale("log")  # the row shares its y axis
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:  # below the panels, never over them (a controller named with its form runs to 95 characters)
        width = int((4.2 * ncol + 1.0) * 11)  # characters of 8 pt text across the figure, less the line's key
        fig.legend(handles, ["\n".join(textwrap.wrap(lab, width)) for lab in labels], loc="outside lower center",
                   fontsize=8, frameon=False)
    said = {"mean": "lines: the mean over the other keys' values", "worst": "dashed: the worst",
            "draws": "dots: each draw"}
    caption = ", ".join(said[k] for k in ("mean", "worst", "draws") if k in drawn)
    fig.suptitle(f"{study.name}: {study.scenario}, {study.duration:g} s, ctrl_dt {study.base.sim.ctrl_dt:g} s"
                 + (f"\n({caption})" if caption else ""), fontsize=9)
    return fig
