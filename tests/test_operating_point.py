"""hydromj.analysis.operating_point: the pose's holding pressures and valve commands, checked through the plant's rates."""

from __future__ import annotations

import numpy as np
import pytest

from hydromj import PlantConfig
from hydromj.analysis.linearize import _PlantRates
from hydromj.analysis.operating_point import check_pose, operating_point, plant_for

POSE = (0.2, 0.4, 1.0)


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.04, -0.03, 0.02)])
def test_the_holding_point_is_an_equilibrium_of_the_plants_rates(offset):
    """At the default operating point every rate of the plant's state (velocities, accelerations and
    pressure rates) is near zero, with leakage on and with valve null offsets."""
    cfg = PlantConfig().replace(**{"hydraulics.valve_null_offset": offset, "friction.enabled": False})
    plant = plant_for(cfg)
    plant.reset(q0=POSE)
    rates = _PlantRates(plant)
    x0, u0 = operating_point(plant, rates, None, None)
    assert np.max(np.abs(u0 + np.asarray(offset))) > 1e-3  # the leak needs the valves opened
    drift = rates(x0, u0)
    assert np.abs(drift[:3]).max() == 0.0
    assert np.abs(drift[3:6]).max() < 1e-2  # rad/s^2: the soft pin's residual (joint 3's linkage)
    assert np.abs(drift[6:12]).max() < 1.0  # Pa/s
    assert np.abs(rates(x0, np.zeros(3))[6:12]).max() > 1e5  # the valves at rest would not hold it


def test_given_pressures_and_commands_are_used_and_checked():
    cfg = PlantConfig()
    plant = plant_for(cfg)
    plant.reset(q0=POSE)
    rates = _PlantRates(plant)
    head, rod = np.full(3, 5e6), np.full(3, 4e6)
    x0, u0 = operating_point(plant, rates, (head, rod), (0.1, 0.0, -0.1))
    np.testing.assert_array_equal(x0[6:12], np.r_[head, rod])
    np.testing.assert_array_equal(u0, [0.1, 0.0, -0.1])
    with pytest.raises(ValueError, match="three positive pressures"):
        operating_point(plant, rates, (head, -rod), None)
    with pytest.raises(ValueError, match="three finite voltages"):
        operating_point(plant, rates, None, (0.0, np.nan, 0.0))


def test_a_pose_outside_a_joints_range_names_the_joint():
    plant = plant_for(PlantConfig())
    with pytest.raises(ValueError, match="joint 3 at"):
        check_pose(plant, np.array([0.0, 0.0, 10.0]))
