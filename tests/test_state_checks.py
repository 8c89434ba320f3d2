"""The divergence checks: StateWatch.ok is false wherever check_state names a problem, and the message says
what, when and which joint."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hydromj import Plant, PlantConfig
from hydromj.physics.plant import UD_HEAD, UD_ROD
from hydromj.sim.state_checks import GAP_LIMIT, VELOCITY_LIMIT, StateWatch, check_state


@pytest.fixture()
def plant():
    p = Plant(PlantConfig())
    p.reset((0.1, 0.5, 0.9))
    return p


def break_relief(p, j):
    p.data.userdata[UD_ROD.start + j] = 1.01 * p.config.hydraulics.relief_pressure


def break_velocity(p, j):
    p.data.qvel[p._jv[j]] = -1.01 * VELOCITY_LIMIT


def break_finite(p, j):
    p.data.userdata[UD_HEAD.start + j] = math.nan


@pytest.mark.parametrize("joint", [0, 1, 2])
@pytest.mark.parametrize("breaker, words", [(break_relief, "above the relief limit"),
                                            (break_velocity, "rad/s beyond"),
                                            (break_finite, "non-finite")])
def test_each_check_names_the_joint_and_the_cheap_watch_agrees(plant, joint, breaker, words):
    watch = StateWatch(plant)
    assert watch.ok() and check_state(plant) == ""
    breaker(plant, joint)
    message = check_state(plant, 1.25)
    assert words in message and f"(joint {joint + 1})" in message and "t = 1.2500 s" in message
    assert not watch.ok()


def test_an_open_pin_is_joint_3(plant):
    watch = StateWatch(plant)
    m = plant.model
    m.site_pos[m.site("rod_anchor").id, 2] += 2 * GAP_LIMIT  # the pin's two halves apart
    mujoco.mj_kinematics(m, plant.data)
    assert not watch.ok()
    assert "linkage pin opened" in check_state(plant) and "(joint 3)" in check_state(plant)


def test_mujoco_s_own_instability_warning_is_reported(plant):
    watch = StateWatch(plant)
    plant.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number = 1
    plant.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].lastinfo = int(plant._jv[1])
    assert not watch.ok()
    assert "MuJoCo found the simulation unstable" in check_state(plant) and "(joint 2)" in check_state(plant)


def test_a_held_arm_passes_for_a_second(plant):
    watch = StateWatch(plant)
    for _ in range(100):
        plant.step(100)
        assert watch.ok() and check_state(plant) == ""
    assert np.all(np.abs(plant.joint_velocities) < 1.0)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_a_force_mujoco_calls_huge_is_divergence_naming_the_joint(joint):
    """Issue 20 item 8: MuJoCo printed 'the simulation is unstable', zeroed the force and the run went on "ok"."""
    p = Plant(PlantConfig())
    p.reset((0.1, 0.5, 0.9))
    p.data.userdata[UD_HEAD.start + joint] = 1e14  # a force above MuJoCo's 1e10 "huge" limit (checked first)
    p.step(1)
    assert p.data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)].number > 0  # MuJoCo's own verdict
    assert "huge actuator force" in check_state(p, 0.5) and f"(joint {joint + 1})" in check_state(p, 0.5)
    assert not StateWatch(p).ok()
