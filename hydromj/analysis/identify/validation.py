"""Validation of a calibrated plant on held-out data: NRMSE fit per signal and a figure of measured against predicted.

The held-out stretch is replayed as one open-loop simulation from its logged initial state, driven
by the logged commands (a pure simulation, as the System Identification Toolbox's ``compare`` gives
it, not a one-step-ahead prediction). Each signal's fit is ``100 (1 - ||y - y_hat|| / ||y - mean(y)||)``
percent: 100 is a perfect match, 0 no better than the signal's mean.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...params import PlantConfig
from .data import IdentificationData
from .parameters import ParameterSet

__all__ = ["Validation", "validate", "nrmse_fit", "plot_validation", "FIGURE_SOFTWARE", "figure_written_here"]

#: The PNG "Software" text of the validation figure: a file that carries it may be replaced by the next one.
FIGURE_SOFTWARE = "hydromj identify validation figure"


def figure_written_here(path: str | Path) -> bool:
    """True if ``path`` is a PNG that :func:`plot_validation` wrote."""
    try:
        from PIL import Image

        with Image.open(path) as im:
            return im.info.get("Software") == FIGURE_SOFTWARE
    except Exception:  # not an image, unreadable: not ours
        return False


def nrmse_fit(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Per column: 100 (1 - ||y - y_hat|| / ||y - mean(y)||), percent (``compare``'s NRMSE fit)."""
    y, yh = np.atleast_2d(np.asarray(measured, float).T).T, np.atleast_2d(np.asarray(predicted, float).T).T
    num = np.linalg.norm(y - yh, axis=0)
    den = np.linalg.norm(y - y.mean(axis=0), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, 100.0 * (1.0 - num / den), np.where(num == 0, 100.0, -np.inf))


@dataclass
class Validation:
    """Measured and predicted signals on the held-out data, and each signal's NRMSE fit (%)."""

    time: np.ndarray
    signals: list[str]
    measured: np.ndarray
    predicted: np.ndarray
    fit: np.ndarray
    failed: bool = False

    def fit_of(self, prefix: str) -> np.ndarray:
        """The fits of the signals whose name starts with ``prefix`` (``"position"``: the three angles)."""
        return np.array([f for s, f in zip(self.signals, self.fit) if s.startswith(prefix)])

    def table(self) -> str:
        return "  ".join(f"{s} {f:.2f}%" for s, f in zip(self.signals, self.fit))


def validate(data: IdentificationData, config: PlantConfig, options) -> Validation:
    """Replay ``data`` through the plant of ``config`` from its first logged state; compare every output."""
    from .segments import SegmentModel  # segments import this module's neighbours, not this one

    import dataclasses

    options = dataclasses.replace(options, burn_in=0)  # every instant of the held-out data counts
    model = SegmentModel(data, ParameterSet([], config), options, [(0, len(data) - 1)])
    local = model.local_start()[0]
    sim = model.simulate(np.zeros(0), 0, local)
    meas = model.measured(0)
    names = [f"position_{j}" for j in (1, 2, 3)]
    if model.use_pressures:
        names += [f"head_pressure_{j}" for j in (1, 2, 3)] + [f"rod_pressure_{j}" for j in (1, 2, 3)]
    failed = sim is None
    if failed:
        sim = np.full_like(meas, np.nan)
    fit = np.full(len(names), -np.inf) if failed else nrmse_fit(meas, sim)
    return Validation(data.time[1:], names, meas, sim, fit, failed)


def plot_validation(v: Validation, path: str | Path, title: str = "") -> Path:
    """Measured against predicted, one panel per joint (angles in degrees; pressures in bar below)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 2 if len(v.signals) > 3 else 1
    fig, axes = plt.subplots(rows, 3, figsize=(13, 3.4 * rows), squeeze=False, sharex=True)
    for j in range(3):
        ax = axes[0, j]
        ax.plot(v.time, np.degrees(v.measured[:, j]), color="0.2", lw=1.4, label="measured")
        ax.plot(v.time, np.degrees(v.predicted[:, j]), color="tab:orange", lw=1.0, ls="--", label="predicted")
        ax.set_title(f"joint {j + 1} angle: fit {v.fit[j]:.1f} %", fontsize=10)
        ax.set_ylabel("deg")
        if rows > 1:
            ax = axes[1, j]
            for c, name, colour in ((3 + j, "head", "tab:blue"), (6 + j, "rod", "tab:green")):
                ax.plot(v.time, v.measured[:, c] / 1e5, color=colour, lw=1.2, alpha=0.6, label=f"{name} measured")
                ax.plot(v.time, v.predicted[:, c] / 1e5, color="tab:orange", lw=0.9, ls="--",
                        label=f"{name} predicted")
            ax.set_title(f"joint {j + 1} pressures: fit {v.fit[3 + j]:.1f} % / {v.fit[6 + j]:.1f} %", fontsize=10)
            ax.set_ylabel("bar")
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="best", fontsize=8)
    if rows > 1:
        axes[1, 0].legend(loc="best", fontsize=7)
    fig.suptitle(title or "Held-out data: measured against predicted (pure simulation from the logged start)")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata={"Software": FIGURE_SOFTWARE})  # the mark written_by_identify reads
    plt.close(fig)
    return path
