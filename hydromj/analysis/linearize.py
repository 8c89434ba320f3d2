"""The plant's linear model about an operating point, by finite differences through the plant itself.

:func:`linearize` builds a :class:`hydromj.physics.plant.Plant` for the configuration and
differentiates it; nothing is re-derived here, so the linear model cannot drift
from the plant. The state is (q, qdot, P_head, P_rod), 12 (15 with spool
dynamics, ``hydraulics.spool_bandwidth > 0``: the spool openings), the inputs the
three valve voltages, the outputs the joint angles and the six pressures.

Two ways to differentiate (``method``)
--------------------------------------
``"step"`` (default): the plant's physics step itself, one ``mj_step`` with the
plant's hydraulics callback, on MuJoCo's whole state (all five dofs, so the rod
pin's soft constraint too). The one-step map (Ad, Bd) is turned into continuous
time by the matrix logarithm of [[Ad, Bd], [0, I]] (exactly the inverse of the
zero-order hold at physics_dt), and the pin's own coordinates (two dofs, modes near
800 Hz) are eliminated quasi-statically (singular perturbation). This is the plant
as it is simulated, integrator and all: where the simulation depends on its
step (a friction regularisation tied to physics_dt, symplectic Euler's
O((omega dt)^2) frequency error), so does the model, and its modes are the
ones a time-domain run of the plant rings at.

``"forward"``: the continuous-time equations, d/dt (q, qdot, P) = (qdot, qddot,
dP/dt) with qddot from MuJoCo's forward dynamics (``mj_forward``: the pin held
rigid by placing the linkage consistently, joint friction as the plant models
it, the payload, the forces the plant's callback writes from the pressures) and
dP/dt from :func:`hydromj.physics.hydraulics.chamber_rates` with the plant's rows: the
dt -> 0 limit of the same plant.

Finite-difference steps are central and scaled per state: 1e-6 of 1 rad, 1 rad/s,
the supply pressure (about 1e7 Pa) and 1 V.

The operating point
-------------------
By default it is the steady state that holds the pose: zero velocity, the
actuator forces of :meth:`Plant.holding_forces` and, per actuator, the chamber
pressures and small valve opening at which the valve's flow into each chamber
equals the internal leak flow out of it, so every rate is zero (without it
joint 3's small chambers equalise through the leak within milliseconds and the
arm sags: ``Plant.reset``'s pressures are not a steady state with leakage on).
With leakage off that opening is zero and the pressures are
:func:`hydraulics.hold_pressures`, the plant's reset state. Where the opening is
not zero the valve's slope is the one-sided one of the side it is open to (the
finite-difference step in u stays below the opening). Where it is zero, the
valve null, the flow law's slope in u jumps with sign(u) (the pressure drops
differ): the central difference there gives the two-sided average of the two
one-sided slopes, exactly (the flows are linear in u on each side); on joint 1
at rest (P1 = P2 = (Ps + Pr) / 2) both sides are equal anyway.

Friction is differentiated as the plant has it: about zero speed a regularised
Coulomb term acts like a steep viscous slope, and so it does here. The model
holds while every joint speed stays inside that band and no chamber reaches the
cavitation floor.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.linalg import expm, logm

from ..physics import hydraulics
from ..params import PlantConfig, plant_config
from ..physics.callback import JOINTS, UD_HEAD, UD_LAST_TIME, UD_ROD, UD_SPOOL, UD_VALVE, callback_constants
from ..physics.plant import Plant
from .operating_point import check_pose as _check_pose, operating_point as _operating_point, plant_for as _plant_for

__all__ = ["LinearModel", "Modes", "linearize", "modes", "FD_RELATIVE_STEP", "METHODS"]


def _control():
    """python-control, or None: imported on first use (it imports matplotlib, a second on import hydromj)."""
    try:
        import control
    except ImportError:  # optional: pip install hydromj[control]
        return None
    return control


#: Finite-difference step relative to each state's scale (1 rad, 1 rad/s, the supply pressure, 1 V).
FD_RELATIVE_STEP = 1e-6

_ACTUATORS = ("joint1", "joint2", "joint3")
#: How the derivatives are taken: through the plant's physics step (default) or its forward dynamics.
METHODS = ("step", "forward")


@dataclass(frozen=True)
class Modes:
    """Oscillatory eigenpairs of a linear model, sorted by natural frequency.

    Attributes
    ----------
    frequency_hz : ndarray
        Undamped natural frequencies |s| / 2 pi (Hz), one per complex pair.
    damping : ndarray
        Damping ratios -Re(s) / |s|.
    eigenvalues : ndarray
        The eigenvalue with positive imaginary part of each pair (1/s).
    real_eigenvalues : ndarray
        The real eigenvalues (1/s): first-order and overdamped modes.
    vectors : ndarray, shape (n, pairs)
        The (right) eigenvector of each pair's ``eigenvalues`` entry, in the state's order.
    """

    frequency_hz: np.ndarray
    damping: np.ndarray
    eigenvalues: np.ndarray
    real_eigenvalues: np.ndarray
    vectors: np.ndarray


def modes(a: np.ndarray, imag_tol: float = 1e-9, min_frequency_hz: float = 0.01) -> Modes:
    """Natural frequencies (Hz) and damping ratios of the oscillatory eigenpairs of ``a``.

    Parameters
    ----------
    a : (n, n) array_like
        State matrix of a continuous-time model (1/s).
    imag_tol : float, optional
        Eigenvalues with |Im s| <= imag_tol |s| count as real.
    min_frequency_hz : float, optional
        Pairs slower than this count as real too (the numerical dust of the model's near-zero
        eigenvalues: the pressure levels and the slow sag the leak and friction leave).
    """
    ev, vec = np.linalg.eig(np.asarray(a, dtype=float))
    mag = np.abs(ev)
    is_complex = (np.abs(ev.imag) > imag_tol * np.maximum(mag, 1e-300)) & (mag > 2 * math.pi * min_frequency_hz)
    upper = np.flatnonzero(is_complex & (ev.imag > 0))
    upper = upper[np.argsort(mag[upper], kind="stable")]
    pairs = ev[upper]
    real = np.sort(ev[~is_complex].real)
    w = np.abs(pairs)
    return Modes(w / (2 * math.pi), -pairs.real / w, pairs, real, vec[:, upper])


@dataclass(frozen=True)
class LinearModel:
    """dx/dt = A dx + B du, dy = C dx + D du about an operating point (continuous time, dt = 0).

    Deviations from the operating point: states ``state_names`` (rad, rad/s, Pa; V for spool
    openings), inputs the three valve voltages (V), outputs the joint angles (rad) and the six
    chamber pressures (Pa).

    Attributes
    ----------
    A, B, C, D : ndarray
        State-space matrices, SI units.
    state_names, input_names, output_names : tuple of str
        Signal labels, in the order of the matrices' rows and columns.
    state : ndarray
        The operating point's state (q, qdot, P_head, P_rod[, spool]).
    valve_commands : ndarray
        The operating point's valve voltages (V).
    payload : float
        Payload (N) the model was built with.
    drift : ndarray
        dx/dt at the operating point: zero (to the solver's precision) at the default holding
        point; not zero when the caller's pressures or commands are not a steady state.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    state: np.ndarray
    valve_commands: np.ndarray
    payload: float
    drift: np.ndarray = field(repr=False)

    @property
    def pose(self) -> np.ndarray:
        return self.state[:3].copy()

    @property
    def head_pressures(self) -> np.ndarray:
        return self.state[6:9].copy()

    @property
    def rod_pressures(self) -> np.ndarray:
        return self.state[9:12].copy()

    def modes(self) -> Modes:
        """The oscillatory modes of ``A`` (:func:`modes`)."""
        return modes(self.A)

    def to_statespace(self):
        """The model as a ``control.StateSpace`` (needs ``pip install hydromj[control]``).

        It is continuous (``dt=0``). ``sys.sample(ctrl_dt)`` gives the zero-order-hold model of
        a digital loop, but note that the hydraulic modes (41-899 Hz over the paper's
        trajectories, ``scripts/modes.py``) lie far above the
        Nyquist limit of the 10 ms control loop (50 Hz): sampled at ctrl_dt they alias, and a
        controller designed on that model sees them only folded. Sample at the physics step or
        design in continuous time for anything that touches them.
        """
        control = _control()
        if control is None:
            raise ImportError("to_statespace needs the python-control package: pip install hydromj[control]")
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.state_names),
                          inputs=list(self.input_names), outputs=list(self.output_names))


class _PlantRates:
    """dx/dt of the plant's reduced state, evaluated through a Plant's mjData and hydraulics rows."""

    def __init__(self, plant: Plant):
        self.plant = plant
        c = callback_constants(plant.model, plant.config)
        self.rows = [tuple(float(v) for v in r[:11]) for r in c["rows"]]
        self.limit = c["limit"]
        self.null_offset = c["null_offset"]
        self.spool_rate = 2 * math.pi * plant.config.hydraulics.spool_bandwidth
        self.nx = 15 if self.spool_rate > 0 else 12
        self.dofs = [int(plant.model.jnt_dofadr[plant.model.joint(n).id]) for n in JOINTS]

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        p = self.plant
        d = p.data
        p.set_joint_state(x[:3], x[3:6], within_range=False)  # the linkage placed consistently: the pin's gap is zero
        d.userdata[UD_HEAD] = x[6:9]
        d.userdata[UD_ROD] = x[9:12]
        d.userdata[UD_LAST_TIME] = d.time  # the callback then only writes the forces from these pressures
        mujoco.mj_forward(p.model, d)
        xa, va = p.actuator_positions, p.actuator_velocities
        commanded = [hydraulics.valve_opening(0.0, float(u[j]), self.limit, 1.0, self.null_offset[j])
                     for j in range(3)]
        opening = x[12:15] if self.spool_rate > 0 else commanded
        out = np.empty(self.nx)
        out[:3] = x[3:6]
        out[3:6] = d.qacc[self.dofs]
        for j in range(3):
            out[6 + j], out[9 + j], _, _ = hydraulics.chamber_rates(
                float(xa[j]), float(va[j]), float(x[6 + j]), float(x[9 + j]), float(opening[j]), *self.rows[j])
        if self.spool_rate > 0:
            out[12:15] = self.spool_rate * (np.asarray(commanded) - x[12:15])
        return out


class _PlantStep:
    """One physics step of the Plant on MuJoCo's whole state z = (qpos, qvel, P_head, P_rod[, spool]).

    The linkage's barrel and piston have coordinates of their own, tied to joint 3 by the rod
    pin, a soft constraint; ``lift`` (nz, nx) maps a reduced state (q, qdot, pressures[, spool])
    to z with the linkage placed consistently (Plant.set_joint_state), ``deflection`` (nz, nz - nx)
    spans the pin's own coordinates (the linkage's qpos and qvel moved alone).
    """

    def __init__(self, plant: Plant, rates: _PlantRates, x0: np.ndarray, u0: np.ndarray,
                 scale: np.ndarray, relative_step: float):
        m = plant.model
        self.plant, self.nx = plant, rates.nx
        self.nq, self.nv = m.nq, m.nv
        self.nz = m.nq + m.nv + rates.nx - 6
        self.dt = float(m.opt.timestep)
        rates(x0, u0)  # the operating point in mjData, as the start of every step
        self.start = plant.get_state()
        self.z0 = self.full(x0)
        self.lift = np.empty((self.nz, self.nx))
        for i in range(self.nx):
            h = relative_step * scale[i]
            e = np.zeros(self.nx)
            e[i] = h
            self.lift[:, i] = (self.full(x0 + e) - self.full(x0 - e)) / (2 * h)
        arm_q = [int(m.jnt_qposadr[m.joint(n).id]) for n in JOINTS]
        linkage = [i for i in range(m.nq) if i not in arm_q]
        dofs = [int(m.jnt_dofadr[m.joint(n).id]) for n in JOINTS]
        linkage_v = [i for i in range(m.nv) if i not in dofs]
        cols = linkage + [m.nq + i for i in linkage_v]
        self.deflection = np.zeros((self.nz, len(cols)))
        self.deflection[cols, np.arange(len(cols))] = 1.0

    def full(self, x: np.ndarray) -> np.ndarray:
        p = self.plant
        p.set_joint_state(x[:3], x[3:6], within_range=False)  # a finite difference may step past a range's edge
        return np.concatenate([p.data.qpos, p.data.qvel, x[6:]])

    def __call__(self, z: np.ndarray, u: np.ndarray) -> np.ndarray:
        p = self.plant
        d = p.data
        nq, nv = self.nq, self.nv
        p.set_state(self.start)  # time, warm start and userdata as at the operating point
        d.qpos[:] = z[:nq]
        d.qvel[:] = z[nq:nq + nv]
        k = nq + nv
        d.userdata[UD_HEAD] = z[k:k + 3]
        d.userdata[UD_ROD] = z[k + 3:k + 6]
        if self.nz > k + 6:
            d.userdata[UD_SPOOL] = z[k + 6:k + 9]
        d.userdata[UD_VALVE] = u
        p.step()
        p.update_pressures()  # the step's pressure update, with the command it ran under
        out = [d.qpos, d.qvel, p.head_pressures, p.rod_pressures]
        return np.concatenate(out + [p.valve_openings] if self.nz > k + 6 else out)


def _reduce(step: _PlantStep, a_full: np.ndarray, b_full: np.ndarray):
    """Eliminate the rod pin's coordinates w quasi-statically (singular perturbation: dw/dt = 0).

    In the coordinates z = lift x + deflection w the pin's modes (about 800 Hz, MuJoCo's soft
    constraint) sit in the w block; dw/dt = 0 leaves A = Axx - Axw Aww^-1 Awx, B = Bx - Axw Aww^-1 Bw.
    Dropping w instead (the pin rigid) would leave the pin's own damping on the slow modes.
    """
    t = np.hstack([step.lift, step.deflection])
    t_inv = np.linalg.inv(t)
    a, b = t_inv @ a_full @ t, t_inv @ b_full
    n = step.nx
    gain = np.linalg.solve(a[n:, n:], np.hstack([a[n:, :n], b[n:]]))
    return a[:n, :n] - a[:n, n:] @ gain[:, :n], b[:n] - a[:n, n:] @ gain[:, n:]


def _log_near_identity(m: np.ndarray, max_terms: int = 100) -> np.ndarray | None:
    """log m = 2 artanh(y) = 2 (y + y^3/3 + y^5/5 + ...), y = (m - I)(m + I)^-1, or None if it does not
    converge. Every eigenvalue z of a one-step map with |s| dt < 1 has |(z - 1)/(z + 1)| < 0.5, so a
    dozen terms reach round-off."""
    eye = np.eye(m.shape[0])
    y = np.linalg.solve((m + eye).T, (m - eye).T).T
    y2 = y @ y
    term, out = y, y.copy()
    for k in range(1, max_terms):
        term = term @ y2
        add = term / (2 * k + 1)
        out += add
        if np.abs(add).max() <= 1e-16 * np.abs(out).max():
            return 2.0 * out
    return None


def _continuous_from_step(ad: np.ndarray, bd: np.ndarray, dt: float, scale: np.ndarray):
    """(A, B) whose zero-order hold over ``dt`` is (ad, bd): the principal matrix logarithm of
    [[ad, bd], [0, I]], taken in scaled coordinates (the entries span 20 orders of magnitude)."""
    nx, nu = bd.shape
    d = np.concatenate([scale, np.ones(nu)])
    aug = np.zeros((nx + nu, nx + nu))
    aug[:nx, :nx], aug[:nx, nx:], aug[nx:, nx:] = ad, bd, np.eye(nu)
    scaled = aug * d[None, :] / d[:, None]
    log = _log_near_identity(scaled)
    if log is None:  # the series did not converge: scipy's general (and, on shared cores, slow) logm
        with warnings.catch_warnings():  # scipy warns at error estimates of 1e-13; checked below instead
            warnings.simplefilter("ignore", RuntimeWarning)
            log = logm(scaled)
        if np.abs(log.imag).max() > 1e-9 * max(1.0, np.abs(log.real).max()):
            raise RuntimeError("the plant's one-step map has no real logarithm (a mode beyond omega*dt = pi)")
        log = log.real
    if np.abs(expm(log) - scaled).max() > 1e-8 * np.abs(scaled).max():
        raise RuntimeError("the logarithm of the plant's one-step map is inaccurate")
    log = log * d[:, None] / d[None, :] / dt
    return log[:nx, :nx], log[:nx, nx:]


def linearize(config: PlantConfig | None, pose, pressures=None, payload: float = 0.0,
              valve_commands=None, method: str = "step", relative_step: float = FD_RELATIVE_STEP) -> LinearModel:
    """Linearise the plant about a pose held still.

    Parameters
    ----------
    config : PlantConfig or None
        Plant parameters (Table 1 defaults when None); friction, leakage, spool and valve limit
        as configured.
    pose : array_like, shape (3,)
        Joint angles (rad).
    pressures : (array_like, array_like), optional
        Head and rod chamber pressures (Pa, 3 each). Default: the holding point
        (:func:`hydraulics.leak_holding_point` per actuator, see the module docstring).
    payload : float, optional
        Payload weight (N) at the tool.
    valve_commands : array_like, shape (3,), optional
        Valve voltages of the operating point (V). Default: the holding point's openings when
        ``pressures`` is None, else zero (the valve null: two-sided average slope).
    method : {"step", "forward"}, optional
        Differentiate the plant's physics step (default; the model's modes are the simulated
        plant's) or its continuous-time equations (the dt -> 0 limit); see the module docstring.
    relative_step : float, optional
        Central-difference step relative to each state's scale: 1 rad, 1 rad/s, the supply
        pressure, 1 V (capped at a tenth of a non-zero operating opening, so that the step
        stays on the side the valve is open to).

    Returns
    -------
    LinearModel
        A, B, C, D (continuous time) with signal names; ``to_statespace()`` for python-control.

    Notes
    -----
    Joint friction is differentiated as the plant has it: about zero speed a regularised
    Coulomb term acts like a steep viscous slope, and so does it here. The linear model holds
    while every joint speed stays inside that band and the pressures stay off the cavitation
    floor. A discrete model for a digital loop: ``to_statespace().sample(ctrl_dt)``, but see
    :meth:`LinearModel.to_statespace` on the hydraulic modes and the 10 ms loop's Nyquist limit.

    Examples
    --------
    >>> import numpy as np
    >>> from hydromj import linearize
    >>> modes = linearize(None, np.radians([0, 40, 50])).modes()
    >>> np.round(modes.frequency_hz).tolist()  # the third hydraulic mode is overdamped at this pose
    [151.0, 182.0]
    """
    cfg = plant_config(config)
    if method not in METHODS:
        raise ValueError(f"unknown method '{method}' (choose from: {', '.join(METHODS)})")
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be three finite joint angles in rad, got {pose.tolist()}")
    previous = mujoco.get_mjcb_control()
    try:
        plant = _plant_for(cfg)
        _check_pose(plant, pose)
        plant.reset(q0=pose, payload=payload)
        rates = _PlantRates(plant)
        x0, u0 = _operating_point(plant, rates, pressures, valve_commands)
        scale = _state_scale(cfg, rates.nx)
        if method == "forward":
            a, b = _jacobians(rates, x0, u0, scale, relative_step)
            drift = rates(x0, u0)
        else:
            step = _PlantStep(plant, rates, x0, u0, scale, relative_step)
            full_scale = np.concatenate([np.ones(step.nq + step.nv), scale[6:]])
            ad, bd = _jacobians(step, step.z0, u0, full_scale, relative_step)
            a, b = _reduce(step, *_continuous_from_step(ad, bd, step.dt, full_scale))
            drift = rates(x0, u0)  # (one step from x0 would show the soft pin settling, not a drift)
    finally:
        mujoco.set_mjcb_control(previous)  # leave the process-global callback as it was
    nx = rates.nx
    state_names = ([f"q[{n}]" for n in _ACTUATORS] + [f"qdot[{n}]" for n in _ACTUATORS]
                   + [f"p_head[{n}]" for n in _ACTUATORS] + [f"p_rod[{n}]" for n in _ACTUATORS])
    if nx == 15:
        state_names += [f"spool[{n}]" for n in _ACTUATORS]
    outputs = [0, 1, 2] + list(range(6, 12))
    c = np.zeros((len(outputs), nx))
    c[np.arange(len(outputs)), outputs] = 1.0
    return LinearModel(a, b, c, np.zeros((len(outputs), 3)), tuple(state_names),
                       tuple(f"u[{n}]" for n in _ACTUATORS), tuple(state_names[i] for i in outputs),
                       x0, u0, float(payload), drift)


def _state_scale(cfg: PlantConfig, nx: int) -> np.ndarray:
    """Each state's scale: 1 rad, 1 rad/s, the supply pressure, 1 V."""
    return np.concatenate([np.ones(6), np.full(6, cfg.hydraulics.supply_pressure), np.ones(nx - 12)])


def _jacobians(rates, x0, u0, scale: np.ndarray, relative_step: float):
    """Central differences of rates(x, u) (a rate or a one-step map) in x and u."""
    n = x0.size
    a = np.empty((n, n))
    for i in range(n):
        h = relative_step * scale[i]
        e = np.zeros(n)
        e[i] = h
        a[:, i] = (rates(x0 + e, u0) - rates(x0 - e, u0)) / (2 * h)
    b = np.empty((n, 3))
    for i in range(3):
        h = relative_step if u0[i] == 0.0 else min(relative_step, 0.1 * abs(u0[i]))
        e = np.zeros(3)
        e[i] = h
        b[:, i] = (rates(x0, u0 + e) - rates(x0, u0 - e)) / (2 * h)
    return a, b
