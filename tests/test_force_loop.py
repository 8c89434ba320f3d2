"""The paper's torque loop sampled with a zero-order hold, on the plant's linearisation."""

import numpy as np

from hydromj.analysis.force_loop import sampled_force_loop
from hydromj.controllers.bsmc import PAPER_EXP_BSMC
from hydromj.params import PlantConfig

POSE = np.radians([0.0, 40.0, 50.0])
#: The force loop leaves the position open: the arm's slow modes (gravity about the pose, time constants of
#: minutes at 10 ms) sit at |z| = 1 + O(1e-5); "stable" means no faster mode grows.
SLOW = 1e-3


def test_section_42_k2_is_unstable_at_10ms_and_not_in_the_continuous_mode():
    k2 = PAPER_EXP_BSMC["k2"]
    rig = sampled_force_loop(None, POSE, k2, 1e-2)
    assert np.allclose(rig["scalar"], (-9.0, -9.0, -499.0))
    assert rig["radius"] > 10.0
    assert np.all(rig["valve_gain"] > 0)                    # the plant's own F2: opening the valve raises x3
    assert sampled_force_loop(None, POSE, k2, 2.5e-5)["radius"] < 1.0 + SLOW


def test_a_k2_with_k2_ts_below_2_is_stable_at_10ms_and_spool_lag_does_not_rescue_the_papers():
    assert sampled_force_loop(None, POSE, (150.0, 150.0, 150.0), 1e-2)["radius"] < 1.0 + SLOW
    lagged = PlantConfig().replace(**{"hydraulics.spool_bandwidth": 50.0})
    assert sampled_force_loop(lagged, POSE, PAPER_EXP_BSMC["k2"], 1e-2)["radius"] > 10.0


def test_a_nominal_valve_gain_above_the_real_one_makes_section_42_stable_at_10ms():
    """The one rig candidate that reproduces the experiment: K2 Ts (F2,real / F2,nominal) < 2."""
    from hydromj.analysis.force_loop import RIG_CANDIDATES, rig_candidates

    cases = {"as configured": {}, "gain": RIG_CANDIDATES["nominal valve gain 5x/5x/250x"]}
    rows = {r["case"]: r for r in rig_candidates(controllers=("bsmc",), duration=1.5, candidates=cases)}
    assert rows["as configured"]["status"] == "diverged"
    assert rows["gain"]["status"] == "ok" and max(rows["gain"]["rms_error_after_1s_deg"]) < 0.5
