"""When a run has stopped being physical: the simulator's divergence checks.

:func:`check_state` names the time and the joint; :class:`StateWatch` is its cheap pre-check for every
control instant (the compiled loop runs the same pre-check in numba and defers to :func:`check_state`
for the message).
"""

from __future__ import annotations

import math

import mujoco

from ..physics.callback import UD_HEAD, UD_ROD
from ..physics.plant import Plant

__all__ = ["check_state", "StateWatch", "VELOCITY_LIMIT", "GAP_LIMIT"]

#: Above this |joint velocity| (rad/s) the run is called diverged; the paper's peak is 0.66.
VELOCITY_LIMIT = 20.0
#: Above this linkage-pin gap (m) the constraint has broken down.
GAP_LIMIT = 1e-3


def check_state(plant: Plant, t: float | None = None) -> str:
    """Empty when the plant's state is physical, else a message naming the time and the joint.

    ``t`` is the time the plant should be at (MuJoCo resets the time when it
    finds the simulation unstable).
    """
    t = plant.time if t is None else t
    dof = plant.unstable_dof()
    if dof is not None:
        return f"MuJoCo found the simulation unstable by t = {t:.4f} s (joint {plant.joint_of_dof(dof)})"
    joint = plant.bad_control_joint()
    if joint is not None:  # MuJoCo zeroes a huge actuator force and goes on: the run is not the plant's
        return (f"MuJoCo found the simulation unstable (a non-finite or huge actuator force, ignored by "
                f"MuJoCo) by t = {t:.4f} s (joint {joint})")
    cfg = plant.config.hydraulics
    q, qd = plant.joint_positions, plant.joint_velocities
    p1, p2 = plant.head_pressures, plant.rod_pressures
    for j in range(3):
        if not all(math.isfinite(v) for v in (q[j], qd[j], p1[j], p2[j])):
            return f"state became non-finite at t = {t:.4f} s (joint {j + 1})"
    for j in range(3):
        if max(p1[j], p2[j]) > cfg.relief_pressure:
            return (f"chamber pressure {max(p1[j], p2[j]) / 1e5:.1f} bar above the relief limit "
                    f"{cfg.relief_pressure / 1e5:.0f} bar at t = {t:.4f} s (joint {j + 1})")
        if abs(qd[j]) > VELOCITY_LIMIT:
            return f"velocity {qd[j]:.1f} rad/s beyond {VELOCITY_LIMIT} rad/s at t = {t:.4f} s (joint {j + 1})"
    if plant.linkage_gap > GAP_LIMIT:
        return f"linkage pin opened {plant.linkage_gap * 1e3:.2f} mm at t = {t:.4f} s (joint 3)"
    return ""


class StateWatch:
    """A cheap, conservative form of :func:`check_state` for every control instant.

    When :meth:`ok` is true, ``check_state`` would return ""; when it is false the
    caller asks ``check_state`` itself (which may still pass), so a run stops at
    the same instant with the same message as with ``check_state`` alone. Plain
    float reads, no array temporaries: about 1.5 us instead of about 15.
    """

    _WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                 mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADCTRL)

    def __init__(self, plant: Plant):
        d = plant.data
        self.qpos, self.qvel, self.userdata, self.site_xpos = d.qpos, d.qvel, d.userdata, d.site_xpos
        self.warnings = [d.warning[int(w)] for w in self._WARNINGS]  # live views into mjData
        self.jq, self.jv = [int(i) for i in plant._jq], [int(i) for i in plant._jv]
        self.sites = int(plant._rod_end), int(plant._rod_anchor)
        self.relief = plant.config.hydraulics.relief_pressure
        self.chambers = [*range(UD_HEAD.start, UD_HEAD.stop), *range(UD_ROD.start, UD_ROD.stop)]
        self.gap2 = (GAP_LIMIT * (1.0 - 1e-9)) ** 2  # margin for norm()'s rounding

    def ok(self) -> bool:
        for w in self.warnings:
            if w.number:
                return False
        q, qd, ud = self.qpos.tolist(), self.qvel.tolist(), self.userdata.tolist()
        for i in self.jq:
            if not abs(q[i]) < math.inf:
                return False
        for i in self.jv:
            if not abs(qd[i]) <= VELOCITY_LIMIT:
                return False
        relief = self.relief
        for i in self.chambers:
            if not abs(ud[i]) <= relief:
                return False
        a, b = self.site_xpos[self.sites[0]].tolist(), self.site_xpos[self.sites[1]].tolist()
        dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
        return dx * dx + dy * dy + dz * dz <= self.gap2

