"""The run command's printed table and ``summary.json``: the per-joint comparison of finished runs."""

from __future__ import annotations

import json
from pathlib import Path

from ..outputs.style import display_name
from ..sim.simulator import RunResult


def write_summary(results: dict[str, RunResult], folder: Path) -> None:
    """``summary.json``: status, message and metrics of each controller's run."""
    summary = {n: {"label": r.label, "status": r.status, "message": r.message, "metrics": r.metrics()}
               for n, r in results.items()}
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")


def _cell(value: float, width: int, digits: int) -> str:
    """A right-aligned number in significant digits that never runs into its neighbour (wide ones go to %e)."""
    if value != value:  # NaN: a figure that does not apply (e.g. after 1 s in a shorter run)
        text = "n/a"
    else:
        text = f"{value:.{digits}g}"  # significant digits: milli-degree errors stay readable
        if len(text) >= width:
            text = f"{value:.2e}"
    return " " + text.rjust(width - 1)


#: What the table's columns are, printed under it (degrees and volts as the headings say; fractions of 0-1).
TABLE_KEY = (
    "key: RMS>1s / max>1s: tracking error after the first second (the start-up transient left out), RMS all: the "
    "whole run's; dU rms: the valve command's step-to-step change, dU rev: the fraction of steps on which that "
    "change reverses sign (chatter); dTq: the actuator torque's step-to-step change at the control instants, dTq "
    "1e-4: between the physics steps; RMS u, peak u>1s: the command; at limit: the fraction of steps at the valve's "
    "limit. Joint 3's torque is the cylinder's force through its linkage, in N m at the joint.")


def format_table(results: dict[str, RunResult]) -> str:
    """Per-joint comparison table: the after-1 s RMS error (the headline), whole-run RMS, max after 1 s,
    chatter (command increment RMS, fraction of sign reversals) and command RMS and peak; a controller by its
    short name, whose form :func:`format_forms` says."""
    cols = [("RMS>1s [deg]", "rms_error_after_1s_deg", 4), ("RMS all [deg]", "rms_error_deg", 4),
            ("max>1s [deg]", "max_error_after_1s_deg", 4), ("dU rms [V]", "command_increment_rms_V", 3),
            ("dU rev", "command_reversal_fraction", 2), ("dTq [N m]", "torque_increment_rms_Nm", 3),
            ("dTq 1e-4 [N m]", "torque_increment_physics_rms_Nm", 3),
            ("RMS u [V]", "rms_command_V", 4), ("peak u>1s [V]", "peak_command_after_1s_V", 4),
            ("at limit", "valve_limit_fraction", 2)]  # the headline's peak (after 1 s), one name for it
    widths = [max(len(h) + 2, 10) for h, _, _ in cols]
    first = max([12] + [len(display_name(n)) + 2 for n in results])  # the forms that ran: :func:`format_forms`
    head = f"{'controller':<{first}}{'joint':>6}" + "".join(h.rjust(w) for (h, _, _), w in zip(cols, widths))
    lines = [head, "-" * len(head)]
    for name, r in results.items():
        m = r.metrics()
        for j in range(3):
            row = f"{display_name(name) if j == 0 else '':<{first}}{j + 1:>6}"
            row += "".join(_cell(m[key][j], w, d) for (_, key, d), w in zip(cols, widths))
            lines.append(row)
    return "\n".join(lines)


def format_forms(results: dict[str, RunResult]) -> str:
    """What ran under each of the table's names: the paper's form or a redesign, with its rate (the label)."""
    width = max(len(display_name(n)) for n in results) + 1
    return "\n".join(f"{display_name(n) + ':':<{width + 1}}{r.label}" for n, r in results.items())
