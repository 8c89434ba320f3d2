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


def test_a_smooth_triangle_s_derivatives_are_its_slope_and_curvature():
    from hydromj.scenarios.excitation import smooth_triangle

    h = 1e-6
    for t in (0.1, 0.9, 1.37, 2.6, 3.99):
        y, dy, ddy = smooth_triangle(t, 4.0)
        assert dy == pytest.approx((smooth_triangle(t + h, 4.0)[0] - smooth_triangle(t - h, 4.0)[0]) / (2 * h), rel=1e-6)
        assert ddy == pytest.approx((smooth_triangle(t + h, 4.0)[1] - smooth_triangle(t - h, 4.0)[1]) / (2 * h),
                                    rel=1e-4, abs=1e-6)
    assert smooth_triangle(1.0, 4.0)[0] == pytest.approx(1.0)  # its peak, a quarter period in


def test_a_speed_sweep_dwells_at_a_constant_speed():
    # a sweep alone (a negligible multi-sine): most of each half period at the plateau's speed, both ways
    ref = MultiSineExcitation((0, 0, 0), ((1.0,),) * 3, ((1e-9,),) * 3, ramp_time=0.0,
                              sweeps=(((0.5, 4.0),), (), ()))
    speed = np.array([ref(t).velocity[0] for t in np.arange(0.0, 8.0, 0.01)])
    plateau = np.abs(speed).max()
    assert plateau == pytest.approx(4.5 * 0.5 / 4.0, rel=0.05)
    near = np.abs(np.abs(speed) - plateau) < 0.1 * plateau
    assert near.mean() > 0.5 and np.any(speed > 0.9 * plateau) and np.any(speed < -0.9 * plateau)


def test_the_swept_experiment_is_faster_and_still_inside_the_ranges_under_the_pid():
    t = np.arange(1.0, 20.0, 0.01)
    swept, plain = excitation_scenario(speed_sweeps=True).reference, excitation_scenario().reference
    rms = [np.sqrt(np.mean([r(x).velocity[:2] ** 2 for x in t], axis=0)) for r in (swept, plain)]
    assert np.all(rms[0] > 1.5 * rms[1])  # joints 1-2: viscous friction's share of the load grows with speed^2
    run = simulate("pid", excitation_scenario(3.0, speed_sweeps=True), PlantConfig())
    assert run.status == "ok"
    assert np.degrees(np.abs(run.error[100:]).max()) < 3.0


def test_bad_sweeps_are_refused():
    with pytest.raises(ValueError, match="sweeps"):
        MultiSineExcitation((0, 0, 0), ((1.0,),) * 3, ((0.1,),) * 3, sweeps=(((0.1, 0.0),), (), ()))
