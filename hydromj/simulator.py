"""The simulator wires a controller to the plant and logs the run.

The controller runs every ``ctrl_dt`` (10 ms by default, the rig's rate); the
physics runs at ``physics_dt`` (1e-4 s) in between, with the valve command held.
Every control instant is logged. A run whose state turns non-finite or leaves
its physical range stops with a message naming the time and the joint; what it
had logged is kept.

Two loops run a simulation and log the same numbers bit for bit. The compiled
loop (:func:`_run_instants`, a numba kernel that calls the controller's kernel,
libmujoco's ``mj_step`` and the native hydraulics callback through symbols
bound with ``llvmlite.binding.add_symbol``, so numba's disk cache stays valid)
is used when the controller has a kernel (:func:`compiled_kernel`), the sensors
are ideal, the reference is a :class:`SinusoidReference` and the plant runs the
native engine; otherwise the Python loop. ``RunResult.meta["loop"]`` says which.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import mujoco
import numpy as np

from . import _jit, hydraulics
from . import plant as _plant
from .controllers import absmc as _absmc
from .controllers import bsmc as _bsmc
from .controllers import pid as _pid
from .controllers.base import Controller, compiled_kernel
from .measurements import Reference
from .metrics import TRACKING_LOST_DEG, run_metrics, status_for
from .nominal import cylinder_jacobian
from .params import PlantConfig, to_dict
from .plant import Plant
from .scenarios import Scenario, SinusoidReference
from .sensors import Sensors

RAD2DEG = 180.0 / math.pi
#: Above this |joint velocity| (rad/s) the run is called diverged; the paper's peak is 0.66.
VELOCITY_LIMIT = 20.0
#: Above this linkage-pin gap (m) the constraint has broken down.
GAP_LIMIT = 1e-3
SERIES_FILE = "series.npz"
METRICS_FILE = "metrics.json"


class ControllerError(RuntimeError):
    """A controller raised, or returned something other than three valve voltages (the message is one line)."""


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
    linkage_gap: np.ndarray | None = None  # (n,), m: rod end to its pin (NaN in runs saved without it)
    valve_opening: np.ndarray | None = None  # (n, 3), V: spool openings of the step that ended at time[k]
                                             # (the command after valve limit and spool lag; NaN if not saved)
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # controller internals
    status: str = "ok"           # "ok", "tracking lost" or "diverged" (hydromj.metrics)
    message: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    SERIES = ("time", "reference", "reference_velocity", "position", "velocity", "head_pressure",
              "rod_pressure", "actuator_force", "torque", "command", "payload", "linkage_gap", "valve_opening")
    SCALAR_SERIES = ("time", "payload", "linkage_gap")

    def __post_init__(self):
        if self.linkage_gap is None:
            self.linkage_gap = np.full(len(self.time), np.nan)
        if self.valve_opening is None:
            self.valve_opening = np.full((len(self.time), 3), np.nan)

    @property
    def error(self) -> np.ndarray:
        """Tracking error q - q_d (n, 3), rad."""
        return self.position - self.reference

    def metrics(self) -> dict[str, Any]:
        """Per-joint figures of :mod:`hydromj.metrics`: RMS error after the first second (the headline),
        whole-run RMS, max |error| after 1 s (deg), chatter (command and torque increments, sign
        reversals) and command RMS and peaks (V)."""
        return run_metrics(self.time, self.error, self.command, self.torque)

    def to_pandas(self, wide: bool = False):
        """The run as a tidy ``pandas.DataFrame`` (time, joint, signal, value) or ``wide`` (see :mod:`hydromj.frames`)."""
        from .frames import to_pandas

        return to_pandas(self, wide=wide)

    def to_parquet(self, path: str | Path, wide: bool = False) -> Path:
        """Write :meth:`to_pandas` to a Parquet file readable by pandas or pyarrow alone (see :mod:`hydromj.frames`)."""
        from .frames import to_parquet

        return to_parquet(self, path, wide=wide)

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
            arrays = {k: z[k] for k in cls.SERIES if k in z.files}
            signals = {k.split("/", 1)[1]: z[k] for k in z.files if k.startswith("signal/")}
        return cls(doc["controller"], doc["scenario"], signals=signals, status=doc["status"],
                   message=doc["message"], meta=doc["meta"], **arrays)


def named_runs(results) -> list[tuple[str, RunResult]]:
    """(name, run) pairs from one RunResult, a mapping of them, or a sequence (named by controller)."""
    if isinstance(results, RunResult):
        return [(results.controller, results)]
    if isinstance(results, Mapping):
        return list(results.items())
    return [(r.controller, r) for r in results]


class _Log:
    """Preallocated per-instant arrays."""

    def __init__(self, n: int):
        self.n = n
        self.k = 0
        self.arrays = {name: np.full((n,) if name in RunResult.SCALAR_SERIES else (n, 3), np.nan)
                       for name in RunResult.SERIES}
        self.signals: dict[str, np.ndarray] = {}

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


@_jit.kernel
def _cylinder_torques(theta3, force3, d1, d2, out):
    """out[i] = J3(theta3[i]) force3[i], as Plant.joint_torques forms it."""
    for i in range(theta3.shape[0]):
        out[i] = cylinder_jacobian(theta3[i], d1, d2) * force3[i]


def _forces_and_torques(position: np.ndarray, p_head: np.ndarray, p_rod: np.ndarray,
                        config: PlantConfig) -> tuple[np.ndarray, np.ndarray]:
    """Plant.actuator_forces and Plant.joint_torques for logged rows, with the same float operations."""
    force = hydraulics.actuator_forces(p_head, p_rod, config.hydraulics)
    torque = force.copy()
    out = np.empty(len(force))
    _cylinder_torques(np.ascontiguousarray(position[:, 2]), np.ascontiguousarray(force[:, 2]),
                      float(config.arm.d1), float(config.arm.d2), out)
    torque[:, 2] = out
    return force, torque


# --------------------------------------------------------------------------- the compiled loop

MJ_STEP_SYMBOL = "hydromj_mj_step_v1"
CONTROL_SYMBOL = "hydromj_native_control_v1"
#: _run_instants' return codes: chunk done, run done, non-finite command, cheap state check failed
RUN_CHUNK, RUN_DONE, RUN_BAD_COMMAND, RUN_CHECK = 0, 1, 2, 3
#: Control instants per compiled call: about 1% of the run (progress is reported between calls).
CHUNKS = 100

if _jit.ENABLED:
    from numba import types as _nt

    _mj_step = _nt.ExternalFunction(MJ_STEP_SYMBOL, _nt.void(_nt.intp, _nt.intp))
    _hydraulics_control = _nt.ExternalFunction(CONTROL_SYMBOL, _nt.void(_nt.intp, _nt.intp))
else:  # never called: simulate uses the Python loop without numba
    _mj_step = _hydraulics_control = None


@_jit.kernel
def _controller_step(kind, g, s, w, x, u, sig):
    if kind == _pid.KERNEL_PID:
        _pid.pid_step(g, s, w, x, u, sig)
    elif kind == _bsmc.KERNEL_BSMC:
        _bsmc.bsmc_step(g, s, w, x, u, sig)
    else:
        _absmc.absmc_step(g, s, w, x, u, sig)


@_jit.kernel
def _run_instants(kind, g, s, w, x, u, sig, model, data, time, qpos, qvel, ud, site_xpos, warn, idx, lim,
                  k0, k1, n, ctrl_dt, substeps, payload, ref_pos, ref_vel, ref_acc,
                  o_time, o_pos, o_vel, o_p1, o_p2, o_cmd, o_load, o_gap, o_open, o_sig):
    """Control instants k0 <= k < k1 of the Python loop in :func:`simulate`, without Python.

    ``idx``: qpos and dof addresses of the joints (3 + 3), the two linkage sites, the
    userdata offsets of head and rod pressures, held valve commands and last update time,
    and the three warnings to watch. ``lim``: relief pressure, velocity limit, squared gap limit.
    Returns (instants logged so far, code): RUN_CHUNK at k1, RUN_DONE after logging the
    last instant, RUN_BAD_COMMAND or RUN_CHECK after logging and (for RUN_CHECK) stepping
    instant k - 1, where Python takes over.
    """
    ud_head, ud_rod, ud_valve, ud_last, ud_spool = idx[8], idx[9], idx[10], idx[11], idx[15]
    relief, vmax, gap2 = lim[0], lim[1], lim[2]
    nsig = sig.shape[0]
    for k in range(k0, k1):
        t = k * ctrl_dt
        # Plant.measurements: finish the pending pressure update (the step just taken, with the
        # command it ran under), so that the pressures are at time t like the positions
        if time[0] > ud[ud_last]:
            _hydraulics_control(model, data)
        for j in range(3):
            x[j] = qpos[idx[j]]
            x[3 + j] = qvel[idx[3 + j]]
            x[6 + j] = ud[ud_head + j]
            x[9 + j] = ud[ud_rod + j]
            x[12 + j] = ref_pos[k, j]
            x[15 + j] = ref_vel[k, j]
            x[18 + j] = ref_acc[k, j]
        _controller_step(kind, g, s, w, x, u, sig)
        o_time[k] = t
        o_load[k] = payload
        ga, gb = idx[6], idx[7]
        gx = site_xpos[ga, 0] - site_xpos[gb, 0]
        gy = site_xpos[ga, 1] - site_xpos[gb, 1]
        gz = site_xpos[ga, 2] - site_xpos[gb, 2]
        o_gap[k] = math.sqrt(gx * gx + gy * gy + gz * gz)  # Plant.linkage_gap's operations
        for j in range(3):
            o_pos[k, j] = x[j]
            o_vel[k, j] = x[3 + j]
            o_p1[k, j] = x[6 + j]
            o_p2[k, j] = x[9 + j]
            o_cmd[k, j] = u[j]
            o_open[k, j] = ud[ud_spool + j]  # Plant.valve_openings after the pending update
        for i in range(nsig):
            o_sig[k, i] = sig[i]
        for j in range(3):
            if not math.isfinite(u[j]):
                return k + 1, RUN_BAD_COMMAND
        if k == n - 1:
            return k + 1, RUN_DONE
        # Plant.set_valve_commands: hold the new command (no update is pending: see above)
        for j in range(3):
            ud[ud_valve + j] = u[j]
        for _ in range(substeps):
            _mj_step(model, data)
        # _StateWatch.ok
        ok = warn[idx[12]] == 0 and warn[idx[13]] == 0 and warn[idx[14]] == 0
        for j in range(3):
            ok = ok and abs(qpos[idx[j]]) < math.inf and abs(qvel[idx[3 + j]]) <= vmax
            ok = ok and abs(ud[ud_head + j]) <= relief and abs(ud[ud_rod + j]) <= relief
        a, b = idx[6], idx[7]
        dx = site_xpos[a, 0] - site_xpos[b, 0]
        dy = site_xpos[a, 1] - site_xpos[b, 1]
        dz = site_xpos[a, 2] - site_xpos[b, 2]
        if not (ok and dx * dx + dy * dy + dz * dz <= gap2):
            return k + 1, RUN_CHECK
    return k1, RUN_CHUNK


_SYMBOLS: dict[str, int] = {}


def _libmujoco_address(name: str) -> int:
    folder = Path(mujoco.__file__).resolve().parent
    libs = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib")) + sorted(folder.glob("mujoco*.dll"))
    if not libs:
        raise RuntimeError(f"libmujoco not found in {folder}")
    lib = ctypes.CDLL(str(libs[0]))
    return int(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value)


def _bind_symbols(control_address: int) -> None:
    """Bind the compiled loop's external symbols (once per process; the callback address is fixed)."""
    if _SYMBOLS.get(CONTROL_SYMBOL) == control_address and MJ_STEP_SYMBOL in _SYMBOLS:
        return
    if CONTROL_SYMBOL in _SYMBOLS:
        raise RuntimeError("the native callback moved since the compiled loop was bound")
    import llvmlite.binding as ll

    step = _libmujoco_address("mj_step")
    ll.add_symbol(MJ_STEP_SYMBOL, step)
    ll.add_symbol(CONTROL_SYMBOL, control_address)
    _SYMBOLS.update({MJ_STEP_SYMBOL: step, CONTROL_SYMBOL: control_address})


def compiled_loop_unavailable(controller: Controller, scenario: Scenario, config: PlantConfig,
                              plant: Plant) -> str:
    """Why :func:`simulate` would use the Python loop for this run ("" when it uses the compiled one)."""
    if not _jit.ENABLED:
        return f"numba unavailable ({_jit.IMPORT_ERROR})"
    if compiled_kernel(controller) is None:
        return f"controller '{controller.name}' has no kernel"
    if not Sensors(config.sensors, np.random.default_rng(0)).ideal:
        return "sensor models are on"
    if type(scenario.reference).__call__ is not SinusoidReference.__call__:
        return "reference is not a SinusoidReference"
    if plant.engine != "native" or getattr(plant, "_native", None) is None:
        return f"plant engine is '{plant.engine}'"
    return ""


class _CompiledRun:
    """The per-run arrays and addresses the compiled loop needs."""

    def __init__(self, controller: Controller, plant: Plant):
        from . import native

        self.kind = compiled_kernel(controller)
        self.arrays = controller.kernel_arrays()
        d, m = plant.data, plant.model
        _bind_symbols(int(native.load().address))
        off = native.struct_offsets(m, d)["time"]
        self.time = np.ctypeslib.as_array(ctypes.cast(d._address + off, ctypes.POINTER(ctypes.c_double)), shape=(1,))
        if self.time[0] != d.time:
            raise RuntimeError("mjData.time view does not match")
        w = d.warning.number  # a live int32 view of the warning counters
        if w.dtype != np.int32 or w.base is None:
            raise RuntimeError("mjData.warning counters are not a live int32 view")
        self.model, self.data = int(m._address), int(d._address)
        self.views = (d.qpos, d.qvel, d.userdata, d.site_xpos, w)
        watched = [int(x) for x in _StateWatch._WARNINGS]
        self.idx = np.array([*[int(i) for i in plant._jq], *[int(i) for i in plant._jv],
                             int(plant._rod_end), int(plant._rod_anchor),
                             _plant.UD_HEAD.start, _plant.UD_ROD.start, _plant.UD_VALVE.start, _plant.UD_LAST_TIME,
                             *watched, _plant.UD_SPOOL.start], dtype=np.int64)
        self.lim = np.array([plant.config.hydraulics.relief_pressure, VELOCITY_LIMIT,
                             (GAP_LIMIT * (1.0 - 1e-9)) ** 2])
        self.plant = plant
        # compile or load the loop now, running no instant, so that a failure leaves the Python loop
        one, row = np.zeros(1), np.zeros((1, 3))
        self.run(0, 0, 1, 1.0, 1, 0.0, (row, row, row), {k: (one if k in RunResult.SCALAR_SERIES else row)
                                                          for k in RunResult.SERIES},
                 np.zeros((1, max(1, self.arrays[5].size))))

    def run(self, k0, k1, n, ctrl_dt, substeps, payload, ref, log_arrays, sig_log):
        a = log_arrays
        self.plant._native.install()  # this mjData's row in the table, the cfunc as mjcb_control
        return _run_instants(self.kind, *self.arrays, self.model, self.data, self.time, *self.views, self.idx,
                             self.lim, k0, k1, n, ctrl_dt, substeps, float(payload), *ref,
                             a["time"], a["position"], a["velocity"], a["head_pressure"], a["rod_pressure"],
                             a["command"], a["payload"], a["linkage_gap"], a["valve_opening"], sig_log)


def _payload_change_instants(schedule, n: int, ctrl_dt: float) -> list[int]:
    """Control instants 0 < k < n at which ``schedule_value(schedule, k ctrl_dt)`` may change."""
    out = set()
    for t_i, _ in schedule:
        t_i = float(t_i)
        if not math.isfinite(t_i):
            continue
        k = min(max(math.ceil(t_i / ctrl_dt), 0), n)
        while k > 0 and (k - 1) * ctrl_dt >= t_i:
            k -= 1
        while k < n and k * ctrl_dt < t_i:
            k += 1
        if 0 < k < n:
            out.add(k)
    return sorted(out)


def _simulate_compiled(run, controller, scenario, config, plant, log, n, ctrl_dt, substeps, payload, progress):
    """The compiled loop's driver: segments at payload changes, chunks for progress. Returns (status, message)."""
    a = log.arrays
    t = (np.arange(n, dtype=np.int64) * ctrl_dt)[:, None]
    ref = scenario.reference(t)  # the scenario's own operations, broadcast over every instant
    a["reference"][:] = ref.position
    a["reference_velocity"][:] = ref.velocity
    ref_arrays = tuple(np.ascontiguousarray(np.broadcast_to(v, (n, 3)), dtype=np.float64)
                       for v in (ref.position, ref.velocity, ref.acceleration))
    names = controller.SIGNALS
    sig_log = np.full((n, sum(k for _, k in names)), np.nan)
    changes = _payload_change_instants(config.payload.schedule, n, ctrl_dt)
    chunk = max(1, -(-n // CHUNKS))
    status, message = "ok", ""
    k = 0
    while k < n:
        if changes and changes[0] == k:
            changes.pop(0)
            new_payload = config.payload.at(k * ctrl_dt)
            if new_payload != payload:
                plant.set_payload(new_payload)
                payload = new_payload
        stop = min(k + chunk, n, changes[0] if changes else n)
        k_next, code = run.run(k, stop, n, ctrl_dt, substeps, payload, ref_arrays, a, sig_log)
        log.k = k_next
        if progress is not None:
            progress(k_next, n)
        if code == RUN_DONE:
            break
        if code == RUN_BAD_COMMAND:
            t = (k_next - 1) * ctrl_dt
            u = a["command"][k_next - 1]
            bad = int(np.flatnonzero(~np.isfinite(u))[0])
            status, message = "diverged", f"controller returned a non-finite command at t = {t:.4f} s (joint {bad + 1})"
            break
        if code == RUN_CHECK:
            t = (k_next - 1) * ctrl_dt
            message = check_state(plant, t + ctrl_dt)
            if message:
                status = "diverged"
                break
        k = k_next
    controller._stepped = controller._stepped or log.k > 0  # as after step(): signals() reads the buffer
    i = 0
    for name, size in names:
        log.signals[name] = np.ascontiguousarray(sig_log[:, i:i + size])
        i += size
    return status, message


def _simulate_python(controller, scenario, config, plant, log, n, ctrl_dt, substeps, payload, progress, sensors):
    """The Python loop, one control instant at a time. Returns (status, message)."""
    status, message = "ok", ""
    # the per-instant loop runs up to once per physics step: array references, a cheap state
    # check and forces/torques computed after the loop keep its overhead small
    a = log.arrays
    a_time, a_ref, a_refv, a_pos, a_vel = a["time"], a["reference"], a["reference_velocity"], a["position"], a["velocity"]
    a_p1, a_p2, a_cmd, a_load = a["head_pressure"], a["rod_pressure"], a["command"], a["payload"]
    a_gap, a_open = a["linkage_gap"], a["valve_opening"]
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
        try:
            u = np.asarray(controller.step(t, ref, read(meas)), dtype=float)
        except Exception as exc:  # a user's controller can fail in any way: name it, the time, the cause
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise ControllerError(f"controller '{controller.name}' failed at t = {t:.4f} s: "
                                  f"{type(exc).__name__}: {first}") from exc
        if u.shape != (3,):
            raise ControllerError(f"controller '{controller.name}' returned shape {u.shape} at t = {t:.4f} s; "
                                  "step() must return three valve voltages")
        a_time[k] = t
        a_ref[k] = ref.position
        a_refv[k] = ref.velocity
        a_pos[k] = meas.joint_positions
        a_vel[k] = meas.joint_velocities
        a_p1[k] = meas.head_pressures
        a_p2[k] = meas.rod_pressures
        a_cmd[k] = u
        a_load[k] = payload
        a_gap[k] = plant.linkage_gap
        a_open[k] = plant.valve_openings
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
    return status, message


def simulate(controller: Controller, scenario: Scenario, config: PlantConfig | None = None,
             duration: float | None = None, payload_schedule=None, plant: Plant | None = None,
             progress: Callable[[int, int], None] | None = None, seed: int = 0,
             loop: str = "auto") -> RunResult:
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
        Called as ``progress(done, total)``: every control instant in the Python loop,
        every 1% of the run in the compiled loop.
    seed:
        Seeds every random source of the run (recorded in the result).
    loop:
        ``"auto"`` (the compiled loop where it applies, see the module docstring),
        ``"python"`` or ``"compiled"`` (an error where it does not apply).
    """
    if loop not in ("auto", "python", "compiled"):
        raise ValueError(f"unknown loop '{loop}' (choose from: auto, python, compiled)")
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
    a = log.arrays
    why_python = compiled_loop_unavailable(controller, scenario, config, plant) if loop != "python" else "asked for"
    run = None
    if not why_python:
        try:
            run = _CompiledRun(controller, plant)
        except Exception as exc:  # symbols, struct layout: nothing has run yet, the Python loop is exact
            why_python = f"compiled loop failed to start: {type(exc).__name__}: {exc}"
    if loop == "compiled" and why_python:
        raise ValueError(f"the compiled loop cannot run this: {why_python}")
    if run is not None:
        status, message = _simulate_compiled(run, controller, scenario, config, plant, log, n, ctrl_dt, substeps,
                                             payload, progress)
    else:
        status, message = _simulate_python(controller, scenario, config, plant, log, n, ctrl_dt, substeps,
                                           payload, progress, sensors)
    k = log.k
    a["actuator_force"][:k], a["torque"][:k] = _forces_and_torques(
        a["position"][:k], a["head_pressure"][:k], a["rod_pressure"][:k], config)
    arrays, signals = log.trimmed()
    meta = {"ctrl_dt": ctrl_dt, "physics_dt": config.sim.physics_dt, "duration": duration, "seed": seed,
            "preset": getattr(controller, "preset", None), "engine": plant.engine,
            "loop": "python" if why_python else "compiled",
            "payload_schedule": [list(p) for p in payload_schedule], "config": to_dict(config)}
    result = RunResult(controller.name, scenario.name, signals=signals, status=status, message=message,
                       meta=meta, **arrays)
    lost = status_for(status, result.metrics())
    if lost != status:
        worst = result.metrics()["max_error_after_1s_deg"]
        j = int(np.nanargmax(worst))
        result.status = lost
        result.message = (f"tracking lost: max error after 1 s {worst[j]:.1f} deg on joint {j + 1} "
                          f"(threshold {TRACKING_LOST_DEG:g} deg)")
    return result
