"""PID on the joint errors with Table 2's gains (error in rad, output in V)."""

from __future__ import annotations

import numpy as np

from .base import Controller


class PID(Controller):
    """u = Kp e + Ki int(e) + Kd de/dt with e = q_d - q.

    The derivative uses the encoder velocity (de/dt = qd_d - qd), so no numerical
    differentiation; the integral is a forward-Euler sum at the control period.
    """

    name = "pid"
    PRESETS = {
        "paper": {"kp": (60.0, 24.0, 15.0), "ki": (32.0, 10.0, 8.0), "kd": (0.4, 0.2, 0.1)},
    }
    # PID is the paper's baseline and keeps Table 2's gains at both rates; the rate-named
    # presets exist so that ``--preset tuned-10ms --ctrl all`` is valid for all three.
    PRESETS["tuned-1e-4"] = PRESETS["paper"]
    PRESETS["tuned-10ms"] = PRESETS["paper"]

    def reset(self) -> None:
        self.integral = np.zeros(3)

    def step(self, t, reference, measurements):
        p = self.params
        error = reference.position - measurements.joint_positions
        derror = reference.velocity - measurements.joint_velocities
        u = p["kp"] * error + p["ki"] * self.integral + p["kd"] * derror
        self.integral = self.integral + error * self.dt
        return u

    def signals(self):
        return {"integral": self.integral.copy()}
