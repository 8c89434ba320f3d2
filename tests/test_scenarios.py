"""The paper's reference trajectories and payload schedules."""

import math

import numpy as np
import pytest

from hydromj.scenarios import DEG, SCENARIOS, get_scenario, parse_payload_schedule


def test_sim_reference_is_section_4_1():
    ref = get_scenario("sim").reference
    for t in (0.0, 0.7, 3.3, 12.9):
        w = 0.4 * math.pi * t
        expected = np.array([30 * math.sin(w), 20 * (1 + math.sin(w + math.pi / 2)), 50 + 30 * math.sin(w + math.pi)])
        assert np.allclose(ref(t).position / DEG, expected, atol=1e-12)


def test_exp_reference_is_section_4_2():
    ref = get_scenario("exp").reference
    for t in (0.0, 1.1, 7.5):
        w = 0.628 * t
        expected = np.array([30 * math.sin(w), 20 * (1 + math.cos(w)), 20 * (2 - math.sin(w))])
        assert np.allclose(ref(t).position / DEG, expected, atol=1e-12)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_reference_derivatives_match_finite_differences(name):
    ref = get_scenario(name).reference
    h = 1e-6
    for t in (0.3, 2.0, 9.1):
        vel = (ref(t + h).position - ref(t - h).position) / (2 * h)
        acc = (ref(t + h).velocity - ref(t - h).velocity) / (2 * h)
        assert np.allclose(ref(t).velocity, vel, rtol=1e-6, atol=1e-8)
        assert np.allclose(ref(t).acceleration, acc, rtol=1e-6, atol=1e-8)


def test_sim_payload_schedule_steps_up_and_down_through_20N():
    sched = get_scenario("sim").payload_schedule
    values = [n for _, n in sched]
    assert 20.0 in values and max(values) > 20.0 and min(values) < 20.0
    assert any(b < a for a, b in zip(values, values[1:])) and any(b > a for a, b in zip(values, values[1:]))


def test_parse_payload_schedule():
    assert parse_payload_schedule("0:0,5:20,10:40") == ((0.0, 0.0), (5.0, 20.0), (10.0, 40.0))
    for bad in ("1:0", "0:-1", "0:0,5", "0:0,5:x", "0:0,5:1,3:2", "0:nan"):
        with pytest.raises(ValueError):
            parse_payload_schedule(bad)


def test_unknown_scenario():
    with pytest.raises(ValueError, match="unknown scenario"):
        get_scenario("moon")
