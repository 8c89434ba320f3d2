"""PID on the joint errors with Table 2's gains (error in rad, output in V)."""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from .base import X_Q, X_QD, X_QDR, X_QR, KernelController

KERNEL_PID = 1
# gains: kp, ki, kd (three each), dt
G_KP, G_KI, G_KD, G_DT = 0, 3, 6, 9


@kernel
def pid_step(g, s, w, x, u, sig):
    """u = Kp e + Ki int(e) + Kd de; then int(e) += e dt. ``s`` and ``sig`` hold the integral."""
    dt = g[G_DT]
    for j in range(3):
        error = x[X_QR + j] - x[X_Q + j]
        derror = x[X_QDR + j] - x[X_QD + j]
        u[j] = g[G_KP + j] * error + g[G_KI + j] * s[j] + g[G_KD + j] * derror
        s[j] = s[j] + error * dt
        sig[j] = s[j]


class PID(KernelController):
    """u = Kp e + Ki int(e) + Kd de/dt with e = q_d - q.

    The derivative uses the encoder velocity (de/dt = qd_d - qd), so no numerical
    differentiation; the integral is a forward-Euler sum at the control period.
    Gains are read at :meth:`reset`.
    """

    name = "pid"
    PRESETS = {
        "paper": {"kp": (60.0, 24.0, 15.0), "ki": (32.0, 10.0, 8.0), "kd": (0.4, 0.2, 0.1)},
    }
    # PID is the paper's baseline and keeps Table 2's gains at both rates; the rate-named
    # presets exist so that ``--preset tuned-10ms --ctrl all`` is valid for all three.
    PRESETS["tuned-1e-4"] = PRESETS["paper"]
    PRESETS["tuned-10ms"] = PRESETS["paper"]

    KERNEL_ID = KERNEL_PID
    KERNEL = pid_step
    SIGNALS = (("integral", 3),)

    def reset(self) -> None:
        p = self.params
        self._init_buffers()
        self._g = np.concatenate([np.broadcast_to(np.asarray(p[k], dtype=float), (3,)) for k in ("kp", "ki", "kd")]
                                 + [np.array([self.dt])])
        self._s = np.zeros(3)
        self._w = np.zeros(1)
        self.integral = self._s[0:3]  # a live view
        self._sig[:] = self._s
