"""Every leaf of the parameter tree acts: changing it changes the plant's behaviour or the nominal model.

A config that sets a value the plant never reads would silently change nothing (ArmParams.barrel_mass
once did). Each leaf is perturbed on its own and a behaviour signature is compared with the defaults':
open-loop runs of the plant (valves driven hard, a velocity kick with the valves closed), the state
checks, the sensors' readings, a short closed-loop run, and the nominal model's constants.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydromj import NominalModel, Plant, PlantConfig
from hydromj.controllers import make_controller
from hydromj.measurements import Measurements
from hydromj.scenarios import get_scenario
from hydromj.physics.sensors import Sensors
from hydromj.sim.simulator import check_state, simulate

#: Leaves whose default is 0 / off / empty get a value that switches them on.
SWITCH_ON = {
    "hydraulics.valve_limit": 3.0,
    "hydraulics.spool_bandwidth": 30.0,
    "hydraulics.valve_null_offset": (0.2, -0.2, 0.05),
    "payload.newtons": 20.0,
    "payload.schedule": ((0.0, 10.0), (0.02, 30.0)),
    "sensors.encoder_resolution": 1e-3,
    "sensors.velocity_noise": 0.01,
    "sensors.pressure_noise": 1e4,
    "sim.physics_dt": 5e-5,
    "sim.ctrl_dt": 2e-2,
    "hydraulics.cavitation_pressure": 2e5,
    "hydraulics.tank_pressure": 5e5,
    "hydraulics.relief_pressure": 1.2e7,
}


def leaves(obj, prefix=""):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaves(value, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", value


def perturbed(key, value):
    if key in SWITCH_ON:
        return SWITCH_ON[key]
    if isinstance(value, bool):
        return not value
    if isinstance(value, tuple):
        return tuple(v * 1.3 for v in value)
    return value * 1.3


def signature(cfg: PlantConfig) -> np.ndarray:
    out = []
    plant = Plant(cfg)
    # valves driven hard from the holding pressures: flows, volumes, leakage, limits, spool, masses
    plant.reset((0.2, 0.6, 1.0))
    for k in range(20):
        plant.set_valve_commands(np.array([6.0, -6.0, 6.0]) * (1 if k < 10 else -1))
        plant.step(int(round(1e-3 / cfg.sim.physics_dt)))
        out += [plant.joint_positions, plant.joint_velocities, plant.head_pressures, plant.rod_pressures]
    # valves closed, a fast kick: the expanding chambers fall to the cavitation floor
    plant.reset((0.2, 0.6, 1.0), qd0=(3.0, 3.0, 3.0))
    plant.step(int(round(0.02 / cfg.sim.physics_dt)))
    out += [plant.head_pressures, plant.rod_pressures, plant.joint_velocities]
    # the state checks: a chamber at 1.5x supply is a divergence or not, depending on the relief setting
    plant.data.userdata[0] = 1.5 * cfg.hydraulics.supply_pressure
    out.append([len(check_state(plant))])
    # the sensors
    true = Measurements(0.0, np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.5, 0.6]),
                        np.full(3, 5e6), np.full(3, 4e6))
    m = Sensors(cfg.sensors, np.random.default_rng(0)).read(true)
    out += [m.joint_positions, m.joint_velocities, m.head_pressures, m.rod_pressures]
    # a closed-loop run: control period and payload act in the simulator
    nominal = NominalModel.from_config(cfg)
    pid = make_controller("pid", nominal, cfg.sim.controller_dt)
    r = simulate(pid, get_scenario("exp"), cfg, duration=0.06)
    out += [r.position[-1], r.command[-1], [len(r.time)]]
    # the nominal model the controllers see
    out.append(nominal.consts)
    return np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in out])


BASE = PlantConfig()
KEYS = [k for k, _ in leaves(BASE)]


@pytest.fixture(scope="module")
def base_signature():
    return signature(BASE)


@pytest.mark.parametrize("key", KEYS)
def test_every_leaf_changes_behaviour(key, base_signature):
    value = dict(leaves(BASE))[key]
    cfg = BASE.replace(**{key: perturbed(key, value)})
    assert not np.array_equal(signature(cfg), base_signature, equal_nan=True), f"{key} changes nothing"


def test_the_leaf_list_is_complete():
    """Every section of PlantConfig is walked (a leaf the walk missed would go unchecked)."""
    assert len(KEYS) >= 40
    assert {k.split(".")[0] for k in KEYS} == {f.name for f in dataclasses.fields(PlantConfig)}
    assert len(KEYS) == sum(len(dataclasses.fields(getattr(BASE, f.name))) for f in dataclasses.fields(PlantConfig))
