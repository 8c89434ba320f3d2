"""Parameter identification (hydromj.analysis.identify): data doors, parameter keys, the replay, a small fit, the config.

The full-size outcome (20 s of the excitation, 16 parameters, +-30 % unknown truth, ideal and README
sensors) is ``scripts/identify_outcome.py``, too slow for the suite; its numbers are in
docs/identification.md. Here a smaller problem checks the same path: 4 s of data, two parameters.
"""

import dataclasses

import numpy as np
import pytest

from hydromj import PlantConfig, load_config, simulate
from hydromj.analysis.identify import (DataError, FitOptions, cut_segments, from_run, identify, load_data,
                                       nrmse_fit, parse_parameters, with_sensors, write_config)
from hydromj.analysis.identify.fit import stack_jacobian
from hydromj.analysis.identify.segments import SegmentModel
from hydromj.params import SensorParams
from hydromj.scenarios.excitation import excitation_scenario

#: The plant that logs the data: Table 1 but for the two parameters the small fit estimates.
TRUE = PlantConfig().replace(**{"hydraulics.bulk_modulus": 1.5e9, "friction.coulomb": (4.0, 5.2, 4.0)})


@pytest.fixture(scope="module")
def run4():
    return simulate("pid", excitation_scenario(4.0), TRUE)


# ------------------------------------------------------------------ parameters


def test_keys_expand_per_joint_and_index_one_joint():
    ps = parse_parameters("hydraulics.bulk_modulus,friction.coulomb,hydraulics.leakage_coeff[2]")
    assert ps.names == ["hydraulics.bulk_modulus", "friction.coulomb[0]", "friction.coulomb[1]",
                        "friction.coulomb[2]", "hydraulics.leakage_coeff[2]"]
    np.testing.assert_allclose(ps.start() * ps.scale, [1.25e9, 4, 4, 4, 1.5e-11])
    cfg = ps.config(ps.start() * np.array([1.2, 1, 1.5, 1, 2]))
    assert cfg.hydraulics.bulk_modulus == pytest.approx(1.5e9)
    assert cfg.friction.coulomb == pytest.approx((4.0, 6.0, 4.0))
    assert cfg.hydraulics.leakage_coeff == pytest.approx((20e-11, 15e-11, 3e-11))


@pytest.mark.parametrize("spec, needle", [("sim.physics_dt", "cannot estimate"), ("friction.coulomb[3]", "indexed"),
                                          ("hydraulics.bulk_modulus[0]", "scalar"), ("", "no parameters")])
def test_bad_keys_are_one_line_errors(spec, needle):
    with pytest.raises(ValueError, match=needle) as info:
        parse_parameters(spec)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ data


def test_csv_parquet_and_run_folder_give_the_same_data(run4, tmp_path):
    frame = run4.to_pandas(wide=True)
    frame.to_csv(tmp_path / "log.csv", index=False)
    run4.to_parquet(tmp_path / "wide.parquet", wide=True)
    run4.to_parquet(tmp_path / "long.parquet")
    run4.save(tmp_path / "run")
    ref = from_run(run4)
    for path in ("log.csv", "wide.parquet", "long.parquet", "run"):
        d = load_data(tmp_path / path)
        for name in ("time", "command", "position", "velocity", "head_pressure", "rod_pressure", "payload"):
            np.testing.assert_allclose(getattr(d, name), getattr(ref, name), rtol=1e-12, err_msg=f"{path} {name}")


def _csv(tmp_path, text):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


def _good_rows(n=30):
    head = "time,command_1,command_2,command_3,position_1,position_2,position_3\n"
    return head + "".join(f"{k * 0.01:.2f},0,0,0,0,0.3,0.8\n" for k in range(n))


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("time,command_1\n0,1\n", "missing column 'command_2'"),
    (_good_rows().replace("0.10,0,0,0", "0.10,x,0,0"), "'x' is not a number"),
    (_good_rows().replace("0.10,", "0.11,"), "equal steps"),
    (_good_rows(5), "at least 20 samples"),
    (_good_rows().replace("0.10,0,0,0,0,0.3,0.8", "0.10,0,0,0,nan,0.3,0.8"), "not a finite number at data row 11"),
    (_good_rows().replace("0.10,0,0,0,0,0.3,0.8", "0.10,0,0,0"), "row 12 has 4 fields"),
])
def test_a_bad_csv_is_one_line(tmp_path, text, needle):
    with pytest.raises(DataError, match=needle) as info:
        load_data(_csv(tmp_path, text))
    assert "\n" not in str(info.value)


def test_other_bad_sources_are_one_line(tmp_path):
    (tmp_path / "x.txt").write_text("1")
    (tmp_path / "folder").mkdir()
    (tmp_path / "p.parquet").write_text("not parquet")
    for path, needle in (("nope.csv", "not found"), ("x.txt", "unknown data format"), ("folder", "not a saved run"),
                         ("p.parquet", "not a readable Parquet")):
        with pytest.raises(DataError, match=needle):
            load_data(tmp_path / path)


def test_sensor_model_rounds_angles_to_counts_and_drops_velocities(run4):
    d = with_sensors(from_run(run4), SensorParams(encoder_resolution=0.0015, pressure_noise=1e4), seed=3)
    counts = d.position / 0.0015
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert d.velocity is None
    noise = d.head_pressure - run4.head_pressure
    assert 0.9e4 < noise.std() < 1.1e4


# ------------------------------------------------------------------ the replay and the fit


def test_segments_cover_the_data_and_fold_a_short_tail():
    assert cut_segments(11, 5) == [(0, 5), (5, 10)]
    assert cut_segments(12, 5) == [(0, 5), (5, 11)]
    assert cut_segments(14, 5) == [(0, 5), (5, 10), (10, 13)]


def test_replay_at_the_true_parameters_reproduces_the_log(run4):
    # a segment restarted from the logged state and driven by the logged commands is the run itself
    data = from_run(run4)
    ps = parse_parameters("hydraulics.bulk_modulus", TRUE)
    model = SegmentModel(data, ps, FitOptions(), cut_segments(len(data), 100))
    for s in (0, 2):
        sim, meas = model.simulate(ps.start(), s, np.zeros(0)), model.measured(s)
        # not bit for bit: the log holds the joints' state, not the linkage's few-nm pin gap or MuJoCo's warm start
        np.testing.assert_allclose(sim[:, :3], meas[:, :3], rtol=0, atol=1e-7)  # rad
        np.testing.assert_allclose(sim[:, 3:], meas[:, 3:], rtol=0, atol=1e3)  # Pa: a tenth of the sensors' noise
    # one period late with the commands is far outside those bounds
    late = dataclasses.replace(data, command=np.vstack([data.command[:1], data.command[:-1]]))
    off = SegmentModel(late, ps, FitOptions(), cut_segments(len(data), 100))
    assert np.abs(off.simulate(ps.start(), 2, np.zeros(0))[:, :3] - off.measured(2)[:, :3]).max() > 1e-5


def test_parameters_the_physics_step_cannot_integrate_are_a_failed_residual_not_a_crash(run4):
    """The fit's bounds reach plants the integrability probe refuses (bulk modulus at its upper bound, link masses
    at their lower: Plant raises ModelError); the replay reports them as failed, as it does a divergence, and the
    fit goes on (a review found the fit crashing with a traceback)."""
    from hydromj.analysis.identify.segments import FAILED_RESIDUAL

    data = from_run(run4)
    ps = parse_parameters("hydraulics.bulk_modulus,arm.link_masses", PlantConfig())
    model = SegmentModel(data, ps, FitOptions(), cut_segments(len(data), 50))
    x = ps.upper.copy()
    x[1:] = ps.lower[1:]
    assert model.simulate(x, 0, np.zeros(0)) is None
    assert np.all(model.residual(x, 0, np.zeros(0)) == FAILED_RESIDUAL)
    assert model.simulate(ps.start(), 0, np.zeros(0)) is not None


def test_the_jacobian_from_known_residuals_and_its_sparse_form_are_the_full_one(run4):
    # the fit hands the Jacobian the residuals it has just evaluated (a replay less) and stacks it sparse for lsmr
    data = with_sensors(from_run(run4).window(0.0, 1.0), SensorParams(encoder_resolution=0.0015, pressure_noise=1e4),
                        seed=3)
    ps = parse_parameters("hydraulics.bulk_modulus,friction.coulomb[1]")
    model = SegmentModel(data, ps, FitOptions(), cut_segments(len(data), 50))
    x, local = ps.start(), model.local_start()
    segs = list(range(len(model.segments)))
    r, jg, jl = model.block(x, segs, local, True)
    r2, jg2, jl2 = model.block(x, segs, local, True, known=r)
    for s in segs:
        np.testing.assert_array_equal(jg2[s], jg[s])
        np.testing.assert_array_equal(jl2[s], jl[s])
    dense = stack_jacobian(jg, jl, segs, len(ps), model.n_local)
    assert model.n_local == 6 and dense.shape == (sum(v.size for v in r.values()), 2 + 6 * len(segs))
    np.testing.assert_array_equal(stack_jacobian(jg, jl, segs, len(ps), model.n_local, sparse=True).toarray(), dense)
    assert np.count_nonzero(dense[: r[0].size, 2 + 6:]) == 0  # a segment's rows are blind to others' initial states


def test_nrmse_fit_is_compare_s_formula():
    y = np.sin(np.linspace(0, 6, 200))
    assert nrmse_fit(y, y)[0] == 100.0
    assert nrmse_fit(y, np.full_like(y, y.mean()))[0] == pytest.approx(0.0)
    e = 0.1 * np.cos(np.linspace(0, 6, 200))
    assert nrmse_fit(y, y + e)[0] == pytest.approx(100 * (1 - np.linalg.norm(e) / np.linalg.norm(y - y.mean())))


def test_small_fit_recovers_unknown_parameters_from_a_wrong_start(run4):
    # the suite's outcome check on a smaller problem: 3 s fitted, 1 s held out, two unknowns 20 % off
    data = from_run(run4)
    result = identify(data, "hydraulics.bulk_modulus,friction.coulomb[1]", PlantConfig(),
                      FitOptions(segment=1.0, max_iterations=8), fit_window=(0.0, 3.0), validation_window=(3.0, 4.0))
    truth = np.array([1.5e9, 5.2])
    np.testing.assert_allclose(result.value, truth, rtol=0.02)
    lo, hi = result.ci95.T
    assert np.all(hi - lo > 0)
    assert result.correlation.shape == (2, 2) and result.correlation[0, 0] == pytest.approx(1.0)
    assert np.all(result.validation.fit_of("position") > 99.0)


def test_a_warm_started_fit_reaches_the_same_estimates(run4):
    # a first pass over 0.25 s segments (half the evaluations) hands its estimates to the 1 s pass
    calls = []
    result = identify(from_run(run4), "hydraulics.bulk_modulus,friction.coulomb[1]", PlantConfig(),
                      FitOptions(segment=1.0, warm_start=0.25, max_iterations=8), fit_window=(0.0, 3.0),
                      validation_window=(3.0, 4.0), progress=lambda k, n: calls.append((k, n)))
    np.testing.assert_allclose(result.value, [1.5e9, 5.2], rtol=0.02)
    assert result.n_segments == 3 and calls[-1][1] == 8 and max(k for k, _ in calls) <= 8
    np.testing.assert_allclose(result.start, [1.25e9, 4.0])  # the start reported is the fit's, not the pass's


def test_a_first_pass_on_a_subset_hands_its_estimates_to_the_full_fit(run4):
    # the bulk modulus alone first (the others held at the start), over 0.25 s segments; then both
    calls = []
    result = identify(from_run(run4), "hydraulics.bulk_modulus,friction.coulomb[1]", PlantConfig(),
                      FitOptions(segment=1.0, warm_start=0.25, first_pass="hydraulics.bulk_modulus", max_iterations=8),
                      fit_window=(0.0, 3.0), validation_window=(3.0, 4.0), progress=lambda k, n: calls.append((k, n)))
    np.testing.assert_allclose(result.value, [1.5e9, 5.2], rtol=0.02)
    assert calls[-1][1] == 8 and max(k for k, _ in calls) <= 8
    np.testing.assert_allclose(result.start, [1.25e9, 4.0])
    with pytest.raises(ValueError, match=r"names friction.coulomb\[0\], which is not among the fitted"):
        identify(from_run(run4), "hydraulics.bulk_modulus,friction.coulomb[1]", PlantConfig(),
                 FitOptions(first_pass="friction.coulomb[0]"))


# ------------------------------------------------------------------ the config file


def test_the_written_config_loads_and_reproduces_the_estimates(tmp_path):
    overrides = {"hydraulics.bulk_modulus": 1.3e9, "friction.coulomb": (3.5, 4.25, 5.0)}
    path = write_config(tmp_path / "cal.toml", overrides, header="test")
    cfg = load_config(path)
    assert cfg.hydraulics.bulk_modulus == 1.3e9 and cfg.friction.coulomb == (3.5, 4.25, 5.0)
    assert cfg.hydraulics.leakage_coeff == PlantConfig().hydraulics.leakage_coeff
    write_config(path, {"hydraulics.bulk_modulus": 1.1e9})  # its own file: replaced
    assert load_config(path).hydraulics.bulk_modulus == 1.1e9


def test_the_written_config_keeps_the_base_file_and_never_replaces_a_foreign_file(tmp_path):
    base = tmp_path / "rig.toml"
    base.write_text("[payload]\nnewtons = 20.0\n\n[controller.bsmc]\nlam1 = [30.0, 30.0, 50.0]\n")
    out = write_config(tmp_path / "cal.toml", {"friction.viscous": (1.0, 2.0, 3.0)}, base)
    cfg = load_config(out)
    assert cfg.payload.newtons == 20.0 and cfg.friction.viscous == (1.0, 2.0, 3.0)
    assert "[controller.bsmc]" in out.read_text()
    with pytest.raises(ValueError, match="not written by identify"):
        write_config(base, {"friction.viscous": (1.0, 2.0, 3.0)})
    assert base.read_text().startswith("[payload]")


def test_the_outcome_s_truth_is_drawn_within_30_percent_of_table_1_and_seeded():
    from hydromj.analysis.identify.outcome import OUTCOME_KEYS, draw_truth

    ps = parse_parameters(OUTCOME_KEYS)
    ratio = ps.to_values_of(draw_truth(0)) / ps.to_values_of(PlantConfig())
    assert len(ratio) == 16 and np.all(np.abs(ratio - 1) <= 0.3) and np.ptp(ratio) > 0.2
    np.testing.assert_array_equal(ps.to_values_of(draw_truth(0)), ps.to_values_of(draw_truth(0)))
    assert not np.array_equal(ps.to_values_of(draw_truth(1)), ps.to_values_of(draw_truth(0)))


def test_a_payload_is_weighed_through_the_plant():
    # 20 N at the tool, logged with ideal sensors; the fit starts from no payload and ignores the log's column
    run = simulate("pid", excitation_scenario(2.0, payload=20.0), PlantConfig())
    result = identify(from_run(run), "payload.newtons", PlantConfig(), FitOptions(max_iterations=6),
                      fit_window=(0.0, 1.5), validation_window=(1.5, 2.0))
    assert result.value[0] == pytest.approx(20.0, rel=0.01)


def test_burn_in_leaves_each_segment_s_first_instants_out(run4):
    data = from_run(run4)
    ps = parse_parameters("hydraulics.bulk_modulus", TRUE)
    full = SegmentModel(data, ps, FitOptions(), cut_segments(len(data), 100))
    cut = SegmentModel(data, ps, FitOptions(burn_in=5), cut_segments(len(data), 100))
    r_full, r_cut = full.residual(ps.start(), 1, np.zeros(0)), cut.residual(ps.start(), 1, np.zeros(0))
    assert r_full.size - r_cut.size == 5 * 9
    np.testing.assert_array_equal(r_cut, r_full[5 * 9:])


def test_the_bounds_never_ask_for_a_plant_the_config_refuses():
    """A base with 50 N of payload and 150 bar of supply: the fit's upper bounds (20x, 1.9x their scale)
    were 1000 N and 285 bar, which the config refuses, and a trial there ended the fit in a traceback."""
    from hydromj.analysis.identify.parameters import parse_parameters

    base = PlantConfig().replace(**{"payload.newtons": 50.0, "hydraulics.supply_pressure": 150e5})
    ps = parse_parameters("payload.newtons,hydraulics.supply_pressure", base)
    scale = np.array([p.scale for p in ps.parameters])
    for corner in ("lower", "upper"):
        ps.config(np.array([getattr(p, corner) for p in ps.parameters]) / scale)  # builds: no ConfigError


# ------------------------------------------------------------------ the API's checks (the CLI's, word for word)

#: Bad options, as FitOptions keyword arguments; tests/test_identify_cli.py gives the same at the command line.
BAD_OPTIONS = [({"segment": -1.0}, "segment (--segment) must be a positive number of seconds"),
               ({"segment": 0.0}, "segment (--segment) must be a positive number"),
               ({"segment": float("nan")}, "segment (--segment) must be a positive number"),
               ({"workers": 0}, "workers (--workers) must be a whole number >= 1"),
               ({"max_iterations": 2.5}, "max_iterations (--max-iterations) must be a whole number"),
               ({"burn_in": -1}, "burn_in (--burn-in) must be a whole number of instants >= 0"),
               ({"position_noise": 0.0}, "position_noise (--position-noise) must be a positive number"),
               ({"encoder_resolution": -0.0015}, "encoder_resolution (--encoder-resolution) must be a number >= 0"),
               ({"warm_start": -0.5}, "warm_start (--warm-start) must be a number >= 0 of seconds"),
               ({"encoder_blur": 2.0}, "encoder_blur (--encoder-blur) must be a number of counts in (0, 0.5]"),
               ({"first_pass": ["friction.coulomb"]}, "first_pass (--first-pass) must be config keys separated by")]


@pytest.mark.parametrize("kwargs, needle", BAD_OPTIONS)
def test_bad_fit_options_are_refused_at_construction_in_one_line(kwargs, needle):
    with pytest.raises(ValueError) as info:
        FitOptions(**kwargs)
    assert str(info.value).startswith(needle) and "\n" not in str(info.value)


@pytest.mark.parametrize("call, needle", [
    ({"fit_window": (0.0, 50.0)}, "fit_window (--fit) 0:50 lies outside the data's 0..4 s"),
    ({"validation_window": (3.0, 4.5)}, "validation_window (--validate) 3:4.5 lies outside the data's 0..4 s"),
    ({"fit_window": (2.0, 1.0)}, "fit_window (--fit) 2:1 must be START:STOP with START < STOP"),
    ({"options": FitOptions(segment=0.015)}, "segment (--segment) 0.015 s is shorter than two sampling periods"),
    ({"options": FitOptions(warm_start=0.01)}, "warm_start (--warm-start) 0.01 s is shorter than two sampling periods"),
])
def test_a_request_the_data_cannot_serve_is_refused_before_any_fit(run4, call, needle):
    with pytest.raises(DataError) as info:
        identify(from_run(run4), "hydraulics.bulk_modulus", **call)
    assert str(info.value).startswith(needle) and "\n" not in str(info.value)


def test_a_sampling_period_of_no_whole_number_of_physics_steps_is_refused():
    from hydromj.analysis.identify.data import IdentificationData

    n = 30
    data = IdentificationData(np.arange(n) * 0.01005, np.zeros((n, 3)), np.tile([0.0, 0.3, 0.8], (n, 1)))
    with pytest.raises(DataError, match=r"the sampling period 0.01005 s is not a whole number of physics steps"):
        identify(data, "hydraulics.bulk_modulus")


def test_a_fit_window_alone_is_validated_on_what_follows_it(run4):
    from hydromj.analysis.identify.fit import check_request

    data = from_run(run4)
    assert check_request(data, PlantConfig(), FitOptions(), (0.0, 3.0)) == ((0.0, 3.0), (3.0, float(data.time[-1])))
    assert check_request(data, PlantConfig(), FitOptions(), (0.0, float(data.time[-1])))[1] is None


# ------------------------------------------------------------------ the encoder-aware residual


def test_encoder_reading_is_the_quantiser_smoothed_over_the_blur():
    from hydromj.analysis.identify.segments import encoder_reading

    r = 0.0015
    q = np.linspace(-0.01, 0.01, 2001)
    sharp = encoder_reading(q, r, 0.01)
    away = np.abs(q / r - np.round(q / r)) < 0.45  # away from the steps
    np.testing.assert_allclose(sharp[away], np.round(q[away] / r) * r, atol=1e-9)
    blurred = encoder_reading(q, r, 0.3)
    assert np.all(np.diff(blurred) > 0)  # smooth and increasing: a usable Jacobian everywhere
    assert np.abs(blurred - q).max() < 0.5 * r


def test_the_encoder_aware_residual_matches_encoder_counts_at_the_truth(run4):
    # the log as an encoder gives it, replayed at the true plant from the true initial states: the angles
    # compared as the encoder reads them agree with the counts nearly everywhere, where the plain
    # comparison keeps the rounding error (no noise: a function of the angle)
    clean = from_run(run4)
    counts = dataclasses.replace(clean, position=np.round(clean.position / 0.0015) * 0.0015, velocity=None)
    ps = parse_parameters("hydraulics.bulk_modulus", TRUE)
    segs = cut_segments(len(counts), 100)
    options = dict(use_pressures=False, burn_in=0)
    plain = SegmentModel(counts, ps, FitOptions(**options), segs)
    aware = SegmentModel(counts, ps, FitOptions(encoder_resolution=0.0015, encoder_blur=0.01, **options), segs)
    r = {}
    for name, m in (("plain", plain), ("aware", aware)):
        r[name] = np.concatenate([m.residual(ps.start(), s, np.concatenate([clean.position[k0], clean.velocity[k0]]))
                                  for s, (k0, _) in enumerate(segs)])
    rms = {k: np.sqrt(np.mean(v ** 2)) for k, v in r.items()}
    assert 0.7 < rms["plain"] < 1.3  # the rounding error, about its std (0.0015 / sqrt(12) rad)
    # what is left (0.41 here against 1.01): whole counts where the replay's micro-radian error puts a
    # sample on the other side of a step, and the blur's own rounding of the steps
    assert rms["aware"] < 0.5 * rms["plain"]


# ------------------------------------------------------------------ null offsets


def test_valve_null_offsets_are_signed_unknowns_fitted_from_zero_within_the_config_s_range():
    ps = parse_parameters("hydraulics.valve_null_offset")
    np.testing.assert_array_equal(ps.start(), 0.0)  # a perfect valve's, not a scale's worth
    assert ps.config(ps.lower).hydraulics.valve_null_offset == (-1.0, -1.0, -1.0)
    assert ps.config(ps.upper).hydraulics.valve_null_offset == (1.0, 1.0, 1.0)


def test_drawn_null_offsets_are_recovered_through_the_plant():
    # the plant that logs has offsets the fit does not know (drawn, of either sign); the PID rejects them,
    # so they show only as the flow the valves pass at zero command
    offset = tuple(np.random.default_rng(22).uniform(-0.05, 0.05, 3))
    run = simulate("pid", excitation_scenario(3.0), PlantConfig().replace(**{"hydraulics.valve_null_offset": offset}))
    result = identify(from_run(run), "hydraulics.valve_null_offset", PlantConfig(), FitOptions(max_iterations=6),
                      fit_window=(0.0, 2.5))
    np.testing.assert_allclose(result.value, offset, rtol=0, atol=5e-4)  # V; they are 13-41 mV
    assert np.all(result.validation.fit_of("position") > 99.0)


def test_the_information_limit_says_which_parameters_the_readme_sensors_leave_open():
    # the Cramer-Rao bound at the truth, on 2 s of README-sensor data: the flow gains and the bulk modulus
    # are pinned by the encoder and the pressures, joint 1's friction (a load pressure of a few kPa under
    # 10 kPa of noise) is not; the bound is what no fit of this data can beat
    from hydromj.analysis.identify.outcome import information_limit

    def limit(period):
        out = information_limit(0, fit_seconds=2.0, workers=1, period=period)
        return dict(zip(out["names"], out["sigma_percent"]))

    lim = limit(0.01)  # logged at the control rig's 10 ms
    assert lim["hydraulics.bulk_modulus"] < 1.0 and lim["hydraulics.flow_gain_head[0]"] < 1.0
    assert lim["friction.coulomb[0]"] > 20.0 * lim["friction.coulomb[2]"]
    assert lim["friction.coulomb[0]"] > 15.0  # out of issue 22's 15 % at one sigma, from this much data
    # the same sensors logged at 1 kHz (the experiment's default): ten times the samples, each with the
    # sensors' full noise; the pressure-borne values' bound shrinks by at least sqrt(10)
    fast = limit(1e-3)
    for name in ("friction.coulomb[0]", "friction.coulomb[1]", "friction.viscous[1]", "hydraulics.leakage_coeff[0]"):
        assert fast[name] < lim[name] / np.sqrt(10.0), (name, fast[name], lim[name])


def test_the_default_burn_in_is_a_duration_whatever_the_sampling_period():
    from hydromj.analysis.identify.segments import burn_in_default

    assert burn_in_default(0.01) == 5 and burn_in_default(1e-3) == 50 and burn_in_default(0.5) == 1


def test_the_initial_pressures_come_from_a_local_fit_over_50_ms_whatever_the_rate():
    # a segment's initial pressures are a local quadratic fit of the noisy log: over a duration, so that a
    # 1 kHz log starts its segments from a value 0.2 sigma off, where 5 samples left 0.7 sigma (a bias on
    # joint 1's leakage of +39 % from the truth, against +10 % with the 50 ms fit, docs/identification.md)
    from hydromj.analysis.identify.segments import _smoothed

    rng = np.random.default_rng(0)

    def error(dt):
        t = np.arange(0.0, 20.0, dt)
        clean = 5e6 + 1e5 * np.sin(2 * np.pi * 2.0 * t)
        noisy = clean + rng.normal(0.0, 1e4, t.size)
        return np.sqrt(np.mean((_smoothed(noisy[:, None], dt)[:, 0] - clean) ** 2)) / 1e4

    assert 0.6 < error(0.01) < 0.8  # 5 samples at 10 ms, as before
    assert error(1e-3) < 0.3


def test_the_encoder_angles_are_weighted_as_one_independent_rounding_per_10_ms(run4):
    from hydromj.analysis.identify.segments import quantised_angle_noise

    count = 0.0015 / np.sqrt(12)
    assert quantised_angle_noise(0.01) == pytest.approx(count, rel=1e-12)
    assert quantised_angle_noise(1e-3) == pytest.approx(count * np.sqrt(10), rel=1e-12)
    assert quantised_angle_noise(0.02) == quantised_angle_noise(0.01)  # slower logs are not weighted up
    # the fit's default weights follow the log's rate; a value given is taken as it is
    data = from_run(run4)
    ps = parse_parameters("hydraulics.bulk_modulus")
    weights = SegmentModel(data, ps, FitOptions(), cut_segments(len(data), 100)).weights
    assert weights[0] == pytest.approx(1.0 / count, rel=1e-9)  # 10 ms
    fast = dataclasses.replace(data, time=data.time / 10.0)  # the same samples read as a 1 kHz log
    weights = SegmentModel(fast, ps, FitOptions(), cut_segments(len(fast), 100)).weights
    assert weights[0] == pytest.approx(1.0 / (count * np.sqrt(10)), rel=1e-9)
    given = SegmentModel(data, ps, FitOptions(position_noise=1e-3), cut_segments(len(data), 100)).weights
    assert given[0] == pytest.approx(1e3, rel=1e-12)


def test_the_initial_velocities_come_from_a_derivative_over_50_ms_at_fast_rates():
    # the angles' derivative spans 50 ms (at least 9 samples): at 1 kHz 9 samples of encoder counts leave
    # the velocity 4 times as noisy (docs/identification.md)
    from hydromj.analysis.identify.segments import initial_velocity_guess

    rng = np.random.default_rng(1)

    class Log:  # what initial_velocity_guess reads of a log: encoder counts of a 0.5 Hz swing, no velocities
        velocity = None

        def __init__(self, dt):
            self.dt, self.time = dt, np.arange(0.0, 10.0, dt)
            angle = 0.3 * np.sin(2 * np.pi * 0.5 * self.time)[:, None] + rng.uniform(-1, 1, (1, 3))
            self.position = np.round(angle / 0.0015) * 0.0015

        def __len__(self):
            return self.time.size

    def error(dt):
        log = Log(dt)
        truth = 0.3 * np.pi * np.cos(2 * np.pi * 0.5 * log.time)
        return np.sqrt(np.mean((initial_velocity_guess(log)[:, 0] - truth) ** 2))

    assert error(1e-3) < 0.015  # rad/s; 9 samples at 1 kHz: about 0.05
    assert error(1e-2) < 0.01   # 9 samples at 10 ms, as before


def test_the_first_pass_holds_the_initial_states_at_the_log_s_with_the_same_burn_in(run4):
    from hydromj.analysis.identify.fit import first_pass_options

    rig = with_sensors(from_run(run4), SensorParams(encoder_resolution=0.0015, pressure_noise=1e4), seed=2)
    held = first_pass_options(rig, FitOptions(free_pressures=True))
    assert held.free_initial is False and held.free_pressures is False and held.burn_in == 5
    ps = parse_parameters("hydraulics.bulk_modulus")
    model = SegmentModel(rig, ps, held, cut_segments(len(rig), 100))
    assert model.n_local == 0 and model.burn_in == 5
    # the pressures it starts from are still the local fit of the noisy log, not a noisy sample
    np.testing.assert_array_equal(model.head0, SegmentModel(rig, ps, FitOptions(), [(0, 10)]).head0)
    assert first_pass_options(rig, FitOptions(burn_in=2)).burn_in == 2
    logged = from_run(run4)  # velocities logged: nothing to hold
    assert first_pass_options(logged, FitOptions()) == FitOptions()


def test_a_fit_with_many_unknowns_solves_with_lsmr_on_the_sparse_jacobian(run4, monkeypatch):
    # above EXACT_SOLVER_MAX_UNKNOWNS the fit hands lsmr the sparse Jacobian; the estimates are the same
    from hydromj.analysis.identify import fit

    args = (from_run(run4), "hydraulics.bulk_modulus,friction.coulomb[1]", PlantConfig())
    kw = dict(fit_window=(0.0, 3.0), validation_window=(3.0, 4.0))
    options = FitOptions(segment=1.0, max_iterations=10, free_initial=True)  # 2 + 3 x 6 unknowns
    exact = identify(*args, options, **kw)
    monkeypatch.setattr(fit, "EXACT_SOLVER_MAX_UNKNOWNS", 0)
    sparse = identify(*args, options, **kw)
    np.testing.assert_allclose(sparse.value, [1.5e9, 5.2], rtol=0.01)
    np.testing.assert_allclose(sparse.value, exact.value, rtol=0.01)
