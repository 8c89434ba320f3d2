"""The identification experiment's reference (hydromj.scenarios.excitation): derivatives, start at rest, range."""

import numpy as np
import pytest

from hydromj import PlantConfig, simulate
from hydromj.scenarios.excitation import MultiSineExcitation, excitation_scenario


def test_velocity_and_acceleration_are_the_derivatives_of_the_position():
    ref = excitation_scenario().reference
    h = 1e-5
    for t in (0.3, 0.99, 1.7, 7.25, 19.0):  # inside the ramp, across its end, after it
        lo, mid, hi = ref(t - h), ref(t), ref(t + h)
        np.testing.assert_allclose(mid.velocity, (hi.position - lo.position) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(mid.acceleration, (hi.velocity - lo.velocity) / (2 * h), atol=1e-4)


def test_it_starts_at_rest_at_its_offset_and_then_moves():
    ref = excitation_scenario().reference
    r0 = ref(0.0)
    np.testing.assert_allclose(r0.position, ref.offset)
    np.testing.assert_allclose(r0.velocity, 0.0)
    speeds = np.array([ref(t).velocity for t in np.arange(1.0, 20.0, 0.01)])
    # every joint moves both ways, several times a second on average (friction's sign flips)
    for j in range(3):
        flips = np.count_nonzero(np.diff(np.sign(speeds[:, j])))
        assert flips > 20, (j, flips)


def test_the_stabilised_experiment_stays_inside_the_joint_ranges_and_tracks():
    run = simulate("pid", excitation_scenario(3.0), PlantConfig())
    assert run.status == "ok"
    assert np.degrees(np.abs(run.error[100:]).max()) < 2.0


def test_mismatched_frequency_and_amplitude_lists_are_refused():
    with pytest.raises(ValueError, match="as many amplitudes"):
        MultiSineExcitation((0, 0, 0), ((1.0,), (1.0, 2.0), (1.0,)), ((0.1,), (0.1,), (0.1,)))
