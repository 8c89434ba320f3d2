"""Joint 3's leak through the plant (issue 18, item 2): the leak feed-forward from the nominal model, the
slow load estimator behind it and the leak-size estimator that scales it (hydromj/controllers/load_estimator.py).

`exp` at 20 N, 10 ms, 20 s (the issue's run), RMS after 1 s. Each estimator is switched off once to show
that it is what the outcome rests on (the test can fail).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from hydromj import NominalModel, PlantConfig
from hydromj.controllers import make_controller
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate

GOAL_DEG = 0.015  # joint 3, issue 18 item 2


@lru_cache(maxsize=None)
def run(ctrl: str, gains: tuple = (), **cfg):
    config = PlantConfig().replace(**{k.replace("__", "."): v for k, v in cfg.items()})
    c = make_controller(ctrl, NominalModel.from_config(config), 0.01, **dict(gains))
    r = simulate(c, get_scenario("exp"), config, duration=20.0, payload_schedule=((0.0, 20.0),))
    assert r.status == "ok", r.message
    return r.metrics()


def joint3(ctrl: str, gains: tuple = (), **cfg) -> float:
    return run(ctrl, gains, **cfg)["rms_error_after_1s_deg"][2]


@pytest.mark.parametrize("ctrl", ["bsmc", "absmc"])
def test_joint_3_meets_the_goal_at_exp_20N(ctrl):
    """0.0090 (BSMC) / 0.0071 (ABSMC) degrees against 0.054 / 0.038 with the reference-force feed-forward alone."""
    assert joint3(ctrl) <= GOAL_DEG


def test_the_load_estimator_is_what_supplies_the_payloads_leak():
    """Without it the feed-forward supplies the leak of the arm's force without the payload and friction
    (0.05 deg: the valve integral carries the rest)."""
    assert joint3("bsmc") <= GOAL_DEG < 0.5 * joint3("bsmc", (("load_tau", 0.0),))


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_a_wrong_nominal_leak_is_found_by_the_leak_size_estimator(scale):
    """The nominal leakage coefficient x0.5 / x2 of the plant's: the goal still holds (0.0100 / 0.0086 deg);
    with the nominal leak believed (leak_scale_tau = 0) it was 0.032 / 0.095 deg."""
    wrong = dict(mismatch__leakage_scale=(scale, scale, scale))
    assert joint3("bsmc", **wrong) <= GOAL_DEG
    if scale == 2.0:
        assert joint3("bsmc", (("leak_scale_tau", 0.0),), **wrong) > 3 * GOAL_DEG


@pytest.mark.parametrize("ctrl", ["bsmc", "absmc"])
def test_a_leak_free_plant_under_a_leaky_nominal_model_neither_rings_nor_drifts(ctrl):
    """The plant without leakage, the controllers told Table 1's: the leak-size estimator takes the feed-forward
    to zero (joint 3 0.0031 / 0.0014 deg; 0.061 deg with it off, which also rang joint 2 at 1.8 N m per step),
    and the torque's step-to-step change stays that of the leaky plant (<= 0.2 N m; 0.155 / 0.106 measured)."""
    m = run(ctrl, leakage__enabled=False)
    assert m["rms_error_after_1s_deg"][2] <= 0.5 * GOAL_DEG
    assert max(m["torque_increment_rms_Nm"]) <= 0.2, m["torque_increment_rms_Nm"]


def test_without_the_leak_size_estimator_the_leak_free_plant_drifts():
    """The same run with the nominal leak believed: the feed-forward asks flow the plant does not drain."""
    assert run("bsmc", (("leak_scale_tau", 0.0),), leakage__enabled=False)["rms_error_after_1s_deg"][2] > 2 * GOAL_DEG


def test_learning_does_not_hurt_where_the_estimator_settles():
    """ABSMC's joint-3 network waits while the leak-size estimator moves (on the leak-free plant it falls from
    1 to 0 within a second): learning that transient leaves ABSMC's joint 3 at 0.0028 deg against 0.0016 with
    the wait (BSMC 0.0031; with the network learning on s1 at a fixed dead zone it had been 0.0068)."""
    free = dict(leakage__enabled=False)
    waits = joint3("absmc", **free)
    assert waits <= 1.05 * joint3("bsmc", **free)
    assert joint3("absmc", (("learn_leak_rate_max", (np.inf, np.inf, np.inf)),), **free) > 1.5 * waits
