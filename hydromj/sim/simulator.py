"""The simulator wires a controller to the plant and logs the run.

The controller runs every ``ctrl_dt`` (10 ms by default, the rig's rate); the
physics runs at ``physics_dt`` (1e-4 s) in between, with the valve command held.
Every control instant is logged. A run whose state turns non-finite or leaves
its physical range stops with a message naming the time and the joint; what it
had logged is kept.

Two loops run a simulation and log the same numbers bit for bit: the compiled
loop of :mod:`hydromj.sim.compiled_loop` where it applies, otherwise the Python loop
here. ``RunResult.meta["loop"]`` says which. The result is a
:class:`~hydromj.sim.result.RunResult`; the divergence checks live in
:mod:`hydromj.sim.state_checks`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import traceback
from typing import Any, Callable

import mujoco
import numpy as np

from .. import _jit
from ..physics import hydraulics
from ..physics import plant as _plant
from .compiled_loop import FATAL_CLEANUPS, CompiledRun, compiled_loop_unavailable, simulate_compiled
from ..controllers.base import Controller
from ..measurements import Reference
from .metrics import TRANSIENT_S, status_for
from ..physics.linkage import cylinder_jacobian
from ..params import PlantConfig, plant_config, to_dict, validate_schedule
from ..physics.plant import Plant
from .result import METRICS_FILE, SERIES_FILE, RunResult, named_runs
from ..scenarios import Scenario, get_scenario
from ..physics.sensors import Sensors
from .state_checks import GAP_LIMIT, VELOCITY_LIMIT, StateWatch, check_state
from .events import ToolLoads

__all__ = ["simulate", "RunResult", "named_runs", "check_state", "ControllerError", "RunTooLarge",
           "check_run_size", "compiled_loop_unavailable", "VELOCITY_LIMIT", "GAP_LIMIT", "SERIES_FILE",
           "METRICS_FILE", "RAD2DEG", "FATAL_CLEANUPS"]

RAD2DEG = 180.0 / math.pi


class ControllerError(RuntimeError):
    """A controller raised, or returned something other than three valve voltages (the message is one line)."""


class RunTooLarge(ValueError):
    """A run whose log would not fit in memory (raised before anything is allocated)."""


def instants(duration: float, ctrl_dt: float) -> int:
    """Control instants a run of ``duration`` logs: 0, ctrl_dt, ... up to ``duration``."""
    return int(math.floor(duration / ctrl_dt + 1e-9)) + 1


def log_bytes(n: int, signal_width: int = 0) -> int:
    """Bytes the log of ``n`` instants takes: every series plus ``signal_width`` signal columns."""
    columns = sum(1 if name in RunResult.SCALAR_SERIES else 3 for name in RunResult.SERIES) + signal_width
    return 8 * n * columns


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (MemAvailable on Linux), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_run_size(duration: float, ctrl_dt: float, signal_width: int = 0) -> None:
    """RunTooLarge unless the log of this run (with the result's copies, 2x) fits in half the free memory."""
    n = instants(duration, ctrl_dt)
    need = 2 * log_bytes(n, signal_width)
    free = available_memory()
    if free is not None and need > free // 2:
        raise RunTooLarge(f"a {duration:g} s run logging every {ctrl_dt:g} s needs about {need / 1e9:.3g} GB "
                          f"for {n} instants, more than half the {free / 1e9:.3g} GB available")


def _failure_site(exc: BaseException, controller) -> str:
    """' (file:line)' of the innermost frame in the controller's own file (else the innermost frame)."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    source = getattr(getattr(type(controller), "step", None), "__code__", None)
    own = [f for f in frames if source is not None and f.filename == source.co_filename]
    frame = (own or frames)[-1]
    try:
        name = os.path.relpath(frame.filename)
        name = frame.filename if name.startswith("..") else name
    except ValueError:  # another drive (Windows)
        name = frame.filename
    return f" ({name}:{frame.lineno})"


def _first_line(exc: BaseException, limit: int = 200) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return text if len(text) <= limit else text[:limit] + "..."


#: The longest run (simulated s) and the fewest control periods of one, at every door (the command
#: lines say "--duration", the API "duration"): a longer one is hours of wall time, a shorter one a
#: sample or two reported as "ok".
MAX_DURATION_S = 3600.0
MIN_CONTROL_PERIODS = 10
#: The API's floor: two control periods (a test may run a few instants; never a one-sample "ok" run).
MIN_API_CONTROL_PERIODS = 2


#: The most instants at which a run's reference is checked against the joints' ranges before it starts (at the
#: control period up to this many, coarser beyond: a user's reference may cost 0.1 ms an evaluation).
RANGE_CHECK_SAMPLES = 20_000


def reference_range_problem(model, reference, duration: float, ctrl_dt: float) -> str:
    """Where ``reference`` leaves a joint's range in ``model`` within ``duration`` (the first instant, the joint,
    the angle), or "": the arm cannot take such a pose, and the run would end in a pressure or tracking failure
    that names neither the file nor the cause."""
    step = max(ctrl_dt, duration / RANGE_CHECK_SAMPLES)
    times = np.arange(0.0, duration + 1e-9, step)
    positions = None
    if getattr(reference, "vectorized", False):  # the library's references: one call for the whole run
        positions = np.asarray(reference(times).position, dtype=float)
    if positions is None or positions.shape != (len(times), 3):
        positions = np.array([reference(float(t)).position for t in times], dtype=float)
    ranges = np.array(_plant.joint_ranges(model))
    outside = (positions < ranges[:, 0]) | (positions > ranges[:, 1]) | ~np.isfinite(positions)
    if not outside.any():
        return ""
    k, j = (int(v) for v in np.argwhere(outside)[0])
    low, high = ranges[j]
    return (f"the reference leaves joint {j + 1}'s range [{low:g}, {high:g}] rad at t = {times[k]:g} s "
            f"(q{j + 1} = {positions[k, j]:.4g} rad): the arm cannot take that pose")


def check_duration_value(duration, ctrl_dt: float, what: str = "duration",
                         min_periods: int = MIN_API_CONTROL_PERIODS) -> None:
    """ValueError naming ``what`` unless ``duration`` is a number of seconds in the accepted range."""
    if isinstance(duration, bool) or not isinstance(duration, (int, float, np.integer, np.floating)):
        raise ValueError(f"{what}: expected a number of seconds, got {duration!r}"[:200])
    if not math.isfinite(duration) or duration > MAX_DURATION_S:
        raise ValueError(f"{what}: must be finite and at most {MAX_DURATION_S:g} s, got {duration!r}")
    if not duration >= min_periods * ctrl_dt * (1 - 1e-9):
        raise ValueError(f"{what}: must cover at least {min_periods} control periods "
                         f"({min_periods * ctrl_dt:g} s at {ctrl_dt:g} s), got {duration!r}")


def _sections(config: PlantConfig) -> tuple:
    """A configuration without its payload (which a run's schedule changes)."""
    return tuple(getattr(config, f.name) for f in dataclasses.fields(config) if f.name != "payload")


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


def _plain(params) -> dict:
    """``params`` as JSON: numeric arrays as (nested) lists, numbers as they are, anything else by its repr."""
    def plain(v):
        if isinstance(v, (bool, int, float, str)) or v is None:
            return v
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray) and v.dtype.kind in "biuf":
            return v.tolist()
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return repr(v)
    return {str(k): plain(v) for k, v in params.items()} if isinstance(params, dict) else {}


def _signal_units(controller) -> dict[str, Any]:
    """The controller's signal units as JSON (a user's controller without ``signal_units`` has none), checked
    before the run: a name maps to one unit string, or to three (one per joint). ControllerError otherwise."""
    get = getattr(controller, "signal_units", None)
    units = get() if callable(get) else {}
    where = f"{type(controller).__name__}.signal_units()"
    if not isinstance(units, dict):
        raise ControllerError(f"{where} must return a dict of signal name -> unit, got {type(units).__name__}")
    out: dict[str, Any] = {}
    for name, unit in units.items():
        ok = isinstance(unit, str) or (isinstance(unit, (tuple, list)) and len(unit) == 3
                                       and all(isinstance(u, str) for u in unit))
        if not (isinstance(name, str) and ok):
            raise ControllerError(f"{where}: {name!r} must map to a unit string or three (one per joint), got {unit!r}")
        out[name] = unit if isinstance(unit, str) else list(unit)
    return out


def _command_ramp(controller, config) -> np.ndarray:
    """Seconds over which each valve's input ramps to a new command: the controller's ``command_ramp``
    (fractions of its period) times the period; none in continuous mode, where the controller already
    updates at every physics step (a ramp over one step would only be a step taken differently by the loops)."""
    if config.sim.continuous:
        return np.zeros(3)
    return np.broadcast_to(np.asarray(getattr(controller, "command_ramp", 0.0), dtype=float), (3,)) * config.sim.ctrl_dt


def _controller_command(controller, t, ref, meas) -> np.ndarray:
    """The controller's command for one call, or a one-line ControllerError naming the time and the cause."""
    try:
        raw = np.asarray(controller.step(t, ref, meas))  # converted once; float() would drop an imaginary part
        u = None if np.iscomplexobj(raw) else raw.astype(float, copy=False)
    except (Exception, SystemExit) as exc:  # a user's controller can fail in any way (sys.exit too)
        first = _first_line(exc)
        raise ControllerError(f"controller '{controller.name}' failed at t = {t:.4f} s: "
                              f"{type(exc).__name__}: {first}{_failure_site(exc, controller)}") from exc
    if u is None:
        raise ControllerError(f"controller '{controller.name}' returned complex values at t = {t:.4f} s; "
                              "step() must return three real valve voltages")
    if u.shape != (3,):
        raise ControllerError(f"controller '{controller.name}' returned shape {u.shape} at t = {t:.4f} s; "
                              "step() must return three valve voltages")
    return u


def _simulate_python(controller, scenario, config, plant, log, n, ctrl_dt, substeps, payload, progress, sensors):
    """The Python loop, one control instant at a time. Returns (status, message)."""
    status, message = "ok", ""
    loads = ToolLoads(plant, getattr(scenario, "events", ()))  # the scenario's tool wrenches, if any
    # the per-instant loop runs up to once per physics step: array references, a cheap state
    # check and forces/torques computed after the loop keep its overhead small
    a = log.arrays
    a_time, a_ref, a_refv, a_pos, a_vel = a["time"], a["reference"], a["reference_velocity"], a["position"], a["velocity"]
    a_p1, a_p2, a_cmd, a_load = a["head_pressure"], a["rod_pressure"], a["command"], a["payload"]
    a_gap, a_open = a["linkage_gap"], a["valve_opening"]
    watch = StateWatch(plant)
    read = sensors.read
    continuous, physics_dt = config.sim.continuous, config.sim.physics_dt
    for k in range(n):
        t = k * ctrl_dt
        new_payload = config.payload.at(t)
        if new_payload != payload:
            plant.set_payload(new_payload)
            payload = new_payload
        if loads:
            loads.apply(t)
        meas = plant.measurements()
        ref: Reference = scenario.reference(t)
        u = _controller_command(controller, t, scenario.reference(k * substeps * physics_dt) if continuous else ref,
                                read(meas))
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
        try:
            log.record_signals(controller.signals())
        except (Exception, SystemExit) as exc:  # not a dict of numbers, or raised
            raise ControllerError(f"controller '{controller.name}' signals() failed at t = {t:.4f} s: "
                                  f"{type(exc).__name__}: {_first_line(exc)}; it must return a dict of "
                                  f"name -> number or array{_failure_site(exc, controller)}") from None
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
        try:
            if continuous:  # the controller at every physics step (the compiled loop's inner = 1)
                plant.step(1)
                for i in range(1, substeps):
                    t_i = (k * substeps + i) * physics_dt
                    u_i = _controller_command(controller, t_i, scenario.reference(t_i), read(plant.measurements()))
                    if not np.all(np.isfinite(u_i)):
                        bad = int(np.flatnonzero(~np.isfinite(u_i))[0])
                        return "diverged", f"controller returned a non-finite command at t = {t_i:.4f} s (joint {bad + 1})"
                    plant.set_valve_commands(u_i)
                    plant.step(1)
            else:
                plant.step(substeps)
        except mujoco.FatalError as exc:  # e.g. the model's <size memory> too small for the constraints now active
            raise _plant.ModelError(f"MuJoCo failed after t = {t:.4f} s: {_plant.mujoco_message(str(exc))}") from None
        message = "" if watch.ok() else check_state(plant, t + ctrl_dt)
        if message:
            status = "diverged"
            break
    return status, message


def _build(controller, config: PlantConfig) -> Controller:
    """``controller`` itself, or one built from a Controller subclass or a name for ``config``'s control rate."""
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, str):
        from ..controllers import controller_class

        controller = controller_class(controller)
    if not (isinstance(controller, type) and issubclass(controller, Controller)):
        raise TypeError(f"controller must be a Controller, a Controller subclass or a name, got {controller!r}")
    from ..controllers.nominal import NominalModel

    return controller(NominalModel.from_config(config), config.sim.controller_dt)


def check_seed(seed) -> int:
    """``seed`` as an int; a ValueError naming it unless it is a non-negative integer (numpy's own error
    named neither the argument nor the rule)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}"[:200])
    return int(seed)


def simulate(controller: Controller | type | str, scenario: Scenario | str, config: PlantConfig | None = None,
             duration: float | None = None, payload_schedule=None, plant: Plant | None = None,
             progress: Callable[[int, int], None] | None = None, seed: int = 0,
             loop: str = "auto") -> RunResult:
    """Run ``controller`` on ``scenario`` and return the logged result.

    Parameters
    ----------
    controller:
        A controller built for ``config.sim.ctrl_dt`` (its ``dt`` must equal it), or a
        :class:`Controller` subclass or a name (``"bsmc"``, ``"file.py:Class"``), which is
        built here with the nominal model of ``config`` and its control period (default
        preset and gains), so the rate is given once.
    scenario:
        Reference trajectory and default payload schedule and duration: a :class:`Scenario` or a name or
        file that :func:`~hydromj.scenarios.get_scenario` takes (``"exp"``, ``"path/to/scenario.toml"``).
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
        Seeds every random source of the run (a non-negative integer, recorded in the result).
    loop:
        ``"auto"`` (the compiled loop where it applies, see the module docstring),
        ``"python"`` or ``"compiled"`` (an error where it does not apply).
    """
    if loop not in ("auto", "python", "compiled"):
        raise ValueError(f"unknown loop '{loop}' (choose from: auto, python, compiled)")
    config = plant_config(config)
    scenario = get_scenario(scenario)  # a name or file too; a TypeError for anything else
    seed = check_seed(seed)
    controller = _build(controller, config)
    if payload_schedule is None:
        if config.payload.schedule or config.payload.newtons > 0:
            payload_schedule = config.payload.schedule or ((0.0, config.payload.newtons),)
        else:
            payload_schedule = scenario.payload_schedule
    try:  # sorted, finite, within the payload limit: as a config file's [payload] schedule
        payload_schedule = validate_schedule(payload_schedule)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"payload_schedule: {exc}") from None
    config = dataclasses.replace(config, payload=dataclasses.replace(
        config.payload, schedule=tuple(tuple(p) for p in payload_schedule)))
    duration = scenario.duration if duration is None else duration
    ctrl_dt = config.sim.ctrl_dt
    check_duration_value(duration, ctrl_dt)  # the command lines' rule, for the API
    duration = float(duration)
    if abs(controller.dt - config.sim.controller_dt) > 1e-12:
        which = "sim.physics_dt (continuous mode)" if config.sim.continuous else "sim.ctrl_dt"
        raise ValueError(f"controller dt {controller.dt} differs from {which} {config.sim.controller_dt}")
    if plant is not None and _sections(plant.config) != _sections(config):
        raise ValueError("plant= was built from another configuration than config= (the run would record "
                         "the wrong one): build it with Plant(config)")
    substeps = int(round(ctrl_dt / config.sim.physics_dt))
    n = instants(duration, ctrl_dt)
    check_run_size(duration, ctrl_dt, sum(k for _, k in getattr(controller, "SIGNALS", ())))
    signal_units = _signal_units(controller)  # checked before the run, not after it

    if plant is None:
        plant = Plant(config)
    problem = reference_range_problem(plant.model, scenario.reference, duration, ctrl_dt)
    if problem:
        raise ValueError(f"scenario '{scenario.name}': {problem}")
    ref0 = scenario.reference(0.0)
    payload = config.payload.at(0.0)
    plant.reset(ref0.position, payload=payload)  # at rest at the reference's start, pressures holding it
    try:
        controller.reset()
    except (Exception, SystemExit) as exc:  # a user's reset() can fail in any way (sys.exit too)
        raise ControllerError(f"controller '{controller.name}' failed in reset(): {type(exc).__name__}: "
                              f"{_first_line(exc)}{_failure_site(exc, controller)}") from None
    plant.set_command_ramp(_command_ramp(controller, config))
    plant.start_chatter_sums(plant.time + TRANSIENT_S)
    sensors = Sensors(config.sensors, np.random.default_rng(seed))
    log = _Log(n)
    status, message = "ok", ""
    a = log.arrays
    why_python = compiled_loop_unavailable(controller, scenario, config, plant) if loop != "python" else "asked for"
    run = None
    if not why_python:
        try:
            run = CompiledRun(controller, plant)
        except Exception as exc:  # symbols, struct layout: nothing has run yet, the Python loop is exact
            why_python = f"compiled loop failed to start: {type(exc).__name__}: {exc}"
    if loop == "compiled" and why_python:
        raise ValueError(f"the compiled loop cannot run this: {why_python}")
    if run is not None:
        status, message = simulate_compiled(run, controller, scenario, config, plant, log, n, ctrl_dt, substeps,
                                             payload, progress)
    else:
        status, message = _simulate_python(controller, scenario, config, plant, log, n, ctrl_dt, substeps,
                                           payload, progress, sensors)
    k = log.k
    a["actuator_force"][:k], a["torque"][:k] = _forces_and_torques(
        a["position"][:k], a["head_pressure"][:k], a["rod_pressure"][:k], config)
    arrays, signals = log.trimmed()
    chatter_sq, chatter_steps = plant.chatter_sums()
    meta = {"ctrl_dt": ctrl_dt, "physics_dt": config.sim.physics_dt, "continuous": config.sim.continuous, "duration": duration, "seed": seed,
            "preset": getattr(controller, "preset", None), "engine": plant.engine,
            "model": str(plant.model_path),  # which MJCF ran (a --model of the user's is otherwise untraceable)
            "form": controller.form(config.sim.continuous), "label": controller.label(config.sim.continuous),
            "signal_units": signal_units,
            "loop": "python" if why_python else "compiled",
            "payload_schedule": [list(p) for p in payload_schedule], "config": to_dict(config),
            # what ran: every gain (the preset's with the overrides), so a run can be repeated from its folder
            "gains": _plain(getattr(controller, "params", {})),
            "changed_gains": list(getattr(controller, "changed_gains", ())),
            "command_ramp_s": _command_ramp(controller, config).tolist(),
            "physics_chatter": {"force_increment_sq_sum": chatter_sq.tolist(), "steps": chatter_steps}}
    if getattr(scenario, "events", ()):  # the tool wrenches the run was under (N, N m, world frame)
        meta["events"] = [dataclasses.asdict(e) for e in scenario.events]
    result = RunResult(controller.name, scenario.name, signals=signals, status=status, message=message,
                       meta=meta, **arrays)
    result.status, result.message = status_for(status, message, result.metrics())
    return result
