"""PID on the joint errors: Table 2's gains (``paper``) and a tuned baseline with flow feed-forward.

    u = u_ff + Kp e + Ki int(e) + Kd de,   e = q_d - q (rad), u in V, limited to +-u_max

``paper`` is Table 2 verbatim (no feed-forward, no limit). The tuned presets are
the fair classical baseline (docs/paper-notes.md has the procedure): the valve
command that gives the reference velocity through the nominal flow gain,

    u_ff = -F1 qd_d / F2(sign of qd_d)     (eq 9 solved for u at zero force rate)

plus PI gains of the order of BSMC's sampled position loop, with conditional
integration (the integral holds while the command is at the limit and the error
would push it further), so it does not wind up.

The derivative uses the encoder velocity (de/dt = qd_d - qd), so no numerical
differentiation; the integral is a forward-Euler sum at the control period.
Gains are read at :meth:`reset`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .nominal import C_KQ1, C_KQ2, C_PR, C_PS, N_CONSTANTS, N_TERMS, T_F1, T_K1, T_K2, nominal_terms_into, valve_gain
from .base import FAST_DT, X, KernelController, command_limit
from .bsmc import ESTIMATOR, lowpass_gain, scheduling_pressures
from ..layout import Layout

KERNEL_PID = 1
GAINS = Layout("PidGains", [("kp", 3), ("ki", 3), ("kd", 3), ("u_max", 3), ("feedforward", 1), ("dt", 1),
                            ("nominal", N_CONSTANTS), ("f2_pressure_gain", 3)])
STATE = Layout("PidState", [("integral", 3), ("p_head_lp", 3), ("p_rod_lp", 3), ("started", 1)])
WORK = Layout("PidWork", [("terms", N_TERMS)])
SIGNALS = (("integral", 3), ("feedforward", 3))
SIG = Layout("PidSignals", SIGNALS)
G, S, Y = GAINS.at, STATE.at, SIG.at


@kernel
def pid_step(g, s, w, x, u, sig):
    """u = sat(u_ff + Kp e + Ki int(e) + Kd de); then int(e) += e dt unless that winds up against the limit."""
    dt = g[G.dt]
    ff = g[G.feedforward] != 0.0
    if ff:
        nominal_terms_into(x[X.q], x[X.q + 1], x[X.q + 2], x[X.qd], x[X.qd + 1], x[X.qd + 2],
                           g[G.nominal:G.nominal + N_CONSTANTS], w)
    c = g[G.nominal:G.nominal + N_CONSTANTS]
    for j in range(3):
        error = x[X.q_ref + j] - x[X.q + j]
        derror = x[X.qd_ref + j] - x[X.qd + j]
        u_ff = 0.0
        if ff:
            v = -w[T_F1 + j] * x[X.qd_ref + j]
            p1, p2 = scheduling_pressures(g[G.f2_pressure_gain + j], s, S.p_head_lp + j, S.p_rod_lp + j,
                                          x[X.p_head + j], x[X.p_rod + j], s[S.started] == 0.0)
            u_ff = v / valve_gain(w[T_K1 + j], w[T_K2 + j], c[C_KQ1 + j], c[C_KQ2 + j], p1, p2, c[C_PS], c[C_PR],
                                  v >= 0.0)
        cmd = u_ff + g[G.kp + j] * error + g[G.ki + j] * s[S.integral + j] + g[G.kd + j] * derror
        limit = g[G.u_max + j]
        pushing = False
        if cmd > limit:
            cmd = limit
            pushing = error > 0.0
        elif cmd < -limit:
            cmd = -limit
            pushing = error < 0.0
        u[j] = cmd
        if not pushing:
            s[S.integral + j] = s[S.integral + j] + error * dt
        sig[Y.integral + j] = s[S.integral + j]
        sig[Y.feedforward + j] = u_ff
    s[S.started] = 1.0


#: Table 2, PID, verbatim.
PAPER_PID = {"kp": (60.0, 24.0, 15.0), "ki": (32.0, 10.0, 8.0), "kd": (0.4, 0.2, 0.1),
             "u_max": math.inf, "feedforward": 0.0, "f2_pressure_hz": 0.0}
#: The fair baseline (docs/paper-notes.md): flow feed-forward, Kp of the order of BSMC's equivalent position
#: gain lam1 |F1| / F2 (about 900 and 22 V/rad at mid pressures) where the robustness matrix passes, Ki = 5 Kp
#: (the integral's zero at 5 rad/s, below the 30-60 rad/s crossover), no Kd. The same gains at 1e-4 s.
TUNED_10MS_PID = {"kp": (600.0, 600.0, 22.0), "ki": (3000.0, 3000.0, 110.0), "kd": (0.0, 0.0, 0.0),
                  "u_max": math.inf, "feedforward": 1.0, "f2_pressure_hz": 0.0, **ESTIMATOR}
#: At one update per physics step the flow feed-forward's F2 is scheduled on pressures low-passed at 5 Hz:
#: at the raw ones it feeds the oil column's oscillation back into the valve (joint 1 burst on a leak-free plant).
TUNED_1E4_PID = dict(TUNED_10MS_PID, f2_pressure_hz=5.0)
#: PID with BSMC's own gains (``tuned-10ms``) as a PID sees them: BSMC's command is the flow of
#: x2s = qd_d - lam1 e - lam_i z1 through |F1|/F2, so Kp = lam1 |F1|/F2, Ki = lam_i |F1|/F2 (+ ki_valve on
#: joint 3), with |F1|/F2 = 31.5, 31.5, 0.426 V s/rad at the home pose (0, 0.3, 0.8) and mid-supply chamber
#: pressures. Beside the tuned PID it shows what the sliding-mode structure adds over its own gains.
BSMC_EQUIVALENT_PID = dict(TUNED_10MS_PID, kp=(946.0, 946.0, 25.6), ki=(9460.0, 9460.0, 110.0))


class PID(KernelController):
    """u = u_ff + Kp e + Ki int(e) + Kd de/dt with e = q_d - q (module docstring)."""

    name = "pid"
    TITLE = "PID"
    PRESETS = {"tuned-10ms": TUNED_10MS_PID, "tuned-1e-4": TUNED_1E4_PID, "paper": PAPER_PID,
               "bsmc-equivalent": BSMC_EQUIVALENT_PID}
    FORMS = {"paper": "Table 2 gains", "tuned-10ms": "retuned baseline: flow feed-forward",
             "tuned-1e-4": "retuned baseline: flow feed-forward, F2 from 5 Hz-filtered pressures",
             "bsmc-equivalent": "BSMC's equivalent gains, flow feed-forward"}

    KERNEL_ID = KERNEL_PID
    KERNEL = pid_step
    SIGNALS = SIGNALS
    SIGNAL_UNITS = {"integral": "rad s", "feedforward": "V"}  # the integral of the position error

    @classmethod
    def default_preset(cls, dt: float) -> str:
        return "tuned-1e-4" if dt < FAST_DT else "tuned-10ms"

    def reset(self) -> None:
        p = self.params
        self._init_buffers()
        values = {k: np.broadcast_to(np.asarray(p[k], dtype=float), (3,)) for k in ("kp", "ki", "kd")}
        values["u_max"] = command_limit(p["u_max"], self.nominal)
        self._g = GAINS.pack(values, feedforward=float(p["feedforward"]), dt=self.dt, nominal=self.nominal.consts,
                             f2_pressure_gain=lowpass_gain(p["f2_pressure_hz"], self.dt))
        self._s = np.zeros(STATE.size)
        self._w = np.zeros(WORK.size)
        self.integral = STATE.view(self._s, "integral")  # a live view
