"""Helpers shared by the physics tests (test_model, test_nominal, test_plant)."""

from __future__ import annotations

import mujoco
import numpy as np

from hydromj import Plant, PlantConfig
from hydromj.params import MIN_LINKAGE_MASS



#: The lightest linkage the plant accepts (params.MIN_LINKAGE_MASS); test_model holds that it is stable.
LIGHT = MIN_LINKAGE_MASS


def make_plant(light: float | None = None, light_payload: bool = False, engine: str | None = None,
               **overrides) -> Plant:
    """A plant with dotted-key config overrides (``**{"payload.newtons": 20}``).

    ``light`` makes a light-linkage test copy: the cylinder's barrel and piston get mass ``light``
    through the config (their inertias scale with it), and with ``light_payload`` the payload body
    gets mass ``light`` and inertia ``light * 1e-2``, so that the arm's joint-space dynamics are the
    analytic ones of Appendix A. The plant is reset afterwards, so its hold pressures see the new masses.
    """
    if light is not None:
        overrides = {"arm.barrel_mass": light, "arm.piston_mass": light, **overrides}
    cfg = PlantConfig().replace(**overrides) if overrides else PlantConfig()
    plant = Plant(cfg) if engine is None else Plant(cfg, engine=engine)
    if light is not None and light_payload:
        m = plant.model
        bid = m.body("payload").id
        m.body_mass[bid] = light
        m.body_inertia[bid] = light * 1e-2
        plant.reset()
    return plant


def forward(plant: Plant) -> None:
    """mj_forward with this plant's callback installed (MuJoCo's callback is process-global)."""
    plant._install()
    mujoco.mj_forward(plant.model, plant.data)


def full_mass_matrix(plant: Plant) -> np.ndarray:
    m = plant.model
    out = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, plant.data, out)
    return out


def joint_dofs(plant: Plant) -> np.ndarray:
    m = plant.model
    return np.array([m.jnt_dofadr[m.joint(n).id] for n in ("joint1", "joint2", "joint3")])


def warnings_raised(plant: Plant) -> dict[str, int]:
    """MuJoCo warnings with a non-zero count, by name."""
    out = {}
    for i, w in enumerate(plant.data.warning):
        if w.number:
            out[mujoco.mjtWarning(i).name] = int(w.number)
    return out
