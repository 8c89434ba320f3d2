"""The plant's command ramp and its physics-rate chatter sums, measured through the plant."""

from __future__ import annotations

import numpy as np
import pytest

from hydromj.physics.plant import Plant


@pytest.mark.parametrize("engine", ["native", "python"])
def test_a_ramped_command_reaches_the_valve_linearly_over_the_ramp(engine):
    """The valve opening climbs by u/N per physics step for N steps, then holds; a second command ramps
    from where the first one got to (ramp cut short by a new command half-way)."""
    plant = Plant(engine=engine)
    plant.reset([0.0, 0.3, 0.8])
    n = 100
    plant.set_command_ramp(n * plant.model.opt.timestep)
    plant.set_valve_commands([1.0, -2.0, 0.5])
    openings = []
    for _ in range(n + 20):
        plant.step(1)
        plant.update_pressures()
        openings.append(plant.valve_openings)
    openings = np.array(openings)
    expected = np.minimum(np.arange(1, n + 21) / n, 1.0)[:, None] * np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(openings, expected, rtol=1e-9, atol=1e-12)
    plant.set_valve_commands([3.0, 0.0, 0.0])       # from 1 V to 3 V
    plant.step(n // 2)
    plant.update_pressures()
    np.testing.assert_allclose(plant.valve_openings[0], 2.0, rtol=1e-9)
    plant.set_valve_commands([0.0, 0.0, 0.0])       # ramps down from 2 V, where the last ramp got to
    plant.step(n // 4)
    plant.update_pressures()
    np.testing.assert_allclose(plant.valve_openings[0], 1.5, rtol=1e-9)


def test_without_a_ramp_the_command_steps():
    plant = Plant()
    plant.reset([0.0, 0.3, 0.8])
    plant.set_valve_commands([1.0, -2.0, 0.5])
    plant.step(1)
    plant.update_pressures()
    np.testing.assert_array_equal(plant.valve_openings, [1.0, -2.0, 0.5])


def test_a_ramp_must_be_a_finite_nonnegative_duration():
    plant = Plant()
    plant.reset([0.0, 0.3, 0.8])
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="command ramp"):
            plant.set_command_ramp(bad)


@pytest.mark.parametrize("engine", ["native", "python"])
def test_chatter_sums_are_the_squared_force_changes_of_every_physics_step(engine):
    """The callback's sums equal the squared step-to-step changes of the actuator forces read after each
    step, counted only after the start time."""
    plant = Plant(engine=engine)
    plant.reset([0.0, 0.3, 0.8])
    dt = plant.model.opt.timestep
    plant.start_chatter_sums(plant.time + 10.5 * dt)
    forces = [plant.actuator_forces.copy()]
    for k in range(60):
        if k % 20 == 0:
            plant.set_valve_commands(np.array([2.0, -1.0, 0.7]) * (-1) ** (k // 20))
        plant.step(1)
        plant.update_pressures()
        forces.append(plant.actuator_forces.copy())
    forces = np.array(forces)
    change = np.diff(forces, axis=0)[10:]            # steps ending after the start time
    sums, steps = plant.chatter_sums()
    assert steps == 50
    np.testing.assert_allclose(sums, np.sum(change**2, axis=0), rtol=1e-9)
    assert np.all(sums > 0)
