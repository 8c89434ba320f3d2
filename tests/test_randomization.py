"""hydromj.envs.randomization and hydromj.scenarios.families: what an episode draws, seeded and in range.

The environment's own tests (tests/test_envs.py, tests/test_env_scenarios.py) check the draws through the
plant; these check the draws themselves and the range checks every door shares.
"""

from __future__ import annotations

import numpy as np
import pytest

from hydromj.envs import randomization
from hydromj.params import PlantConfig
from hydromj.scenarios.families import RandomPointToPoint


def test_draws_are_seeded_in_range_and_ordered():
    ranges = randomization.check_ranges({"payload": (0, 40), "leakage_scale": (0.5, 2.0),
                                         "link_mass_scale": (0.8, 1.2)})
    a = randomization.draw(ranges, np.random.default_rng(5))
    b = randomization.draw(ranges, np.random.default_rng(5))
    assert a == b and 0 <= a.payload <= 40 and 0.5 <= a.leakage_scale <= 2.0
    assert all(0.8 <= s <= 1.2 for s in a.link_mass_scale) and a.bulk_modulus_scale is None
    # a reference family draws after the ranges: the other draws stay what they were
    with_family = randomization.draw({**ranges, "reference": RandomPointToPoint()}, np.random.default_rng(5))
    assert (with_family.payload, with_family.leakage_scale) == (a.payload, a.leakage_scale)
    cfg = randomization.plant_config(PlantConfig(), a)
    np.testing.assert_allclose(cfg.hydraulics.leakage_coeff,
                               np.asarray(PlantConfig().hydraulics.leakage_coeff) * a.leakage_scale)


@pytest.mark.parametrize("ranges, needle", [({"colour": (0, 1)}, "unknown randomisation"),
                                            ({"payload": (5, 1)}, "low <= high"),
                                            ({"payload": (-1, 1)}, "must not be negative"),
                                            ({"leakage_scale": (0, 1)}, "must be positive"),
                                            ({"reference": 5}, "family with draw")])
def test_bad_ranges_name_the_key(ranges, needle):
    with pytest.raises(ValueError, match=needle):
        randomization.check_ranges(ranges)


def test_a_range_whose_end_the_plant_refuses_is_refused_when_the_environment_is_built():
    """A leakage scale of 600 built the environment, and its first reset then refused the episode's plant as a value
    in another unit; the ends of every range are checked when it is built, naming the randomisation and the
    factor."""
    from hydromj.envs import HydroArmEnv

    with pytest.raises(ValueError, match=r"randomisation 'leakage_scale' \(1.0, 600.0\): 600 makes "
                                         r"hydraulics.leakage_coeff 1.2e-07/.*, outside 0 to 1e-07, the plausible "
                                         r"range in m\^3/\(s Pa\): use a smaller scale$"):
        HydroArmEnv(randomize={"leakage_scale": (1.0, 600.0)})  # a factor, not a value in another unit
    with pytest.raises(ValueError, match=r"randomisation 'payload' \(0.0, 400.0\): at 400, payload must be at "
                                         r"most 200 N"):  # a new user's try: it had failed at a reset, at 254.78 N
        HydroArmEnv(randomize={"payload": (0.0, 400.0)})
    randomization.check_configs(PlantConfig(), randomization.check_ranges(
        {"leakage_scale": (0.1, 10.0), "bulk_modulus_scale": (0.5, 1.5), "link_mass_scale": (0.8, 1.2)}))


def test_a_point_to_point_family_draws_moves_inside_its_box():
    family = RandomPointToPoint(moves=3, move_time=(0.5, 1.0), dwell=(0.1, 0.2))
    ref = family.draw(np.random.default_rng(2))
    again = family.draw(np.random.default_rng(2))
    t = np.linspace(0.0, 6.0, 301)
    q = np.array([ref(x).position for x in t])
    np.testing.assert_array_equal(q, np.array([again(x).position for x in t]))
    lo, hi = np.asarray(family.low), np.asarray(family.high)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)  # minimum-jerk moves do not overshoot
    with pytest.raises(ValueError, match="moves"):
        RandomPointToPoint(moves=0)
