"""The MuJoCo plant: the arm of models/hydro3dof.xml driven by the hydraulics of hydromj.physics.hydraulics.

A ``Plant`` owns one ``MjModel``/``MjData`` pair. Its ``mjcb_control`` callback
integrates the six chamber pressures at every physics step from the held valve
commands and writes the actuator forces. The pressures, the held commands and
the time of the last pressure update live in ``mjData.userdata``, so
``mj_getState``/``mj_setState`` with ``mjSTATE_INTEGRATION`` checkpoint and
restore them along with the mechanics.

MuJoCo's control callback is process-global: only one plant steps at a time.
``Plant.step`` installs this plant's callback before stepping.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from pathlib import Path

import mujoco
import numpy as np

from . import hydraulics
from ..measurements import Measurements
from .callback import (JOINTS, UD_CHATTER_FROM, UD_CHATTER_SQ, UD_CHATTER_STEPS, UD_FORCE_PREV,
                       UD_HEAD, UD_LAST_TIME, UD_RAMP, UD_ROD, UD_SIZE, UD_SPOOL, UD_VALVE, UD_VALVE_FROM,
                       UD_VALVE_SINCE, PROBE_STEPS, callback_constants, drive_probe, make_python_callback)
from .linkage import cylinder_jacobian, linkage_coordinates
from .model_params import apply_arm, apply_joint_friction
from ..params import PlantConfig, check_payload, plant_config

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
DEFAULT_MODEL = MODELS_DIR / "scene.xml"

#: Hydraulics callbacks a plant can run (see :mod:`hydromj.physics.native`).
ENGINES = ("native", "python")


def mujoco_message(text: str) -> str:
    """A MuJoCo error in one line: its first two lines (what failed, then the element and line or the fix)."""
    return " ".join([line.strip() for line in text.splitlines() if line.strip()][:2])


class ModelError(RuntimeError):
    """The MJCF model cannot be used for this plant (or this plant cannot be integrated)."""


def set_mujoco_log(to_file: bool, to_console: bool) -> tuple[bool, bool] | None:
    """Where MuJoCo writes its warnings (by default MUJOCO_LOG.TXT in the current folder, and the console);
    returns the setting it had (None for a MuJoCo without log configuration, whose default stays)."""
    try:
        log = mujoco.MjLogConfig.get()
        before = (bool(log.logto_file), bool(log.logto_console))
        log.logto_file, log.logto_console = to_file, to_console
        log.set()
    except (AttributeError, TypeError):
        return None
    return before


@contextlib.contextmanager
def _mujoco_log_off():
    """MuJoCo's warning log off for the block: a probe that makes it warn must not write MUJOCO_LOG.TXT into the
    user's folder (nor print); the setting it had is restored."""
    before = set_mujoco_log(False, False)
    try:
        yield
    finally:
        if before is not None:
            set_mujoco_log(*before)


def joint_ranges(model: mujoco.MjModel) -> list[tuple[float, float]]:
    """(low, high) of each of the arm's joints in ``model`` (rad; -inf, inf where a joint is not limited, whose
    jnt_range MuJoCo leaves at 0, 0)."""
    out = []
    for name in JOINTS:
        try:
            jid = model.joint(name).id
        except KeyError as exc:  # every caller's model is a user's --model too
            raise ModelError(f"model lacks a named element the plant needs: {exc}") from None
        low, high = model.jnt_range[jid]
        out.append((float(low), float(high)) if model.jnt_limited[jid] else (-math.inf, math.inf))
    return out


def start_pose_problem(model: mujoco.MjModel, q0, what: str = "q0") -> str:
    """Why the arm cannot start at ``q0`` in ``model`` (a joint's range excludes it), or ""."""
    for j, (low, high) in enumerate(joint_ranges(model)):
        if not low <= q0[j] <= high:  # NaN fails too
            return f"{what}[{j}] = {q0[j]:g} rad is outside joint {j + 1}'s range [{low:g}, {high:g}] rad"
    return ""


def joint_vector(value, what: str) -> np.ndarray:
    """``value`` as three finite floats, one per arm joint; a ValueError naming ``what`` otherwise."""
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected three numbers (one per joint), got {value!r}"[:200]) from None
    if vector.shape != (3,):
        raise ValueError(f"{what}: expected three numbers (one per joint), got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"{what}: must be finite, got {vector.tolist()}")
    return vector


def load_model(path: str | Path = DEFAULT_MODEL) -> mujoco.MjModel:
    """Compile the MJCF at ``path`` (compile before any Python callback is installed)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)  # compiling with a Python callback installed fails
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ModelError(f"{path}: {mujoco_message(str(exc))}") from None
    finally:
        mujoco.set_mjcb_control(previous)
    if model.nuserdata < UD_SIZE:
        raise ModelError(f"{path}: needs <size nuserdata=\"{UD_SIZE}\"/> for the chamber pressures")
    return model


def _check_nstep(nstep) -> None:
    """The one rule for a number of physics steps (``step``, ``replay``): a whole number, at least 1."""
    if not (isinstance(nstep, (int, np.integer)) and nstep >= 1):
        raise ValueError(f"nstep must be a whole number of at least 1, got {nstep!r}")


class Plant:
    """The simulated rig: MuJoCo mechanics plus hydraulic chambers.

    Parameters
    ----------
    config:
        Plant parameters (Table 1 defaults when omitted).
    model_path:
        MJCF file; ``models/scene.xml`` (the arm with floor, light and cameras) by default.
    engine:
        ``"native"`` (default): the hydraulics callback compiled by numba (:mod:`hydromj.physics.native`),
        used only if it compiles and its self-check against the Python callback is bit-identical;
        otherwise the plant falls back to ``"python"`` with a warning. ``"python"``: the readable
        reference callback. ``plant.engine`` says which one runs.
    """

    def __init__(self, config: PlantConfig | None = None, model_path: str | Path = DEFAULT_MODEL,
                 engine: str = "native"):
        self.config = plant_config(config)
        self.model = load_model(model_path)
        #: The MJCF file the plant was compiled from (its structure; the config sets its values).
        self.model_path = Path(model_path).resolve()
        self.data = mujoco.MjData(self.model)
        m = self.model
        try:
            self._jq = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINTS])
            self._jv = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINTS])
            self._barrel_q = m.jnt_qposadr[m.joint("barrel_hinge").id]
            self._barrel_v = m.jnt_dofadr[m.joint("barrel_hinge").id]
            self._cyl_q = m.jnt_qposadr[m.joint("cylinder").id]
            self._cyl_v = m.jnt_dofadr[m.joint("cylinder").id]
            self._payload_body = m.body("payload").id
            self._rod_end = m.site("rod_end").id
            self._rod_anchor = m.site("rod_anchor").id
            self._actuators = np.array([m.actuator(n).id for n in ("joint1", "joint2", "cylinder")])
            self._mjcf_mass: dict[str, tuple[float, np.ndarray]] = {}
            self._apply_config()  # names the links' geoms and the tool site too
        except KeyError as exc:
            raise ModelError(f"model lacks a named element the plant needs: {exc}") from None
        self._callback = make_python_callback(m, self.config)
        self._native = None
        self.engine = "python"
        self.reset()
        probed = self._check_integrable()
        self.engine = self._select_engine(engine, probed)  # self-checked from the reset state
        self._install()

    def _check_integrable(self) -> mujoco.MjData:
        """A copy of the reset state driven through the probe (:func:`callback.drive_probe`) by the reference
        engine; ModelError unless it stays finite, with no MuJoCo warning. The native engine is then checked
        against this copy bit for bit."""
        m = self.model
        d = mujoco.MjData(m)
        mujoco.mj_copyData(d, m, self.data)
        with np.errstate(all="ignore"), _mujoco_log_off():
            drive_probe(m, d, lambda: mujoco.set_mjcb_control(self._callback))
        if not (np.all(np.isfinite(d.userdata)) and np.all(np.isfinite(d.qpos))) or any(w.number for w in d.warning):
            raise ModelError(f"the plant cannot be integrated at its physics step of {m.opt.timestep:g} s: its state "
                             f"left the finite numbers within {PROBE_STEPS * m.opt.timestep * 1e3:g} ms of valve "
                             "commands (check the config's units: areas m^2 (cylinder) or m^3/rad (rotary), "
                             "pressures and bulk modulus Pa, volumes m^3)")
        return d

    # ------------------------------------------------------------------ configuration

    def _apply_config(self) -> None:
        m, cfg = self.model, self.config
        m.opt.timestep = cfg.sim.physics_dt
        apply_arm(m, cfg.arm, self._mjcf_mass)
        for j, jid in enumerate(self._jv):
            apply_joint_friction(m, int(jid), cfg.friction.viscous[j] if cfg.friction.enabled else 0.0,
                                 cfg.friction.coulomb[j] if cfg.friction.enabled else 0.0,
                                 cfg.friction.velocity_band)
        self.set_payload(cfg.payload.at(0.0))

    def set_payload(self, newtons: float) -> None:
        """Put a payload of weight ``newtons`` at the tool (the controllers are not told)."""
        newtons = check_payload(newtons)
        self.model.body_mass[self._payload_body] = max(newtons / self.config.arm.gravity, 1e-9)
        self.payload = float(newtons)

    # ------------------------------------------------------------------ state

    def set_joint_state(self, q, qd=(0.0, 0.0, 0.0), within_range: bool = True) -> None:
        """Place the arm (and the cylinder linkage consistently) at ``q`` with velocity ``qd`` (rad, rad/s).

        Three finite numbers each, and ``q`` within the joints' ranges as :meth:`reset` requires (a ValueError
        otherwise); ``within_range=False`` lets a caller place the arm against or past its stops on purpose
        (a finite difference about a pose at a range's edge, a test of the limit constraint)."""
        d = self.data
        q, qd = joint_vector(q, "q"), joint_vector(qd, "qd")
        problem = start_pose_problem(self.model, q, "q") if within_range else ""
        if problem:
            raise ValueError(problem)
        d.qpos[self._jq] = q
        d.qvel[self._jv] = qd
        phi, x, dphi, dx = linkage_coordinates(float(q[2]), float(qd[2]), self.config.arm)
        d.qpos[self._barrel_q], d.qpos[self._cyl_q] = phi, x
        d.qvel[self._barrel_v], d.qvel[self._cyl_v] = dphi, dx

    def holding_forces(self) -> np.ndarray:
        """Actuator forces that hold the arm still at its current pose (gravity of every body).

        Solves the static balance of all five MuJoCo dofs, actuator forces plus
        the rod pin's constraint force against gravity, so the linkage bodies'
        and the payload's weight are included.
        """
        m, d = self.model, self.data
        saved_qvel = d.qvel.copy()
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        bias = np.zeros(m.nv)
        mujoco.mj_rne(m, d, 0, bias)
        jp1, jp2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp1, None, self._rod_end)
        mujoco.mj_jacSite(m, d, jp2, None, self._rod_anchor)
        jeq = jp1 - jp2
        act = np.zeros((m.nv, 3))
        for j, jid in enumerate([self._jv[0], self._jv[1], self._cyl_v]):
            act[jid, j] = 1.0
        a = np.hstack([act, jeq.T])
        sol, *_ = np.linalg.lstsq(a, bias, rcond=None)
        d.qvel[:] = saved_qvel
        return sol[:3]

    def reset(self, q0=(0.0, 0.3, 0.8), qd0=(0.0, 0.0, 0.0), time: float = 0.0,
              payload: float | None = None) -> None:
        """Reset to pose ``q0`` with chamber pressures that hold it (no start-up jolt).

        The pressures are :func:`hydraulics.hold_pressures` of the forces that
        balance gravity at ``q0`` with the payload (N; default: the configured
        payload at ``time``); valve commands are zero.
        """
        m, d = self.model, self.data
        q0, qd0 = joint_vector(q0, "q0"), joint_vector(qd0, "qd0")
        problem = start_pose_problem(m, q0)
        if problem:
            raise ValueError(problem)
        mujoco.mj_resetData(m, d)
        d.time = time
        self._time0 = float(time)
        self.set_payload(self.config.payload.at(time) if payload is None else payload)
        self.set_joint_state(q0, qd0)
        p_head, p_rod = hydraulics.hold_pressures(self.holding_forces(), self.config.hydraulics)
        d.userdata[UD_HEAD] = p_head
        d.userdata[UD_ROD] = p_rod
        d.userdata[UD_VALVE] = 0.0
        d.userdata[UD_SPOOL] = 0.0
        d.userdata[UD_LAST_TIME] = time
        d.userdata[UD_VALVE_SINCE] = time
        d.userdata[UD_FORCE_PREV] = hydraulics.actuator_forces(p_head, p_rod, self.config.hydraulics)
        d.userdata[UD_CHATTER_FROM] = np.finfo(np.float64).max  # never (finite: userdata stays finite)
        self._install()
        try:
            mujoco.mj_forward(m, d)
        except mujoco.FatalError as exc:  # e.g. <size memory> too small for this model's constraints
            raise ModelError(f"MuJoCo cannot simulate this model: {mujoco_message(str(exc))}") from None

    # ------------------------------------------------------------------ stepping

    def _select_engine(self, engine: str, probed: mujoco.MjData) -> str:
        """Build the native callback for this plant's mjData if asked for and sound (it reproduces ``probed``,
        the reference engine's run of the probe, bit for bit); else python."""
        if engine not in ENGINES:
            raise ValueError(f"unknown engine '{engine}' (choose from: {', '.join(ENGINES)})")
        if engine == "python":
            return "python"
        try:
            from . import native

            m = self.model
            c = callback_constants(m, self.config)

            def make(data):
                return native.NativeHydraulics(m, data, c["rows"], c["qadr"], c["vadr"], c["dt"], c["limit"],
                                               c["spool_gain"], c["null_offset"])

            problem = native.self_check(m, self.data, probed, make)
            if problem:
                raise native.NativeUnavailable(f"self-check failed: {problem}")
            self._native = make(self.data)
        except Exception as exc:  # any failure of the native path leaves the reference engine
            warnings.warn(f"native engine unavailable, using the python callback: {exc}", RuntimeWarning,
                          stacklevel=3)
            self._native = None
            return "python"
        return "native"

    def _install(self) -> None:
        if self._native is not None:
            self._native.install()
        elif mujoco.get_mjcb_control() is not self._callback:  # setting costs ~1 us, asking 0.05
            mujoco.set_mjcb_control(self._callback)

    def _run_callback(self) -> None:
        """Run this plant's hydraulics callback once, as mj_forward does before its actuation stage.

        The callback reads only time, qpos, qvel and userdata, which mj_forward does not change
        before it, and writes userdata and ctrl; the next mj_step recomputes everything else.
        """
        if self._native is not None:
            self._native.call(self.model)
        else:
            self._callback(self.model, self.data)

    def set_valve_commands(self, u) -> None:
        """Hold valve voltages ``u`` (3,) from now until the next call.

        The pressure update for the step that just ended runs at the start of
        the next step (or in a forward) and reads the held command, so the step
        that just ended is integrated first, with the command it was run under:
        otherwise a new command would act one step early, and whether a bare
        mj_forward came in between would change the trajectory.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (3,) or not np.isfinite(u).all():  # NaN would reach MuJoCo as a warning and a log file
            raise ValueError(f"valve commands must be three finite voltages, got {u.tolist()}")
        self.update_pressures()  # what mj_forward would do to the pressures, at a fraction of its cost
        self._hold(u, bool(self.data.userdata[UD_RAMP].any()))

    def _hold(self, u: np.ndarray, ramp: bool) -> None:
        """Hold the checked command ``u`` from now (the pressures brought up to now first); ``ramp``: a command
        ramp is set, and it starts from where the last one has got to."""
        ud = self.data.userdata
        if ramp:
            now = self.data.time
            elapsed = now - ud[UD_VALVE_SINCE]
            for j in range(3):
                ud[UD_VALVE_FROM.start + j] = hydraulics.held_command(ud[UD_VALVE_FROM.start + j], ud[UD_VALVE.start + j],
                                                                      elapsed, ud[UD_RAMP.start + j])
            ud[UD_VALVE_SINCE] = now
        ud[UD_VALVE] = u

    def set_command_ramp(self, seconds) -> None:
        """From now on, each new valve command is reached by a linear ramp over ``seconds`` (one, or one per
        valve) from the valve input in effect (the controller's output hold; 0, the default after
        ``reset``: a step)."""
        seconds = np.broadcast_to(np.asarray(seconds, dtype=float), (3,))
        if not (np.all(np.isfinite(seconds)) and np.all(seconds >= 0.0)):
            raise ValueError(f"the command ramp must be a finite duration >= 0 s, got {seconds.tolist()}")
        ud = self.data.userdata
        self.update_pressures()
        ud[UD_VALVE_FROM] = ud[UD_VALVE]
        ud[UD_VALVE_SINCE] = self.data.time
        ud[UD_RAMP] = seconds

    def start_chatter_sums(self, from_time: float) -> None:
        """Sum the actuator forces' squared step-to-step changes at every physics step after ``from_time``
        (s), from zero; :meth:`chatter_sums` reads them."""
        ud = self.data.userdata
        ud[UD_CHATTER_SQ] = 0.0
        ud[UD_CHATTER_STEPS] = 0.0
        ud[UD_CHATTER_FROM] = float(from_time)

    def chatter_sums(self) -> tuple[np.ndarray, int]:
        """(sum over physics steps of (F[i] - F[i-1])^2 per actuator (N^2 m^2 or N^2), steps summed)."""
        ud = self.data.userdata
        return ud[UD_CHATTER_SQ].copy(), int(ud[UD_CHATTER_STEPS])

    def step(self, nstep: int = 1) -> None:
        """Advance the physics by ``nstep`` (a whole number, at least 1) steps of ``physics_dt``."""
        _check_nstep(nstep)
        self._install()
        mujoco.mj_step(self.model, self.data, nstep)

    def replay(self, commands: np.ndarray, nstep: int, pressures: bool = True) -> np.ndarray:
        """Hold each row of ``commands`` (n, 3; V) for ``nstep`` physics steps; after each, the joint angles and,
        if ``pressures``, the head and rod pressures: (n, 3) or (n, 9).

        The same as ``set_valve_commands``, ``step``, ``update_pressures`` and the accessors in turn, bit for
        bit, without their per-call checks (the commands are checked once, the callback installed once), so
        that a replay of logged commands spends its time in MuJoCo rather than in Python.
        """
        commands = np.asarray(commands, dtype=float)
        if commands.ndim != 2 or commands.shape[1] != 3 or not np.isfinite(commands).all():
            raise ValueError(f"valve commands must be finite voltages, (n, 3), got shape {commands.shape}")
        _check_nstep(nstep)
        out = np.empty((len(commands), 9 if pressures else 3))
        m, d = self.model, self.data
        ud, qpos, jq = d.userdata, d.qpos, self._jq
        ramp = bool(ud[UD_RAMP].any())  # set_command_ramp is not called within the loop
        self._install()
        self.update_pressures()  # after that, each step's own update below keeps them up to date
        for k, u in enumerate(commands):
            self._hold(u, ramp)
            mujoco.mj_step(m, d, nstep)
            self.update_pressures()
            out[k, :3] = qpos[jq]
            if pressures:
                out[k, 3:6], out[k, 6:9] = ud[UD_HEAD], ud[UD_ROD]
        return out

    # ------------------------------------------------------------------ named accessors

    @property
    def time(self) -> float:
        """Simulated time (s): the reset time plus the whole physics steps taken since, times ``physics_dt``.

        MuJoCo accumulates ``data.time += timestep`` (1 s of steps reads 0.9999999999999062);
        the step count is exact, as the simulator's ``k * ctrl_dt``.
        """
        dt = self.model.opt.timestep
        return self._time0 + round((self.data.time - self._time0) / dt) * dt

    @property
    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._jq].copy()

    @property
    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._jv].copy()

    @property
    def head_pressures(self) -> np.ndarray:
        return self.data.userdata[UD_HEAD].copy()

    @property
    def rod_pressures(self) -> np.ndarray:
        return self.data.userdata[UD_ROD].copy()

    @property
    def valve_commands(self) -> np.ndarray:
        return self.data.userdata[UD_VALVE].copy()

    @property
    def valve_openings(self) -> np.ndarray:
        """Spool openings (V) the last pressure update used: the commands after saturation and spool lag."""
        return self.data.userdata[UD_SPOOL].copy()

    @property
    def actuator_positions(self) -> np.ndarray:
        """x_a as MuJoCo has it: joint 1 and 2 angles, the cylinder's slide coordinate."""
        d = self.data
        return np.array([d.qpos[self._jq[0]], d.qpos[self._jq[1]], d.qpos[self._cyl_q]])

    @property
    def actuator_velocities(self) -> np.ndarray:
        d = self.data
        return np.array([d.qvel[self._jv[0]], d.qvel[self._jv[1]], d.qvel[self._cyl_v]])

    @property
    def actuator_forces(self) -> np.ndarray:
        """A1 P1 - A2 P2 per actuator (N m, N m, N)."""
        return hydraulics.actuator_forces(self.head_pressures, self.rod_pressures, self.config.hydraulics)

    @property
    def joint_torques(self) -> np.ndarray:
        """Torques the actuators put on the joints, tau = J(theta) F (eq 4)."""
        f = self.actuator_forces
        q3 = self.data.qpos[self._jq[2]]
        return np.array([f[0], f[1], cylinder_jacobian(q3, self.config.arm.d1, self.config.arm.d2) * f[2]])

    @property
    def linkage_gap(self) -> float:
        """Distance (m) between the rod end and its pin on link 3 (zero for a rigid pin)."""
        a, b = self.data.site_xpos[self._rod_end].tolist(), self.data.site_xpos[self._rod_anchor].tolist()
        dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
        return math.sqrt(dx * dx + dy * dy + dz * dz)  # the compiled loop forms it with the same operations

    def unstable_dof(self) -> int | None:
        """The dof MuJoCo flagged as unstable (bad qpos/qvel/qacc) since the last reset, else None.

        MuJoCo resets mjData when it detects this, so the state after such a step is not the run's.
        """
        for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                  mujoco.mjtWarning.mjWARN_BADQPOS):
            stat = self.data.warning[int(w)]
            if stat.number > 0:
                return int(stat.lastinfo)
        return None

    def bad_control_joint(self) -> int | None:
        """The joint (1-3) whose actuator force MuJoCo found non-finite or huge since the last reset, else None.

        MuJoCo warns ("the simulation is unstable"), sets the force to zero and goes on.
        """
        stat = self.data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)]
        if stat.number > 0:
            hits = np.flatnonzero(self._actuators == int(stat.lastinfo))
            return int(hits[0]) + 1 if len(hits) else 3
        return None

    def joint_of_dof(self, dof: int) -> int:
        """1, 2 or 3: the arm joint a MuJoCo dof belongs to (the linkage's dofs belong to joint 3)."""
        for j, v in enumerate(self._jv):
            if dof == v:
                return j + 1
        return 3

    def update_pressures(self) -> None:
        """Bring the chamber pressures up to ``data.time`` now.

        The callback integrates a step's pressures at the start of the next step,
        so right after ``mj_step`` the stored pressures are one step old. This runs
        that pending update (with the command the step ran under), as the next
        step or an ``mj_forward`` would; it does nothing when none is pending.
        """
        if self.data.time > self.data.userdata[UD_LAST_TIME]:
            self._run_callback()

    def measurements(self) -> Measurements:
        """The sensor readings a controller may use, all at ``data.time`` (pressures updated first)."""
        self.update_pressures()
        return Measurements(self.time, self.joint_positions, self.joint_velocities,
                            self.head_pressures, self.rod_pressures)

    def get_state(self) -> np.ndarray:
        """Full integration state (mechanics, pressures, held commands) for checkpointing."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state :meth:`get_state` returned (a ValueError for one of another size or not finite:
        a NaN state was taken, and MuJoCo's next step reset the arm with only a warning)."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        size = mujoco.mj_stateSize(self.model, spec)
        try:
            state = np.asarray(state, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"state: expected get_state()'s array of {size} numbers, got {state!r}"[:200]) from None
        if state.shape != (size,):
            raise ValueError(f"state: expected get_state()'s array of {size} numbers, got shape {state.shape}")
        if not np.all(np.isfinite(state)):
            raise ValueError("state: must be finite (get_state() never returns NaN or inf)")
        mujoco.mj_setState(self.model, self.data, state, spec)
