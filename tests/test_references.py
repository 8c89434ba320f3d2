"""Each reference's velocity and acceleration are the derivatives of its position (numerical differences)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydromj.scenarios import SCENARIOS, Chirp, MultiSine, PointToPoint, SplineReference, Step

DEG = math.pi / 180

REFERENCES = {
    "sim": SCENARIOS["sim"].reference,
    "exp": SCENARIOS["exp"].reference,
    "step_filtered": Step((0.0, 20 * DEG, 40 * DEG), (5 * DEG, 25 * DEG, 50 * DEG), (1.0, 1.5, 2.0), filter_hz=1.5),
    "point_to_point": PointToPoint([[0, 0.3, 0.7], [0.3, 0.5, 0.9], [0.0, 0.3, 0.6]], [1.5, 2.0], [0.5, 1.0, 1.0]),
    "multisine": MultiSine([0.3, 1.1, 2.7], [[0.05, 0.02, 0.03], [0.02, 0.02, 0.01], [0.01, 0.005, 0.002]],
                           [[0, 1, 2], [0.5, 0.1, 0], [3, 2, 1]], (0, 0.3, 0.7)),
    "multisine_schroeder": MultiSine.schroeder([0.2, 0.4, 0.8, 1.6], 0.01, 0.5),
    "chirp": Chirp(0.1, 4.0, 8.0, (0.02, 0.01, 0.01), (0.0, 0.3, 0.7), start_time=0.5),
    "spline": SplineReference([0, 1, 2.5, 4], [[0, 0.3, 0.7], [0.2, 0.4, 0.6], [-0.1, 0.3, 0.8], [0, 0.3, 0.7]]),
    "spline_natural": SplineReference([0, 1, 2.5, 4], [[0, 0.3, 0.7], [0.2, 0.4, 0.6], [-0.1, 0.3, 0.8],
                                                       [0, 0.3, 0.7]], clamped=False),
}


def _kinks(ref) -> list[float]:
    """Times where a derivative of the reference is not smooth (the differences skip them)."""
    if isinstance(ref, PointToPoint):
        return [t for a, b in ref.phases() for t in (a, b)]
    if isinstance(ref, Chirp):
        return [ref.start_time, ref.start_time + ref.sweep_time]
    if isinstance(ref, SplineReference):
        return list(ref.times)
    if isinstance(ref, Step):
        return list(ref.time)
    return []


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_velocity_and_acceleration_are_the_derivatives(name):
    ref = REFERENCES[name]
    h = 1e-5
    t = np.linspace(0.013, 9.9, 997)
    t = t[[all(abs(ti - k) > 3 * h for k in _kinks(ref)) for ti in t]]
    t = t[:, None]  # (n, 1): the paper's sinusoids broadcast over the joints
    plus, mid, minus = ref(t + h), ref(t), ref(t - h)
    vel = (plus.position - minus.position) / (2 * h)
    acc = (plus.velocity - minus.velocity) / (2 * h)
    scale_v = max(1e-6, np.abs(mid.velocity).max())
    scale_a = max(1e-6, np.abs(mid.acceleration).max())
    assert np.abs(vel - mid.velocity).max() < 1e-6 * scale_v + 1e-9
    assert np.abs(acc - mid.acceleration).max() < 1e-5 * scale_a + 1e-7
    assert np.abs(mid.velocity).max() > 0  # each one moves: the test could fail


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_scalar_and_vector_evaluation_agree(name):
    ref = REFERENCES[name]
    t = np.array([0.0, 0.37, 1.21, 3.3, 7.9])
    many = ref(t[:, None])
    for i, ti in enumerate(t):
        one = ref(float(ti))
        np.testing.assert_array_equal(one.position, many.position[i])
        np.testing.assert_array_equal(one.velocity, many.velocity[i])


def test_filtered_step_is_the_third_order_filter_response():
    """(w/(s+w))^3 integrated independently: its step response equals the closed form."""
    from scipy.signal import lti, step

    f = 1.5
    w = 2 * math.pi * f
    ref = Step(0.0, 1.0, 0.5, filter_hz=f)
    tt = np.linspace(0, 3, 301)
    _, y = step(lti([w ** 3], np.poly([-w, -w, -w])), T=tt)
    np.testing.assert_allclose(ref(tt + 0.5).position[:, 0], y, atol=1e-9)
    assert np.all(ref(np.array([0.0, 0.49])).position == 0.0)
    # 2 % settling at 7.52 / w, as the docstring says
    late = ref(0.5 + np.linspace(7.52 / w, 20 / w, 50)).position[:, 0]
    assert np.all(np.abs(late - 1) < 0.02) and abs(ref(0.5 + 7.5 / w).position[0] - 1) > 0.02


def test_raw_step_jumps():
    ref = Step((0, 0, 0), (1, 2, 3), 1.0, filter_hz=0)
    np.testing.assert_array_equal(ref(0.999).position, [0, 0, 0])
    np.testing.assert_array_equal(ref(1.0).position, [1, 2, 3])
    np.testing.assert_array_equal(ref(1.0).velocity, [0, 0, 0])


def test_point_to_point_reaches_and_dwells_at_each_waypoint():
    ref = REFERENCES["point_to_point"]
    for (arrive, leave), wp in zip(ref.phases(), ref.waypoints):
        for t in np.linspace(arrive, leave - 1e-9, 5):
            np.testing.assert_allclose(ref(t).position, wp, atol=1e-12)
            np.testing.assert_array_equal(ref(t).velocity, 0.0)
    assert ref.phases()[1] == (2.0, 3.0) and ref.total_time == 6.0


def test_multisine_and_chirp_frequencies():
    ms = MultiSine([1.0], [0.1], [0.0], 0.2)
    np.testing.assert_allclose(ms(0.25).position, 0.3)
    ch = Chirp(0.5, 2.5, 4.0, 0.1)
    assert ch.frequency_at(2.0) == pytest.approx(1.5) and ch.frequency_at(10.0) == 2.5
    # zero crossings per second of the held part match f1
    t = np.linspace(4.0, 8.0, 40001)
    crossings = np.count_nonzero(np.diff(np.sign(ch(t).position[:, 0])) != 0)
    assert crossings == pytest.approx(2 * 2.5 * 4.0, abs=1)


@pytest.mark.parametrize("make, match", [
    (lambda: PointToPoint([[0, 0, 0]], []), "at least two"),
    (lambda: PointToPoint([[0, 0, 0], [1, 1, 1]], [0.0]), "move_times"),
    (lambda: PointToPoint([[0, 0, 0], [1, 1, 1]], [1.0], [1.0, -1.0]), "dwell"),
    (lambda: MultiSine([-1.0], [0.1]), "frequencies"),
    (lambda: MultiSine([1.0, 2.0], [0.1]), "amplitudes"),
    (lambda: Chirp(1.0, 2.0, 0.0, 0.1), "sweep_time"),
    (lambda: Step(0, (1, 2), 1.0), "final"),
    (lambda: SplineReference([0, 0], [[0, 0, 0], [1, 1, 1]]), "increasing"),
])
def test_bad_arguments_say_what(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_schroeder_phases_keep_the_peak_of_equal_tones_near_their_rms():
    """Schroeder's phases (one home, used by MultiSine.schroeder and the identification experiment): n equal
    tones at harmonics of 1 Hz peak near their RMS sqrt(n / 2), while in phase they peak near n."""
    from hydromj.scenarios.excitation import MultiSineExcitation
    from hydromj.scenarios.references import schroeder_phases

    n = 16
    t = np.linspace(0.0, 1.0, 20000, endpoint=False)[:, None]
    k = np.arange(1, n + 1)
    crest = lambda phases: np.abs(np.sin(2 * np.pi * k * t + phases).sum(axis=1)).max() / math.sqrt(n / 2)  # noqa: E731
    np.testing.assert_allclose(schroeder_phases(3), [0.0, -2 * np.pi / 3, -2 * np.pi], rtol=0, atol=1e-15)
    assert crest(schroeder_phases(n)) < 2.0 and crest(np.full(n, np.pi / 2)) > 5.0
    ms = MultiSine.schroeder(list(k), 0.01)
    np.testing.assert_array_equal(np.asarray(ms.phases)[:, 0], schroeder_phases(n))
    one = MultiSineExcitation((0.0, 0.0, 0.0), (tuple(k), (1.0,), (1.0,)), (tuple([0.01] * n), (0.0,), (0.0,)),
                              ramp_time=0.0)
    np.testing.assert_allclose([one(float(x)).position[0] for x in t[::97, 0]],
                               [ms(float(x)).position[0] for x in t[::97, 0]], rtol=0, atol=1e-15)
