"""The Gymnasium environment on any scenario (a name, a file, an object) and on references drawn from a family."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydromj.envs import HydroArmEnv
from hydromj.scenarios import PointToPoint, RandomPointToPoint, Scenario, ToolWrench, get_scenario
from hydromj.sim.simulator import simulate

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "scenarios"


def _episode(env, seed=0, steps=None):
    obs, _ = env.reset(seed=seed)
    rows = [obs]
    for _ in range(steps or env.n_instants - 1):
        obs, _, term, trunc, _ = env.step(np.zeros(3))
        rows.append(obs)
        if term or trunc:
            break
    return np.array(rows)


@pytest.mark.parametrize("spec", ["exp", str(EXAMPLES / "pick_and_place.toml"), str(EXAMPLES / "recorded.csv")])
def test_a_name_a_file_or_an_object(spec):
    env = HydroArmEnv(scenario=spec, base="pid", duration=0.5)
    sc = get_scenario(spec)
    assert env.scenario == sc
    obs = _episode(env)
    np.testing.assert_allclose(obs[0, 12:15], sc.reference(0.0).position)


def test_events_act_as_in_the_simulator():
    """A zero residual on BSMC reproduces simulate on a scenario with a tool-force pulse, bit for bit."""
    q0 = (0.0, 0.35, 0.7)
    sc = Scenario("pulse", "", PointToPoint([q0, (0.1, 0.4, 0.75)], [0.5], [0.1, 0.3]), 0.8, ((0.0, 0.0),),
                  (ToolWrench(0.3, (0.0, 0.0, -80.0), duration=0.2),))
    env = HydroArmEnv(scenario=sc, base="bsmc")
    obs = _episode(env)
    r = simulate("bsmc", sc)
    np.testing.assert_array_equal(obs[:, :3], r.position)
    quiet = simulate("bsmc", Scenario("q", "", sc.reference, 0.8, ((0.0, 0.0),)))
    assert np.abs(r.position - quiet.position).max() > 1e-5  # the pulse did something


def test_references_drawn_from_a_family_change_per_episode_and_repeat_per_seed():
    fam = RandomPointToPoint(moves=2, move_time=(0.3, 0.5), dwell=(0.1, 0.2))
    env = HydroArmEnv(scenario="exp", base="pid", duration=0.3, randomize={"reference": fam, "payload": (0, 10)})
    a = _episode(env, seed=1, steps=5)
    d1 = env.draw
    b = _episode(env, seed=2, steps=5)
    c = _episode(env, seed=1, steps=5)
    assert isinstance(d1.reference, PointToPoint)
    np.testing.assert_array_equal(a, c)
    assert not np.array_equal(a[:, 12:15], b[:, 12:15])
    np.testing.assert_allclose(a[0, 12:15], d1.reference.waypoints[0])
    # the drawn waypoints lie in the family's bounds
    wp = np.array(d1.reference.waypoints)
    assert np.all(wp >= np.array(fam.low)) and np.all(wp <= np.array(fam.high))


def test_a_family_adds_its_draw_after_the_ranges():
    """Adding a reference family leaves the draws of the ranges as they were (same seed, same payload)."""
    a = HydroArmEnv(scenario="exp", duration=0.1, randomize={"payload": (0, 40)})
    b = HydroArmEnv(scenario="exp", duration=0.1, randomize={"payload": (0, 40), "reference": RandomPointToPoint()})
    a.reset(seed=3), b.reset(seed=3)
    assert a.draw.payload == b.draw.payload


def test_a_bad_family_is_refused():
    with pytest.raises(ValueError, match="draw"):
        HydroArmEnv(randomize={"reference": (0, 1)})
