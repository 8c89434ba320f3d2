"""The simulator wires a controller to the plant and logs the run.

The controller runs every ``ctrl_dt`` (10 ms by default, the rig's rate); the
physics runs at ``physics_dt`` (1e-4 s) in between, with the valve command held.
Every control instant is logged. A run whose state turns non-finite or leaves
its physical range stops with a message naming the time and the joint; what it
had logged is kept.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np

from . import hydraulics
from .controllers.base import Controller
from .measurements import Reference
from .nominal import NominalModel, cylinder_jacobian
from .params import PlantConfig, to_dict
from .plant import Plant
from .scenarios import Scenario
from .sensors import Sensors

RAD2DEG = 180.0 / math.pi
#: Above this |joint velocity| (rad/s) the run is called diverged; the paper's peak is 0.66.
VELOCITY_LIMIT = 20.0
#: Above this linkage-pin gap (m) the constraint has broken down.
GAP_LIMIT = 1e-3
SERIES_FILE = "series.npz"
METRICS_FILE = "metrics.json"


@dataclass
class RunResult:
    """Time series of one run at the control instants, plus its metadata.

    Arrays have one row per control instant k (time[k] = k*ctrl_dt): the true
    state at time[k] (what the sensors reported to the controller may differ,
    see ``config.sensors``) and the command computed from it. Units are SI.
    """

    controller: str
    scenario: str
    time: np.ndarray
    reference: np.ndarray        # q_d (n, 3), rad
    reference_velocity: np.ndarray
    position: np.ndarray         # q (n, 3), rad
    velocity: np.ndarray
    head_pressure: np.ndarray    # P1 (n, 3), Pa
    rod_pressure: np.ndarray     # P2 (n, 3), Pa
    actuator_force: np.ndarray   # A1 P1 - A2 P2 (n, 3): N m, N m, N
    torque: np.ndarray           # J F (n, 3), N m
    command: np.ndarray          # valve voltage the controller asked for (n, 3), V
    payload: np.ndarray          # (n,), N
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # controller internals
    status: str = "ok"           # "ok" or "diverged"
    message: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    SERIES = ("time", "reference", "reference_velocity", "position", "velocity", "head_pressure",
              "rod_pressure", "actuator_force", "torque", "command", "payload")

    @property
    def error(self) -> np.ndarray:
        """Tracking error q - q_d (n, 3), rad."""
        return self.position - self.reference

    def metrics(self) -> dict[str, Any]:
        """Per-joint RMS error and max |error| after the first second (deg), RMS and peak command (V)."""
        e = self.error * RAD2DEG
        late = self.time >= 1.0
        if not late.any():
            late = np.ones_like(self.time, dtype=bool)
        cmd = self.command
        return {
            "rms_error_deg": np.sqrt(np.mean(e**2, axis=0)).tolist(),
            "max_error_after_1s_deg": np.max(np.abs(e[late]), axis=0).tolist(),
            "rms_command_V": np.sqrt(np.mean(cmd**2, axis=0)).tolist(),
            "peak_command_V": np.max(np.abs(cmd), axis=0).tolist(),
            "duration_s": float(self.time[-1]) if len(self.time) else 0.0,
        }

    # ------------------------------------------------------------------ persistence

    def save(self, folder: str | Path) -> Path:
        """Write ``series.npz`` (every array; controller signals as ``signal/<name>``) and ``metrics.json``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        arrays = {k: getattr(self, k) for k in self.SERIES}
        arrays.update({f"signal/{k}": v for k, v in self.signals.items()})
        np.savez_compressed(folder / SERIES_FILE, **arrays)
        doc = {"controller": self.controller, "scenario": self.scenario, "status": self.status,
               "message": self.message, "metrics": self.metrics(), "meta": self.meta}
        (folder / METRICS_FILE).write_text(json.dumps(doc, indent=2) + "\n")
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> "RunResult":
        """Read a run saved by :meth:`save`."""
        folder = Path(folder)
        doc = json.loads((folder / METRICS_FILE).read_text())
        with np.load(folder / SERIES_FILE) as z:
            arrays = {k: z[k] for k in cls.SERIES}
            signals = {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith("signal/")}
        return cls(doc["controller"], doc["scenario"], signals=signals, status=doc["status"],
                   message=doc["message"], meta=doc["meta"], **arrays)


class _Log:
    """Preallocated per-instant arrays."""

    def __init__(self, n: int):
        self.n = n
        self.k = 0
        self.arrays = {name: np.full((n,) if name in ("time", "payload") else (n, 3), np.nan)
                       for name in RunResult.SERIES}
        self.signals: dict[str, np.ndarray] = {}

    def record(self, **values) -> None:
        k = self.k
        for name, v in values.items():
            self.arrays[name][k] = v

    def record_signals(self, signals: dict[str, np.ndarray]) -> None:
        for name, v in signals.items():
            v = np.asarray(v, dtype=float)
            if name not in self.signals:
                self.signals[name] = np.full((self.n, *v.shape), np.nan)
            self.signals[name][self.k] = v

    def trimmed(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        k = self.k
        return ({n: a[:k] for n, a in self.arrays.items()}, {n: a[:k] for n, a in self.signals.items()})


def check_state(plant: Plant, t: float | None = None) -> str:
    """Empty when the plant's state is physical, else a message naming the time and the joint.

    ``t`` is the time the plant should be at (MuJoCo resets the time when it
    finds the simulation unstable).
    """
    t = plant.time if t is None else t
    dof = plant.unstable_dof()
    if dof is not None:
        return f"MuJoCo found the simulation unstable by t = {t:.4f} s (joint {plant.joint_of_dof(dof)})"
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


class _StateWatch:
    """A cheap, conservative form of :func:`check_state` for every control instant.

    When :meth:`ok` is true, ``check_state`` would return ""; when it is false the
    caller asks ``check_state`` itself (which may still pass), so a run stops at
    the same instant with the same message as with ``check_state`` alone. Plain
    float reads, no array temporaries: about 1.5 us instead of about 15.
    """

    _WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                 mujoco.mjtWarning.mjWARN_BADQPOS)

    def __init__(self, plant: Plant):
        d = plant.data
        self.qpos, self.qvel, self.userdata, self.site_xpos = d.qpos, d.qvel, d.userdata, d.site_xpos
        self.warnings = [d.warning[int(w)] for w in self._WARNINGS]  # live views into mjData
        self.jq, self.jv = [int(i) for i in plant._jq], [int(i) for i in plant._jv]
        self.sites = int(plant._rod_end), int(plant._rod_anchor)
        self.relief = plant.config.hydraulics.relief_pressure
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
        for i in range(6):
            if not abs(ud[i]) <= relief:
                return False
        a, b = self.site_xpos[self.sites[0]].tolist(), self.site_xpos[self.sites[1]].tolist()
        dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
        return dx * dx + dy * dy + dz * dz <= self.gap2


def _forces_and_torques(position: np.ndarray, p_head: np.ndarray, p_rod: np.ndarray,
                        config: PlantConfig) -> tuple[np.ndarray, np.ndarray]:
    """Plant.actuator_forces and Plant.joint_torques for logged rows, with the same float operations."""
    force = hydraulics.actuator_forces(p_head, p_rod, config.hydraulics)
    torque = force.copy()
    d1, d2 = config.arm.d1, config.arm.d2
    torque[:, 2] = [cylinder_jacobian(q3, d1, d2) * f3 for q3, f3 in zip(position[:, 2].tolist(), force[:, 2].tolist())]
    return force, torque


def simulate(controller: Controller, scenario: Scenario, config: PlantConfig | None = None,
             duration: float | None = None, payload_schedule=None, plant: Plant | None = None,
             progress: Callable[[int, int], None] | None = None, seed: int = 0) -> RunResult:
    """Run ``controller`` on ``scenario`` and return the logged result.

    Parameters
    ----------
    controller:
        Built for ``config.sim.ctrl_dt`` (its ``dt`` must equal it).
    scenario:
        Reference trajectory and default payload schedule and duration.
    config:
        Plant parameters; the scenario's payload schedule is used unless
        ``payload_schedule`` or a schedule/newtons in ``config.payload`` is given
        (``payload_schedule`` wins, then config, then the scenario).
    plant:
        A plant to reuse (built from the same ``config``); its payload follows the schedule.
    progress:
        Called as ``progress(done, total)`` every control instant.
    seed:
        Seeds every random source of the run (recorded in the result).
    """
    config = config or PlantConfig()
    if payload_schedule is None:
        if config.payload.schedule or config.payload.newtons > 0:
            payload_schedule = config.payload.schedule or ((0.0, config.payload.newtons),)
        else:
            payload_schedule = scenario.payload_schedule
    config = dataclasses.replace(config, payload=dataclasses.replace(
        config.payload, schedule=tuple(tuple(p) for p in payload_schedule)))
    duration = scenario.duration if duration is None else float(duration)
    ctrl_dt = config.sim.ctrl_dt
    if abs(controller.dt - ctrl_dt) > 1e-12:
        raise ValueError(f"controller dt {controller.dt} differs from sim.ctrl_dt {ctrl_dt}")
    substeps = int(round(ctrl_dt / config.sim.physics_dt))
    n = int(math.floor(duration / ctrl_dt + 1e-9)) + 1

    if plant is None:
        plant = Plant(config)
    ref0 = scenario.reference(0.0)
    payload = config.payload.at(0.0)
    plant.reset(ref0.position, payload=payload)  # at rest at the reference's start, pressures holding it
    controller.reset()
    sensors = Sensors(config.sensors, np.random.default_rng(seed))
    log = _Log(n)
    status, message = "ok", ""
    # the per-instant loop runs up to once per physics step: array references, a cheap state
    # check and forces/torques computed after the loop keep its overhead small
    a = log.arrays
    a_time, a_ref, a_refv, a_pos, a_vel = a["time"], a["reference"], a["reference_velocity"], a["position"], a["velocity"]
    a_p1, a_p2, a_cmd, a_load = a["head_pressure"], a["rod_pressure"], a["command"], a["payload"]
    watch = _StateWatch(plant)
    read = sensors.read
    for k in range(n):
        t = k * ctrl_dt
        new_payload = config.payload.at(t)
        if new_payload != payload:
            plant.set_payload(new_payload)
            payload = new_payload
        meas = plant.measurements()
        ref: Reference = scenario.reference(t)
        u = np.asarray(controller.step(t, ref, read(meas)), dtype=float)
        a_time[k] = t
        a_ref[k] = ref.position
        a_refv[k] = ref.velocity
        a_pos[k] = meas.joint_positions
        a_vel[k] = meas.joint_velocities
        a_p1[k] = meas.head_pressures
        a_p2[k] = meas.rod_pressures
        a_cmd[k] = u
        a_load[k] = payload
        log.record_signals(controller.signals())
        log.k += 1
        if progress is not None:
            progress(k + 1, n)
        if not math.isfinite(u.sum()) and not np.all(np.isfinite(u)):
            bad = int(np.flatnonzero(~np.isfinite(u))[0])
            status, message = "diverged", f"controller returned a non-finite command at t = {t:.4f} s (joint {bad + 1})"
            break
        if k == n - 1:
            break
        plant.set_valve_commands(u)
        plant.step(substeps)
        message = "" if watch.ok() else check_state(plant, t + ctrl_dt)
        if message:
            status = "diverged"
            break
    k = log.k
    a["actuator_force"][:k], a["torque"][:k] = _forces_and_torques(a_pos[:k], a_p1[:k], a_p2[:k], config)
    arrays, signals = log.trimmed()
    meta = {"ctrl_dt": ctrl_dt, "physics_dt": config.sim.physics_dt, "duration": duration, "seed": seed,
            "preset": getattr(controller, "preset", None), "engine": plant.engine,
            "payload_schedule": [list(p) for p in payload_schedule], "config": to_dict(config)}
    return RunResult(controller.name, scenario.name, signals=signals, status=status, message=message,
                     meta=meta, **arrays)


def nominal_for(config: PlantConfig) -> NominalModel:
    """The nominal model a controller gets for a plant built from ``config``."""
    return NominalModel.from_config(config)
