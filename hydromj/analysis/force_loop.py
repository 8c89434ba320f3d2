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

from ..params import PlantConfig
from .linearize import linearize

__all__ = ["sampled_force_loop"]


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
    config = config or PlantConfig()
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
