"""hydromj.physics.plant: the MuJoCo arm with its hydraulics callback, against physics and an independent integration."""

from __future__ import annotations


import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydromj import NominalModel
from hydromj.physics import hydraulics
from hydromj.physics.callback import ACTUATED_JOINTS, UD_HEAD, UD_LAST_TIME
from hydromj.physics.plant import Plant
from physics_helpers import LIGHT, forward, make_plant, warnings_raised

CLOSED = {"friction.enabled": False, "leakage.enabled": False}


def run(plant, commands, nstep=10):
    """Hold each command for ``nstep`` steps; return time series (positions, velocities, pressures, forces)."""
    out = []
    for u in commands:
        plant.set_valve_commands(u)
        plant.step(nstep)
        out.append(np.r_[plant.joint_positions, plant.joint_velocities, plant.head_pressures,
                         plant.rod_pressures, plant.data.ctrl])
    return np.array(out)


def commands(n=100, seed=5):
    return np.random.default_rng(seed).uniform(-8.0, 8.0, (n, 3)) * [1, 1, 0.1]


# ----------------------------------------------------------------------------- state handling


def test_checkpoint_restores_pressures_and_continues_bit_identically():
    plant = make_plant(**{"payload.newtons": 20.0})
    u = commands()
    run(plant, u[:30])
    state = plant.get_state()
    saved_userdata = plant.data.userdata.copy()
    first = run(plant, u[30:])
    end_state = plant.get_state()
    plant.set_state(state)
    np.testing.assert_array_equal(plant.data.userdata, saved_userdata)
    assert not np.array_equal(saved_userdata[UD_HEAD], first[-1, 6:9])  # the pressures had moved on
    second = run(plant, u[30:])
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(plant.get_state(), end_state)


def test_bare_forward_does_not_advance_pressures():
    """mj_forward calls the callback too: it only brings the pressures to the current time, once.

    After a step, the first forward does the update the next step would do (time
    has advanced); further forwards change nothing, and a run with forwards
    sprinkled in is bit-identical to one without.
    """
    a, b = make_plant(), make_plant()
    u = commands(40)
    run(a, u[:20])
    run(b, u[:20])
    a.set_valve_commands([9.0, -9.0, 1.0])  # a command that would move the pressures at once
    forward(a)
    before = a.data.userdata.copy()
    t = a.time
    for _ in range(5):
        forward(a)
    np.testing.assert_array_equal(a.data.userdata, before)
    assert a.time == t
    np.testing.assert_array_equal(a.data.ctrl, a.actuator_forces)  # forces rewritten from them
    a.step(1)  # the step uses them; the callback at its end time (the next step) advances them
    np.testing.assert_array_equal(a.data.userdata[:6], before[:6])
    forward(a)
    assert not np.array_equal(a.data.userdata[UD_HEAD], before[UD_HEAD])
    # forwards between steps do not change the trajectory
    a.set_state(b.get_state())
    ra, rb = [], []
    for v in u[20:]:
        for _ in range(10):
            a.set_valve_commands(v)
            b.set_valve_commands(v)
            forward(a)
            a.step(1)
            forward(a)
            b.step(1)
        ra.append(np.r_[a.data.qpos, a.data.qvel])
        rb.append(np.r_[b.data.qpos, b.data.qvel])
    np.testing.assert_array_equal(np.array(ra), np.array(rb))
    forward(b)
    np.testing.assert_array_equal(a.data.userdata, b.data.userdata)


def test_reset_holds_the_arm():
    """Hold pressures balance gravity at the pose: 0.2 s with closed valves, joints move < 1e-3 rad."""
    for newtons, q0 in ((0.0, (0.0, 0.3, 0.8)), (20.0, (0.5, -0.6, 1.5)), (20.0, (-0.3, 0.9, 0.35))):
        plant = make_plant(**CLOSED, **{"payload.newtons": newtons})
        plant.reset(q0=q0)
        np.testing.assert_array_equal(plant.valve_commands, 0.0)
        assert plant.data.userdata[UD_LAST_TIME] == plant.time == 0.0
        plant.step(2000)
        assert np.abs(plant.joint_positions - q0).max() < 1e-3
        assert np.abs(plant.joint_velocities).max() < 1e-2


def test_two_plants_with_the_same_input_are_bit_identical():
    """Stepped interleaved, so each step must install its own plant's (process-global) callback."""
    a, b = make_plant(), make_plant()
    ua = commands(60)
    ra, rb = [], []
    for u in ua:
        ra.append(run(a, [u]))
        rb.append(run(b, [u]))
    np.testing.assert_array_equal(np.array(ra), np.array(rb))
    c = make_plant(**{"leakage.enabled": False})  # a different plant, stepped in between, changes nothing
    rc = run(c, ua[:5])
    np.testing.assert_array_equal(run(a, ua[:5]), run(b, ua[:5]))  # a and b still agree after c ran
    assert not np.array_equal(rc, run(make_plant(), ua[:5]))      # and c really was a different plant


def test_valve_limit_saturates_commands():
    a = make_plant(**{"hydraulics.valve_limit": 4.0})
    b = make_plant()
    big = np.array([[20.0, -20.0, 7.0]] * 10)
    np.testing.assert_array_equal(run(a, big)[:, :9], run(b, np.clip(big, -4, 4))[:, :9])


def test_payload_enters_the_model():
    plant = make_plant(**{"payload.newtons": 20.0})
    body = plant.model.body("payload").id
    assert plant.model.body_mass[body] == pytest.approx(20.0 / 9.81)
    plant.set_payload(0.0)
    assert plant.model.body_mass[body] < 1e-6
    with pytest.raises(ValueError):
        plant.set_payload(-1.0)
    for not_a_weight in ("5", True, None):  # a string had raised math's TypeError; True read as 1 N
        with pytest.raises(ValueError, match="payload must be a finite, non-negative weight in newtons"):
            plant.set_payload(not_a_weight)
    with pytest.raises(ValueError, match="payload must be at most 200 N"):  # the config's and the schedule's limit
        plant.set_payload(250.0)


# ----------------------------------------------------------------------------- energy


def energy(plant):
    h = plant.config.hydraulics
    mech = plant.data.energy[0] + plant.data.energy[1]
    return mech + hydraulics.compressibility_energy(plant.head_pressures, plant.rod_pressures,
                                                    plant.actuator_positions, h)


def explicit_euler_callback(plant):
    """The wrong order: the force from the pressures of the start of the step, and the pressures
    from the velocity of the start of the step (explicit Euler on the pressure-velocity loop).

    The force is latched when time advances, so that an extra mj_forward repeats it.
    """
    m, cfg = plant.model, plant.config
    rows = hydraulics.actuator_parameters(cfg.hydraulics, cfg.leakage.enabled)
    qadr = [int(m.jnt_qposadr[m.joint(n).id]) for n in ACTUATED_JOINTS]
    vadr = [int(m.jnt_dofadr[m.joint(n).id]) for n in ACTUATED_JOINTS]
    dt = m.opt.timestep
    force = [rows[j][0] * plant.data.userdata[j] - rows[j][1] * plant.data.userdata[3 + j] for j in range(3)]

    def callback(m, d):
        ud = d.userdata
        if d.time > ud[UD_LAST_TIME]:
            ud[UD_LAST_TIME] = d.time
            for j in range(3):
                force[j] = rows[j][0] * ud[j] - rows[j][1] * ud[3 + j]  # before the update
                ud[j], ud[3 + j] = hydraulics.step_chamber_pressures(
                    d.qpos[qadr[j]], d.qvel[vadr[j]], ud[j], ud[3 + j], ud[6 + j], dt, *rows[j])
        d.ctrl[:3] = force

    return callback


def free_oscillation(plant, nstep, callback=None):
    """Energy after each step, with the pressures brought to the step's time by a forward."""
    out = np.empty(nstep)
    ke = np.empty(nstep)
    for k in range(nstep):
        if callback is None:
            plant.step(1)
            forward(plant)
        else:
            mujoco.set_mjcb_control(callback)
            mujoco.mj_step(plant.model, plant.data)
            mujoco.mj_forward(plant.model, plant.data)
        out[k] = energy(plant)
        ke[k] = plant.data.energy[1]
    return out, ke


def energy_plant():
    plant = make_plant(**CLOSED)
    plant.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    plant.reset(q0=(0.2, 0.4, 0.9), qd0=(0.05, 0.05, 0.1))
    return plant


def test_energy_is_conserved_with_closed_valves():
    """Valves closed, no leakage, no friction: mechanical + oil energy has no secular drift over 1 s.

    Drift is the change of the windowed mean (0.1 s windows) from the first to
    the last window, relative to the initial kinetic energy of the perturbation;
    symplectic Euler's O(omega dt) fluctuation within a window averages out.
    """
    plant = energy_plant()
    ke0 = plant.data.energy[1]
    assert ke0 > 1e-3
    e, ke = free_oscillation(plant, 10000)
    w = 1000
    drift = abs(e[-w:].mean() - e[:w].mean()) / ke0
    assert drift < 0.01, drift
    # the oscillation is still there: nothing soaks it up (friction off, a nearly workless pin)
    assert np.ptp(ke[-w:]) > 0.8 * np.ptp(ke[:w])
    assert all(w.number == 0 for w in plant.data.warning)
    assert plant.head_pressures.min() > plant.config.hydraulics.cavitation_pressure  # no floor involved


def test_energy_test_catches_the_explicit_euler_order():
    plant = energy_plant()
    ke0 = plant.data.energy[1]
    e, _ = free_oscillation(plant, 300, explicit_euler_callback(plant))
    assert (e[-50:].mean() - e[:50].mean()) / ke0 > 1.0  # grows by orders of magnitude


# ----------------------------------------------------------------------------- leakage, bang-bang


def test_leakage_equalises_the_chambers_of_a_closed_actuator():
    """Joint 1 carries no gravity: with valves closed its leakage takes P1 - P2 to zero."""
    plant = make_plant(**{"friction.enabled": False})
    plant.data.userdata[0] += 2e5  # 2 bar across joint 1's piston
    start = plant.head_pressures[0] - plant.rod_pressures[0]
    plant.step(500)
    mid = plant.head_pressures[0] - plant.rod_pressures[0]
    plant.step(1500)
    end = plant.head_pressures[0] - plant.rod_pressures[0]
    assert abs(end) < 0.01 * abs(start) and abs(end) < abs(mid) < abs(start)
    # without leakage the difference only oscillates about an offset held by the oil springs
    tight = make_plant(**CLOSED)
    tight.data.userdata[0] += 2e5
    tight.step(2000)
    assert abs(tight.head_pressures[0] - tight.rod_pressures[0]) > 0.2 * abs(start)


def test_bang_bang_keeps_pressures_finite_and_above_cavitation():
    plant = make_plant(**{"payload.newtons": 20.0})
    floor = plant.config.hydraulics.cavitation_pressure
    pmin, pmax = np.inf, -np.inf
    for k in range(2000):  # 2 s, command updated every 1 ms
        t = k * 1e-3
        u = 10.0 * np.sign(np.sin(2 * np.pi * np.array([2.0, 1.5, 3.0]) * t + np.array([0.1, 1.0, 2.0])))
        plant.set_valve_commands(u)
        plant.step(10)
        p = plant.data.userdata[:6]
        assert np.all(np.isfinite(p)), (t, p)
        pmin, pmax = min(pmin, p.min()), max(pmax, p.max())
    assert pmin >= floor
    assert pmax < plant.config.hydraulics.relief_pressure
    assert np.all(np.isfinite(plant.data.qpos)) and np.all(np.isfinite(plant.data.qvel))
    assert not warnings_raised(plant)


# ----------------------------------------------------------------------------- independent integration


def test_valve_step_matches_an_independent_integration():
    """Open-loop valve step, light-linkage copy, no payload, no friction, leakage on, 1 s.

    Reference: solve_ivp (LSODA, tight tolerances) of eqs 1 and 3-7 with the
    analytic M0, C0, G0, h, J and the chamber rates of eqs 5-7/48 written out here
    (the paper's orifice law with plain square roots, branch chosen by the sign of
    u; no drop comes near zero in this run, or the roots would turn NaN), from the
    plant's reset state. |q_mj - q_ivp| <= 1 % of
    each joint's range of motion.
    """
    plant = make_plant(light=LIGHT, light_payload=True, **{"friction.enabled": False})
    cfg = plant.config
    nom = NominalModel.from_config(cfg)
    h = cfg.hydraulics
    a1, a2 = np.asarray(h.head_area), np.asarray(h.rod_area)
    kq1, kq2 = np.asarray(h.flow_gain_head), np.asarray(h.flow_gain_rod)
    v10, v20, leak = np.asarray(h.head_volume0), np.asarray(h.rod_volume0), np.asarray(h.leakage_coeff)
    ps, pr, beta = h.supply_pressure, h.tank_pressure, h.bulk_modulus
    u = np.array([5.0, -5.0, 0.2])
    y0 = np.r_[plant.joint_positions, plant.joint_velocities, plant.head_pressures, plant.rod_pressures]

    def rhs(_t, y):
        q, qd, p1, p2 = y[:3], y[3:6], y[6:9], y[9:]
        jac = nom.actuator_jacobian(q)
        xa, xd = nom.actuator_positions(q), jac @ qd                                  # eq 3
        pos = u >= 0                                                                  # eq 7
        q1 = kq1 * u * np.sqrt(np.where(pos, ps - p1, p1 - pr))
        q2 = kq2 * u * np.sqrt(np.where(pos, p2 - pr, ps - p2))
        ql = leak * (p1 - p2)                                                         # eq 48
        dp1 = beta / (v10 + a1 * xa) * (-a1 * xd + q1 - ql)                           # eq 5
        dp2 = beta / (v20 - a2 * xa) * (a2 * xd - q2 + ql)                            # eq 6
        tau = jac @ (a1 * p1 - a2 * p2)                                               # eq 4
        qdd = np.linalg.solve(nom.mass_matrix(q), tau - nom.coriolis_matrix(q, qd) @ qd - nom.gravity(q))  # eq 1
        return np.r_[qd, qdd, dp1, dp2]

    t_eval = np.arange(1, 101) * 0.01
    sol = solve_ivp(rhs, (0.0, 1.0), y0, method="LSODA", t_eval=t_eval, rtol=1e-9,
                    atol=np.r_[np.full(6, 1e-10), np.full(6, 1e-2)])
    assert sol.success
    plant.set_valve_commands(u)
    q_mj = []
    for _ in t_eval:
        plant.step(100)
        q_mj.append(plant.joint_positions)
    q_mj, q_ivp = np.array(q_mj), sol.y[:3].T
    motion = np.ptp(np.vstack([y0[:3], q_ivp]), axis=0)
    assert np.all(motion > 0.1)  # every joint really moves
    err = np.abs(q_mj - q_ivp).max(axis=0)
    assert np.all(err <= 0.01 * motion), (err, motion)
    assert not warnings_raised(plant)


def test_spool_lag_is_first_order_and_saturation_clips():
    """A valve command step reaches the spool through 1 - exp(-2 pi f t); the limit clips it."""
    from hydromj.params import PlantConfig

    f = 50.0
    cfg = PlantConfig().replace(**{"hydraulics.spool_bandwidth": f, "hydraulics.valve_limit": 2.0})
    for engine in ("python", "native"):
        plant = Plant(cfg, engine=engine)
        plant.reset()
        plant.set_valve_commands([1.0, -5.0, 0.5])
        n = 40
        plant.step(n)  # the first step's callback runs at t0 (no update); n-1 updates have run
        k = n - 1
        expected = 1.0 - np.exp(-2 * np.pi * f * k * cfg.sim.physics_dt)
        openings = plant.valve_openings
        assert openings[0] == pytest.approx(1.0 * expected, rel=1e-12)
        assert openings[1] == pytest.approx(-2.0 * expected, rel=1e-12)  # clipped at the 2 V limit
        assert openings[2] == pytest.approx(0.5 * expected, rel=1e-12)


@pytest.mark.parametrize("engine", ["python", "native"])
def test_valve_null_offset_opens_the_valve_at_zero_command(engine):
    """A valve with null offsets o and no command moves the arm exactly as an offset-free valve
    commanded with o (the bias is on the spool: it adds to the command after the amplifier's clip),
    and the arm really moves: every joint drifts off its hold, in the offset's direction, within 0.2 s."""
    from hydromj.params import PlantConfig

    offset = (0.3, -0.2, 0.05)
    biased = Plant(PlantConfig().replace(**{"hydraulics.valve_null_offset": offset}), engine=engine)
    plain = Plant(engine=engine)
    for plant in (biased, plain):
        plant.reset()
    rest = biased.joint_positions
    biased.set_valve_commands([0.0, 0.0, 0.0])
    plain.set_valve_commands(offset)
    for _ in range(20):
        biased.step(100)
        plain.step(100)
        np.testing.assert_array_equal(biased.joint_positions, plain.joint_positions)
        np.testing.assert_array_equal(biased.head_pressures, plain.head_pressures)
    moved = biased.joint_positions - rest
    assert np.all(np.sign(moved) == np.sign(offset)) and np.all(np.abs(moved) > 5e-4), moved
    clipped = Plant(PlantConfig().replace(**{"hydraulics.valve_null_offset": (0.5, 0.0, 0.0),
                                             "hydraulics.valve_limit": 2.0}), engine=engine)
    clipped.reset()
    clipped.set_valve_commands([-5.0, 0.0, 0.0])
    clipped.step(3)
    assert clipped.valve_openings[0] == pytest.approx(-1.5)  # -2 V clipped command + 0.5 V bias


def test_valve_null_offset_is_a_finite_voltage_within_a_volt():
    from hydromj.params import ConfigError, PlantConfig

    for bad in ((float("nan"), 0.0, 0.0), (0.0, 1.5, 0.0)):
        with pytest.raises(ConfigError, match="valve_null_offset"):
            PlantConfig().replace(**{"hydraulics.valve_null_offset": bad})


def test_ideal_valve_opens_at_once():
    plant = Plant()
    plant.reset()
    plant.set_valve_commands([1.5, -0.5, 0.25])
    plant.step(3)
    assert np.array_equal(plant.valve_openings, [1.5, -0.5, 0.25])


@pytest.mark.parametrize("engine", ["python", "native"])
def test_a_new_command_acts_on_the_next_step(engine):
    """The pressures two steps after a command are eqs 5-7 applied by hand from the pre-command state with
    that command (a valve that opens one step late, in both engines alike, is off by about 2 bar)."""
    plant = Plant(engine=engine)
    plant.reset()
    cfg = plant.config
    rows = hydraulics.actuator_parameters(cfg.hydraulics, cfg.leakage.enabled)
    u = np.array([4.0, -4.0, 0.5])
    p_head, p_rod = plant.head_pressures, plant.rod_pressures  # the pre-command state
    late_head, late_rod = p_head.copy(), p_rod.copy()  # the same steps with the opening one step late
    plant.set_valve_commands(u)
    for k in range(2):
        plant.step(1)
        x, xd = plant.actuator_positions, plant.actuator_velocities  # where the step's motion ends
        for j in range(3):
            late_head[j], late_rod[j] = hydraulics.step_chamber_pressures(
                x[j], xd[j], late_head[j], late_rod[j], u[j] if k else 0.0, cfg.sim.physics_dt, *rows[j])
            p_head[j], p_rod[j] = hydraulics.step_chamber_pressures(x[j], xd[j], p_head[j], p_rod[j], u[j],
                                                                    cfg.sim.physics_dt, *rows[j])
    plant.update_pressures()
    assert np.abs(late_head - p_head).max() > 1e5  # the test tells the two timings apart (> 1 bar)
    np.testing.assert_allclose(plant.head_pressures, p_head, rtol=1e-12, atol=0)
    np.testing.assert_allclose(plant.rod_pressures, p_rod, rtol=1e-12, atol=0)


@pytest.mark.parametrize("engine", ["python", "native"])
@pytest.mark.parametrize("ramp", [0.0, 0.004])
def test_replay_is_the_per_call_loop_bit_for_bit(engine, ramp):
    """Plant.replay (the identification's replay loop) against set_valve_commands, step, update_pressures and
    the accessors in turn, with and without a command ramp, with and without the pressures."""
    u = commands(40)
    a, b = Plant(engine=engine), Plant(engine=engine)
    for p in (a, b):
        p.reset()
        p.set_command_ramp(ramp)
    expected = []
    for v in u:
        a.set_valve_commands(v)
        a.step(10)
        a.update_pressures()
        expected.append(np.r_[a.joint_positions, a.head_pressures, a.rod_pressures])
    got = b.replay(u, 10)
    np.testing.assert_array_equal(got, np.array(expected))
    assert np.abs(got[-1, 3:] - got[0, 3:]).max() > 1e5  # the pressures moved: the test compares something
    np.testing.assert_array_equal(b.get_state(), a.get_state())  # and leaves the plant where the loop does
    np.testing.assert_array_equal(b.replay(u[:5], 10, pressures=False), a.replay(u[:5], 10)[:, :3])


def test_replay_refuses_bad_commands_before_stepping():
    plant = Plant()
    for u, nstep in ((np.array([[0.0, np.nan, 0.0]]), 10), (np.zeros((4, 2)), 10), (np.zeros((4, 3)), 0)):
        with pytest.raises(ValueError, match="finite voltages|at least 1"):
            plant.replay(u, nstep)
    assert plant.time == 0.0


# ----------------------------------------------------------------------------- the API refuses nonsense


def test_non_finite_or_misshapen_valve_commands_are_refused():
    plant = Plant()
    for u in ([np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [1.0, 2.0]):
        with pytest.raises(ValueError, match="three finite voltages"):
            plant.set_valve_commands(u)
    assert np.array_equal(plant.valve_commands, [0.0, 0.0, 0.0])  # nothing was held
    assert not warnings_raised(plant)


@pytest.mark.parametrize("nstep", [0, -5, 2.5])
def test_step_needs_a_whole_positive_number_of_steps(nstep):
    plant = Plant()
    with pytest.raises(ValueError, match="at least 1"):
        plant.step(nstep)
    assert plant.time == 0.0


def test_reset_outside_the_joint_ranges_is_refused_with_the_range():
    plant = Plant()
    with pytest.raises(ValueError, match=r"q0\[1\] = 5 rad is outside joint 2's range \[-1.5, 1.5\] rad"):
        plant.reset(q0=[0.0, 5.0, 5.0])
    with pytest.raises(ValueError, match="joint 3's range"):
        plant.reset(q0=[0.0, 0.3, 0.0])
    with pytest.raises(ValueError, match="q0: must be finite"):
        plant.reset(q0=[np.nan, 0.3, 0.8])
    with pytest.raises(ValueError, match=r"q0: expected three numbers \(one per joint\), got shape \(2,\)"):
        plant.reset(q0=[0.0, 0.5])  # was an IndexError from inside the range check
    with pytest.raises(ValueError, match="qd0: must be finite"):
        plant.reset(qd0=[0.0, np.inf, 0.0])


@pytest.mark.parametrize("q, qd, needle", [
    ([0.0, 0.5, np.nan], (0.0, 0.0, 0.0), "q: must be finite"),      # MuJoCo reset its data at the next step
    ([0.0, 5.0, 0.8], (0.0, 0.0, 0.0), r"q\[1\] = 5 rad is outside joint 2's range"),  # reset's rule
    ([0.0, 0.5], (0.0, 0.0, 0.0), r"q: expected three numbers \(one per joint\), got shape \(2,\)"),
    ([0.0, 0.5, 0.8], (0.0, 0.0), r"qd: expected three numbers"),
    ([0.0, 0.5, 0.8], (0.0, np.nan, 0.0), "qd: must be finite"),
])
def test_set_joint_state_refuses_what_reset_refuses_and_writes_nothing(q, qd, needle):
    """A NaN angle was taken and MuJoCo's next step reset the arm to its model pose with only a warning;
    a pose past a range was taken although reset refuses it. Checked before anything is written."""
    plant = Plant()
    plant.reset(q0=(0.1, 0.4, 0.9))
    before = plant.data.qpos.copy(), plant.data.qvel.copy()
    with pytest.raises(ValueError, match=needle):
        plant.set_joint_state(q, qd)
    assert np.array_equal(plant.data.qpos, before[0]) and np.array_equal(plant.data.qvel, before[1])


def test_set_joint_state_past_a_stop_on_purpose_is_placed_there():
    plant = Plant()
    plant.set_joint_state([0.0, 1.6, 0.8], within_range=False)
    mujoco.mj_forward(plant.model, plant.data)
    assert plant.joint_positions[1] == pytest.approx(1.6)


def test_time_is_the_step_count_times_the_step():
    plant = Plant()
    plant.reset()
    for _ in range(100):
        plant.step(100)
    assert plant.data.time != 1.0  # MuJoCo's sum of 10000 steps of 1e-4 (0.9999999999999062)
    assert plant.time == 1.0
    plant.reset(time=0.5)
    plant.step(5000)
    assert plant.time == 0.5 + 5000 * plant.config.sim.physics_dt


@pytest.mark.parametrize("engine", ["python", "native"])
def test_a_plant_too_stiff_for_its_physics_step_is_refused_naming_the_units(engine, tmp_path, monkeypatch):
    """Areas far larger than Table 1's (0.5 m^2 for 15e-4; the config refuses 15, a value in cm^2, as implausible)
    make the oil columns too stiff for a 1e-4 s step: driven through the probe's valve commands the state leaves
    the finite numbers. The plant refuses itself, whatever
    the engine (the native one had fallen back to python with a warning, and the run then blamed the
    controller for a non-finite command at t = 0; a new user's try); Table 1's plant passes the same probe."""
    from hydromj.params import PlantConfig
    from hydromj.physics.plant import ModelError, set_mujoco_log

    monkeypatch.chdir(tmp_path)
    # MuJoCo's default, a log file in the current folder (the command lines turn it off when imported, so a
    # test run after theirs would not see the probe write one)
    before = set_mujoco_log(True, False)
    try:
        with pytest.raises(ModelError, match=r"cannot be integrated at its physics step of 0\.0001 s: .* units"):
            Plant(PlantConfig().replace(**{"hydraulics.head_area": 0.5}), engine=engine)
        # MuJoCo warned in the probe, but wrote no MUJOCO_LOG.TXT into the user's folder, and the setting is back
        assert list(tmp_path.iterdir()) == [] and set_mujoco_log(True, False) == (True, False)
    finally:
        set_mujoco_log(*before)
    Plant(PlantConfig(), engine=engine)  # passes


def test_set_state_refuses_a_state_of_another_size_or_not_finite():
    """A NaN state was taken, and MuJoCo's next step reset the arm to its model pose with only a warning."""
    plant = Plant()
    state = plant.get_state()
    for bad, needle in [(state[:-1], "got shape"), (np.full_like(state, np.nan), "must be finite"), ("x", "expected")]:
        with pytest.raises(ValueError, match=f"state: {needle}" if needle == "must be finite" else needle):
            plant.set_state(bad)
    assert np.array_equal(plant.get_state(), state)
    plant.set_state(state)  # its own state round-trips
    assert np.array_equal(plant.get_state(), state)


@pytest.mark.parametrize("element, renamed", [('name="link2_mass"', 'name="link2_heavy"'),
                                              ('name="tool"', 'name="tip"'), ('name="joint3"', 'name="elbow"')])
def test_a_model_missing_a_named_element_is_a_model_error(tmp_path, element, renamed):
    """Only the elements looked up first were caught; a renamed geom, site or joint ended in a KeyError
    traceback from the config's application or the joint ranges (a user's try)."""
    from hydromj.physics.plant import DEFAULT_MODEL, ModelError

    xml = (DEFAULT_MODEL.parent / "hydro3dof.xml").read_text()
    assert element in xml
    (tmp_path / "hydro3dof.xml").write_text(xml.replace(element, renamed, 1))
    scene = (DEFAULT_MODEL.parent / "scene.xml").read_text()
    (tmp_path / "scene.xml").write_text(scene)
    with pytest.raises(ModelError, match="model lacks a named element the plant needs"):
        Plant(model_path=tmp_path / "scene.xml")
