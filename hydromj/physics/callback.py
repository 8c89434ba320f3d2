"""The hydraulics callback's data: the userdata layout and the readable Python reference callback.

``mjData.userdata`` holds the chamber pressures, the held valve commands, the
time of the last pressure update and the spools' openings (:data:`USERDATA`).
:func:`make_python_callback` is the reference ``mjcb_control``; the native engine
(:mod:`hydromj.physics.native`) computes the same and checks itself against it.
Both read their constants from :func:`callback_constants`.
"""

from __future__ import annotations

import mujoco

from . import hydraulics
from ..layout import Layout
from ..params import PlantConfig

#: mjData.userdata: head and rod chamber pressures (Pa), held valve commands (V), the time of the last
#: pressure update (s), the valve spools' openings (V). models/hydro3dof.xml sizes it.
#: Then the command ramp (the command the ramp started from, when, and its duration in s; 0 = a step) and
#: the physics-rate chatter accumulators (the last actuator force, the sum of its squared step-to-step
#: changes, the steps summed, and the time from which they are summed).
USERDATA = Layout("Userdata", [("head", 3), ("rod", 3), ("valve", 3), ("last_time", 1), ("spool", 3),
                               ("valve_from", 3), ("valve_since", 1), ("ramp", 3),
                               ("force_prev", 3), ("chatter_sq", 3), ("chatter_steps", 1), ("chatter_from", 1)])
_U = USERDATA.at
UD_HEAD = slice(_U.head, _U.head + 3)
UD_ROD = slice(_U.rod, _U.rod + 3)
UD_VALVE = slice(_U.valve, _U.valve + 3)
UD_LAST_TIME = _U.last_time
UD_SPOOL = slice(_U.spool, _U.spool + 3)
UD_VALVE_FROM = slice(_U.valve_from, _U.valve_from + 3)
UD_VALVE_SINCE = _U.valve_since
UD_RAMP = slice(_U.ramp, _U.ramp + 3)
UD_FORCE_PREV = slice(_U.force_prev, _U.force_prev + 3)
UD_CHATTER_SQ = slice(_U.chatter_sq, _U.chatter_sq + 3)
UD_CHATTER_STEPS, UD_CHATTER_FROM = _U.chatter_steps, _U.chatter_from
UD_SIZE = USERDATA.size

#: Valve commands (V, per valve) a plant's callback is driven through, ten physics steps each, from a new plant's
#: reset state: to check that the plant can be integrated at its step (a value in the wrong unit, such as a head
#: area in cm^2, can make an oil column too stiff for it) and that the native engine matches this one
#: (:func:`drive_probe`).
#: Both valve branches, the limit and a near-null command.
PROBE_COMMANDS = ((3.0, -2.0, 1.0), (-4.0, 5.0, -6.0), (0.0, 0.0, 0.0), (10.0, -10.0, 10.0), (-1e-4, 1e-4, -10.0),
                  (0.5, 0.25, 0.125))
PROBE_STEPS = 10 * len(PROBE_COMMANDS)


def drive_probe(model: mujoco.MjModel, data: mujoco.MjData, install) -> None:
    """Step ``data`` through :data:`PROBE_COMMANDS` under the callback ``install()`` makes MuJoCo's; the callback
    MuJoCo had is restored (callbacks are process-global)."""
    previous = mujoco.get_mjcb_control()
    try:
        install()
        for i in range(PROBE_STEPS):
            data.userdata[UD_VALVE] = PROBE_COMMANDS[i // 10]
            mujoco.mj_step(model, data)
    finally:
        mujoco.set_mjcb_control(previous)

JOINTS = ("joint1", "joint2", "joint3")
#: The MuJoCo joint that carries each actuator's x_a (joint 3's is the slide).
ACTUATED_JOINTS = ("joint1", "joint2", "cylinder")

def callback_constants(model: mujoco.MjModel, cfg: PlantConfig) -> dict:
    """What either hydraulics callback needs: per-actuator parameter rows (hydraulics.actuator_parameters),
    qpos/dof addresses of the actuated joints, the physics step, the valve limit, the spool gain and the
    valves' null offsets."""
    dt = float(model.opt.timestep)
    return {
        "rows": hydraulics.actuator_parameters(cfg.hydraulics, cfg.leakage.enabled),
        "qadr": [int(model.jnt_qposadr[model.joint(n).id]) for n in ACTUATED_JOINTS],
        "vadr": [int(model.jnt_dofadr[model.joint(n).id]) for n in ACTUATED_JOINTS],
        "dt": dt,
        "limit": float(cfg.hydraulics.valve_limit),
        "spool_gain": cfg.hydraulics.spool_gain(dt),
        "null_offset": [float(v) for v in cfg.hydraulics.valve_null_offset],
    }


def make_python_callback(model: mujoco.MjModel, cfg: PlantConfig):
    """The readable reference callback: pure floats, one actuator at a time.

    Order matters. MuJoCo calls the callback inside mj_forward at the start of a
    step, after velocities are known: the pressures are advanced with the newest
    velocity and the force is formed from the new pressures, so the subsequent
    velocity update sees them (symplectic Euler on the pressure-velocity loop).
    A bare mj_forward (time not advanced) only rewrites the forces.
    """
    c = callback_constants(model, cfg)
    rows = [tuple(float(v) for v in r) for r in c["rows"]]  # plain floats: the fastest to unpack per step
    qadr, vadr, dt, limit, spool_gain = c["qadr"], c["vadr"], c["dt"], c["limit"], c["spool_gain"]
    null_offset = c["null_offset"]
    step = hydraulics.step_chamber_pressures
    opening = hydraulics.valve_opening
    held = hydraulics.held_command
    head, rod, valve, spool, start, prev, sq = _U.head, _U.rod, _U.valve, _U.spool, _U.valve_from, _U.force_prev, _U.chatter_sq
    ramp = _U.ramp

    def control_callback(m, d):
        ud = d.userdata
        ctrl = d.ctrl
        if d.time > ud[UD_LAST_TIME]:
            ud[UD_LAST_TIME] = d.time
            qpos, qvel = d.qpos, d.qvel
            elapsed = d.time - ud[UD_VALVE_SINCE]
            summed = d.time > ud[UD_CHATTER_FROM]
            for j in range(3):
                u = opening(ud[spool + j], held(ud[start + j], ud[valve + j], elapsed, ud[ramp + j]), limit, spool_gain,
                            null_offset[j])
                ud[spool + j] = u
                p1, p2 = step(qpos[qadr[j]], qvel[vadr[j]], ud[head + j], ud[rod + j], u, dt, *rows[j])
                ud[head + j] = p1
                ud[rod + j] = p2
                force = rows[j][0] * p1 - rows[j][1] * p2
                if summed:
                    change = force - ud[prev + j]
                    ud[sq + j] = ud[sq + j] + change * change
                ud[prev + j] = force
            if summed:
                ud[UD_CHATTER_STEPS] = ud[UD_CHATTER_STEPS] + 1.0
        for j in range(3):
            ctrl[j] = rows[j][0] * ud[head + j] - rows[j][1] * ud[rod + j]

    return control_callback
