"""Joint friction measured through the plant: eq 47, bv*qdot + bc*sgn(qdot), on every joint, in every pose.

The hydraulic actuators are disconnected (no control callback, zero actuator force) and gravity is
switched off, so a velocity servo's torque on the driven joint is what it takes to overcome friction
alone; the servo's integral action makes the speed exact in steady state. The other joints are held
by a stiff position loop.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hydromj import Plant, PlantConfig

POSES = ((0.0, 0.7, 0.9), (0.5, 1.0, 1.5), (-0.5, 0.3, 0.5))
SPEEDS = (0.02, 0.05, 0.2, 1.0)


def friction_torque(plant: Plant, joint: int, pose, speed: float, duration: float = 0.3) -> tuple[float, float]:
    """Mean servo torque (N m) and mean speed (rad/s) over the last third of a run at ``speed`` on ``joint``."""
    m, d = plant.model, plant.data
    plant.reset(pose)
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    gravity = m.opt.gravity.copy()
    m.opt.gravity[:] = 0.0
    try:
        d.ctrl[:] = 0.0
        dt = m.opt.timestep
        jq, jv = plant._jq, plant._jv
        hold = d.qpos[jq].copy()
        target = np.zeros(3)
        target[joint] = speed
        integral = 0.0
        n = int(round(duration / dt))
        torques, speeds = [], []
        for k in range(n):
            v = d.qvel[jv]
            err = target[joint] - v[joint]
            integral += err * dt
            tau = 2000.0 * (hold - d.qpos[jq]) - 50.0 * v
            tau[joint] = 300.0 * err + 2e4 * integral
            d.qfrc_applied[jv] = tau
            mujoco.mj_step(m, d)
            if k >= 2 * n // 3:
                torques.append(tau[joint])
                speeds.append(d.qvel[jv[joint]])
    finally:
        m.opt.gravity[:] = gravity
        mujoco.set_mjcb_control(previous)
    return float(np.mean(torques)), float(np.mean(speeds))


@pytest.fixture(scope="module")
def plant():
    return Plant(PlantConfig())


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_friction_is_eq47_on_every_joint_and_pose(plant, joint):
    f = plant.config.friction
    for pose in POSES:
        for speed in SPEEDS:
            torque, measured = friction_torque(plant, joint, pose, speed)
            assert measured == pytest.approx(speed, rel=1e-3)
            expected = f.viscous[joint] * measured + f.coulomb[joint]
            assert torque == pytest.approx(expected, rel=0.05), (joint, pose, speed)
            assert -friction_torque(plant, joint, pose, -speed)[0] == pytest.approx(expected, rel=0.05)


def test_sign_is_regularised_only_inside_the_band(plant):
    """Below the band the Coulomb term ramps linearly (the same band on every joint); at the band it is full."""
    band = plant.config.friction.velocity_band
    for joint in range(3):
        half, _ = friction_torque(plant, joint, POSES[0], band / 2)
        full, _ = friction_torque(plant, joint, POSES[0], 2 * band)
        bv, bc = plant.config.friction.viscous[joint], plant.config.friction.coulomb[joint]
        assert half == pytest.approx(bv * band / 2 + bc / 2, rel=0.05)
        assert full == pytest.approx(bv * 2 * band + bc, rel=0.05)


def test_each_coefficient_acts_on_its_own_joint():
    """Coulomb and viscous parts follow the config per joint (a joint with friction off has none)."""
    cfg = PlantConfig().replace(**{"friction.coulomb": (1.0, 2.0, 0.0), "friction.viscous": (0.0, 8.0, 2.0)})
    plant = Plant(cfg)
    for joint, expected in enumerate((1.0, 8.0 * 0.5 + 2.0, 2.0 * 0.5)):
        torque, _ = friction_torque(plant, joint, POSES[1], 0.5)
        assert torque == pytest.approx(expected, rel=0.05, abs=0.02)
    off = Plant(PlantConfig().replace(**{"friction.enabled": False}))
    for joint in range(3):
        assert abs(friction_torque(off, joint, POSES[1], 0.5)[0]) < 0.05


@pytest.mark.parametrize("pose_deg", [(0.0, 40.0, 50.0), (30.0, 10.0, 80.0), (-20.0, 30.0, 20.0)])
def test_friction_adds_no_mass_to_the_coupled_modes(pose_deg):
    """Inside its band the friction is a viscous slope b_v + b_c / band and nothing else: the plant's
    coupled modes with friction on equal, within 1 %, those of a plant whose friction is that slope as
    plain (implicit, massless) joint damping; both linearised in continuous time (method="forward").
    MuJoCo's friction-loss row adds an inertia 1/R in its band; with the old regulariser (0.08 kg m^2)
    this differed by up to 8 % and showed an extra, heavily damped mode."""
    from hydromj import linearize

    cfg = PlantConfig()
    fr = cfg.friction
    slope = cfg.replace(**{"friction.viscous": tuple(v + c / fr.velocity_band for v, c in zip(fr.viscous, fr.coulomb)),
                           "friction.coulomb": (0.0, 0.0, 0.0)})
    pose = np.radians(pose_deg)
    ours, massless = (linearize(c, pose, method="forward").modes() for c in (cfg, slope))
    fast_ours, fast_ref = ours.frequency_hz > 10.0, massless.frequency_hz > 10.0
    assert fast_ours.sum() == fast_ref.sum()  # no extra mode
    np.testing.assert_allclose(ours.frequency_hz[fast_ours], massless.frequency_hz[fast_ref], rtol=0.01)
    np.testing.assert_allclose(ours.damping[fast_ours], massless.damping[fast_ref], rtol=0.02)
