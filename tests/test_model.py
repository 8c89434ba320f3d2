"""models/hydro3dof.xml: MuJoCo's dynamics of the arm against the analytic model of Appendices A and B."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hydromj import NominalModel, PlantConfig
from hydromj.physics.linkage import cylinder_jacobian, cylinder_position
from hydromj.physics.plant import DEFAULT_MODEL, MODELS_DIR, load_model
from physics_helpers import LIGHT, forward, full_mass_matrix, joint_dofs, make_plant, warnings_raised

CFG = PlantConfig()
NOM = NominalModel.from_config(CFG)
A = CFG.arm


def test_model_structure():
    m = load_model(MODELS_DIR / "hydro3dof.xml")
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER  # one callback per step
    assert m.opt.timestep == pytest.approx(1e-4)
    assert m.nuserdata >= 13
    for name in ("joint1", "joint2", "joint3", "barrel_hinge", "cylinder"):
        m.joint(name)
    for name in ("base", "link1", "link2", "link3", "barrel", "piston", "payload"):
        m.body(name)
    for name in ("joint1", "joint2", "cylinder"):
        assert m.actuator(name).trntype == mujoco.mjtTrn.mjTRN_JOINT
    assert m.joint("cylinder").type == mujoco.mjtJoint.mjJNT_SLIDE
    np.testing.assert_allclose(m.joint("joint1").axis, [0, 0, 1])
    np.testing.assert_allclose(m.joint("joint2").axis, m.joint("joint3").axis)
    m.equality("rod_pin")
    scene = load_model(DEFAULT_MODEL)
    for cam in ("front", "side", "iso"):
        scene.camera(cam)
    scene.geom("floor"), scene.light("key")


#: Another arm, all of whose geometry, masses and gravity come from the config (not the MJCF's numbers).
ALT_ARM = {"arm.l1": 0.15, "arm.l2": 0.6, "arm.l3": 0.25, "arm.link_masses": (4.0, 6.0, 3.0), "arm.gravity": 9.0,
           "arm.d0": 0.29, "arm.d1": 0.3, "arm.d2": 0.04}
ARMS = [pytest.param({}, id="table1"), pytest.param(ALT_ARM, id="config-arm")]


@pytest.mark.parametrize("arm", ARMS)
def test_link_geometry_and_linkage_hinges(arm):
    """Lengths l1, l2, l3 and the d0/d1/d2 linkage as built from the config, at a few poses."""
    plant = make_plant(**arm)
    A = plant.config.arm
    m, d = plant.model, plant.data
    for q in ([0.0, 0.0, 0.5], [0.4, 0.7, 1.3], [-0.8, -0.5, 2.2]):
        plant.set_joint_state(q)
        mujoco.mj_kinematics(m, d)
        j2 = d.xanchor[m.joint("joint2").id]
        j3 = d.xanchor[m.joint("joint3").id]
        tool = d.site_xpos[m.site("tool").id]
        base = d.xanchor[m.joint("joint1").id]
        assert np.linalg.norm(j2 - base) == pytest.approx(A.l1)
        assert np.linalg.norm(j3 - j2) == pytest.approx(A.l2)
        assert np.linalg.norm(tool - j3) == pytest.approx(A.l3)
        # theta2 from the upward vertical, theta3 relative to link 2
        assert (j3 - j2)[2] == pytest.approx(A.l2 * math.cos(q[1]))
        assert (tool - j3)[2] == pytest.approx(A.l3 * math.cos(q[1] + q[2]))
        # the cylinder hinges in the plane of the links, d1 and d2 from joint 3, and the rod end
        # d0 - x from the barrel hinge along the barrel
        hinge = d.xanchor[m.joint("barrel_hinge").id]
        pin = d.site_xpos[m.site("rod_anchor").id]
        axis = d.xaxis[m.joint("joint3").id]
        off = lambda p: p - axis * (axis @ (p - j3))  # noqa: E731 - project onto the links' plane
        assert np.linalg.norm(off(hinge) - j3) == pytest.approx(A.d1, abs=1e-9)
        assert np.linalg.norm(off(pin) - j3) == pytest.approx(A.d2, abs=1e-9)
        assert np.linalg.norm(pin - hinge) == pytest.approx(
            A.d0 - cylinder_position(q[2], A.d0, A.d1, A.d2), abs=1e-9)
        assert plant.linkage_gap < 1e-9  # set_joint_state closes the linkage exactly


def random_configurations(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        # |theta2| >= 0.2 keeps m11 >= m2 (l2 sin 0.2)^2 = 0.05 kg m^2
        q = np.array([rng.uniform(-1.4, 1.4), rng.choice([-1, 1]) * rng.uniform(0.2, 1.4), rng.uniform(0.2, 2.9)])
        yield q, rng.normal(scale=1.0, size=3)


@pytest.mark.parametrize("arm", ARMS)
def test_mass_matrix_and_bias_are_m0_c0_g0(arm):
    """50+ random states of the light-linkage copy: M (joint block) = M0, qfrc_bias = C0 qd + G0.

    With ``config-arm`` every length, mass and gravity differs from the MJCF's: the plant takes them
    from the config as the nominal model does.
    """
    plant = make_plant(light=LIGHT, light_payload=True, **arm)
    NOM = NominalModel.from_config(plant.config)
    d = plant.data
    dofs = joint_dofs(plant)
    block = np.ix_(dofs, dofs)
    for q, qd in random_configurations(60, seed=11):
        plant.set_joint_state(q, qd)
        forward(plant)
        M = full_mass_matrix(plant)[block]
        M0 = NOM.mass_matrix(q)
        # the copy's linkage is light, not massless: its bodies add at most LIGHT * (0.1 m)^2 to M
        linkage = LIGHT * 0.01
        assert np.linalg.norm(M - M0) <= 1e-4 * np.linalg.norm(M0) + linkage
        np.testing.assert_allclose(np.diag(M), np.diag(M0), rtol=1e-4, atol=linkage)
        assert abs(M[1, 2] - M0[1, 2]) <= 1e-4 * abs(M0[1, 1]) + linkage
        bias = d.qfrc_bias[dofs].copy()
        expected = NOM.coriolis_matrix(q, qd) @ qd + NOM.gravity(q)
        # and at most LIGHT * (g * 0.1 m + 0.01 m^2 |qd|^2) to the bias
        assert np.linalg.norm(bias - expected) <= 1e-4 * np.linalg.norm(expected) + LIGHT * (
            0.981 + 0.01 * float(qd @ qd))
        # the velocity part on its own (gravity dominates the sum)
        plant.set_joint_state(q, np.zeros(3))
        forward(plant)
        coriolis = bias - d.qfrc_bias[dofs]
        expected_c = NOM.coriolis_matrix(q, qd) @ qd
        assert np.linalg.norm(coriolis - expected_c) <= 1e-4 * np.linalg.norm(expected_c) + LIGHT * 0.01 * float(qd @ qd)


def test_full_model_differs_only_by_the_linkage():
    """The default model (0.3 kg barrel, 0.1 kg piston) is close to M0 but not equal: the copy matters."""
    plant = make_plant()
    dofs = joint_dofs(plant)
    q = np.array([0.3, 0.6, 1.0])
    plant.set_joint_state(q)
    forward(plant)
    M = full_mass_matrix(plant)[np.ix_(dofs, dofs)]
    rel = np.linalg.norm(M - NOM.mass_matrix(q)) / np.linalg.norm(NOM.mass_matrix(q))
    assert 1e-4 < rel < 0.1


def sweep(plant, seconds=2.0, every=10):
    """Drive theta3 from 10 deg to about 105 deg (P control on valve 3) while joints 1 and 2 swing.

    Yields after every ``every`` steps.
    """
    plant.reset(q0=(0.0, 0.3, math.radians(10.0)))
    n = int(round(seconds / 1e-4))
    for k in range(n):
        t = plant.time
        ref3 = math.radians(10.0 + 47.5 * (1 - math.cos(math.pi * min(t / (0.9 * seconds), 1.0))))
        q = plant.joint_positions
        plant.set_valve_commands([3.0 * math.sin(2 * math.pi * t), 5.0 * math.sin(3.0 * t), 2.0 * (ref3 - q[2])])
        plant.step(1)
        if k % every == 0:
            yield


def test_slide_coordinate_follows_eq_a5_under_load():
    """Full model, 20 N payload, friction and leakage on: |x_slide - (d0 - L(theta3))| <= 10 um."""
    plant = make_plant(**{"payload.newtons": 20.0})
    theta, worst = [], 0.0
    for _ in sweep(plant):
        q3 = plant.joint_positions[2]
        theta.append(q3)
        worst = max(worst, abs(plant.actuator_positions[2] - cylinder_position(q3, A.d0, A.d1, A.d2)))
        assert plant.linkage_gap < 10e-6
    assert math.degrees(min(theta)) <= 10.5 and math.degrees(max(theta)) >= 100.0
    assert worst < 10e-6
    assert not warnings_raised(plant)


def test_joint3_torque_is_j3_times_the_slider_force():
    """Light-linkage copy under a 20 N payload: the pin delivers tau3 = J3 F to joint 3 (within 0.5 %).

    qfrc_constraint on joint 3's dof is what the pin delivers (no limit, no
    friction active); the net generalized force M qacc + bias - passive agrees with it.
    """
    plant = make_plant(light=LIGHT, **{"payload.newtons": 20.0, "friction.enabled": False})
    m, d = plant.model, plant.data
    j3 = joint_dofs(plant)[2]
    cyl = m.jnt_dofadr[m.joint("cylinder").id]
    samples = 0
    for _ in sweep(plant, every=20):
        forward(plant)
        force = d.qfrc_actuator[cyl]
        assert force == pytest.approx(plant.actuator_forces[2], rel=1e-12)
        tau = d.qfrc_constraint[j3]
        net = (full_mass_matrix(plant) @ d.qacc + d.qfrc_bias - d.qfrc_passive)[j3]
        assert net == pytest.approx(tau, rel=1e-6, abs=1e-6)
        expected = cylinder_jacobian(plant.joint_positions[2], A.d1, A.d2) * force
        assert expected == pytest.approx(plant.joint_torques[2], rel=1e-12)
        if abs(expected) > 0.5:  # skip the instants where the torque crosses zero
            assert tau == pytest.approx(expected, rel=5e-3)
            samples += 1
    assert samples > 500


def test_random_valve_commands_raise_no_warning():
    """1 s of seeded random commands held for 10 ms each, defaults (friction, leakage on)."""
    plant = make_plant()
    rng = np.random.default_rng(2019)
    for _ in range(100):
        plant.set_valve_commands(rng.uniform(-10.0, 10.0, 3))
        plant.step(100)
    assert plant.time == pytest.approx(1.0)
    assert not warnings_raised(plant), warnings_raised(plant)
    assert all(w.number == 0 for w in plant.data.warning)
    assert np.all(np.isfinite(plant.data.qpos)) and np.all(np.isfinite(plant.data.userdata))


def test_lightest_accepted_linkage_is_stable_and_lighter_is_refused():
    """At MIN_LINKAGE_MASS, 1 s of random valve commands with friction and leakage on: the pin holds
    (gap under 1 um) and no warning; lighter linkages are refused with a one-line error."""
    from hydromj.params import ConfigError, MIN_LINKAGE_MASS
    from hydromj.sim.simulator import check_state

    plant = make_plant(light=LIGHT, light_payload=True)
    assert LIGHT == MIN_LINKAGE_MASS
    rng = np.random.default_rng(3)
    worst_gap = 0.0
    for _ in range(100):
        plant.set_valve_commands(rng.uniform(-5.0, 5.0, 3))
        plant.step(100)
        assert check_state(plant) == ""
        worst_gap = max(worst_gap, plant.linkage_gap)
    assert worst_gap < 1e-6
    assert not warnings_raised(plant)
    for key in ("arm.barrel_mass", "arm.piston_mass"):
        with pytest.raises(ConfigError, match=key.split(".")[1]) as info:
            PlantConfig().replace(**{key: MIN_LINKAGE_MASS / 10})
        assert "\n" not in str(info.value)


def test_lightest_accepted_linkage_solves_as_a_converged_solver_would():
    """At MIN_LINKAGE_MASS MuJoCo's default Newton solve (warm-started, stopping at its tolerance) gives
    the pressures a fully converged solve gives, to 10 Pa, over 0.5 s of random valve commands: the
    lightest accepted linkage is clean (at 1e-6 kg the two parted by 0.9 kPa)."""
    from hydromj.params import MIN_LINKAGE_MASS

    def pressures(converged: bool) -> np.ndarray:
        plant = make_plant(light=MIN_LINKAGE_MASS, light_payload=True)
        if converged:
            plant.model.opt.tolerance, plant.model.opt.iterations = 1e-30, 500
        rng = np.random.default_rng(3)
        out = []
        for _ in range(50):
            plant.set_valve_commands(rng.uniform(-5.0, 5.0, 3))
            for _ in range(10):
                plant.step(10)
                out.append(np.concatenate([plant.head_pressures, plant.rod_pressures]))
        return np.array(out)

    assert np.abs(pressures(False) - pressures(True)).max() < 10.0
