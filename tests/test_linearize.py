"""hydromj.analysis.linearize: the linear model against the nonlinear plant it was taken from.

The plant is driven in the time domain (an initial pressure and velocity offset, or a valve
step) and observed at the physics rate; the measurements are compared with the linear model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.linalg import expm

from hydromj import Plant, PlantConfig
from hydromj.physics import hydraulics
from hydromj import linearize
from hydromj.analysis.linearize import LinearModel, modes
from hydromj.params import MIN_LINKAGE_MASS
from hydromj.physics.callback import UD_HEAD, UD_ROD

DEG = math.pi / 180
POSES = [np.array([0.0, 40.0, 50.0]) * DEG,  # the sim scenario's start
         np.array([30.0, 20.0, 80.0]) * DEG,
         np.array([-30.0, 10.0, 25.0]) * DEG]
CONFIGS = {"as configured": {}, "friction off": {"friction.enabled": False}}
#: Below this the speed of every joint stays in a test, well inside friction's regularisation band.
SMALL_SPEED = 1e-3


def config(name: str) -> PlantConfig:
    return PlantConfig().replace(**CONFIGS[name]) if CONFIGS[name] else PlantConfig()


def plant_run(cfg: PlantConfig, lin: LinearModel, nstep: int, dx=None, du=None, full: bool = False) -> np.ndarray:
    """The plant's (q, qdot, P_head, P_rod) at every physics step from the operating point plus ``dx``,
    under the operating point's valve commands plus ``du``; with ``full``, all of MuJoCo's qpos and
    qvel (the linkage's barrel and piston too) in place of q and qdot."""
    plant = Plant(cfg, engine="python")
    plant.reset(q0=lin.pose, payload=lin.payload)
    x = lin.state if dx is None else lin.state + dx
    plant.set_joint_state(x[:3], x[3:6])
    plant.data.userdata[UD_HEAD] = x[6:9]
    plant.data.userdata[UD_ROD] = x[9:12]
    plant.set_valve_commands(lin.valve_commands if du is None else lin.valve_commands + du)
    out = []
    for k in range(nstep + 1):
        if k:
            plant.step()
        m = plant.measurements()
        mech = [plant.data.qpos, plant.data.qvel] if full else [m.joint_positions, m.joint_velocities]
        out.append(np.concatenate(mech + [m.head_pressures, m.rod_pressures]))
    return np.array(out)


def identified_eigenvalues(response: np.ndarray, dt: float) -> np.ndarray:
    """Continuous-time eigenvalues of the least-squares linear map x_{k+1} = Ad x_k fitted to a free
    response (dynamic mode decomposition: a multi-output Prony fit), s = log(z) / dt."""
    scale = np.abs(response).max(axis=0)
    z = response / np.where(scale > 0, scale, 1.0)
    ad = z[1:].T @ np.linalg.pinv(z[:-1].T, rcond=1e-12)
    return np.log(np.linalg.eigvals(ad).astype(complex)) / dt


# ----------------------------------------------------------------------------- the modes


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("pose", POSES, ids=["pose_a", "pose_b", "pose_c"])
def test_eigenfrequencies_equal_the_plants_ringing(name, pose):
    """Offset the pressures and speeds a little, record the plant at the physics rate, fit the free
    response's modes: every oscillatory mode of the linearisation is there within 1 % in frequency and
    0.02 in damping ratio (the ringing ones, damping ratio < 0.5, and the heavily damped ones that
    friction's band makes), and the plant rings in no other mode below 700 Hz. The fit sees all of
    MuJoCo's state: the rod pin is a soft constraint with modes of its own near 800 Hz (1 % damped),
    which the linear model eliminates; left out of the record they corrupt a 12-state fit."""
    cfg = config(name)
    lin = linearize(cfg, pose)
    nstep = 1500
    rng = np.random.default_rng(1)
    dx = np.concatenate([np.zeros(3), rng.normal(0.0, 1e-5, 3), rng.normal(0.0, 100.0, 6)])
    base, kicked = plant_run(cfg, lin, nstep, full=True), plant_run(cfg, lin, nstep, dx=dx, full=True)
    response = kicked - base  # what the offset did; the operating point's residual drift cancels
    assert np.abs(response[:, 5:10]).max() < SMALL_SPEED
    measured = identified_eigenvalues(response, cfg.sim.physics_dt)
    measured = measured[(measured.imag > 0) & (np.abs(measured) < 2 * math.pi * 700)]
    predicted = lin.modes()
    assert predicted.frequency_hz.size >= 2 and predicted.frequency_hz.max() < 700
    rings = -measured.real / np.abs(measured) < 0.5
    assert rings.sum() == (predicted.damping < 0.5).sum()
    for f, zeta in zip(predicted.frequency_hz, predicted.damping):
        nearest = measured[np.argmin(np.abs(np.abs(measured) / (2 * math.pi) - f))]
        assert abs(nearest) / (2 * math.pi) == pytest.approx(f, rel=0.01)
        assert -nearest.real / abs(nearest) == pytest.approx(zeta, abs=0.02)


def test_conservative_plant_rings_undamped_at_the_linear_frequencies():
    """Friction and leakage off, the valves at their null: three undamped modes (the hydraulic
    columns against the coupled arm), measured in the plant within 1 %."""
    cfg = PlantConfig().replace(**{"friction.enabled": False, "leakage.enabled": False})
    lin = linearize(cfg, POSES[0])
    assert np.all(lin.valve_commands == 0.0)
    predicted = lin.modes()
    fast = predicted.frequency_hz > 10.0
    assert fast.sum() == 3 and np.all(np.abs(predicted.damping[fast]) < 1e-3)
    dx = np.concatenate([np.zeros(3), [1e-5, -2e-5, 3e-5], [50.0, -80.0, 120.0, -60.0, 90.0, -40.0]])
    response = plant_run(cfg, lin, 1500, dx=dx, full=True) - plant_run(cfg, lin, 1500, full=True)
    measured = identified_eigenvalues(response, cfg.sim.physics_dt)
    measured = measured[(measured.imag > 0) & (np.abs(measured) < 2 * math.pi * 700)
                        & (-measured.real / np.abs(measured) < 0.1)]
    np.testing.assert_allclose(np.sort(np.abs(measured)) / (2 * math.pi), predicted.frequency_hz[fast], rtol=0.01)


def test_light_linkage_modes_are_the_independent_integrations():
    """Issue 9's independent integration of the paper's model (no barrel or piston mass, friction and
    leakage off) rings at 179.2 / 88.8 / 214.6 Hz at (0, 40, 50) deg; so does the linearised plant
    with the linkage made (nearly) massless."""
    cfg = PlantConfig().replace(**{"friction.enabled": False, "leakage.enabled": False,
                                   "arm.barrel_mass": MIN_LINKAGE_MASS, "arm.piston_mass": MIN_LINKAGE_MASS})
    hz = linearize(cfg, POSES[0]).modes().frequency_hz
    np.testing.assert_allclose(np.sort(hz[hz > 10.0]), [88.8, 179.2, 214.6], rtol=2e-3)


# ----------------------------------------------------------------------------- a valve step


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("joint", [0, 1, 2])
def test_small_valve_step_matches_the_plant(name, joint):
    """A 0.5 mV valve step on one joint for 50 ms: the linear model's joint angles and pressure
    differences (exact zero-order hold at the physics step) match the plant's within 2 % of their peak."""
    cfg = config(name)
    lin = linearize(cfg, POSES[0])
    dt, nstep = cfg.sim.physics_dt, 500
    du = np.zeros(3)
    du[joint] = 5e-4
    plant = plant_run(cfg, lin, nstep, du=du) - plant_run(cfg, lin, nstep)
    assert np.abs(plant[:, 3:6]).max() < SMALL_SPEED
    nx = lin.A.shape[0]
    aug = np.zeros((nx + 3, nx + 3))
    aug[:nx, :nx], aug[:nx, nx:] = lin.A * dt, lin.B * dt
    phi = expm(aug)
    x, model = np.zeros(nx), np.zeros((nstep + 1, nx))
    for k in range(nstep):
        x = phi[:nx, :nx] @ x + phi[:nx, nx:] @ du
        model[k + 1] = x
    for cols in (slice(0, 3), None):  # joint angles; pressure differences P_head - P_rod
        ours = model[:, cols] if cols else model[:, 6:9] - model[:, 9:12]
        theirs = plant[:, cols] if cols else plant[:, 6:9] - plant[:, 9:12]
        assert np.abs(theirs - ours).max() <= 0.02 * np.abs(ours).max()
    assert np.argmax(np.abs(model[-1, :3])) == joint  # it drove that joint


# ----------------------------------------------------------------------------- the operating point


def test_default_operating_point_holds_the_pose_against_leakage():
    """Run the plant from the linearisation's operating point under its valve openings: the
    pressures and the pose stay put, while from Plant.reset's pressures with the valves at their
    null the leak moves joint 3's chambers by bars within 10 ms."""
    cfg = PlantConfig()
    lin = linearize(cfg, POSES[0])
    assert np.max(np.abs(lin.valve_commands)) > 0.01
    held = plant_run(cfg, lin, 100)
    assert np.abs(held[:, 6:] - held[0, 6:]).max() < 2e3  # Pa (the soft pin and friction settle)
    assert np.abs(held[:, :3] - held[0, :3]).max() < 1e-6  # rad
    plant = Plant(cfg, engine="python")
    plant.reset(q0=POSES[0])
    p0 = plant.head_pressures
    plant.step(100)
    m = plant.measurements()
    assert np.abs(m.head_pressures - p0).max() > 1e5 and abs(m.joint_positions[2] - POSES[0][2]) > 1e-3
    np.testing.assert_allclose(lin.drift[6:], 0.0, atol=1e-3 * cfg.hydraulics.bulk_modulus * 1e-6)


def test_operating_point_commands_cancel_the_valve_null_offset():
    """With null offsets the holding commands are the offset-free ones minus the offsets, and the
    plant run from the operating point under them stays put."""
    offset = (0.05, -0.04, 0.02)
    cfg = PlantConfig().replace(**{"hydraulics.valve_null_offset": offset})
    lin, plain = linearize(cfg, POSES[0]), linearize(PlantConfig(), POSES[0])
    np.testing.assert_allclose(lin.valve_commands, plain.valve_commands - np.asarray(offset), atol=1e-12)
    held = plant_run(cfg, lin, 100)
    assert np.abs(held[:, :3] - held[0, :3]).max() < 1e-6  # rad


def test_without_leakage_the_operating_point_is_the_reset_state():
    cfg = PlantConfig().replace(**{"leakage.enabled": False})
    lin = linearize(cfg, POSES[1], payload=20.0)
    plant = Plant(cfg, engine="python")
    plant.reset(q0=POSES[1], payload=20.0)
    np.testing.assert_array_equal(lin.head_pressures, plant.head_pressures)
    np.testing.assert_array_equal(lin.rod_pressures, plant.rod_pressures)
    np.testing.assert_array_equal(lin.valve_commands, 0.0)


# ----------------------------------------------------------------------------- closed forms


def test_pressure_rows_are_the_hydraulics_closed_forms():
    """Joints 1 and 2 are rotary (x_a = q): dP1/dqdot = -beta A1 / V1 and, at the valve null with
    P1 = P2 = (Ps + Pr) / 2 on joint 1, dP1/du = beta / V1 kq1 sqrt(Ps - P1), the same on both sides."""
    cfg = PlantConfig()
    lin = linearize(cfg, POSES[0], method="forward")
    h = cfg.hydraulics
    v1, v2 = hydraulics.chamber_volumes(lin.pose[:2].tolist() + [0.0], h)
    for j in (0, 1):
        assert lin.A[6 + j, 3 + j] == pytest.approx(-h.bulk_modulus * h.head_area[j] / v1[j], rel=1e-6)
        assert lin.A[9 + j, 3 + j] == pytest.approx(h.bulk_modulus * h.rod_area[j] / v2[j], rel=1e-6)
    assert lin.valve_commands[0] == 0.0
    assert lin.head_pressures[0] == pytest.approx((h.supply_pressure + h.tank_pressure) / 2)
    expected = h.bulk_modulus / v1[0] * h.flow_gain_head[0] * math.sqrt(h.supply_pressure - lin.head_pressures[0])
    assert lin.B[6, 0] == pytest.approx(expected, rel=1e-6)


def test_acceleration_rows_are_mujocos_inverse_inertia():
    """With friction off, d qddot / d P_head of joints 1 and 2 is the column of the plant's joint-space
    inverse inertia (MuJoCo's own, the linkage eliminated) times A1."""
    cfg = PlantConfig().replace(**{"friction.enabled": False})
    lin = linearize(cfg, POSES[1], method="forward")
    plant = Plant(cfg, engine="python")
    plant.reset(q0=POSES[1])
    # the response to a unit torque on each joint, from MuJoCo's forward dynamics with the pin
    inv_inertia = np.empty((3, 3))
    qacc0 = plant.data.qacc[plant._jv].copy()
    for j in range(2):
        plant.data.qfrc_applied[:] = 0.0
        plant.data.qfrc_applied[plant._jv[j]] = 1.0
        mujoco.mj_forward(plant.model, plant.data)
        inv_inertia[:, j] = plant.data.qacc[plant._jv] - qacc0
    for j in range(2):
        np.testing.assert_allclose(lin.A[3:6, 6 + j], inv_inertia[:, j] * cfg.hydraulics.head_area[j],
                                   rtol=1e-5, atol=1e-6 * np.abs(inv_inertia[:, j]).max() * 15e-4)


@pytest.mark.parametrize("pose", POSES, ids=["pose_a", "pose_b", "pose_c"])
def test_step_and_forward_dynamics_agree_where_the_step_does_not_matter(pose):
    """Friction off, the modes of the plant's one-step map (its logarithm) and of its continuous
    equations differ only by the integrator's O((omega dt)^2) error and the soft pin: 0.5 %."""
    cfg = PlantConfig().replace(**{"friction.enabled": False})
    step, forward = linearize(cfg, pose).modes(), linearize(cfg, pose, method="forward").modes()
    np.testing.assert_allclose(step.frequency_hz, forward.frequency_hz, rtol=5e-3)
    np.testing.assert_allclose(step.damping, forward.damping, atol=5e-3)


# ----------------------------------------------------------------------------- helpers and API


def test_modes_of_a_second_order_system():
    w, zeta = 2 * math.pi * 50.0, 0.2
    a = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
    m = modes(np.kron(np.eye(2), a))
    np.testing.assert_allclose(m.frequency_hz, [50.0, 50.0])
    np.testing.assert_allclose(m.damping, [zeta, zeta])
    overdamped = modes(np.array([[0.0, 1.0], [-100.0, -30.0]]))
    assert overdamped.frequency_hz.size == 0
    np.testing.assert_allclose(overdamped.real_eigenvalues, [-15 - math.sqrt(125), -15 + math.sqrt(125)])


def test_names_and_shapes():
    lin = linearize(None, POSES[0])
    assert lin.A.shape == (12, 12) and lin.B.shape == (12, 3) and lin.C.shape == (9, 12) and lin.D.shape == (9, 3)
    assert lin.state_names[:3] == ("q[joint1]", "q[joint2]", "q[joint3]")
    assert lin.input_names == ("u[joint1]", "u[joint2]", "u[joint3]")
    assert lin.output_names[3:] == lin.state_names[6:12]
    np.testing.assert_array_equal(lin.C @ lin.state, np.concatenate([lin.pose, lin.state[6:12]]))


@pytest.mark.parametrize("method", ["step", "forward"])
def test_spool_lag_adds_three_states_at_its_bandwidth(method):
    """The plant's spool gain 1 - exp(-2 pi f dt) per step is the zero-order hold of a lag at f."""
    cfg = PlantConfig().replace(**{"hydraulics.spool_bandwidth": 100.0})
    lin = linearize(cfg, POSES[0], method=method)
    assert lin.A.shape == (15, 15) and lin.state_names[12:] == ("spool[joint1]", "spool[joint2]", "spool[joint3]")
    np.testing.assert_allclose(lin.A[12:, 12:], -2 * math.pi * 100.0 * np.eye(3), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lin.B[12:], 2 * math.pi * 100.0 * np.eye(3), rtol=1e-6, atol=1e-6)
    if method == "forward":  # the valve acts on the pressures only through the spool
        assert np.all(lin.B[:12] == 0.0)


@pytest.mark.parametrize("pose", [[0.0, 0.3], [0.0, float("nan"), 0.8]])
def test_bad_pose_is_refused(pose):
    with pytest.raises(ValueError, match="pose"):
        linearize(None, pose)


def test_pose_outside_the_joint_range_is_refused():
    with pytest.raises(ValueError, match="joint 3 .* outside its range"):
        linearize(None, [0.0, 0.3, 3.2])


def test_same_inputs_same_model_bit_for_bit():
    first = linearize(None, POSES[1], payload=20.0)
    linearize(PlantConfig(), POSES[2])  # the same compiled plant, used in between
    again = linearize(None, POSES[1], payload=20.0)
    for a, b in ((first.A, again.A), (first.B, again.B), (first.state, again.state)):
        np.testing.assert_array_equal(a, b)


def test_an_operating_point_beyond_the_valve_limit_is_refused():
    """Joint 3 needs about 0.5 V to hold (0, 40, 50) deg against its leak; a 0.1 V valve cannot."""
    cfg = PlantConfig().replace(**{"hydraulics.valve_limit": 0.1})
    with pytest.raises(ValueError, match="beyond hydraulics.valve_limit = 0.1 V"):
        linearize(cfg, POSES[0])
    assert linearize(PlantConfig().replace(**{"hydraulics.valve_limit": 10.0}), POSES[0]).B[8, 2] != 0.0


def test_bad_method_is_refused():
    with pytest.raises(ValueError, match="unknown method 'rk4'"):
        linearize(None, POSES[0], method="rk4")


def test_leaves_the_control_callback_as_it_was():
    plant = Plant(PlantConfig(), engine="python")
    before = mujoco.get_mjcb_control()
    linearize(None, POSES[0])
    assert mujoco.get_mjcb_control() is before
    del plant


def test_statespace_without_python_control_says_what_to_install(monkeypatch):
    import importlib

    module = importlib.import_module("hydromj.analysis.linearize")  # (hydromj.linearize is the function)
    monkeypatch.setattr(module, "_control", lambda: None)
    with pytest.raises(ImportError, match=r"pip install hydromj\[control\]"):
        linearize(None, POSES[0]).to_statespace()


def test_statespace_when_python_control_is_installed():
    control = pytest.importorskip("control")
    lin = linearize(None, POSES[0])
    sys = lin.to_statespace()
    assert isinstance(sys, control.StateSpace) and sys.dt == 0
    np.testing.assert_array_equal(sys.A, lin.A)
    assert sys.input_labels == list(lin.input_names) and sys.output_labels == list(lin.output_names)
    sampled = sys.sample(1e-4)
    np.testing.assert_allclose(np.sort(np.abs(np.log(sampled.poles().astype(complex)) / 1e-4)),
                               np.sort(np.abs(sys.poles())), rtol=1e-6, atol=1e-3)


def test_the_docstring_example_gives_what_it_shows():
    """It was marked +SKIP and showed three modes at 24/75/178 Hz the linearisation no longer has."""
    import doctest

    from hydromj.analysis import linearize as module

    finder = doctest.DocTestFinder()
    (test,) = [t for t in finder.find(module.linearize, "linearize", globs={}) if t.examples]
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.summarize(verbose=False).failed == 0 and len(test.examples) == 4
