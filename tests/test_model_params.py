"""hydromj.physics.model_params: the config written into the compiled model, checked with MuJoCo's own quantities."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hydromj import Plant, PlantConfig
from hydromj.physics.model_params import FRICTION_ADDED_INERTIA
from hydromj.physics.linkage import cylinder_position


def friction_rows(plant):
    """(dof, R, reference damping B) of every friction-loss constraint row after mj_forward."""
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    rows = []
    for i in range(d.nefc):
        if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF:
            dof = int(d.efc_id[i])
            # aref = -B v for a friction row (no position term): B from MuJoCo's own reference acceleration
            v = d.qvel[dof]
            rows.append((dof, float(d.efc_R[i]), -float(d.efc_aref[i]) / v if v else None))
    return rows


@pytest.mark.parametrize("pose", [(0.0, 0.02, 0.1), (0.4, 1.0, 1.5)])
def test_friction_regulariser_is_set_for_the_band_on_every_joint(pose):
    """1/R = FRICTION_ADDED_INERTIA and B = R b_c / band on each joint's friction row (MuJoCo's efc_R and
    efc_aref), whatever the pose: the band's slope B / R = b_c / band with no inertia that matters."""
    cfg = PlantConfig().replace(**{"friction.coulomb": (4.0, 2.0, 8.0)})
    plant = Plant(cfg)
    plant.reset(pose, qd0=(0.3, -0.2, 0.1))
    rows = {dof: (r, b) for dof, r, b in friction_rows(plant)}
    for j, dof in enumerate(plant._jv):
        r, b = rows[int(dof)]
        assert 1.0 / r == pytest.approx(FRICTION_ADDED_INERTIA, rel=1e-6)
        assert b / r == pytest.approx(cfg.friction.coulomb[j] / cfg.friction.velocity_band, rel=1e-6)


def test_no_coulomb_friction_means_no_constraint_row():
    plant = Plant(PlantConfig().replace(**{"friction.coulomb": (4.0, 0.0, 4.0)}))
    plant.reset((0.1, 0.5, 0.9), qd0=(0.1, 0.1, 0.1))
    assert sorted(dof for dof, _, _ in friction_rows(plant)) == sorted(int(plant._jv[j]) for j in (0, 2))


def test_the_cylinder_stroke_covers_the_linkage_travel_of_any_arm():
    """For the config's d0, d1, d2 the slide's range holds x3a over joint 3's whole range, with the margin."""
    cfg = PlantConfig().replace(**{"arm.d0": 0.29, "arm.d1": 0.3, "arm.d2": 0.04})
    plant = Plant(cfg)
    m, a = plant.model, cfg.arm
    lo, hi = m.jnt_range[m.joint("cylinder").id]
    travel = [cylinder_position(t, a.d0, a.d1, a.d2) for t in np.linspace(*m.jnt_range[m.joint("joint3").id], 50)]
    assert lo < min(travel) and max(travel) < hi
    assert min(travel) - lo == pytest.approx(1e-4) and hi - max(travel) == pytest.approx(1e-4, abs=2e-5)


def test_linkage_masses_and_inertias_follow_the_config():
    base, heavy = Plant(PlantConfig()), Plant(PlantConfig().replace(**{"arm.barrel_mass": 0.6}))
    b = base.model.body("barrel").id
    assert heavy.model.body_mass[b] == pytest.approx(0.6)
    np.testing.assert_allclose(heavy.model.body_inertia[b], 2.0 * base.model.body_inertia[b])
