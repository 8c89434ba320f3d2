"""The plant's coupled modes along a scenario's trajectory, from :func:`hydromj.analysis.linearize`.

``python scripts/modes.py`` prints, per scenario and payload, the three coupled
hydraulic modes over one period of the reference: the plant's own frequencies
with friction and leakage off (undamped: the oil columns against the coupled
arm, the frequencies that bound the physics step) and the modes of the plant as
configured (friction and leakage on: damping ratios, and where a mode is
overdamped), with the largest omega*dt at the physics step. ``--plot`` draws
them along the trajectory with a Bode plot of valve voltage to joint angle at a
chosen pose.

Each mode is named after the actuator whose chambers hold most of its oil
energy (the assignment of modes to actuators that maximises the summed shares),
so a mode keeps its name where frequencies cross along the trajectory. As
configured, friction's regularised band about zero speed can make a mode
overdamped at some poses: it is left out of its ranges there, and counted.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from scipy.optimize import linear_sum_assignment

from ..physics.hydraulics import chamber_volumes
from .linearize import LinearModel, linearize
from ..physics.linkage import cylinder_position
from ..params import PlantConfig, plant_config
from ..scenarios import get_scenario

__all__ = ["ModeSurvey", "survey", "actuator_modes", "oil_energy_shares", "format_table", "frequency_response", "plot",
           "N_MODES"]

RENDERS = Path(__file__).resolve().parents[2] / "renders"
#: Coupled hydraulic modes of the arm (one per actuator).
N_MODES = 3
DEG = math.pi / 180.0


@dataclass(frozen=True)
class ModeSurvey:
    """Modes at poses sampled over one period of a scenario's reference, at one payload.

    Attributes
    ----------
    scenario : str
    payload : float
        Payload (N).
    phase : ndarray, shape (n,)
        Time of each pose over the reference's period (0..1).
    poses : ndarray, shape (n, 3)
        Joint angles (rad).
    undamped_hz : ndarray, shape (n, 3)
        The three coupled modes (Hz) with friction and leakage off, per actuator (:func:`actuator_modes`).
    frequency_hz, damping : ndarray, shape (n, 3)
        The plant's modes as configured, per actuator; NaN where that mode is overdamped.
    fastest : ndarray, shape (n,)
        The largest |eigenvalue| (rad/s) as configured, oscillatory or not.
    physics_dt : float
        The physics step (s) the models were taken at.
    """

    scenario: str
    payload: float
    phase: np.ndarray
    poses: np.ndarray
    undamped_hz: np.ndarray
    frequency_hz: np.ndarray
    damping: np.ndarray
    fastest: np.ndarray
    physics_dt: float


def oil_energy_shares(lin: LinearModel, config: PlantConfig) -> np.ndarray:
    """(3, pairs): the share of each actuator's chambers in each oscillatory mode's oil energy.

    A mode shape's pressure amplitudes dP store dP^2 V / (2 beta) in a chamber of volume V; the
    shares over the three actuators (head and rod chambers together) sum to one per mode.
    """
    modes = lin.modes()
    q = lin.pose
    arm = config.arm
    x_a = np.array([q[0], q[1], cylinder_position(float(q[2]), arm.d0, arm.d1, arm.d2)])
    v_head, v_rod = chamber_volumes(x_a, config.hydraulics)
    vec = modes.vectors
    energy = np.abs(vec[6:9]) ** 2 * v_head[:, None] + np.abs(vec[9:12]) ** 2 * v_rod[:, None]
    return energy / energy.sum(axis=0, keepdims=True)


def actuator_modes(lin: LinearModel, config: PlantConfig) -> tuple[np.ndarray, np.ndarray]:
    """Frequency (Hz) and damping ratio of the oscillatory mode that belongs to each actuator.

    Each oscillatory mode goes to one actuator, the assignment that maximises the summed oil-energy
    shares (:func:`oil_energy_shares`); an actuator left without one (its mode overdamped) gets NaN.
    Labelling by mode shape, not by rank, keeps a mode's name when frequencies cross along a trajectory.
    """
    modes = lin.modes()
    f, z = np.full(N_MODES, np.nan), np.full(N_MODES, np.nan)
    if modes.frequency_hz.size:
        rows, cols = linear_sum_assignment(-oil_energy_shares(lin, config))
        f[rows], z[rows] = modes.frequency_hz[cols], modes.damping[cols]
    return f, z


def survey(config: PlantConfig | None, scenario: str, n_poses: int = 36, payloads=None) -> list[ModeSurvey]:
    """Linearise the plant at ``n_poses`` poses over one period of ``scenario``'s reference.

    Parameters
    ----------
    config : PlantConfig or None
        Plant parameters (Table 1 defaults when None).
    scenario : str
        ``"sim"`` or ``"exp"`` (:func:`hydromj.scenarios.get_scenario`).
    n_poses : int, optional
        Poses sampled evenly over the reference's period.
    payloads : sequence of float, optional
        Payloads (N); default: every payload of the scenario's schedule.

    Returns
    -------
    list of ModeSurvey
        One per payload.
    """
    cfg = plant_config(config)
    sc = get_scenario(scenario)
    if n_poses < 1:
        raise ValueError(f"n_poses must be at least 1, got {n_poses}")
    if payloads is None:
        payloads = sorted({n for _, n in sc.payload_schedule})
    conservative = cfg.replace(**{"friction.enabled": False, "leakage.enabled": False})
    phase = np.arange(n_poses) / n_poses
    poses = np.array([sc.reference(p * 2 * math.pi / sc.reference.omega).position for p in phase])
    out = []
    for payload in payloads:
        undamped, freq, damp, fastest = [], [], [], []
        for q in poses:
            lin = linearize(cfg, q, payload=payload)
            f, z = actuator_modes(lin, cfg)
            freq.append(f)
            damp.append(z)
            fastest.append(np.abs(np.linalg.eigvals(lin.A)).max())
            undamped.append(actuator_modes(linearize(conservative, q, payload=payload), conservative)[0])
        out.append(ModeSurvey(scenario, float(payload), phase, poses, np.array(undamped), np.array(freq),
                              np.array(damp), np.array(fastest), cfg.sim.physics_dt))
    return out


def _range(values: np.ndarray, fmt: str) -> str:
    v = values[np.isfinite(values)]
    return "–" if v.size == 0 else f"{format(v.min(), fmt)}–{format(v.max(), fmt)}"


def format_table(surveys: Sequence[ModeSurvey]) -> str:
    """Two markdown tables: the undamped coupled modes with their max omega*dt, and the modes as configured.

    The first (friction and leakage off) gives the frequencies the physics step must resolve; the
    second the plant's modes with friction and leakage, with their damping ratios and at how many
    of the poses each one oscillates (elsewhere it is overdamped). Modes are named after the
    actuator whose chambers hold most of their oil energy (:func:`actuator_modes`).
    """
    dt = surveys[0].physics_dt
    lines = [f"Coupled modes with friction and leakage off (undamped) over one period of the reference, each "
             f"named after the actuator whose oil holds most of its energy; ω·dt at physics_dt = {dt:g} s:", "",
             "| scenario | payload (N) | joint 1 (Hz) | joint 2 (Hz) | joint 3 (Hz) | max ω·dt |",
             "|---|---|---|---|---|---|"]
    for s in surveys:
        cells = " | ".join(_range(s.undamped_hz[:, j], ".0f") for j in range(N_MODES))
        lines.append(f"| {s.scenario} | {s.payload:g} | {cells} | {2 * math.pi * np.nanmax(s.undamped_hz) * dt:.2f} |")
    lines += ["", "The plant as configured (friction and leakage on): frequency (Hz) and damping ratio of each "
                  "joint's mode (in brackets: at how many poses it oscillates; elsewhere it is overdamped), "
                  "and the largest |s|·dt of all eigenvalues:", "",
              "| scenario | payload (N) | joint 1 | joint 2 | joint 3 | max \\|s\\|·dt |",
              "|---|---|---|---|---|---|"]
    n = len(surveys[0].phase)
    for s in surveys:
        cells = []
        for j in range(N_MODES):
            osc = int(np.isfinite(s.frequency_hz[:, j]).sum())
            cells.append("overdamped" if osc == 0 else
                         f"{_range(s.frequency_hz[:, j], '.0f')}, ζ {_range(s.damping[:, j], '.2f')}"
                         + ("" if osc == n else f" ({osc}/{n})"))
        lines.append(f"| {s.scenario} | {s.payload:g} | {' | '.join(cells)} | {s.fastest.max() * dt:.2f} |")
    return "\n".join(lines)


def frequency_response(lin: LinearModel, frequency_hz: np.ndarray) -> np.ndarray:
    """G(j 2 pi f) = C (j 2 pi f I - A)^-1 B + D for each frequency: shape (n, outputs, inputs)."""
    eye = np.eye(lin.A.shape[0])
    return np.array([lin.C @ np.linalg.solve(2j * math.pi * f * eye - lin.A, lin.B) + lin.D
                     for f in np.asarray(frequency_hz, dtype=float)])


def plot(survey: ModeSurvey, lin: LinearModel, path: Path, ctrl_dt: float) -> Path:
    """Modes along ``survey``'s trajectory (left) and the Bode plot of u_j -> q_j at ``lin``'s pose (right), PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(N_MODES):
        c = colors[j % len(colors)]
        axes[0, 0].plot(survey.phase, survey.undamped_hz[:, j], "--", color=c, lw=1)
        axes[0, 0].plot(survey.phase, survey.frequency_hz[:, j], ".-", color=c, ms=4, lw=1, label=f"joint {j + 1}")
        axes[1, 0].plot(survey.phase, survey.damping[:, j], ".-", color=c, ms=4, lw=1)
    axes[0, 0].set_ylabel("frequency [Hz]")
    axes[0, 0].set_title(f"{survey.scenario}, payload {survey.payload:g} N: as configured (solid), "
                         "friction and leakage off (dashed)", fontsize=9)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].set_ylabel("damping ratio (as configured)")
    axes[1, 0].set_xlabel("time over the reference period")
    f = np.logspace(-1, math.log10(0.5 / survey.physics_dt), 600)  # up to the physics step's Nyquist
    g = frequency_response(lin, f)
    for j in range(3):
        resp = g[:, j, j]
        axes[0, 1].loglog(f, np.abs(resp) / DEG, color=colors[j], label=f"u{j + 1} → θ{j + 1}")
        axes[1, 1].semilogx(f, np.degrees(np.unwrap(np.angle(resp))), color=colors[j])
    nyquist = 0.5 / ctrl_dt
    for ax in (axes[0, 1], axes[1, 1]):
        ax.axvline(nyquist, color="k", ls=":", lw=1)
    axes[0, 1].text(nyquist, axes[0, 1].get_ylim()[0], f" Nyquist of ctrl_dt = {ctrl_dt:g} s", fontsize=7,
                    rotation=90, va="bottom")
    axes[0, 1].set_ylabel("|θ/u| [deg/V]")
    axes[0, 1].legend(fontsize=8)
    axes[0, 1].set_title(f"pose {np.round(np.degrees(lin.pose), 1).tolist()} deg, payload {lin.payload:g} N",
                         fontsize=9)
    axes[1, 1].set_ylabel("phase [deg]")
    axes[1, 1].set_xlabel("frequency [Hz]")
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)
    return path
