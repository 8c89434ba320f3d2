"""Chamber-pressure dynamics of a valve-controlled hydraulic actuator (eqs 5-7, 48).

This module knows nothing of MuJoCo. One actuator has a head chamber (1) and a
rod chamber (2):

    V1 = V10 + A1 x_a          V2 = V20 - A2 x_a
    dP1/dt = beta/V1 (-A1 xdot_a + Q1 - QL)
    dP2/dt = beta/V2 ( A2 xdot_a - Q2 + QL)
    F = A1 P1 - A2 P2

with the servo-valve orifice law (7) made physical: the square root is signed,
so flow reverses when a chamber's pressure passes the supply or tank pressure,
and it turns laminar (linear) below ``laminar_pressure`` so that its slope stays
finite at zero drop. QL = v (P1 - P2) is the internal leakage of eq 48. A
chamber never falls below the cavitation pressure.

The scalar functions take plain floats and use only ``math`` so that the very
same source is compiled by numba for the native engine.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import HydraulicParams


def orifice_root(dp: float, laminar_dp: float) -> float:
    """sign(dp)*sqrt(|dp|), continued linearly (slope matched) for |dp| < laminar_dp."""
    if dp >= laminar_dp:
        return math.sqrt(dp)
    if dp <= -laminar_dp:
        return -math.sqrt(-dp)
    return dp / math.sqrt(laminar_dp)


def orifice_root_slope(dp: float, laminar_dp: float) -> float:
    """d orifice_root / d dp."""
    a = abs(dp)
    if a >= laminar_dp:
        return 0.5 / math.sqrt(a)
    return 1.0 / math.sqrt(laminar_dp)


def valve_flows(u, p_head, p_rod, kq_head, kq_rod, p_supply, p_tank, laminar_dp):
    """Flows (Q1 into the head chamber, Q2 out of the rod chamber), eq 7, m^3/s.

    For u >= 0 the valve connects supply to the head and the rod to tank; for
    u < 0 the other way round. Returns (Q1, Q2, dQ1/dP1, dQ2/dP2).
    """
    if u >= 0.0:
        q1 = kq_head * u * orifice_root(p_supply - p_head, laminar_dp)
        dq1 = -kq_head * u * orifice_root_slope(p_supply - p_head, laminar_dp)
        q2 = kq_rod * u * orifice_root(p_rod - p_tank, laminar_dp)
        dq2 = kq_rod * u * orifice_root_slope(p_rod - p_tank, laminar_dp)
    else:
        q1 = kq_head * u * orifice_root(p_head - p_tank, laminar_dp)
        dq1 = kq_head * u * orifice_root_slope(p_head - p_tank, laminar_dp)
        q2 = kq_rod * u * orifice_root(p_supply - p_rod, laminar_dp)
        dq2 = -kq_rod * u * orifice_root_slope(p_supply - p_rod, laminar_dp)
    return q1, q2, dq1, dq2


def v_head_at(x, v_head0, a_head):
    """Head-chamber volume V1 = V10 + A1 x."""
    return v_head0 + a_head * x


def v_rod_at(x, v_rod0, a_rod):
    """Rod-chamber volume V2 = V20 - A2 x."""
    return v_rod0 - a_rod * x


def chamber_rates(x, xdot, p_head, p_rod, u, a_head, a_rod, kq_head, kq_rod, v_head0, v_rod0,
                  p_supply, p_tank, beta, leak, laminar_dp):
    """Pressure rates (dP1/dt, dP2/dt) of one actuator and the slopes of their valve terms.

    Returns (dP1, dP2, s1, s2) with s_i the derivative of chamber i's valve-flow
    term with respect to its own pressure (<= 0); the stepper treats the valve
    terms implicitly with them and the leak separately.
    """
    v_head = v_head_at(x, v_head0, a_head)
    v_rod = v_rod_at(x, v_rod0, a_rod)
    q1, q2, dq1, dq2 = valve_flows(u, p_head, p_rod, kq_head, kq_rod, p_supply, p_tank, laminar_dp)
    q_leak = leak * (p_head - p_rod)
    k_head = beta / v_head
    k_rod = beta / v_rod
    rate_head = k_head * (-a_head * xdot + q1 - q_leak)
    rate_rod = k_rod * (a_rod * xdot - q2 + q_leak)
    slope_head = k_head * dq1
    slope_rod = -k_rod * dq2
    return rate_head, rate_rod, slope_head, slope_rod


def held_command(start, target, elapsed, ramp):
    """The valve input ``elapsed`` s after the command changed from ``start`` to ``target``: the target
    at once (a zero-order hold, ``ramp`` = 0), or a linear ramp that reaches it after ``ramp`` s."""
    if ramp <= 0.0 or elapsed >= ramp:
        return target
    return start + (target - start) * (elapsed / ramp)


def valve_opening(spool, command, limit, gain, null_offset=0.0):
    """The servo valve's opening (V) after one step: the command clipped to +-limit (when limit > 0),
    plus the valve's null offset (the opening at zero command: a spool bias, so it is not clipped
    with the amplifier's command), passed through a first-order spool lag whose per-step gain is
    ``gain`` (1 = ideal valve)."""
    u = command
    if limit > 0.0:
        u = -limit if u < -limit else (limit if u > limit else u)
    u = u + null_offset
    if gain >= 1.0:
        return u
    return spool + gain * (u - spool)


def step_chamber_pressures(x, xdot, p_head, p_rod, u, dt, a_head, a_rod, kq_head, kq_rod, v_head0,
                           v_rod0, p_supply, p_tank, beta, leak, laminar_dp, p_cavitation):
    """Advance one actuator's chamber pressures by ``dt``; returns (P1, P2).

    The velocity term is explicit: called with the newest velocity before the
    force is formed, this makes the pressure-velocity loop symplectic Euler,
    which stays bounded for omega*dt < 2 (explicit Euler on that loop grows at
    every step). The valve and leakage terms, whose own time constants can be
    shorter than dt in a small chamber, are linearly implicit in the chamber's
    own pressure (never unstable, exact at equilibrium); the leak is
    trapezoidal across both chambers (second order, and it conserves oil).
    """
    # ``x`` is where the step's motion ends (MuJoCo's Euler: x_k = x_{k-1} + dt*xdot_k), so the
    # volumes are taken at the middle of that motion. With V(x) instead, the velocity term
    # -beta*dV/V(x_k) misses -beta*ln(V_k/V_{k-1}) by beta*dV^2/(2V^2) every step, always of one
    # sign: closed chambers gain "oil" in proportion to the integral of xdot^2 and their pressure
    # level creeps (tests/test_plant.py, energy test). At the midpoint the error is O(dV^3).
    x_mid = x - 0.5 * dt * xdot
    r1, r2, s1, s2 = chamber_rates(x_mid, xdot, p_head, p_rod, u, a_head, a_rod, kq_head, kq_rod, v_head0,
                                   v_rod0, p_supply, p_tank, beta, leak, laminar_dp)
    # Valve terms implicit (their time constant can be below dt: s1, s2 <= 0, so a, d >= 1); the
    # leak trapezoidal, coupling the chambers through a 2x2 solve. The leak flow so integrated is
    # the same in both rows: oil leaving one chamber is exactly the oil entering the other.
    g1 = 0.5 * dt * beta / v_head_at(x_mid, v_head0, a_head) * leak
    g2 = 0.5 * dt * beta / v_rod_at(x_mid, v_rod0, a_rod) * leak
    a = 1.0 - dt * s1 + g1
    d = 1.0 - dt * s2 + g2
    det = a * d - g1 * g2
    p1 = p_head + dt * (r1 * d + g1 * r2) / det
    p2 = p_rod + dt * (a * r2 + g2 * r1) / det
    if p1 < p_cavitation:
        p1 = p_cavitation
    if p2 < p_cavitation:
        p2 = p_cavitation
    return p1, p2


# --------------------------------------------------------------------------- vector helpers


def actuator_parameters(h: HydraulicParams, leakage: bool = True) -> np.ndarray:
    """Per-actuator constant rows in the argument order of :func:`step_chamber_pressures`.

    Shape (3, 12): a_head, a_rod, kq_head, kq_rod, v_head0, v_rod0, p_supply,
    p_tank, beta, leak, laminar_dp, p_cavitation.
    """
    rows = []
    for j in range(3):
        rows.append([
            h.head_area[j], h.rod_area[j], h.flow_gain_head[j], h.flow_gain_rod[j],
            h.head_volume0[j], h.rod_volume0[j], h.supply_pressure, h.tank_pressure,
            h.bulk_modulus, h.leakage_coeff[j] if leakage else 0.0, h.laminar_pressure,
            h.cavitation_pressure,
        ])
    return np.array(rows, dtype=float)


def chamber_volumes(x_a: np.ndarray, h: HydraulicParams) -> tuple[np.ndarray, np.ndarray]:
    """Head and rod chamber volumes (m^3) at actuator positions ``x_a``."""
    x_a = np.asarray(x_a, dtype=float)
    return np.asarray(h.head_volume0) + np.asarray(h.head_area) * x_a, np.asarray(h.rod_volume0) - np.asarray(h.rod_area) * x_a


def actuator_forces(p_head: np.ndarray, p_rod: np.ndarray, h: HydraulicParams) -> np.ndarray:
    """F = A1 P1 - A2 P2 (N for the cylinder, N m for the rotaries), eq 4."""
    return np.asarray(h.head_area) * np.asarray(p_head) - np.asarray(h.rod_area) * np.asarray(p_rod)


def pressure_rates(x_a, xdot_a, p_head, p_rod, u, h: HydraulicParams, leakage: bool = True):
    """Vector form of eqs 5-6 for the three actuators: (dP1/dt, dP2/dt)."""
    rows = actuator_parameters(h, leakage)
    d1, d2 = np.zeros(3), np.zeros(3)
    for j in range(3):
        d1[j], d2[j], _, _ = chamber_rates(x_a[j], xdot_a[j], p_head[j], p_rod[j], u[j], *rows[j, :11])
    return d1, d2


def hold_pressures(force: np.ndarray, h: HydraulicParams) -> tuple[np.ndarray, np.ndarray]:
    """Chamber pressures that produce ``force`` at the valve's null point.

    A critically lapped valve opened slightly (u -> 0+) moves the actuator with
    Q1/A1 = Q2/A2 (incompressible steady flow), i.e.
    kq1 sqrt(Ps - P1)/A1 = kq2 sqrt(P2 - Pr)/A2; with A1 P1 - A2 P2 = F this fixes
    both pressures. It is the pressure level a real actuator settles at when it
    holds a load, and it is where the plant starts (no start-up jolt).
    """
    force = np.asarray(force, dtype=float)
    a1, a2 = np.asarray(h.head_area), np.asarray(h.rod_area)
    k1, k2 = np.asarray(h.flow_gain_head), np.asarray(h.flow_gain_rod)
    ps, pr = h.supply_pressure, h.tank_pressure
    # (Ps - P1) = c (P2 - Pr) with c = (k2 A1 / (k1 A2))^2
    c = (k2 * a1 / (k1 * a2)) ** 2
    # A1 (Ps - c (P2 - Pr)) - A2 P2 = F  ->  P2 = (A1 Ps + A1 c Pr - F) / (A1 c + A2)
    p_rod = (a1 * ps + a1 * c * pr - force) / (a1 * c + a2)
    p_head = ps - c * (p_rod - pr)
    return p_head, p_rod


def hydraulic_stiffness(x_a: np.ndarray, h: HydraulicParams) -> np.ndarray:
    """Oil-column stiffness dF/dx_a = beta (A1^2/V1 + A2^2/V2) with the valves closed."""
    v1, v2 = chamber_volumes(x_a, h)
    a1, a2 = np.asarray(h.head_area), np.asarray(h.rod_area)
    return h.bulk_modulus * (a1**2 / v1 + a2**2 / v2)


def compressibility_energy(p_head, p_rod, x_a, h: HydraulicParams) -> float:
    """Energy function of the oil, exact for a constant bulk modulus: -sum V (P + beta).

    With closed valves and no leakage, V dP/dt = -beta dV/dt in each chamber, so
    d/dt[-V (P + beta)] = -P dV/dt: the power the oil gives the pistons. Hence
    mechanical energy plus this is conserved (up to a constant).
    """
    v1, v2 = chamber_volumes(x_a, h)
    b = h.bulk_modulus
    return float(-np.sum(v1 * (np.asarray(p_head) + b)) - np.sum(v2 * (np.asarray(p_rod) + b)))


def leak_holding_point(force: float, row) -> tuple[float, float, float] | None:
    """Chamber pressures and valve opening that hold one actuator still under ``force`` against its leak.

    :func:`hold_pressures` is the valve-null split, a steady state only without leakage; with it
    the cross-port leak equalises the chambers (in milliseconds in joint 3's small cylinder).

    With xdot = 0 the chamber rates vanish when the valve's flow into the head chamber and
    out of the rod chamber both equal the leak flow QL = v (P1 - P2); for a valve open to one
    side (u = s |u|) the flows are u g1(P1) and u g2(P2), so g1 = g2 (or QL = 0), and with
    A1 P1 - A2 P2 = F that fixes the pressures; then u = QL / g1. ``row`` is one row of
    :func:`actuator_parameters`. Returns (P_head, P_rod, u), or None when there is no
    leak or neither side gives a solution (then the valve null with
    :func:`hold_pressures` is the steady state, or as close to one as there is).
    """
    from scipy.optimize import brentq  # only here: the pressure step itself needs no scipy

    a1, a2, k1, k2, v10, v20, ps, pr, beta, leak, lam, p_cav = (float(v) for v in row)

    def unit_flows(p2: float, side: float):
        p1 = (force + a2 * p2) / a1
        q1, q2, _, _ = valve_flows(side, p1, p2, k1, k2, ps, pr, lam)
        return p1, side * q1, side * q2  # the flows per volt of opening on that side

    if leak > 0.0:
        for side in (1.0, -1.0):
            lo, hi = max(p_cav, (a1 * p_cav - force) / a2), min(ps, (a1 * ps - force) / a2)
            if not lo < hi:
                continue

            def mismatch(p2, side=side):
                _, g1, g2 = unit_flows(p2, side)
                return g1 - g2

            if mismatch(lo) * mismatch(hi) > 0:
                continue
            p2 = brentq(mismatch, lo, hi, xtol=1e-9, rtol=1e-15)
            p1, g1, _ = unit_flows(p2, side)
            u = leak * (p1 - p2) / g1 if g1 != 0.0 else 0.0
            if u * side > 0.0:
                return p1, p2, u
    return None
