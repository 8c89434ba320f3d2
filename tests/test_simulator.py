"""The simulator: rates, payload schedule, logging, persistence, determinism, divergence."""

import numpy as np
import pytest

from hydromj.controllers import Controller, make_controller
from hydromj.params import PlantConfig
from hydromj.physics.plant import Plant
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import ControllerError, RunResult, simulate
from hydromj.controllers.nominal import NominalModel


def pid_run(duration=0.5, **kwargs):
    cfg = PlantConfig()
    ctrl = make_controller("pid", NominalModel.from_config(cfg), cfg.sim.ctrl_dt)
    return simulate(ctrl, get_scenario("sim"), cfg, duration=duration, **kwargs)


def test_logs_one_row_per_control_instant():
    r = pid_run(0.5)
    assert r.status == "ok"
    assert len(r.time) == 51
    assert np.allclose(np.diff(r.time), 0.01)
    for name in RunResult.SERIES:
        assert len(getattr(r, name)) == 51
        assert np.all(np.isfinite(getattr(r, name)))
    # the reference is the scenario's, and the run starts on it at rest
    assert np.allclose(r.reference[0], get_scenario("sim").reference(0.0).position)
    assert np.allclose(r.position[0], r.reference[0]) and np.allclose(r.velocity[0], 0.0)


def test_payload_schedule_is_applied_at_its_times():
    r = pid_run(0.5, payload_schedule=((0.0, 0.0), (0.2, 30.0)))
    assert np.all(r.payload[r.time < 0.2 - 1e-9] == 0.0)
    assert np.all(r.payload[r.time >= 0.2 - 1e-9] == 30.0)


def test_same_inputs_same_results_bit_for_bit():
    a, b = pid_run(0.3), pid_run(0.3)
    for name in RunResult.SERIES:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_save_load_roundtrip(tmp_path):
    r = pid_run(0.2)
    r.save(tmp_path)
    back = RunResult.load(tmp_path)
    for name in RunResult.SERIES:
        assert np.array_equal(getattr(r, name), getattr(back, name))
    assert back.signals.keys() == r.signals.keys()
    assert back.metrics() == r.metrics()
    assert back.meta["ctrl_dt"] == 0.01


def test_a_saved_run_holds_the_gains_that_ran_and_repeats_from_them(tmp_path):
    """metrics.json records every gain of the controller that ran and which were changed from its preset: a run
    repeated from the saved gains alone is the same bit for bit (a gain set in a config file had left no trace)."""
    cfg = PlantConfig()
    nominal = NominalModel.from_config(cfg)
    first = simulate(make_controller("bsmc", nominal, 0.01, lam1=[31.0, 30.0, 50.0]),
                     get_scenario("exp"), cfg, duration=0.3)
    first.save(tmp_path)
    back = RunResult.load(tmp_path)
    assert back.meta["changed_gains"] == ["lam1"] and back.meta["gains"]["lam1"] == [31.0, 30.0, 50.0]
    saved = {k: back.meta["gains"][k] for k in back.meta["changed_gains"]}
    again = simulate(make_controller("bsmc", nominal, 0.01, **saved), get_scenario("exp"), cfg, duration=0.3)
    assert np.array_equal(again.command, first.command) and again.meta["gains"] == back.meta["gains"]


def test_metrics_on_a_known_error():
    t = np.arange(0, 2.001, 0.01)
    n = len(t)
    pos = np.zeros((n, 3))
    ref = np.zeros((n, 3))
    ref[:, 0] = np.deg2rad(2.0)          # constant 2 deg error on joint 1
    ref[t < 1.0, 1] = np.deg2rad(5.0)    # 5 deg on joint 2 only in the first second
    cmd = np.tile([3.0, -4.0, 0.0], (n, 1))
    z = np.zeros((n, 3))
    r = RunResult("x", "sim", t, ref, z, pos, z, z, z, z, z, cmd, np.zeros(n))
    m = r.metrics()
    assert m["rms_error_deg"][0] == pytest.approx(2.0)
    assert m["max_error_after_1s_deg"][1] == pytest.approx(0.0)
    assert m["max_error_after_1s_deg"][0] == pytest.approx(2.0)
    assert m["rms_command_V"] == pytest.approx([3.0, 4.0, 0.0])
    assert m["peak_command_V"] == pytest.approx([3.0, 4.0, 0.0])


class NaNController(Controller):
    name = "nan"

    def step(self, t, reference, measurements):
        return np.array([0.0, np.nan if t >= 0.05 else 0.0, 0.0])


def test_non_finite_command_stops_with_time_and_joint():
    cfg = PlantConfig()
    r = simulate(NaNController(NominalModel.from_config(cfg), cfg.sim.ctrl_dt), get_scenario("exp"), cfg, duration=1.0)
    assert r.status == "diverged"
    assert "joint 2" in r.message and "t = 0.05" in r.message
    assert len(r.time) == 6  # what was logged is kept


def test_controller_rate_must_match():
    cfg = PlantConfig()
    ctrl = make_controller("pid", NominalModel.from_config(cfg), 0.02)
    with pytest.raises(ValueError, match="differs"):
        simulate(ctrl, get_scenario("sim"), cfg, duration=0.1)


def test_sensor_noise_is_seeded_and_changes_what_the_controller_sees():
    cfg = PlantConfig().replace(**{"sensors.pressure_noise": 1e4, "sensors.encoder_resolution": 2e-3,
                                   "sensors.velocity_noise": 0.01})
    def run(seed):
        ctrl = make_controller("pid", NominalModel.from_config(cfg), cfg.sim.ctrl_dt)
        return simulate(ctrl, get_scenario("sim"), cfg, duration=0.3, seed=seed)
    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a.command, b.command) and np.array_equal(a.position, b.position)
    assert not np.array_equal(a.command, c.command)
    ideal = pid_run(0.3)
    assert not np.allclose(a.command, ideal.command)


# --------------------------------------------------------------------------- compiled loop = Python loop

def assert_same_run(a, b):
    """Every logged series and signal equal bit for bit (NaN where NaN), same status and message."""
    assert (a.status, a.message, len(a.time)) == (b.status, b.message, len(b.time))
    for name in RunResult.SERIES:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert list(a.signals) == list(b.signals)
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name], equal_nan=True), name


def both_loops(ctrl, dt, duration, scenario="sim", payload_schedule=None, kernel_gains=None, **gains):
    """Both loops on one case; ``kernel_gains`` {name: values} are written into the controller's parameters after
    construction, which the kernel's gains are built from at reset (a non-finite gain, which every door refuses,
    to drive a non-finite command on purpose)."""
    cfg = PlantConfig().replace(**{"sim.ctrl_dt": dt})
    out = {}
    for loop in ("python", "compiled"):
        c = make_controller(ctrl, NominalModel.from_config(cfg), dt, **gains)
        for name, values in (kernel_gains or {}).items():
            c.params[name] = np.asarray(values, dtype=float)
        out[loop] = simulate(c, get_scenario(scenario), cfg, duration=duration, loop=loop,
                             payload_schedule=payload_schedule)
        out[loop + "_controller"] = c
    assert out["python"].meta["loop"] == "python" and out["compiled"].meta["loop"] == "compiled"
    return out


@pytest.mark.parametrize("ctrl", ["pid", "bsmc", "absmc"])
@pytest.mark.parametrize("dt, duration", [(1e-2, 0.6), (1e-4, 0.06)])
def test_compiled_loop_equals_python_loop_with_a_payload_change(ctrl, dt, duration):
    sched = ((0.0, 20.0), (duration / 2, 40.0))
    out = both_loops(ctrl, dt, duration, payload_schedule=sched)
    a, b = out["python"], out["compiled"]
    assert a.status == "ok" and set(np.unique(a.payload)) == {20.0, 40.0}
    assert_same_run(a, b)
    # the controllers end in the same state too
    pa, pb = out["python_controller"], out["compiled_controller"]
    assert np.array_equal(pa.kernel_arrays()[1], pb.kernel_arrays()[1])
    if ctrl == "absmc":
        for k, v in pa.adaptive_state().items():
            assert np.array_equal(v, pb.adaptive_state()[k]), k


@pytest.mark.parametrize("ctrl, dt, duration, gains", [
    ("bsmc", 1e-2, 2.0, {"preset": "paper"}),                 # state check: velocity limit
    ("pid", 1e-4, 0.3, {"kp": (3e4, 3e4, 3e4)}),              # state check at the paper's rate
    ("pid", 1e-2, 0.3, {"kernel_gains": {"kp": (0.0, np.inf, 0.0)}}),   # non-finite command
])
def test_compiled_loop_diverges_like_the_python_loop(ctrl, dt, duration, gains):
    out = both_loops(ctrl, dt, duration, **gains)
    assert out["python"].status == "diverged" and "joint" in out["python"].message
    assert_same_run(out["python"], out["compiled"])


def test_auto_picks_the_compiled_loop_only_where_it_applies():
    assert pid_run(0.05).meta["loop"] == "compiled"
    noisy = PlantConfig().replace(**{"sensors.velocity_noise": 0.01})
    c = make_controller("pid", NominalModel.from_config(noisy), noisy.sim.ctrl_dt)
    assert simulate(c, get_scenario("sim"), noisy, duration=0.05).meta["loop"] == "python"
    with pytest.raises(ValueError, match="sensor"):
        simulate(c, get_scenario("sim"), noisy, duration=0.05, loop="compiled")
    cfg = PlantConfig()
    r = simulate(NaNController(NominalModel.from_config(cfg), cfg.sim.ctrl_dt), get_scenario("sim"), cfg, duration=0.02)
    assert r.meta["loop"] == "python"


def test_compiled_loop_reports_progress_in_chunks():
    calls = []
    r = pid_run(1.0, progress=lambda done, total: calls.append((done, total)))
    assert r.meta["loop"] == "compiled"
    assert calls[-1] == (101, 101) and len(calls) <= 110
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_a_plain_function_drives_the_plant_open_loop():
    """The API a user drives without the CLI: a valve-command callable in, time series out."""
    from hydromj.controllers import FunctionController

    # leakage off too: with it, closed valves cannot hold joint 3 (docs/paper-notes.md)
    cfg = PlantConfig().replace(**{"friction.enabled": False, "leakage.enabled": False})
    seen = []

    def command(t, reference, measurements):
        seen.append(measurements.time)
        return np.array([2.0, 0.0, 0.0]) if t >= 0.1 else np.zeros(3)

    ctrl = FunctionController(NominalModel.from_config(cfg), cfg.sim.ctrl_dt, command=command, name="open_loop")
    r = simulate(ctrl, get_scenario("exp"), cfg, duration=0.3)
    assert r.controller == "open_loop" and len(seen) == 31
    assert np.all(r.command[r.time >= 0.1 - 1e-12, 0] == 2.0)
    # a positive command on joint 1 opens supply to its head chamber: it turns positive, nothing else moves much
    # (about kq u sqrt(Ps - P1) / A1 = 0.063 rad/s at 2 V)
    assert 0.05 < r.velocity[-1, 0] < 0.08 and np.all(np.abs(r.position[-1, 1:] - r.position[0, 1:]) < 0.05)
    for series in (r.position, r.velocity, r.head_pressure, r.rod_pressure, r.actuator_force, r.command):
        assert series.shape == (31, 3)


@pytest.mark.parametrize("loop", ["python", "compiled"])
def test_valve_openings_are_logged_after_the_limit(loop):
    """`command` is what the controller asked for; `valve_opening` is what the valve did with it."""
    cfg = PlantConfig().replace(**{"hydraulics.valve_limit": 4.0})
    # a controller designed without knowing the limit (an unlimited nominal valve) asks for more
    ctrl = make_controller("pid", NominalModel.from_config(PlantConfig()), cfg.sim.ctrl_dt, preset="paper")
    r = simulate(ctrl, get_scenario("sim"), cfg, duration=1.0, loop=loop)
    assert r.meta["loop"] == loop
    assert np.abs(r.command).max() > 4.0           # PID asks for more than the valve gives
    assert np.abs(r.valve_opening[1:]).max() <= 4.0
    # with an ideal spool the opening is the previous instant's command, clipped
    np.testing.assert_array_equal(r.valve_opening[1:], np.clip(r.command[:-1], -4.0, 4.0))


# ----------------------------------------------------------------------------- the rate given once, limits


def test_controller_given_by_class_or_name_takes_the_config_rate():
    """The control period is given once: simulate builds a class or a name for config.sim.ctrl_dt."""
    cfg = PlantConfig().replace(**{"sim.ctrl_dt": 0.005})

    class Zero(Controller):
        name = "zero"

        def step(self, t, reference, measurements):
            return np.zeros(3)

    by_class = simulate(Zero, get_scenario("exp"), cfg, duration=0.1)
    assert by_class.controller == "zero" and len(by_class.time) == 21 and by_class.meta["ctrl_dt"] == 0.005
    by_name = simulate("pid", get_scenario("exp"), cfg, duration=0.1)
    built = simulate(make_controller("pid", NominalModel.from_config(cfg), 0.005), get_scenario("exp"), cfg,
                     duration=0.1)
    for name in RunResult.SERIES:
        assert np.array_equal(getattr(by_name, name), getattr(built, name)), name
    with pytest.raises(TypeError, match="Controller subclass or a name"):
        simulate(object, get_scenario("exp"), cfg, duration=0.1)


def test_a_run_too_large_for_memory_is_refused_before_allocating():
    from hydromj.sim.simulator import RunTooLarge, check_run_size

    check_run_size(600.0, 1e-4)  # endurance-sized at the paper's rate: 6e6 rows, fits
    with pytest.raises(RunTooLarge, match="needs about"):
        check_run_size(1e9, 1e-4)
    with pytest.raises(ValueError, match="at most 3600 s"):  # refused as a duration first
        pid_run(1e9)


@pytest.mark.parametrize("duration, needle", [(0, "at least 2 control periods"), (-1, "at least 2"),
                                              (float("nan"), "must be finite"), (float("inf"), "must be finite"),
                                              ("5", "expected a number"), (True, "expected a number")])
def test_simulate_refuses_a_meaningless_duration(duration, needle):
    """Issue 20 item 9: 0 gave an 'ok' one-sample run, -1/NaN/inf raw errors."""
    with pytest.raises(ValueError, match=needle):
        simulate("pid", get_scenario("exp"), PlantConfig(), duration=duration)


def test_simulate_refuses_an_unsorted_schedule_and_a_plant_of_another_config():
    cfg = PlantConfig()
    with pytest.raises(ValueError, match="payload_schedule: times out of order"):
        simulate("pid", get_scenario("exp"), cfg, duration=0.1, payload_schedule=((0.0, 0.0), (5.0, 20.0), (2.0, 0.0)))
    other = Plant(cfg.replace(**{"hydraulics.bulk_modulus": 1.0e9}))
    with pytest.raises(ValueError, match="another configuration"):
        simulate("pid", get_scenario("exp"), cfg, duration=0.1, plant=other)
    r = simulate("pid", get_scenario("exp"), cfg.replace(**{"payload.newtons": 20.0}), duration=0.1, plant=Plant(cfg))
    assert r.status == "ok"  # the payload is the run's, not the plant's


def test_max_error_after_1s_of_a_shorter_run_is_nan_and_printed_n_a():
    """Not silently the whole run's maximum under the 'after 1 s' label."""
    from hydromj.cli.run import format_table

    r = pid_run(0.5)
    m = r.metrics()
    assert not m["after_1s"]
    assert np.all(np.isnan(m["max_error_after_1s_deg"])) and np.all(np.isnan(m["rms_error_after_1s_deg"]))
    assert np.all(np.isfinite(m["rms_error_deg"]))
    rows = format_table({"pid": r}).splitlines()[2:]
    assert all(row.split()[-10] == "n/a" and row.split()[-8] == "n/a" for row in rows), rows  # RMS and max after 1 s


@pytest.mark.parametrize("metrics, needle", [
    ("not json", "not a run's metrics file"), ("[1, 2]", "not a JSON object"),
    ('{"controller": "pid"}', "'scenario' missing"),
    ('{"controller": "pid", "scenario": "exp", "status": "ok", "message": "", "meta": 5}', "'meta' missing or not"),
])
def test_load_of_a_malformed_run_is_a_value_error_naming_the_file(tmp_path, metrics, needle):
    """Issue 20 item 9: RunResult.load failed with bare KeyErrors."""
    (tmp_path / "metrics.json").write_text(metrics)
    with pytest.raises(ValueError, match=needle):
        RunResult.load(tmp_path)


def test_load_of_a_series_without_its_arrays_names_the_missing_one(tmp_path):
    r = pid_run(0.1)
    r.save(tmp_path)
    np.savez(tmp_path / "series.npz", time=r.time)
    with pytest.raises(ValueError, match="no 'reference'"):
        RunResult.load(tmp_path)


def test_a_scenario_is_taken_by_name_and_gives_the_same_run():
    by_name = simulate("pid", "exp", duration=0.3)
    by_object = simulate("pid", get_scenario("exp"), duration=0.3)
    assert by_name.scenario == by_object.scenario == "exp"
    assert np.array_equal(by_name.position, by_object.position)
    with pytest.raises(ValueError, match="unknown scenario 'nosuch'"):
        simulate("pid", "nosuch", duration=0.3)
    with pytest.raises(TypeError, match="scenario: expected a Scenario or a scenario's name or file, got int"):
        simulate("pid", 3, duration=0.3)


@pytest.mark.parametrize("seed", ["a", 1.5, -1, True, None])
def test_a_seed_that_is_not_a_non_negative_integer_is_refused_by_name(seed):
    """numpy's SeedSequence error named neither the argument nor the rule."""
    with pytest.raises(ValueError, match="seed: expected a non-negative integer"):
        simulate("pid", "exp", duration=0.3, seed=seed)


@pytest.mark.parametrize("config", [{"payload": {"newtons": 3}}, {}, "table1.toml"])
def test_a_config_that_is_not_a_plant_config_is_refused_at_every_api_door(config):
    """A dict raised an AttributeError deep in the plant; an empty one, being falsy, silently stood for the
    defaults (linearize)."""
    from hydromj.analysis.linearize import linearize
    from hydromj.sim.continuous import continuous_config

    from hydromj.params import apply_overrides

    doors = [lambda: simulate("pid", "exp", config, duration=0.3), lambda: Plant(config),
             lambda: linearize(config, np.radians([0, 40, 50])), lambda: continuous_config(config),
             lambda: NominalModel.from_config(config), lambda: apply_overrides(config, {"payload.newtons": 1.0})]
    for door in doors:
        with pytest.raises(TypeError, match="(config|cfg): expected a PlantConfig"):
            door()


def test_a_controller_returning_complex_voltages_is_stopped_not_truncated():
    """np.asarray(..., float) dropped the imaginary part with only numpy's ComplexWarning; the run read 'ok'."""
    from hydromj.controllers import FunctionController
    from hydromj.sim.simulator import ControllerError

    cfg = PlantConfig()
    ctrl = FunctionController(NominalModel.from_config(cfg), cfg.sim.ctrl_dt, name="complex",
                              command=lambda t, reference, measurements: np.array([1j, 0.0, 0.0]))
    with pytest.raises(ControllerError, match="returned complex values at t = 0.0000 s"):
        simulate(ctrl, "exp", cfg, duration=0.3)


def test_a_run_records_the_model_it_ran_on(tmp_path):
    """A run on a user's --model left no trace of it in metrics.json."""
    import shutil

    from hydromj.physics.plant import DEFAULT_MODEL

    for name in ("scene.xml", "hydro3dof.xml"):
        shutil.copy(DEFAULT_MODEL.parent / name, tmp_path / name)
    cfg = PlantConfig()
    assert simulate("pid", "exp", cfg, duration=0.2).meta["model"] == str(DEFAULT_MODEL.resolve())
    mine = simulate("pid", "exp", cfg, duration=0.2, plant=Plant(cfg, model_path=tmp_path / "scene.xml"))
    assert mine.meta["model"] == str((tmp_path / "scene.xml").resolve())


@pytest.mark.parametrize("units, needle", [
    ([("x", "V")], "must return a dict"),
    ({"x": None}, "'x' must map to a unit string or three"),
    ({"x": ("V", "V")}, "'x' must map to a unit string or three"),
    ({"x": 3.0}, "'x' must map to a unit string or three"),
])
def test_a_controllers_signal_units_are_checked_before_the_run(units, needle):
    """A review: a user's bad signal_units() had raised after the run was simulated (throwing it away), and a
    tuple of the wrong length had been dropped silently. Both are one line before anything runs."""
    from hydromj.controllers import FunctionController

    calls = []

    class Units(FunctionController):
        def signal_units(self):
            return units

    cfg = PlantConfig()
    ctrl = Units(NominalModel.from_config(cfg), cfg.sim.ctrl_dt, command=lambda t, r, m: calls.append(t) or np.zeros(3))
    with pytest.raises(ControllerError, match=needle):
        simulate(ctrl, get_scenario("exp"), cfg, duration=0.1)
    assert calls == []  # nothing ran
