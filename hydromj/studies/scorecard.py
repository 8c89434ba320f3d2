"""The benchmark's scorecard: its markdown tables and its one figure, from the rows of :mod:`.benchmark`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..outputs.style import color_of, display_name, ordered_names
from .benchmark import KIND, SUITE, SUITE_VERSION, within_rating

__all__ = ["scorecard_markdown", "plot_scorecard", "SCORECARD_MD", "SCORECARD_PNG"]

SCORECARD_MD = "scorecard.md"
SCORECARD_PNG = "scorecard.png"


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if isinstance(v, bool):
        return "pass" if v else "fail"
    if v == 0:
        return "0"
    return f"{v:.3g}"


#: Below these a metric is shown as "<" them: a filtered step's asymptotic overshoot of 2e-11 % (or a final error of
#: 8e-16 deg) is no number a reader can use, and printed as one it reads as one.
RESOLUTION = {"overshoot_pct": 0.01, "final_error_deg": 1e-6}


def _joints(row: dict, name: str, nan_text: str = "n/a") -> str:
    vals = [row.get(f"{name}_j{j}") for j in (1, 2, 3)]
    floor = RESOLUTION.get(name)

    def one(v):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return nan_text
        return f"<{floor:g}" if floor is not None and 0 < abs(v) < floor else _fmt(v)
    return "/".join(one(v) for v in vals)


def _label(row: dict) -> str:
    """The controller with the form that ran (the run's label), else its name and preset."""
    if isinstance(row.get("label"), str) and row["label"]:
        return row["label"]
    name = display_name(row["controller"]) if ":" not in row["controller"] else row["controller"]
    preset = row.get("preset")
    return f"{name} ({preset})" if preset and preset != "None" else name


def _controllers(rows) -> list[str]:
    return ordered_names(list(dict.fromkeys(r["controller"] for r in rows)))


def scorecard_markdown(rows: list[dict[str, Any]], ctrl_dt: float, rating: float) -> str:
    """The scorecard as markdown: one table per question, a row per controller (and case)."""
    by = {(r["controller"], r["case"]): r for r in rows}
    ctrls = _controllers(rows)
    out = [f"# Benchmark scorecard (suite v{SUITE_VERSION})", "",
           f"Control every {ctrl_dt * 1e3:g} ms; joints 1/2/3; controllers named with the form that ran; "
           f"valve rating {rating:g} V. Cases (`hydromj/studies/benchmark.py`):", ""]
    out.extend(f"- `{case}`: {SUITE[case][1].description}" for case in SUITE if any(r["case"] == case for r in rows))
    out.append("")
    failed = [r for r in rows if r.get("status") != "ok"]
    for r in failed:
        out.append(f"- **{_label(r)} on {r['case']}: {r.get('status')}** {r.get('message', '')}")
    if failed:
        out.append("")

    def table(title, head, cases, cells):
        out.extend([f"## {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)])
        for case in cases:
            for c in ctrls:
                r = by.get((c, case))
                if r is not None:
                    out.append("| " + " | ".join(([case] if head[0] == "case" else []) + [_label(r)] + cells(r)) + " |")
        out.append("")

    tracking = [c for c in SUITE if KIND[c] == "tracking" and any(k[1] == c for k in by)]
    if tracking:
        table("Tracking after the first second (deg)", ["case", "controller", "RMS", "max"], tracking,
              lambda r: [_joints(r, "rms_error_after_1s_deg"), _joints(r, "max_error_after_1s_deg")])
    for case, title, head, cols in (
            ("step", "Steps of 3 deg (3 Hz third-order filter), one joint at a time",
             ["rise 10-90 % (s)", "overshoot (%)", "2 % settling (s)"],
             ["rise_time_s", "overshoot_pct", "settling_time_s"]),
            ("pick_place", "Point-to-point with 20 N picked up and set down",
             ["final error (deg)", "settled within 0.01 deg after the last arrival (s)"],
             ["final_error_deg", "settling_after_arrival_s"]),
            ("tool_force", "A (30, 30, -100) N step at the tool",
             ["peak deviation (deg)", "recovery to 10 % of the peak (s)"],
             ["peak_deviation_deg", "recovery_time_s"]),
            ("chirp", "Chirp 0.2-20 Hz (closed loop q/q_d; '>19' = above the estimate's range)",
             ["bandwidth -3 dB (Hz)", "phase lag at 1 Hz (deg)"], ["bandwidth_hz", "phase_lag_1hz_deg"])):
        if any(k[1] == case for k in by):
            table(title, ["controller"] + head, [case],
                  lambda r, cols=cols: [_joints(r, c, ">19" if c == "bandwidth_hz" else "n/a") for c in cols])
    cases = [c for c in SUITE if any(k[1] == c for k in by)]
    table(f"Chatter and command after the first second, every case (valve rating {rating:g} V)",
          ["case", "controller", "command increment RMS (V)", "reversal fraction", "peak command (V)", "valve"], cases,
          lambda r: [_joints(r, "command_increment_rms_V"), _joints(r, "command_reversal_fraction"),
                     _joints(r, "peak_command_after_1s_V"), _fmt(within_rating(r, rating))])
    return "\n".join(out)


def plot_scorecard(rows: list[dict[str, Any]], path: Path, rating: float) -> Path:
    """One figure, six panels: tracking, steps, point-to-point, tool force, chirp lag, peak command."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    by = {(r["controller"], r["case"]): r for r in rows}
    ctrls = _controllers(rows)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
    width = 0.8 / max(1, len(ctrls))

    def bars(ax, groups, value, title, ylabel, log=False):
        x = np.arange(len(groups))
        shown = []
        for i, c in enumerate(ctrls):
            vals = [value(by.get((c, g[0])), g[1]) if by.get((c, g[0])) else np.nan for g in groups]
            vals = [v if (v is not None and np.isfinite(v) and (v > 0 or not log)) else np.nan for v in vals]
            shown += [v for v in vals if np.isfinite(v)]
            ax.bar(x + (i - (len(ctrls) - 1) / 2) * width, vals, width, color=color_of(c, i),
                   label=display_name(c) if ":" not in c else c)
        ax.set_xticks(x, [g[2] for g in groups], fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(ylabel)
        if log and shown:
            ax.set_yscale("log")
        if not shown:
            ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center", va="center", color="0.5")
        ax.grid(axis="y", alpha=0.3)

    def worst(r, name):
        return max(r.get(f"{name}_j{j}", np.nan) for j in (1, 2, 3))

    tracking = [(c, "rms_error_after_1s_deg", c) for c in SUITE if KIND[c] == "tracking"]
    bars(axes[0, 0], tracking, lambda r, n: worst(r, n), "Tracking: worst joint's RMS error after 1 s", "deg", log=True)
    joints = lambda case, name: [(case, f"{name}_j{j}", f"joint {j}") for j in (1, 2, 3)]  # noqa: E731
    bars(axes[0, 1], joints("step", "settling_time_s"), lambda r, n: r.get(n, np.nan), "Step: 2 % settling time", "s")
    bars(axes[0, 2], joints("pick_place", "final_error_deg"), lambda r, n: r.get(n, np.nan),
         "Point-to-point with pick-up: final error", "deg", log=True)
    bars(axes[1, 0], joints("tool_force", "peak_deviation_deg"), lambda r, n: r.get(n, np.nan),
         "Tool-force step: peak deviation", "deg", log=True)
    bars(axes[1, 1], joints("chirp", "phase_lag_1hz_deg"), lambda r, n: r.get(n, np.nan),
         "Chirp: phase lag at 1 Hz", "deg")
    cases = [(c, "peak_command_after_1s_V", c) for c in SUITE]
    bars(axes[1, 2], cases, lambda r, n: worst(r, n), "Peak command after 1 s (worst joint)", "V", log=True)
    axes[1, 2].axhline(rating, color="k", ls="--", lw=1)
    axes[1, 2].text(len(cases) - 0.5, rating, f" valve rating {rating:g} V", va="bottom", ha="right", fontsize=8)
    for ax in axes[1, 2], axes[0, 0]:
        ax.tick_params(axis="x", labelrotation=30)
    axes[0, 0].legend(fontsize=8, loc="upper left")
    fig.suptitle(f"hydromj benchmark, suite v{SUITE_VERSION}", fontsize=12)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
