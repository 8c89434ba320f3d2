"""Scenario events through the plant: the tool wrench's size and place, its timing in both loops, payload pick-up."""

from __future__ import annotations


import numpy as np
import pytest

from hydromj.params import PlantConfig
from hydromj.physics.plant import Plant
from hydromj.scenarios import PayloadPickup, PayloadSetDown, PointToPoint, Scenario, Step, ToolWrench, payload_schedule_for
from hydromj.sim.events import ToolLoads, change_instants
from hydromj.sim.simulator import simulate

Q0 = (0.0, 0.35, 0.7)
HOLD = Step(Q0, Q0, 0.0)


def _scenario(events=(), duration=1.5, schedule=((0.0, 0.0),), reference=HOLD):
    return Scenario("events-test", "", reference, duration, schedule, tuple(events))


def test_a_downward_tool_force_holds_like_the_payload_of_that_weight():
    """Open loop (valves shut) from the pressures that hold 30 N: with the payload replaced by a 30 N
    downward force at the tool the arm moves as it does with the payload; with neither it moves otherwise."""
    def pose_after(keep_payload, force):
        plant = Plant(PlantConfig())
        plant.reset(Q0, payload=30.0)
        if not keep_payload:
            plant.set_payload(0.0)
        ToolLoads(plant, [ToolWrench(0.0, force=(0.0, 0.0, -force))]).apply(0.0)
        plant.step(2000)
        return plant.joint_positions

    loaded = pose_after(True, 0.0)
    by_force, unloaded = pose_after(False, 30.0), pose_after(False, 0.0)
    assert np.abs(unloaded - loaded).max() > 0.01  # the weight matters
    assert np.abs(by_force - loaded).max() < 0.03 * np.abs(unloaded - loaded).max()  # the force is that weight


@pytest.mark.parametrize("loop", ["python", "compiled"])
def test_a_pulse_acts_from_its_start_to_its_end_and_no_longer(loop):
    quiet = simulate("bsmc", _scenario(), loop=loop)
    step = simulate("bsmc", _scenario([ToolWrench(0.5, force=(0.0, 0.0, -150.0))]), loop=loop)
    pulse = simulate("bsmc", _scenario([ToolWrench(0.5, force=(0.0, 0.0, -150.0), duration=0.3)]), loop=loop)
    assert pulse.meta["loop"] == loop
    t = quiet.time
    k_on, k_off = int(np.searchsorted(t, 0.5)), int(np.searchsorted(t, 0.8))
    # identical up to the instant the force starts acting (it acts over the period after it)
    np.testing.assert_array_equal(pulse.position[:k_on + 1], quiet.position[:k_on + 1])
    assert np.abs(pulse.position[k_on + 1] - quiet.position[k_on + 1]).max() > 0
    # the pulse and the step agree until the pulse ends, then part
    np.testing.assert_array_equal(pulse.position[:k_off + 1], step.position[:k_off + 1])
    assert np.abs(pulse.position[k_off + 1] - step.position[k_off + 1]).max() > 0
    # a downward force at the tool pulls joints 2 and 3 down: the controllers see a deviation
    dev = np.abs(step.position - quiet.position)[k_on:].max(axis=0)
    assert dev[1] > 1e-5 and dev[2] > 1e-5


def test_both_loops_give_the_same_run_with_events():
    sc = _scenario([ToolWrench(0.3, force=(20.0, 0.0, -80.0), torque=(0.0, 5.0, 0.0), duration=0.42)],
                   reference=PointToPoint([Q0, (0.1, 0.45, 0.8)], [0.6], [0.2, 0.5]))
    a, b = simulate("pid", sc, loop="python"), simulate("pid", sc, loop="compiled")
    assert (a.meta["loop"], b.meta["loop"]) == ("python", "compiled")
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.command, b.command)


def test_change_instants_are_the_first_at_or_after_each_time():
    assert change_instants([0.5, 0.505, 0.8, 5.0], 100, 0.01) == [50, 51, 80]
    assert change_instants([0.0], 100, 0.01) == []  # applied before the first instant


def test_payload_is_picked_up_during_the_dwell_and_set_down_later():
    ref = PointToPoint([Q0, (0.1, 0.5, 0.9), Q0], [0.5, 0.5], [0.2, 0.4, 0.5])
    sched = payload_schedule_for(ref, [PayloadPickup(1, 25.0, delay=0.1), PayloadSetDown(2, delay=0.2)])
    assert np.allclose(sched, ((0.0, 0.0), (0.8, 25.0), (1.8, 0.0)))
    r = simulate("bsmc", _scenario(duration=2.2, schedule=sched, reference=ref))
    load = r.payload
    k1, k2 = int(np.searchsorted(r.time, sched[1][0] - 1e-12)), int(np.searchsorted(r.time, sched[2][0] - 1e-12))
    assert np.all(load[:k1] == 0) and np.all(load[k1:k2] == 25.0) and np.all(load[k2:] == 0)
    # through the plant: the run parts from the unloaded one right after the pick-up instant, and the
    # weight sags joints 2 and 3 (their angles grow away from the upright)
    empty = simulate("bsmc", _scenario(duration=2.2, reference=ref))
    np.testing.assert_array_equal(r.position[:k1 + 1], empty.position[:k1 + 1])
    sag = (r.position - empty.position)[k1 + 1:k1 + 11]
    assert np.all(sag[:, 1:] > 0)
    with pytest.raises(ValueError, match="delay"):
        payload_schedule_for(ref, [PayloadPickup(1, 25.0, delay=1.0)])
    with pytest.raises(ValueError, match="point_to_point"):
        payload_schedule_for(HOLD, [PayloadPickup(1, 25.0)])
