"""The compiled control loop: reference, controller kernel, logging and stepping without Python.

:func:`_run_instants` is a numba kernel that calls the controller's kernel, libmujoco's ``mj_step``
and the native hydraulics callback through symbols bound with ``llvmlite.binding.add_symbol``, so
numba's disk cache stays valid. :func:`hydromj.sim.simulator.simulate` uses it when the controller has
a kernel (:func:`~hydromj.controllers.base.compiled_kernel`), the sensors are ideal, the reference is
a :class:`~hydromj.scenarios.SinusoidReference` and the plant runs the native engine
(:func:`compiled_loop_unavailable` says why not otherwise); it logs the same numbers bit for bit as
the Python loop. References that are :class:`~hydromj.scenarios.Trajectory` (``vectorized``) are
evaluated for the whole run at once; a scenario's tool wrenches (:mod:`hydromj.sim.events`) are set
between the compiled segments, which end at each instant the wrench changes.
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from .. import _jit
from ..physics import callback as _callback
from ..physics import hydraulics
from ..physics import plant as _plant
from ..controllers import absmc as _absmc
from ..controllers import bsmc as _bsmc
from ..controllers import pid as _pid
from ..controllers.base import X, Controller, compiled_kernel
from ..layout import Layout
from ..params import PlantConfig
from ..physics.plant import Plant
from .result import RunResult
from ..scenarios import Scenario, SinusoidReference
from ..physics.sensors import Sensors
from .state_checks import GAP_LIMIT, VELOCITY_LIMIT, StateWatch, check_state
from .events import ToolLoads

__all__ = ["compiled_loop_unavailable", "FATAL_CLEANUPS", "simulate_compiled", "CompiledRun"]

#: What the loop's integer index array holds: the joints' qpos and dof addresses, the two sites of the
#: linkage pin, the userdata offsets of the plant's state, the four MuJoCo warnings it watches.
INDEX = Layout("LoopIndex", [("qpos", 3), ("dof", 3), ("rod_end", 1), ("rod_anchor", 1), ("ud_head", 1),
                             ("ud_rod", 1), ("ud_valve", 1), ("ud_last", 1), ("warnings", 4), ("ud_spool", 1),
                             ("ud_valve_from", 1), ("ud_valve_since", 1), ("ud_ramp", 1)])
I = INDEX.at
#: The loop's limits: relief pressure (Pa), velocity limit (rad/s), squared pin-gap limit (m^2).
LIMITS = Layout("LoopLimits", [("relief", 1), ("velocity", 1), ("gap2", 1)])
L = LIMITS.at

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


_held_command = _jit.kernel(hydraulics.held_command)


@_jit.kernel
def _controller_step(kind, g, s, w, x, u, sig):
    if kind == _pid.KERNEL_PID:
        _pid.pid_step(g, s, w, x, u, sig)
    elif kind == _bsmc.KERNEL_BSMC:
        _bsmc.bsmc_step(g, s, w, x, u, sig)
    else:
        _absmc.absmc_step(g, s, w, x, u, sig)


@_jit.kernel
def _sense(x, qpos, qvel, ud, idx, ud_head, ud_rod, ref_pos, ref_vel, ref_acc, r):
    """The controller's inputs ``x`` (layout ``X``): the joint state and pressures, and the reference at row ``r``."""
    for j in range(3):
        x[X.q + j] = qpos[idx[I.qpos + j]]
        x[X.qd + j] = qvel[idx[I.dof + j]]
        x[X.p_head + j] = ud[ud_head + j]
        x[X.p_rod + j] = ud[ud_rod + j]
        x[X.q_ref + j] = ref_pos[r, j]
        x[X.qd_ref + j] = ref_vel[r, j]
        x[X.qdd_ref + j] = ref_acc[r, j]


@_jit.kernel
def _run_instants(kind, g, s, w, x, u, sig, model, data, time, qpos, qvel, ud, site_xpos, warn, idx, lim,
                  k0, k1, n, ctrl_dt, substeps, payload, ref_pos, ref_vel, ref_acc, inner, ref_base,
                  o_time, o_pos, o_vel, o_p1, o_p2, o_cmd, o_load, o_gap, o_open, o_sig):
    """Control instants k0 <= k < k1 of the Python loop in :func:`simulate`, without Python.

    ``idx``: the integer addresses of :data:`INDEX` (read as ``idx[I.qpos + j]``); ``lim``: the
    limits of :data:`LIMITS`.
    Returns (instants logged so far, code): RUN_CHUNK at k1, RUN_DONE after logging the
    last instant, RUN_BAD_COMMAND or RUN_CHECK after logging and (for RUN_CHECK) stepping
    instant k - 1, where Python takes over.

    ``inner`` = 0: the controller runs once per control instant (the reference arrays have a row per
    instant). ``inner`` = 1 (continuous mode): it runs before every physics step, on the measurements
    of that step, and the reference arrays have a row per physics step (row k*substeps + i - ref_base:
    the driver passes one chunk's rows at a time).
    """
    ud_head, ud_rod, ud_valve, ud_last, ud_spool = idx[I.ud_head], idx[I.ud_rod], idx[I.ud_valve], idx[I.ud_last], idx[I.ud_spool]
    relief, vmax, gap2 = lim[L.relief], lim[L.velocity], lim[L.gap2]
    nsig = sig.shape[0]
    stride = substeps if inner != 0 else 1
    for k in range(k0, k1):
        t = k * ctrl_dt
        r = k * stride - ref_base
        # Plant.measurements: finish the pending pressure update (the step just taken, with the
        # command it ran under), so that the pressures are at time t like the positions
        if time[0] > ud[ud_last]:
            _hydraulics_control(model, data)
        _sense(x, qpos, qvel, ud, idx, ud_head, ud_rod, ref_pos, ref_vel, ref_acc, r)
        _controller_step(kind, g, s, w, x, u, sig)
        o_time[k] = t
        o_load[k] = payload
        ga, gb = idx[I.rod_end], idx[I.rod_anchor]
        gx = site_xpos[ga, 0] - site_xpos[gb, 0]
        gy = site_xpos[ga, 1] - site_xpos[gb, 1]
        gz = site_xpos[ga, 2] - site_xpos[gb, 2]
        o_gap[k] = math.sqrt(gx * gx + gy * gy + gz * gz)  # Plant.linkage_gap's operations
        for j in range(3):
            o_pos[k, j] = x[X.q + j]
            o_vel[k, j] = x[X.qd + j]
            o_p1[k, j] = x[X.p_head + j]
            o_p2[k, j] = x[X.p_rod + j]
            o_cmd[k, j] = u[j]
            o_open[k, j] = ud[ud_spool + j]  # Plant.valve_openings after the pending update
        for i in range(nsig):
            o_sig[k, i] = sig[i]
        for j in range(3):
            if not math.isfinite(u[j]):
                return k + 1, RUN_BAD_COMMAND
        if k == n - 1:
            return k + 1, RUN_DONE
        # Plant.set_valve_commands: hold the new command (no update is pending: see above), the ramp
        # (where there is one) starting from where the last one has got to
        ud_from, ud_since, ud_ramp = idx[I.ud_valve_from], idx[I.ud_valve_since], idx[I.ud_ramp]
        if ud[ud_ramp] != 0.0 or ud[ud_ramp + 1] != 0.0 or ud[ud_ramp + 2] != 0.0:
            elapsed = time[0] - ud[ud_since]
            for j in range(3):
                ud[ud_from + j] = _held_command(ud[ud_from + j], ud[ud_valve + j], elapsed, ud[ud_ramp + j])
            ud[ud_since] = time[0]
        for j in range(3):
            ud[ud_valve + j] = u[j]
        for i in range(substeps):
            if inner != 0 and i > 0:  # continuous mode: the controller at every physics step
                if time[0] > ud[ud_last]:
                    _hydraulics_control(model, data)
                _sense(x, qpos, qvel, ud, idx, ud_head, ud_rod, ref_pos, ref_vel, ref_acc, r + i)
                _controller_step(kind, g, s, w, x, u, sig)
                for j in range(3):
                    if not math.isfinite(u[j]):
                        return k + 1, RUN_BAD_COMMAND
                    ud[ud_valve + j] = u[j]
            _mj_step(model, data)
        # _StateWatch.ok
        ok = warn[idx[I.warnings]] == 0 and warn[idx[I.warnings + 1]] == 0 and warn[idx[I.warnings + 2]] == 0
        ok = ok and warn[idx[I.warnings + 3]] == 0  # a huge actuator force (mjWARN_BADCTRL): diverged too
        for j in range(3):
            ok = ok and abs(qpos[idx[I.qpos + j]]) < math.inf and abs(qvel[idx[I.dof + j]]) <= vmax
            ok = ok and abs(ud[ud_head + j]) <= relief and abs(ud[ud_rod + j]) <= relief
        a, b = idx[I.rod_end], idx[I.rod_anchor]
        dx = site_xpos[a, 0] - site_xpos[b, 0]
        dy = site_xpos[a, 1] - site_xpos[b, 1]
        dz = site_xpos[a, 2] - site_xpos[b, 2]
        if not (ok and dx * dx + dy * dy + dz * dz <= gap2):
            return k + 1, RUN_CHECK
    return k1, RUN_CHUNK


_SYMBOLS: dict[str, int] = {}

#: Run (and cleared) when a fatal MuJoCo error ends the process inside the compiled loop, where it
#: cannot be raised; a command line adds the removal of its half-written run folder.
FATAL_CLEANUPS: list[Callable[[], None]] = []


def _fatal_in_compiled_loop(message: bytes) -> None:
    """mju_user_error while the compiled loop runs: MuJoCo cannot continue and numba frames cannot
    carry an exception, so say it in one line, clean up and exit (instead of MuJoCo's default:
    print, write MUJOCO_LOG.TXT into the current folder and exit 1)."""
    for cleanup in FATAL_CLEANUPS:
        try:
            cleanup()
        except Exception:  # noqa: BLE001 - exiting anyway
            pass
    text = _plant.mujoco_message(message.decode(errors="replace"))
    when = f" at t = {_FATAL_TIME[0][0]:.4f} s" if _FATAL_TIME else ""
    sys.stderr.write(f"{Path(sys.argv[0]).name or 'python'}: error: MuJoCo failed in the compiled loop{when}: "
                     f"{text}\n")
    sys.stderr.flush()
    os._exit(2)


_FATAL_HANDLER = ctypes.CFUNCTYPE(None, ctypes.c_char_p)(_fatal_in_compiled_loop)
_FATAL_TIME: list[np.ndarray] = []  # the running mjData's time, for the message


class _FatalErrorsExit:
    """Installs :func:`_fatal_in_compiled_loop` as MuJoCo's global error handler while the compiled
    loop runs (the Python bindings' own per-call handler takes precedence everywhere else)."""

    def __init__(self, time_view: np.ndarray):
        self.time_view = time_view
        folder = Path(mujoco.__file__).resolve().parent
        libs = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib")) + \
            sorted(folder.glob("mujoco*.dll"))
        self.slot = ctypes.c_void_p.in_dll(ctypes.CDLL(str(libs[0])), "mju_user_error") if libs else None
        self.handler = ctypes.cast(_FATAL_HANDLER, ctypes.c_void_p).value

    def __enter__(self):
        if self.slot is not None:
            self.previous, self.slot.value = self.slot.value, self.handler
            _FATAL_TIME[:] = [self.time_view]
        return self

    def __exit__(self, *exc):
        if self.slot is not None:
            self.slot.value = self.previous
            _FATAL_TIME.clear()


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
    if not Sensors(config.sensors, np.random.default_rng(0)).ideal:
        return "sensor models are on"
    if getattr(controller, "estimator", None) is not None:
        return f"controller '{controller.name}' filters its measurements (in Python)"
    if compiled_kernel(controller) is None:
        return f"controller '{controller.name}' has no kernel"
    if type(scenario.reference).__call__ is not SinusoidReference.__call__ and \
            not getattr(scenario.reference, "vectorized", False):
        return "reference is neither a SinusoidReference nor vectorized (hydromj.scenarios.Trajectory)"
    if plant.engine != "native" or getattr(plant, "_native", None) is None:
        return f"plant engine is '{plant.engine}'"
    return ""


class CompiledRun:
    """The per-run arrays and addresses the compiled loop needs."""

    def __init__(self, controller: Controller, plant: Plant):
        from ..physics import native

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
        watched = [int(x) for x in StateWatch._WARNINGS]
        self.idx = INDEX.pack(qpos=plant._jq, dof=plant._jv, rod_end=plant._rod_end, rod_anchor=plant._rod_anchor,
                              ud_head=_callback.UD_HEAD.start, ud_rod=_callback.UD_ROD.start, ud_valve=_callback.UD_VALVE.start,
                              ud_last=_callback.UD_LAST_TIME, warnings=watched, ud_spool=_callback.UD_SPOOL.start,
                              ud_valve_from=_callback.UD_VALVE_FROM.start, ud_valve_since=_callback.UD_VALVE_SINCE,
                              ud_ramp=_callback.UD_RAMP.start).astype(np.int64)
        self.lim = LIMITS.pack(relief=plant.config.hydraulics.relief_pressure, velocity=VELOCITY_LIMIT,
                               gap2=(GAP_LIMIT * (1.0 - 1e-9)) ** 2)
        self.plant = plant
        # compile or load the loop now, running no instant, so that a failure leaves the Python loop
        one, row = np.zeros(1), np.zeros((1, 3))
        self.run(0, 0, 1, 1.0, 1, 0.0, (row, row, row), {k: (one if k in RunResult.SCALAR_SERIES else row)
                                                          for k in RunResult.SERIES},
                 np.zeros((1, max(1, self.arrays[5].size))))

    def run(self, k0, k1, n, ctrl_dt, substeps, payload, ref, log_arrays, sig_log, inner=0, ref_base=0):
        a = log_arrays
        self.plant._native.install()  # this mjData's row in the table, the cfunc as mjcb_control
        return _run_instants(self.kind, *self.arrays, self.model, self.data, self.time, *self.views, self.idx,
                             self.lim, k0, k1, n, ctrl_dt, substeps, float(payload), *ref, int(inner), int(ref_base),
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


def simulate_compiled(run, controller, scenario, config, plant, log, n, ctrl_dt, substeps, payload, progress):
    """The compiled loop's driver: segments at payload changes, chunks for progress. Returns (status, message)."""
    a = log.arrays
    t = (np.arange(n, dtype=np.int64) * ctrl_dt)[:, None]
    ref = scenario.reference(t)  # the scenario's own operations, broadcast over every instant
    a["reference"][:] = ref.position
    a["reference_velocity"][:] = ref.velocity
    inner = 1 if config.sim.continuous else 0
    ref_arrays = None if inner else tuple(np.ascontiguousarray(np.broadcast_to(v, (n, 3)), dtype=np.float64)
                                          for v in (ref.position, ref.velocity, ref.acceleration))
    names = controller.SIGNALS
    sig_log = np.full((n, sum(k for _, k in names)), np.nan)
    changes = _payload_change_instants(config.payload.schedule, n, ctrl_dt)
    loads = ToolLoads(plant, getattr(scenario, "events", ()))  # tool wrenches: set between segments
    if loads:
        loads.apply(0.0)
        changes = sorted(set(changes) | set(loads.instants(n, ctrl_dt)))
    chunk = max(1, -(-n // CHUNKS))
    fatal_errors_exit = _FatalErrorsExit(run.time)
    status, message = "ok", ""
    k = 0
    while k < n:
        if changes and changes[0] == k:
            changes.pop(0)
            new_payload = config.payload.at(k * ctrl_dt)
            if new_payload != payload:
                plant.set_payload(new_payload)
                payload = new_payload
            loads.apply(k * ctrl_dt)
        stop = min(k + chunk, n, changes[0] if changes else n)
        if inner:  # the reference at every physics step of this chunk only: t = (k substeps + i) physics_dt
            rows = np.arange(k * substeps, stop * substeps, dtype=np.int64)
            fine = scenario.reference((rows * config.sim.physics_dt)[:, None])
            ref_arrays = tuple(np.ascontiguousarray(np.broadcast_to(v, (len(rows), 3)), dtype=np.float64)
                               for v in (fine.position, fine.velocity, fine.acceleration))
        with fatal_errors_exit:
            k_next, code = run.run(k, stop, n, ctrl_dt, substeps, payload, ref_arrays, a, sig_log, inner,
                                   k * substeps if inner else 0)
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

