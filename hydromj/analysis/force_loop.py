"""The paper's torque loop (eq 21) sampled with a zero-order hold: can its K2 be stable at a control period?

The fast part of BSMC's second step is the force loop: u = F2^-1 (... - K2 s2 ...) with x3 = A1 P1 - A2 P2.
Where the chambers hold their oil over a period, x3 integrates the valve flow (dx3/dt = F2 u + ...), so one
ZOH period maps the force error by e3(k+1) = (1 - K2 Ts) e3(k): stable only for K2 Ts < 2. With Section 4.2's
K2 = (1e3, 1e3, 5e4) 1/s at the rig's Ts = 10 ms that is (-9, -9, -499). :func:`sampled_force_loop` checks it
on the plant's own linearisation (:func:`hydromj.linearize`, coupling, leakage, friction and spool as
configured): it closes u = -K2 (C_f B)^-1 C_f dx (the loop's K2 term, with the plant's own valve gain C_f B
for F2) around the ZOH model at ``ts`` and returns the closed loop's spectral radius.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from ..params import PlantConfig, plant_config
from .linearize import linearize

__all__ = ["sampled_force_loop", "RIG_CANDIDATES", "rig_candidates", "print_rig_candidates"]


def _zoh(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a * ts, b * ts
    e = expm(big)
    return e[:n, :n], e[:n, n:]


def sampled_force_loop(config: PlantConfig | None, pose, k2, ts: float, payload: float = 0.0) -> dict:
    """The force loop u = -K2 F2^-1 e3 on the plant linearised at ``pose``, held over ``ts`` (ZOH).

    Returns ``{"radius": spectral radius of the sampled closed loop (> 1: unstable),
    "scalar": 1 - K2 ts per joint (the integrator estimate), "valve_gain": diag of C_f B}``.
    """
    config = plant_config(config)
    lin = linearize(config, pose, payload=payload)
    n = lin.A.shape[0]
    h = config.hydraulics
    cf = np.zeros((3, n))
    for j in range(3):  # x3 = A1 P1 - A2 P2: states 6-8 head, 9-11 rod pressures
        cf[j, 6 + j] = h.head_area[j]
        cf[j, 9 + j] = -h.rod_area[j]
    f2 = cf @ lin.B                                  # d(x3)/dt per volt: the plant's own F2 (3x3, ~diagonal)
    gain = np.diag(np.asarray(k2, dtype=float)) @ np.linalg.inv(f2) @ cf
    ad, bd = _zoh(lin.A, lin.B, ts)
    radius = float(np.max(np.abs(np.linalg.eigvals(ad - bd @ gain))))
    return {"radius": radius, "scalar": 1.0 - np.asarray(k2, dtype=float) * ts, "valve_gain": np.diag(f2)}


#: What the rig may have had that the plant has not, each as the plant options that express it
#: (docs/paper-notes.md, "Section 4.2's gains at the rig's 10 ms").
RIG_CANDIDATES = {
    "as configured": {},
    "spool lag 50 Hz": {"hydraulics.spool_bandwidth": 50.0},
    "spool lag 10 Hz": {"hydraulics.spool_bandwidth": 10.0},
    "valve limit 10 V": {"hydraulics.valve_limit": 10.0},
    "spool 10 Hz + limit 10 V": {"hydraulics.spool_bandwidth": 10.0, "hydraulics.valve_limit": 10.0},
    "nominal valve gain 5x/5x/250x": {"mismatch.flow_gain_scale": (5.0, 5.0, 250.0)},
    "nominal valve gain 10x/10x/500x": {"mismatch.flow_gain_scale": (10.0, 10.0, 500.0)},
}


def rig_candidates(controllers=("bsmc", "absmc"), duration: float = 5.0, ctrl_dt: float = 0.01,
                   scenario: str = "exp", candidates: dict | None = None) -> list[dict]:
    """Run Section 4.2's gains (``paper-exp``) at ``ctrl_dt`` on each of ``candidates`` (default
    :data:`RIG_CANDIDATES`: name -> plant overrides); one row each."""
    from ..controllers import make_controller
    from ..controllers.nominal import NominalModel
    from ..scenarios import get_scenario
    from ..sim.simulator import simulate

    rows = []
    for name in controllers:
        for case, overrides in (RIG_CANDIDATES if candidates is None else candidates).items():
            cfg = PlantConfig().replace(**{"sim.ctrl_dt": ctrl_dt, **overrides})
            controller = make_controller(name, NominalModel.from_config(cfg), ctrl_dt, preset="paper-exp")
            r = simulate(controller, get_scenario(scenario), cfg, duration=duration)
            m = r.metrics()
            rows.append({"label": r.label, "case": case, "status": r.status, "message": r.message,
                         "rms_error_after_1s_deg": m["rms_error_after_1s_deg"], "peak_command_V": m["peak_command_V"]})
    return rows


def print_rig_candidates(**kw) -> None:
    """:func:`rig_candidates` as a table (``python -c "from hydromj.analysis.force_loop import print_rig_candidates;
    print_rig_candidates()"``)."""
    for row in rig_candidates(**kw):
        rms = "/".join(f"{v:.3g}" for v in row["rms_error_after_1s_deg"])
        print(f"{row['label']:<56} {row['case']:<32} {row['status']:<14} RMS>1s {rms} deg  {row['message'][:60]}")
