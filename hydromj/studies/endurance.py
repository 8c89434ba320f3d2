"""Endurance: does a long run stay bounded?

A controller that tracks for 20 s can still drift over minutes: chamber pressure
levels that creep (nothing in the force loop holds the level of an unequal-area
cylinder), a linkage constraint that opens, adaptive weights or robust gains that
grow without bound. :func:`period_statistics` summarises a run period by period of
its (periodic) reference, and :func:`boundedness_problems` compares the last
periods with the early ones.
"""

from __future__ import annotations

import math

import numpy as np

from ..sim.simulator import RAD2DEG, RunResult
from ..controllers.nominal import NominalModel

#: Quantities of a controller's signals whose growth is checked (whatever of them a controller logs).
ADAPTIVE_SIGNALS = ("eta1", "eta2", "w1_norm", "w2_norm", "d1_hat", "d2_hat")


def period_statistics(result: RunResult, period: float) -> dict[str, np.ndarray]:
    """Per-period summaries (one row per whole period of the reference).

    Keys: ``rms_error_deg`` (P, 3); ``head_pressure_mean_bar``, ``rod_pressure_mean_bar`` (P, 3);
    ``pressure_max_bar`` (P, 3); ``linkage_gap_max_um`` (P,); and for each adaptive signal the
    controller logs, ``<name>_max_abs`` (P, 3).
    """
    t = result.time
    n_periods = int(math.floor((t[-1] + 1e-9) / period))
    index = np.minimum((t / period).astype(int), n_periods - 1)
    keep = t < n_periods * period
    stats: dict[str, list] = {}

    def add(key, values):
        stats.setdefault(key, []).append(values)

    err = result.error * RAD2DEG
    for k in range(n_periods):
        sel = keep & (index == k)
        add("rms_error_deg", np.sqrt(np.mean(err[sel] ** 2, axis=0)))
        add("head_pressure_mean_bar", result.head_pressure[sel].mean(axis=0) / 1e5)
        add("rod_pressure_mean_bar", result.rod_pressure[sel].mean(axis=0) / 1e5)
        add("pressure_max_bar", np.maximum(result.head_pressure[sel], result.rod_pressure[sel]).max(axis=0) / 1e5)
        add("linkage_gap_max_um", result.linkage_gap[sel].max() * 1e6)
        for name in ADAPTIVE_SIGNALS:
            if name in result.signals:
                add(f"{name}_max_abs", np.abs(result.signals[name][sel]).max(axis=0))
    return {k: np.asarray(v) for k, v in stats.items()}


def boundedness_problems(stats: dict[str, np.ndarray], growth: float = 1.5, pressure_drift_bar: float = 5.0,
                         gap_limit_um: float = 10.0) -> list[str]:
    """What grew or drifted: the last quarter of the periods against the second quarter.

    The first quarter is left out (the start-up transient and the adaptation's
    learning phase). A quantity passes when its maximum over the last quarter is
    at most ``growth`` times its maximum over the second quarter (plus a small
    absolute floor), mean pressures move by at most ``pressure_drift_bar``, and the
    linkage gap stays under ``gap_limit_um``.
    """
    n = len(stats["rms_error_deg"])
    if n < 4:
        raise ValueError(f"need at least 4 whole periods, got {n}")
    early = slice(n // 4, n // 2)
    late = slice(n - n // 4, n)
    problems = []
    for key, values in stats.items():
        values = np.atleast_2d(values.T).T if values.ndim == 1 else values
        if key.endswith("_mean_bar"):
            drift = np.abs(values[late].mean(axis=0) - values[early].mean(axis=0))
            for j in np.flatnonzero(drift > pressure_drift_bar):
                problems.append(f"{key} of joint {j + 1} drifted {drift[j]:.2f} bar")
            continue
        if key == "linkage_gap_max_um":
            if values.max() > gap_limit_um:
                problems.append(f"linkage gap reached {values.max():.2f} um")
            continue
        floor = 1e-6 if key.endswith("_max_abs") else 1e-4
        before, after = values[early].max(axis=0), values[late].max(axis=0)
        for j in np.flatnonzero(after > growth * before + floor):
            problems.append(f"{key} of joint {j + 1} grew from {before[j]:.4g} to {after[j]:.4g}")
    return problems


def run(controller: str, duration: float = 600.0, payload: float = 20.0, ctrl_dt: float = 0.01,
        seed: int = 0, progress=None, config=None, gains=None) -> RunResult:
    """A long run of ``controller`` on the Section 4.2 trajectory (period 2π / 0.628 rad/s, 10.005 s) with a constant payload.

    ``config``: the plant configuration (Table 1 by default; its control period is replaced by ``ctrl_dt``);
    ``gains``: the controller's gains over its preset (a config file's ``[controller.<name>]``).
    """
    from ..controllers import make_controller
    from ..params import plant_config
    from ..scenarios import get_scenario
    from ..sim.simulator import simulate

    cfg = plant_config(config).replace(**{"sim.ctrl_dt": ctrl_dt})
    ctrl = make_controller(controller, NominalModel.from_config(cfg), ctrl_dt, **(gains or {}))
    return simulate(ctrl, get_scenario("exp"), cfg, duration=duration, payload_schedule=((0.0, payload),),
                    seed=seed, progress=progress)


def reference_period(scenario_name: str = "exp") -> float:
    from ..scenarios import get_scenario

    return 2.0 * math.pi / get_scenario(scenario_name).reference.omega


