"""The configuration's arm and friction written into a compiled MuJoCo model.

``models/hydro3dof.xml`` carries Table 1's geometry and masses as its defaults;
:func:`apply_arm` and :func:`apply_joint_friction` overwrite the model's
numbers from a :class:`~hydromj.params.PlantConfig`, so that the config is the
one source of truth for the plant as it is for the nominal model (a config that
sets ``arm.l2`` moves the elbow in MuJoCo too, not only in the controllers'
M0, C0, G0). Only quantities MuJoCo reads at every step are edited (body
positions, masses, inertias, site positions, ranges, gravity, joint friction);
the visual capsules follow the links' lengths.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .linkage import cylinder_position
from ..params import ArmParams

__all__ = ["apply_arm", "apply_joint_friction", "FRICTION_ADDED_INERTIA", "STROKE_MARGIN"]

#: The inertia (kg m^2) MuJoCo's friction-loss constraint adds to a joint inside its band, 1/R: below
#: 1 % of the smallest joint inertia along the paper's trajectories (joint 1, 0.076 kg m^2), so the
#: friction adds no mass that matters (inside the band the row's force is -(1/R)(qddot - aref)).
FRICTION_ADDED_INERTIA = 5e-4
#: The cylinder's stroke beyond the linkage's travel over joint 3's range (m), as in the MJCF.
STROKE_MARGIN = 1e-4


def _set_capsule_length(model: mujoco.MjModel, geom: str, length: float) -> None:
    gid = model.geom(geom).id
    model.geom_pos[gid, 2] = length / 2.0
    model.geom_size[gid, 1] = length / 2.0


def apply_arm(model: mujoco.MjModel, arm: ArmParams, mjcf_masses: dict[str, tuple[float, np.ndarray]]) -> None:
    """Write the arm's geometry, link and linkage masses and gravity into ``model``.

    ``mjcf_masses`` maps the barrel and piston bodies to their MJCF (mass, inertia), filled on the
    first call: their inertias scale with the configured masses.
    """
    model.opt.gravity[:] = (0.0, 0.0, -arm.gravity)
    m1, m2, m3 = arm.link_masses
    body = {n: model.body(n).id for n in ("link1", "link2", "link3", "payload", "barrel", "piston")}
    # point masses at the links' tips (Appendix A): m1 on the vertical axis at l1, m2 at l2, m3 at l3
    for name, mass, length in (("link1", m1, arm.l1), ("link2", m2, arm.l2), ("link3", m3, arm.l3)):
        model.body_mass[body[name]] = mass
        model.body_ipos[body[name]] = (0.0, 0.0, length)
    model.body_pos[body["link2"]] = (0.0, 0.0, arm.l1)
    model.body_pos[body["link3"]] = (0.0, 0.0, arm.l2)
    model.body_pos[body["payload"]] = (0.0, 0.0, arm.l3)
    model.site_pos[model.site("tool").id] = (0.0, 0.0, arm.l3)
    for geom, length in (("link1", arm.l1), ("link2", arm.l2), ("link3", arm.l3)):
        _set_capsule_length(model, geom, length)
    model.geom_pos[model.geom("link2_mass").id, 2] = arm.l2
    model.geom_pos[model.geom("link3_mass").id, 2] = arm.l3
    # the linkage (Appendix B): barrel hinge d1 below joint 3 on link 2, rod pin d2 up link 3,
    # piston origin d0 along the barrel, so that the slide coordinate is x3a = d0 - L(theta3)
    side = float(model.body_pos[body["barrel"], 1])
    model.body_pos[body["barrel"]] = (0.0, side, arm.l2 - arm.d1)
    model.body_pos[body["piston"]] = (0.0, 0.0, arm.d0)
    model.site_pos[model.site("rod_anchor").id] = (0.0, side, arm.d2)
    model.geom_pos[model.geom("barrel_bracket").id, 2] = arm.l2 - arm.d1
    model.geom_pos[model.geom("rod_bracket").id, 2] = arm.d2
    j3 = model.joint("joint3").id
    lo, hi = (cylinder_position(float(t), arm.d0, arm.d1, arm.d2) for t in model.jnt_range[j3])
    model.jnt_range[model.joint("cylinder").id] = (min(lo, hi) - STROKE_MARGIN, max(lo, hi) + STROKE_MARGIN)
    for name, mass in (("barrel", arm.barrel_mass), ("piston", arm.piston_mass)):
        bid = body[name]
        if name not in mjcf_masses:
            mjcf_masses[name] = (float(model.body_mass[bid]), model.body_inertia[bid].copy())
        mass0, inertia0 = mjcf_masses[name]
        model.body_mass[bid] = mass
        model.body_inertia[bid] = inertia0 * (mass / mass0)


def apply_joint_friction(model: mujoco.MjModel, dof: int, viscous: float, coulomb: float, band: float) -> None:
    """Eq 47 on one dof: viscous ``viscous`` N m s/rad and Coulomb ``coulomb`` N m, sign regularised below ``band``.

    The viscous term is MuJoCo's joint damping (integrated implicitly by the Euler integrator). The
    Coulomb term is MuJoCo's friction-loss constraint. Its soft regime is set here, not left to MuJoCo's
    defaults: those scale the regularisation with ``dof_invweight0`` (computed at qpos0, where the upright
    arm gives joint 1 almost no inertia), so joint 1 had almost no Coulomb friction and every joint a
    different band. Inside the band the row's force is -(1/R)(qddot - aref) with aref = -B qdot: an
    added inertia 1/R and, in steady motion, a slope B/R. R = 1/FRICTION_ADDED_INERTIA makes the added
    inertia negligible (below 1 % of any joint's inertia along the paper's trajectories) and
    B = R coulomb / band gives the band's slope coulomb / band on every joint, in every pose.

    The price: inside the band the slope acts on the step's starting velocity (explicitly), so a joint
    whose inertia I is below coulomb * dt / (2 band) (0.02 kg m^2 with Table 1's friction: only the
    folded-upright pose's joint 1) rings inside the band, bounded by the Coulomb force
    (docs/paper-notes.md).
    """
    model.dof_damping[dof] = viscous
    model.dof_frictionloss[dof] = coulomb
    if coulomb <= 0.0:
        return
    regulariser = 1.0 / FRICTION_ADDED_INERTIA
    # MuJoCo: R = (1 - d) / d * dof_invweight0, d the impedance at zero violation (solimp's dmin)
    invweight = float(model.dof_invweight0[dof])
    d = 1.0 / (1.0 + regulariser / invweight)
    d = min(max(d, 1e-6), 0.9999)
    regulariser = (1.0 - d) / d * invweight  # what MuJoCo will use, after the clamp
    rate = regulariser * coulomb / band
    model.dof_solimp[dof] = (d, d, 0.001, 0.5, 2.0)
    # direct solref (-stiffness, -damping); MuJoCo divides the damping by dmax, so pass rate * d
    model.dof_solref[dof] = (-1.0, -rate * d)
