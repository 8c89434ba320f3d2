"""hydromj.physics.hydraulics: eqs 5-7 and 48 on their own, no MuJoCo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydromj.physics import hydraulics as hy
from hydromj.params import BAR, HydraulicParams

H = HydraulicParams()
ROWS = hy.actuator_parameters(H, leakage=True)
ROWS_NOLEAK = hy.actuator_parameters(H, leakage=False)
DT = 1e-4


def rates(j, x, xdot, p1, p2, u, rows=ROWS):
    return hy.chamber_rates(x, xdot, p1, p2, u, *rows[j, :11])


def step(j, x, xdot, p1, p2, u, dt=DT, rows=ROWS):
    return hy.step_chamber_pressures(x, xdot, p1, p2, u, dt, *rows[j])


# ----------------------------------------------------------------------------- hold pressures


@pytest.mark.parametrize("force", [[0.0, 0.0, 0.0], [20.0, -35.0, -400.0], [-60.0, 60.0, 2000.0]])
def test_hold_pressures_make_the_force_and_null_the_flow(force):
    force = np.array(force)
    p1, p2 = hy.hold_pressures(force, H)
    np.testing.assert_allclose(hy.actuator_forces(p1, p2, H), force, rtol=1e-12, atol=1e-9)
    assert np.all((p1 > H.tank_pressure) & (p1 < H.supply_pressure))
    assert np.all((p2 > H.tank_pressure) & (p2 < H.supply_pressure))
    for j in range(3):
        # a valve opened a hair (u -> 0+) moves the piston without compressing either chamber:
        # Q1/A1 == Q2/A2, so at xdot = Q1/A1 both chamber rates vanish (no leakage)
        u = 1e-3
        q1, q2, _, _ = hy.valve_flows(u, p1[j], p2[j], *ROWS[j, 2:4], *ROWS[j, 6:8], H.laminar_pressure)
        assert q1 / H.head_area[j] == pytest.approx(q2 / H.rod_area[j], rel=1e-12)
        xdot = q1 / H.head_area[j]
        r1, r2, _, _ = rates(j, 0.0, xdot, p1[j], p2[j], u, rows=ROWS_NOLEAK)
        assert abs(r1) < 1e-9 * H.bulk_modulus and abs(r2) < 1e-9 * H.bulk_modulus


# ----------------------------------------------------------------------------- orifice law


def test_orifice_root_is_signed_continuous_and_monotone():
    lam = H.laminar_pressure
    dps = np.linspace(-3 * lam, 3 * lam, 6001)
    vals = np.array([hy.orifice_root(dp, lam) for dp in dps])
    assert np.all(np.diff(vals) > 0)
    np.testing.assert_allclose(vals, -vals[::-1], atol=1e-12)  # odd
    for edge in (lam, -lam):
        assert hy.orifice_root(edge * (1 + 1e-12), lam) == pytest.approx(hy.orifice_root(edge * (1 - 1e-12), lam))
    assert hy.orifice_root(50 * BAR, lam) == pytest.approx(math.sqrt(50 * BAR))
    # the slope is the derivative
    for dp in (-5 * lam, -0.3 * lam, 0.0, 0.7 * lam, 40 * lam):
        h = 1e-3 * lam
        fd = (hy.orifice_root(dp + h, lam) - hy.orifice_root(dp - h, lam)) / (2 * h)
        assert hy.orifice_root_slope(dp, lam) == pytest.approx(fd, rel=1e-5)


def test_flow_reverses_when_a_chamber_passes_supply_or_tank():
    j, ps, pr = 0, H.supply_pressure, H.tank_pressure
    kq = ROWS[j, 2:4]
    lam = H.laminar_pressure

    def flows(u, p1, p2):
        return hy.valve_flows(u, p1, p2, kq[0], kq[1], ps, pr, lam)[:2]

    # u > 0: supply -> head, rod -> tank
    assert flows(5.0, 50 * BAR, 50 * BAR)[0] > 0 and flows(5.0, 50 * BAR, 50 * BAR)[1] > 0
    assert flows(5.0, ps + 20 * BAR, 50 * BAR)[0] < 0       # head above supply pushes back into supply
    assert flows(5.0, 50 * BAR, pr - 2 * BAR)[1] < 0        # rod below tank draws from tank
    # u < 0: head -> tank, supply -> rod (Q2 is the flow out of the rod chamber)
    assert flows(-5.0, 50 * BAR, 50 * BAR)[0] < 0 and flows(-5.0, 50 * BAR, 50 * BAR)[1] < 0
    assert flows(-5.0, pr - 2 * BAR, 50 * BAR)[0] > 0       # head below tank draws from tank
    assert flows(-5.0, 50 * BAR, ps + 20 * BAR)[1] > 0      # rod above supply pushes back
    # eq 7 where it is physical
    q1, q2 = flows(4.0, 30 * BAR, 60 * BAR)
    assert q1 == pytest.approx(kq[0] * 4.0 * math.sqrt(ps - 30 * BAR))
    assert q2 == pytest.approx(kq[1] * 4.0 * math.sqrt(60 * BAR - pr))
    # zero command, zero flow, whatever the pressures
    assert flows(0.0, 300 * BAR, -10 * BAR) == (0.0, 0.0)


def test_no_nan_for_any_pressure_or_command():
    pressures = np.linspace(-10 * BAR, 300 * BAR, 41)
    commands = np.linspace(-20.0, 20.0, 17)
    for j in range(3):
        for u in commands:
            for p1 in pressures:
                for p2 in pressures[::4]:
                    for x in (-0.03 if j == 2 else -1.4, 0.0, 0.03 if j == 2 else 1.4):
                        r1, r2, s1, s2 = rates(j, x, 0.1, p1, p2, u)
                        assert math.isfinite(r1) and math.isfinite(r2)
                        assert s1 <= 0.0 and s2 <= 0.0  # the linearly implicit step never amplifies
                        n1, n2 = step(j, x, 0.1, p1, p2, u)
                        assert math.isfinite(n1) and math.isfinite(n2)
                        assert n1 >= H.cavitation_pressure and n2 >= H.cavitation_pressure


# ----------------------------------------------------------------------------- stepping


@pytest.mark.parametrize("j", [0, 1, 2])
def test_step_matches_closed_form_with_closed_valves(j):
    """Closed valves, no leak, constant velocity: V dP = -beta dV, so P = P0 - beta ln(V/V0).

    ``x`` passed to the stepper is where the step's motion ends (MuJoCo's Euler
    moves x by dt*xdot before the next callback). Chosen so dV/V is about 1 %: a
    step that took the volume at the end of the motion would be 0.5 % off.
    """
    xdot, dt = (0.33, 1e-2) if j < 2 else (0.09, 1e-3)  # dV/V of about 0.2 %
    x_end = 0.1 if j < 2 else 0.0
    x_start = x_end - xdot * dt
    p1, p2 = 60 * BAR, 40 * BAR
    n1, n2 = step(j, x_end, xdot, p1, p2, 0.0, dt=dt, rows=ROWS_NOLEAK)
    v1s, v2s = hy.chamber_volumes(np.full(3, x_start), H)
    v1e, v2e = hy.chamber_volumes(np.full(3, x_end), H)
    e1 = p1 - H.bulk_modulus * math.log(v1e[j] / v1s[j])
    e2 = p2 - H.bulk_modulus * math.log(v2e[j] / v2s[j])
    assert abs(v1e[j] - v1s[j]) / v1s[j] > 1.5e-3  # the test is sensitive
    assert n1 - p1 == pytest.approx(e1 - p1, rel=1e-4)
    assert n2 - p2 == pytest.approx(e2 - p2, rel=1e-4)


@pytest.mark.parametrize("j", [0, 2])
def test_closed_chambers_conserve_oil_over_many_cycles(j):
    """Oscillate the piston many times: the pressures must come back (no creep of the level)."""
    amp = 2e-3 if j == 0 else 5e-5  # about 15 bar of swing
    omega, n = 2 * math.pi * 200.0, 20000  # 40 cycles at omega*dt = 0.126
    p1, p2 = 50 * BAR, 50 * BAR
    x = 0.0
    for k in range(1, n + 1):
        x_new = amp * math.sin(omega * k * DT)
        xdot = (x_new - x) / DT
        x = x_new
        p1, p2 = step(j, x, xdot, p1, p2, 0.0, rows=ROWS_NOLEAK)
    # x is back at sin(2 pi * 40) = 0: the pressures must be back at 50 bar to well under a pascal
    # per bar of swing (the volume-at-end-of-step rule drifts by tens of kPa here)
    swing = H.bulk_modulus * H.head_area[j] * amp / H.head_volume0[j]
    assert abs(x) < 1e-12
    assert abs(p1 - 50 * BAR) < 1e-4 * swing
    assert abs(p2 - 50 * BAR) < 1e-4 * swing


@pytest.mark.parametrize("j", [0, 1, 2])
def test_leakage_equalises_closed_chambers(j):
    """Valves closed, piston held: dP/dt = -v beta (1/V1 + 1/V2) (P1 - P2) (eq 48)."""
    p1, p2 = 80 * BAR, 20 * BAR
    v1, v2 = H.head_volume0[j], H.rod_volume0[j]
    rate = H.leakage_coeff[j] * H.bulk_modulus * (1 / v1 + 1 / v2)
    n = int(round(3.0 / rate / DT))  # three time constants
    diffs = [p1 - p2]
    for _ in range(n):
        p1, p2 = step(j, 0.0, 0.0, p1, p2, 0.0)
        diffs.append(p1 - p2)
    diffs = np.array(diffs)
    assert np.all(np.diff(diffs) < 0) and diffs[-1] > 0  # monotone, no overshoot
    assert diffs[-1] / diffs[0] == pytest.approx(math.exp(-rate * n * DT), rel=0.02)
    # oil is conserved, V1 dP1 = -V2 dP2, up to the linearly implicit step's O(rate*dt)
    # (rate*dt is 0.01 for the rotaries and 0.03 for the cylinder's small head chamber)
    assert v1 * (p1 - 80 * BAR) == pytest.approx(-v2 * (p2 - 20 * BAR), rel=0.03)
    # and no leakage, no change
    q1, q2 = step(j, 0.0, 0.0, 80 * BAR, 20 * BAR, 0.0, rows=ROWS_NOLEAK)
    assert (q1, q2) == (80 * BAR, 20 * BAR)


def test_cavitation_floor_holds():
    # a chamber pulled open fast cannot go below the floor
    for _ in range(3):
        p1, p2 = step(2, 0.0, 2.0, 1 * BAR, 1 * BAR, 0.0, rows=ROWS_NOLEAK)
    assert p1 == H.cavitation_pressure
    assert p2 > 1 * BAR


def test_valve_drives_pressures_toward_supply_and_tank():
    """A held command with the piston still: the head fills to supply, the rod drains to tank."""
    p1, p2 = 50 * BAR, 50 * BAR
    for _ in range(20000):
        p1, p2 = step(0, 0.0, 0.0, p1, p2, 2.0, rows=ROWS_NOLEAK)
    assert p1 == pytest.approx(H.supply_pressure, abs=1.0)
    assert p2 == pytest.approx(H.tank_pressure, abs=1.0)


# ----------------------------------------------------------------------------- vector helpers


def test_vector_forms_match_the_scalar_ones():
    rng = np.random.default_rng(3)
    x = np.array([0.3, -0.2, 0.01])
    xd = rng.normal(size=3)
    p1, p2 = rng.uniform(10, 90, 3) * BAR, rng.uniform(10, 90, 3) * BAR
    u = rng.uniform(-10, 10, 3)
    d1, d2 = hy.pressure_rates(x, xd, p1, p2, u, H)
    for j in range(3):
        r1, r2, _, _ = rates(j, x[j], xd[j], p1[j], p2[j], u[j])
        assert (d1[j], d2[j]) == (r1, r2)
    v1, v2 = hy.chamber_volumes(x, H)
    np.testing.assert_allclose(v1, np.array(H.head_volume0) + np.array(H.head_area) * x)
    np.testing.assert_allclose(v2, np.array(H.rod_volume0) - np.array(H.rod_area) * x)
    assert np.all(v1 > 0) and np.all(v2 > 0)


def test_stiffness_and_energy_are_consistent_with_the_rates():
    """Closed chambers: dF/dx = -hydraulic_stiffness and dE_oil/dt = -F xdot."""
    x = np.array([0.2, -0.3, -0.01])
    p1, p2 = np.full(3, 40 * BAR), np.full(3, 60 * BAR)
    xd = np.array([0.3, -0.2, 0.05])
    d1, d2 = hy.pressure_rates(x, xd, p1, p2, np.zeros(3), H, leakage=False)
    force_rate = np.array(H.head_area) * d1 - np.array(H.rod_area) * d2
    np.testing.assert_allclose(force_rate, -hy.hydraulic_stiffness(x, H) * xd, rtol=1e-12)
    h = 1e-6
    e_plus = hy.compressibility_energy(p1 + h * d1, p2 + h * d2, x + h * xd, H)
    e_minus = hy.compressibility_energy(p1 - h * d1, p2 - h * d2, x - h * xd, H)
    power = -np.sum(hy.actuator_forces(p1, p2, H) * xd)
    assert (e_plus - e_minus) / (2 * h) == pytest.approx(power, rel=1e-5)


@pytest.mark.parametrize("j", [0, 1, 2])
def test_leakage_conserves_oil(j):
    """Valves closed, piston held: oil that leaks out of one chamber enters the other,
    so V1 P1 + V2 P2 (beta times the oil's compression) stays constant step by step."""
    p1, p2 = 80 * BAR, 20 * BAR
    v1, v2 = H.head_volume0[j], H.rod_volume0[j]
    start = v1 * p1 + v2 * p2
    for _ in range(2000):
        p1, p2 = step(j, 0.0, 0.0, p1, p2, 0.0)
    assert p1 - p2 < 60 * BAR  # it did leak
    assert v1 * p1 + v2 * p2 == pytest.approx(start, rel=1e-12)


def test_leak_holding_point_balances_valve_flow_and_leak():
    """At the returned point both chamber rates vanish and the force is the one asked for."""
    for j, force in ((1, 40.0), (1, -40.0), (2, -390.0), (2, 800.0)):
        p1, p2, u = hy.leak_holding_point(force, ROWS[j])
        r1, r2, _, _ = rates(j, 0.0, 0.0, p1, p2, u)
        assert ROWS[j, 0] * p1 - ROWS[j, 1] * p2 == pytest.approx(force, abs=1e-6)
        assert abs(r1) < 1e-3 and abs(r2) < 1e-3  # Pa/s, against leak rates of order 1e8
        assert np.sign(u) == np.sign(p1 - p2)


def test_without_leak_there_is_no_leak_holding_point():
    assert hy.leak_holding_point(-390.0, ROWS_NOLEAK[2]) is None
