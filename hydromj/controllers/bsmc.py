"""Backstepping sliding mode control (BSMC), eqs 10-21 of the paper, and its sampled-data form.

Position loop (step 1), with e = q - q_d and z1 = int e dt:

    s1   = de + lam1 e + lam_i z1                                         (10, + integral)
    x2s  = qd_d - lam1 e - lam_i z1,   dx2s = qdd_d - lam1 de - lam_i e    (11)
    x3d  = J^-1 (C0 x2s + G0 + M0 dx2s - K1 s1 - eta1 tanh(s1/psi1))     (14)

x3d is the desired *actuator* force (N m for the rotary actuators, N for the
cylinder); J x3d is the desired joint torque.

Torque loop (step 2), with x3 = A1 P1 - A2 P2 from the measured pressures:

    e3 = x3 - x3d,   s2 = e3 + lam2 z3,   z3 = int e3 dt                 (15, 19)
    u  = F2^-1 (dx3d - F1 v - K2 s2 - lam2 e3 - c J^T s1 - eta2 tanh(s2/psi2))   (21)

The paper's form (preset ``paper``, and ``tuned-1e-4`` at one update per
physics step) takes v = qd, the measured velocity, c = 1 (the cross term that
cancels s1^T J e3 of (18)), dx3d as the backward difference of x3d, no integral
(lam_i = 0) and no command limit.

At the rig's 10 ms (``tuned-10ms``) that form is not a sampled-data design:
-F1 qd / F2 is positive velocity feedback with unit loop gain (it cancels the
oil column's stiffness), K2 Ts was 7-10 and the differenced x3d carried the
switching term's chatter. The sampled-data form (docs/paper-notes.md has the
derivation and the measurements):

- v = x2s: the valve's flow feed-forward for the *desired* velocity. e3 then
  obeys de3/dt = F1 s1 + ..., the oil spring's passive coupling, which cancels
  s1^T J e3 when V2 weights e3 by the hydraulic compliance J/|F1|; the cross
  term is dropped (c = 0). In general v = x2s + kappa_v s1 (kappa_v = 1: the
  measured velocity; at 1e-4 s joint 3 uses -0.5, damping through the valve).
- dx3d from a critically damped second-order command filter on x3d (command-
  filtered backstepping): x3d is replaced by the filter's output and dx3d by
  its rate, so no difference of the switching term reaches the valve.
- the force loop left open at 10 ms (K2 = lam2 = eta2 = 0: its sampled gain would be K2 Ts where the
  chambers hold their oil and K2 tau_leak where the leak drains them, and no K2 fits both); lam1 Ts
  well below 1 and a boundary layer psi1 wide enough that eta1/psi1 is a sampled loop's gain.
- integral action for the steady flow disturbance the nominal model does not know (the leakage a held
  load drives, flow-gain errors): an integral sliding surface (lam_i) on joints 1-2 and, on joint 3,
  whose flow gain |F1|/F2 varies tenfold along the stroke, an integral on the valve command in volts
  (ki_valve).
- F2 floored at a fraction of its full-drop value (f2_floor), so a pressure sample near supply or
  tank never turns an ordinary bracket into kilovolts.
- the command limited to the valve's +-u_max with conditional integration
  (z1 and z3 hold while the command is at the limit): no wind-up.

F2 depends on sign(u) (eq 7); F2 > 0, so sign(u) = sign of the bracket in (21)
and F2 is evaluated with that sign. Table 2's c1 and c2 are lam1 and lam2.

The step is the kernel :func:`bsmc_step` over flat arrays whose layouts are the
:class:`~hydromj.layout.Layout` tables below; its pieces are shared
with ABSMC's kernel. Gains are read at :meth:`BSMC.reset`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .nominal import NominalModel
from .nominal import (C_KQ1, C_KQ2, C_LEAK, C_PR, C_PS, C_A1, C_A2, N_CONSTANTS, T_C, T_F1, T_G, T_J, T_K1, T_K2,
                       T_M, N_TERMS, leak_command, nominal_terms_into, valve_gain)
from .base import FAST_DT, X, KernelController, command_limit
from .load_estimator import leak_regime, leak_scale_update, load_regressors, load_update
from ..layout import Layout

KERNEL_BSMC = 2

#: Gains per joint (three each), in the order of the gains array.
GAIN_NAMES = ("lam1", "lam2", "eta1", "eta2", "k1", "k2", "psi1", "psi2", "lam_i", "ki_valve", "u_max", "f2_floor",
              "kappa_v", "leak_ff", "f2_pressure_gain")
#: The load estimator behind the leak feed-forward (hydromj.controllers.load_estimator), per joint:
#: its time constant (s; 0: off), the tool-mass bounds (kg) and the Coulomb-torque bound (N m).
LOAD_GAIN_NAMES = ("load_tau", "load_mass_min", "load_mass_max", "load_coulomb_max", "load_error_max",
                   "leak_regime_onset", "kappa_leak",
                   "leak_scale_tau", "leak_scale_max")  # the leak-size estimator: time constant (s; 0: off), bound
GAINS = Layout("BsmcGains", [(n, 3) for n in GAIN_NAMES] + [(n, 3) for n in LOAD_GAIN_NAMES] + [
    ("load_band", 1),        # rad/s: the Coulomb regressor's linear band
    ("cross", 1),            # weight of the -J^T s1 cross term (1 in the paper)
    ("filtered", 1),         # 1: command filter on x3d, 0: backward difference
    ("filter_phi", 12),      # per joint: the filter's 2x2 transition matrix over dt, row-major
    ("filter_gamma", 6),     # per joint: its 2x1 input matrix
    ("dt", 1),
    ("nominal", N_CONSTANTS),
])
STATE = Layout("BsmcState", [
    ("z3", 3),               # int e3 dt
    ("z1", 3),               # int e dt (the integral sliding surface)
    ("x3d_prev", 3),         # last step's raw x3d (backward difference)
    ("x3d_filtered", 3),     # the command filter's output and rate
    ("x3d_rate", 3),
    ("saturated", 3),        # 1 where last step's command was at the limit
    ("p_head_lp", 3),        # the pressures F2 is scheduled on, low-passed (f2_pressure_hz > 0)
    ("p_rod_lp", 3),
    ("load_mass", 3),        # the load estimator's tool mass (kg) and Coulomb torque (N m) per joint
    ("load_coulomb", 3),
    ("leak_scale", 3),       # the leak-size estimator's theta_L (plant leak over nominal; 1 until it learns)
    ("command_prev", 3),     # last step's command and measured actuator force (the period's flow balance)
    ("force_prev", 3),
    ("started", 1),
])
WORK = Layout("BsmcWork", [("terms", N_TERMS), ("e", 3), ("de", 3), ("x2s", 3), ("dx2s", 3), ("dx3d", 3),
                           ("zero", 3),
                           ("leak_regime", 3),   # load_estimator.leak_regime of this step (0: the chambers hold)
                           ("leak_scale_rate", 3),  # |d theta_L / dt| of this step (1/s)
                           ("integral_command", 3)])  # V: the integral action's share of this step's command
SIGNALS = (("torque_desired", 3), ("force_desired", 3), ("force_error", 3), ("s1", 3), ("s2", 3),
           ("leak_scale", 3))  # the leak-size estimator's theta_L (1 where it is off)
SIG = Layout("BsmcSignals", SIGNALS)
#: x3's unit per joint: the rotary actuators' A P is a torque, the cylinder's a force.
ACTUATOR_FORCE_UNITS = ("N m", "N m", "N")
SIGNAL_UNITS = {"torque_desired": "N m", "force_desired": ACTUATOR_FORCE_UNITS, "force_error": ACTUATOR_FORCE_UNITS,
                "s1": "rad/s", "s2": ACTUATOR_FORCE_UNITS, "leak_scale": "1"}
G, S, W, Y = GAINS.at, STATE.at, WORK.at, SIG.at


@kernel
def position_errors(g, s, w, x, sig):
    """Nominal terms into ``w``; e, de, x2s, dx2s into ``w`` and s1 into ``sig`` (eqs 10, 11)."""
    nominal_terms_into(x[X.q], x[X.q + 1], x[X.q + 2], x[X.qd], x[X.qd + 1], x[X.qd + 2],
                       g[G.nominal:G.nominal + N_CONSTANTS], w)
    for j in range(3):
        lam1, lam_i = g[G.lam1 + j], g[G.lam_i + j]
        e = x[X.q + j] - x[X.q_ref + j]
        de = x[X.qd + j] - x[X.qd_ref + j]
        z1 = s[S.z1 + j]
        w[W.e + j] = e
        w[W.de + j] = de
        sig[Y.s1 + j] = de + lam1 * e + lam_i * z1
        w[W.x2s + j] = x[X.qd_ref + j] - lam1 * e - lam_i * z1
        w[W.dx2s + j] = x[X.qdd_ref + j] - lam1 * de - lam_i * e


@kernel
def actuator_force(c, x, j):
    """The measured actuator force of joint ``j`` (N, or N m for the rotary actuators): A1 P1 - A2 P2."""
    return c[C_A1 + j] * x[X.p_head + j] - c[C_A2 + j] * x[X.p_rod + j]


@kernel
def nominal_force(w, x, j, velocity):
    """The actuator force the nominal model needs on joint ``j``, (C qd + M qdd_ref + G) / J, at the
    velocities ``x[velocity:velocity + 3]`` (the measured X.qd or the reference's X.qd_ref)."""
    r = 3 * j
    return (w[T_C + r] * x[velocity] + w[T_C + r + 1] * x[velocity + 1] + w[T_C + r + 2] * x[velocity + 2]
            + w[T_M + r] * x[X.qdd_ref] + w[T_M + r + 1] * x[X.qdd_ref + 1]
            + w[T_M + r + 2] * x[X.qdd_ref + 2] + w[T_G + j]) / w[T_J + j]


@kernel
def desired_force(g, s, w, x, sig, comp1, eta1):
    """tau_d = J x3d of (14)/(33) with D1hat = ``comp1``; x3d (filtered or not), dx3d, e3 and s2 (15, 19).

    Writes tau_d, x3d, e3, s2 into ``sig`` and dx3d into ``w``.
    """
    dt = g[G.dt]
    started = s[S.started] != 0.0
    filtered = g[G.filtered] != 0.0
    for j in range(3):
        r = 3 * j
        cx = w[T_C + r] * w[W.x2s] + w[T_C + r + 1] * w[W.x2s + 1] + w[T_C + r + 2] * w[W.x2s + 2]
        mx = w[T_M + r] * w[W.dx2s] + w[T_M + r + 1] * w[W.dx2s + 1] + w[T_M + r + 2] * w[W.dx2s + 2]
        s1 = sig[Y.s1 + j]
        tau = (cx + w[T_G + j] + mx - g[G.k1 + j] * s1 + comp1[j]
               - eta1[j] * math.tanh(s1 / g[G.psi1 + j]))
        x3d = tau / w[T_J + j]
        if filtered:
            if not started:  # start the filter at rest on its input
                s[S.x3d_filtered + j] = x3d
                s[S.x3d_rate + j] = 0.0
            xf, vf = s[S.x3d_filtered + j], s[S.x3d_rate + j]
            p = G.filter_phi + 4 * j
            q = G.filter_gamma + 2 * j
            w[W.dx3d + j] = vf
            sig[Y.force_desired + j] = xf
            # advance the filter to the next instant (its output now is the state before the update)
            s[S.x3d_filtered + j] = g[p] * xf + g[p + 1] * vf + g[q] * x3d
            s[S.x3d_rate + j] = g[p + 2] * xf + g[p + 3] * vf + g[q + 1] * x3d
        else:
            w[W.dx3d + j] = (x3d - s[S.x3d_prev + j]) / dt if started else 0.0
            sig[Y.force_desired + j] = x3d
        s[S.x3d_prev + j] = x3d
        sig[Y.torque_desired + j] = sig[Y.force_desired + j] * w[T_J + j]
    c = g[G.nominal:G.nominal + N_CONSTANTS]
    for j in range(3):
        x3 = actuator_force(c, x, j)
        e3 = x3 - sig[Y.force_desired + j]
        sig[Y.force_error + j] = e3
        sig[Y.s2 + j] = e3 + g[G.lam2 + j] * s[S.z3 + j]


@kernel
def scheduling_pressures(a, s, i1, i2, p1, p2, first):
    """The pressures F2 is scheduled on: the measured ones (a = 0), or their first-order low-pass of
    per-sample gain ``a`` kept in ``s[i1]``, ``s[i2]`` (at one update per physics step F2 at the raw
    pressures feeds the undamped oil column back into the valve; docs/paper-notes.md)."""
    if a <= 0.0:
        return p1, p2
    if first:
        s[i1], s[i2] = p1, p2
    else:
        s[i1] = s[i1] + a * (p1 - s[i1])
        s[i2] = s[i2] + a * (p2 - s[i2])
    return s[i1], s[i2]


@kernel
def valve_command(g, s, w, x, u, sig, comp2, eta2, offset):
    """u of (21)/(34) with D2hat = ``comp2``: the bracket v, then v / F2 with F2 at sign(v), minus the
    valve offset ``offset`` (V), limited to u_max."""
    c = g[G.nominal:G.nominal + N_CONSTANTS]
    for j in range(3):
        s2, e3 = sig[Y.s2 + j], sig[Y.force_error + j]
        # the velocity whose flow is fed forward: x2s + kappa_v s1 = x2s + kappa_v (qd - x2s);
        # kappa_v = 1 is the measured velocity (the paper), 0 the desired one, < 0 adds damping
        # valve damping where the leak makes the actuator a force source (load_estimator.leak_regime)
        theta = leak_scale(g, s, w, x, j, c)
        sig[Y.leak_scale + j] = theta
        leak = c[C_LEAK + j] * theta  # the leak the plant is estimated to have
        regime = leak_regime(w[T_K1 + j], w[T_K2 + j], c[C_A1 + j], c[C_A2 + j], leak, g[G.dt],
                             g[G.leak_regime_onset + j])
        w[W.leak_regime + j] = regime
        kappa_v = g[G.kappa_v + j] + g[G.kappa_leak + j] * regime
        velocity = w[W.x2s + j] + kappa_v * sig[Y.s1 + j]
        v = (w[W.dx3d + j] - w[T_F1 + j] * velocity - g[G.k2 + j] * s2 - g[G.lam2 + j] * e3
             - g[G.cross] * w[T_J + j] * sig[Y.s1 + j] - comp2[j] - eta2[j] * math.tanh(s2 / g[G.psi2 + j]))
        p1, p2 = scheduling_pressures(g[G.f2_pressure_gain + j], s, S.p_head_lp + j, S.p_rod_lp + j,
                                      x[X.p_head + j], x[X.p_rod + j], s[S.started] == 0.0)
        f2 = valve_gain(w[T_K1 + j], w[T_K2 + j], c[C_KQ1 + j], c[C_KQ2 + j], p1, p2,
                        c[C_PS], c[C_PR], v >= 0.0)
        # the valve gain's floor, as a fraction of its full-drop value (eq 7 with Ps - Pr across each edge)
        floor = g[G.f2_floor + j] * (w[T_K1 + j] * c[C_KQ1 + j] + w[T_K2 + j] * c[C_KQ2 + j]) * math.sqrt(c[C_PS] - c[C_PR])
        if f2 < floor:
            f2 = floor
        cmd = v / f2 - offset[j] - g[G.ki_valve + j] * s[S.z1 + j]
        # the integral's share through the flow feed-forward and the valve integral: x2s + kappa_v s1 holds
        # -(1 - kappa_v) lam_i z1, which v = dx3d - F1 (x2s + kappa_v s1) - ... turns into +F1 (1 - kappa_v) lam_i z1.
        # Its path through x3d (K1 s1, and K2 e3 where the force loop is closed) is not counted
        w[W.integral_command + j] = (w[T_F1 + j] * (1.0 - kappa_v) * g[G.lam_i + j] * s[S.z1 + j] / f2
                                     - g[G.ki_valve + j] * s[S.z1 + j])
        if g[G.leak_ff + j] != 0.0:
            # the leak flow of the force the reference needs (nominal model, reference velocity and
            # acceleration): a feed-forward with no feedback path (docs/paper-notes.md)
            force = nominal_force(w, x, j, X.qd_ref)
            if g[G.load_tau + j] > 0.0:
                force += load_force(g, s, w, x, j, c)
            cmd += g[G.leak_ff + j] * leak_command(w[T_K1 + j], w[T_K2 + j], c[C_KQ1 + j], c[C_KQ2 + j], c[C_A1 + j],
                                                   c[C_A2 + j], leak, c[C_PS], c[C_PR], force)
        limit = g[G.u_max + j]
        s[S.saturated + j] = 0.0
        if cmd > limit:
            cmd = limit
            s[S.saturated + j] = 1.0
        elif cmd < -limit:
            cmd = -limit
            s[S.saturated + j] = 1.0
        u[j] = cmd
        s[S.command_prev + j] = cmd
        s[S.force_prev + j] = actuator_force(c, x, j)


@kernel
def leak_scale(g, s, w, x, j, c):
    """theta_L of actuator ``j`` after this sample (load_estimator.leak_scale_update; 1 while off): the period
    just ended balanced the held command's flow against the motion's, the force's change and the leak."""
    w[W.leak_scale_rate + j] = 0.0
    if g[G.leak_scale_tau + j] <= 0.0 or c[C_LEAK + j] <= 0.0:
        return 1.0
    if s[S.started] == 0.0:
        s[S.leak_scale + j] = 1.0
        return 1.0
    theta = s[S.leak_scale + j]
    if s[S.saturated + j] != 0.0:
        return theta  # the plant's valve gave less than the command: no balance to read
    p1, p2 = x[X.p_head + j], x[X.p_rod + j]
    u_prev = s[S.command_prev + j]
    f2 = valve_gain(w[T_K1 + j], w[T_K2 + j], c[C_KQ1 + j], c[C_KQ2 + j], p1, p2, c[C_PS], c[C_PR], u_prev >= 0.0)
    force = actuator_force(c, x, j)
    balance = f2 * u_prev + w[T_F1 + j] * x[X.qd + j] - (force - s[S.force_prev + j]) / g[G.dt]
    drain = (w[T_K1 + j] + w[T_K2 + j]) * c[C_LEAK + j]
    rate = g[G.dt] / g[G.leak_scale_tau + j]
    new = leak_scale_update(theta, balance, drain * (p1 - p2), rate if rate < 1.0 else 1.0,
                            g[G.leak_scale_max + j], drain * 0.05 * (c[C_PS] - c[C_PR]))
    w[W.leak_scale_rate + j] = abs(new - theta) / g[G.dt]
    s[S.leak_scale + j] = new
    theta = new
    return theta


@kernel
def load_force(g, s, w, x, j, c):
    """The load estimator's step for actuator ``j`` (hydromj.controllers.load_estimator): adapt the tool
    mass and Coulomb torque on the measured force's residual at the measured state, then return the
    force they add at the reference (pose and velocity): the share of the load the nominal model lacks."""
    band = g[G.load_band]
    nominal = nominal_force(w, x, j, X.qd)
    measured = actuator_force(c, x, j)
    phi_m, phi_c = load_regressors(j, x[X.q + 1], x[X.q + 2], x[X.qd + j], c, band)
    mass, coulomb = s[S.load_mass + j], s[S.load_coulomb + j]
    residual = measured - nominal - mass * phi_m - coulomb * phi_c
    rate = g[G.dt] / g[G.load_tau + j]
    if abs(w[W.e + j]) > g[G.load_error_max + j] or s[S.saturated + j] != 0.0:
        rate = 0.0  # learn from tracking, not from transients far off the reference nor against the limit
    mass, coulomb = load_update(mass, coulomb, phi_m, phi_c, residual, rate if rate < 1.0 else 1.0,
                                g[G.load_mass_min + j], g[G.load_mass_max + j], g[G.load_coulomb_max + j])
    s[S.load_mass + j], s[S.load_coulomb + j] = mass, coulomb
    phi_m, phi_c = load_regressors(j, x[X.q_ref + 1], x[X.q_ref + 2], x[X.qd_ref + j], c, band)
    return mass * phi_m + coulomb * phi_c


@kernel
def end_step(g, s, w, sig):
    """z3 += e3 dt and z1 += e dt (forward Euler), held where the command is at its limit; mark the step done."""
    dt = g[G.dt]
    for j in range(3):
        if s[S.saturated + j] == 0.0:
            s[S.z3 + j] = s[S.z3 + j] + sig[Y.force_error + j] * dt
            s[S.z1 + j] = s[S.z1 + j] + w[W.e + j] * dt
    s[S.started] = 1.0


@kernel
def bsmc_step(g, s, w, x, u, sig):
    """One BSMC step, eqs 10-21."""
    position_errors(g, s, w, x, sig)
    zero = w[W.zero:W.zero + 3]
    desired_force(g, s, w, x, sig, zero, g[G.eta1:G.eta1 + 3])
    valve_command(g, s, w, x, u, sig, zero, g[G.eta2:G.eta2 + 3], zero)
    end_step(g, s, w, sig)


def command_filter(hz: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation over ``dt`` of x'' = w^2 (u - x) - 2 w x', w = 2 pi hz.

    Returns (Phi 2x2, Gamma 2) so that [x, x'](k+1) = Phi [x, x'](k) + Gamma u(k).
    """
    from scipy.linalg import expm

    omega = 2.0 * math.pi * hz
    a = np.array([[0.0, 1.0], [-omega * omega, -2.0 * omega]])
    b = np.array([0.0, omega * omega])
    big = np.zeros((3, 3))
    big[:2, :2], big[:2, 2] = a * dt, b * dt
    e = expm(big)
    return e[:2, :2], e[:2, 2]


#: Table 2, BSMC (simulation column), verbatim; the forms the paper implies.
PAPER_BSMC = {
    "lam1": (60.0, 60.0, 40.0),
    "lam2": (250.0, 1000.0, 50.0),
    "eta1": (50.0, 50.0, 50.0),
    "eta2": (100.0, 100.0, 100.0),
    "k1": (30.0, 25.0, 30.0),
    "k2": (1e3, 1e3, 5e4),
    # tanh widths (not in the paper; our choice, docs/paper-notes.md)
    "psi1": (0.05, 0.05, 0.05),      # rad/s
    "psi2": (10.0, 10.0, 100.0),     # N m, N m, N
    "lam_i": 0.0,                    # 1/s^2: no integral surface
    "ki_valve": 0.0,                 # V/(rad s): no integral of e on the valve command
    "u_max": math.inf,               # V: no command limit
    "f2_floor": 1e-3,                # F2 floored at this fraction of its full-drop value (Remark 1)
    "kappa_v": 1.0,                  # -F1 qd: the measured velocity's flow (eq 21)
    "leak_ff": 0.0,                  # no leak feed-forward
    "load_tau": 0.0,                 # no load estimator (hydromj.controllers.load_estimator)
    "load_mass_min": 0.0, "load_mass_max": 20.0, "load_coulomb_max": 40.0, "load_band": 0.01,
    "load_error_max": math.inf,      # rad: the estimator learns only while |e| is below this
    "kappa_leak": 0.0,               # added to kappa_v as the leak makes the actuator a force source
    "leak_regime_onset": math.inf,   # ... beyond this many leak time constants per control period (inf: never)
    "leak_scale_tau": 0.0,           # s: the leak-size estimator's time constant (0: the nominal leak is believed)
    "leak_scale_max": 4.0,           # its bound on the plant's leak over the nominal one
    "f2_pressure_hz": 0.0,           # F2 at the measured pressures
    "cross_term": 1.0,
    "x3d_filter_hz": 0.0,            # backward difference
}

#: Section 4.2, the experiment's BSMC gains (run on the rig at 10 ms): c1, c2 and eta1 differ from Table 2.
PAPER_EXP_BSMC = dict(PAPER_BSMC, lam1=(60.0, 70.0, 35.0), lam2=(250.0, 850.0, 45.0), eta1=(5.0, 5.0, 5.0))
#: The rig's input and output: the measurement filter behind real sensors (hydromj.controllers.observer; off with
#: ideal sensors) and the command ramped over each period (docs/paper-notes.md).
ESTIMATOR = {"estimator": 1.0, "estimator_position_hz": 0.25, "estimator_pressure_hz": 10.0,
             "command_ramp": (1.0, 1.0, 0.0),
             # joints 1-2: the estimate projected onto the encoder count's interval, a 0.02 Hz pull to its
             # centre inside (observer.py; joint 3 keeps the first-order correction)
             "estimator_count_interval": (1.0, 1.0, 0.0), "estimator_dwell_hz": 0.02}

#: 10 ms control: the sampled-data form (module docstring, docs/paper-notes.md).
TUNED_10MS_BSMC = dict(PAPER_BSMC, lam1=(30.0, 30.0, 60.0), lam_i=(300.0, 300.0, 0.0), ki_valve=(0.0, 0.0, 110.0),
                       lam2=(0.0, 0.0, 0.0), k2=(0.0, 0.0, 0.0), eta1=(5.0, 5.0, 2.0), eta2=(0.0, 0.0, 0.0),
                       k1=(30.0, 25.0, 5.0), psi1=(0.5, 0.5, 0.5), kappa_v=0.0, cross_term=0.0, x3d_filter_hz=10.0,
                       f2_floor=0.2, leak_ff=(0.0, 0.0, 1.0), load_tau=(0.0, 0.0, 0.5), load_error_max=0.0087,
                       kappa_leak=(0.0, 0.0, -0.8), leak_regime_onset=(math.inf, math.inf, 30.0),
                       leak_scale_tau=(0.0, 0.0, 0.2), **ESTIMATOR)

#: One control update per 1e-4 s physics step: the same form; the hydraulic modes are now below the
#: Nyquist rate, so joint 3 affords velocity feedback through the valve (damping) and higher gains.
#: At this rate the force loop can be closed on joints 1-2 (K2 = 1000): without it the valve feeds the
#: undamped oil columns of a leak-free plant (joint 1 diverged at 3.8 s); the force loop's pressure feedback
#: is the damping the leak gave (docs/paper-notes.md).
TUNED_1E4_BSMC = dict(TUNED_10MS_BSMC, lam1=(60.0, 60.0, 150.0), ki_valve=(0.0, 0.0, 300.0),
                      kappa_v=(0.0, 0.0, -0.5), x3d_filter_hz=50.0, k2=(1000.0, 1000.0, 0.0))



def lowpass_gain(hz, dt: float) -> np.ndarray:
    """Per-sample gains of first-order low-passes of bandwidths ``hz`` (one or three; 0: off)."""
    hz = np.broadcast_to(np.asarray(hz, dtype=float), (3,))
    if np.any(hz < 0) or not np.all(np.isfinite(hz)):
        raise ValueError(f"a filter bandwidth must be finite and >= 0 Hz, got {hz.tolist()}")
    return np.where(hz > 0, 1.0 - np.exp(-2.0 * math.pi * hz * dt), 0.0)


def bsmc_gains(params: dict, dt: float, nominal: NominalModel) -> dict:
    """The values of :data:`GAINS` from a parameter dict (also checks the choices)."""
    hz = np.broadcast_to(np.asarray(params["x3d_filter_hz"], dtype=float), (3,))
    if np.any(hz < 0) or (np.any(hz > 0) and not np.all(hz > 0)):
        raise ValueError("x3d_filter_hz must be 0 (backward difference) or positive on every joint")
    phi, gamma = np.zeros((3, 4)), np.zeros((3, 2))
    if np.all(hz > 0):
        for j in range(3):
            p, q = command_filter(float(hz[j]), dt)
            phi[j], gamma[j] = p.ravel(), q
    values = {k: params[k] for k in GAIN_NAMES + LOAD_GAIN_NAMES + ("load_band",) if k != "f2_pressure_gain"}
    values["f2_pressure_gain"] = lowpass_gain(params["f2_pressure_hz"], dt)
    values["u_max"] = command_limit(params["u_max"], nominal)  # never more than the rig's valves give
    values.update(cross=float(params["cross_term"]), filtered=float(np.all(hz > 0)),
                  filter_phi=phi.ravel(), filter_gamma=gamma.ravel(), dt=dt, nominal=nominal.consts)
    return values


class BSMC(KernelController):
    """Backstepping sliding mode control, eqs 10-21, Table 2 (``paper``), and its sampled-data form."""

    name = "bsmc"
    PRESETS = {
        "tuned-1e-4": TUNED_1E4_BSMC,
        "tuned-10ms": TUNED_10MS_BSMC,
        "paper": PAPER_BSMC,
        "paper-exp": PAPER_EXP_BSMC,
    }
    TITLE = "BSMC"
    FORMS = {"paper": "paper form, Table 2", "paper-exp": "paper form, Section 4.2 gains",
             "tuned-10ms": "sampled-data: force loop open",
             "tuned-1e-4": "sampled-data: force loop closed on joints 1-2, open on joint 3"}
    KERNEL_ID = KERNEL_BSMC
    KERNEL = bsmc_step
    SIGNALS = SIGNALS
    SIGNAL_UNITS = SIGNAL_UNITS
    GAINS, STATE, WORK = GAINS, STATE, WORK

    @classmethod
    def default_preset(cls, dt: float) -> str:
        return "tuned-1e-4" if dt < FAST_DT else "tuned-10ms"

    def reset(self) -> None:
        p = self.params
        for key in GAIN_NAMES[:-1] + ("f2_pressure_hz",) + LOAD_GAIN_NAMES:  # f2_pressure_gain is derived from f2_pressure_hz
            p[key] = np.broadcast_to(np.asarray(p[key], dtype=float), (3,)).copy()
        self._init_buffers()
        self._g = type(self).GAINS.pack(self._gain_values())
        self._s = np.zeros(type(self).STATE.size)
        self._w = np.zeros(type(self).WORK.size)
        self.z3 = STATE.view(self._s, "z3")  # live views
        self.z1 = STATE.view(self._s, "z1")

    def _gain_values(self) -> dict:
        return bsmc_gains(self.params, self.dt, self.nominal)

    def signals(self):
        return super().signals() if self._stepped else {}
