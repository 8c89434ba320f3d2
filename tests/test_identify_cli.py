"""identify.py (hydromj.cli.identify): bad input is one line and exit 2 with nothing written; a fit writes a config."""

import subprocess
import sys
from pathlib import Path

import pytest

from hydromj import PlantConfig, load_config, simulate
from hydromj.cli.identify import main
from hydromj.scenarios.excitation import excitation_scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def log_csv(tmp_path_factory):
    folder = tmp_path_factory.mktemp("log")
    true = PlantConfig().replace(**{"friction.coulomb": (4.0, 4.0, 4.8)})
    run = simulate("pid", excitation_scenario(2.0), true)
    path = folder / "log.csv"
    run.to_pandas(wide=True).to_csv(path, index=False)
    return path


#: Null offsets (V) drawn for the plant that logs offsets_csv: unknown to the fit.
OFFSETS = (0.021, -0.034, 0.012)


@pytest.fixture(scope="module")
def offsets_run(tmp_path_factory):
    # a run folder: its meta says how the preset ramped joints 1-2's commands over each period, which a
    # CSV does not carry (held instead, the replay's error on joints 1-2 would be taken up by their offsets)
    path = tmp_path_factory.mktemp("offsets") / "run"
    true = PlantConfig().replace(**{"hydraulics.valve_null_offset": OFFSETS, "friction.coulomb": (4.0, 4.0, 4.8)})
    simulate("pid", excitation_scenario(2.0), true).save(path)
    return path


def _err(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_the_script_refuses_a_bad_file_in_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,command_1\n0,1\n")
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "identify.py"), str(bad), "--params",
                           "hydraulics.bulk_modulus", "--out", str(tmp_path / "c.toml")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "missing column 'command_2'" in proc.stderr
    assert not (tmp_path / "c.toml").exists()


@pytest.mark.parametrize("extra, needle", [
    (["--params", "sim.ctrl_dt"], "cannot estimate"),
    (["--params", "friction.coulomb", "--fit", "0:50"], "outside the data"),
    (["--params", "friction.coulomb", "--segment", "-1"], "positive"),
    (["--params", "friction.coulomb", "--config", "missing.toml"], "not found"),
    (["--params", "friction.coulomb", "--fit", "0:1.99", "--figure", "v.png"], "give --validate"),  # nothing held out
])
def test_bad_options_are_one_line_exit_2(log_csv, tmp_path, capsys, monkeypatch, extra, needle):
    monkeypatch.chdir(tmp_path)  # a relative --figure lands here, should a check ever let it through
    assert main([str(log_csv), *extra, "--out", str(tmp_path / "c.toml"), "--quiet"]) == 2
    assert needle in _err(capsys)
    assert not (tmp_path / "c.toml").exists()


def test_a_file_it_did_not_write_is_never_replaced(log_csv, tmp_path, capsys):
    foreign = tmp_path / "mine.toml"
    foreign.write_text("[friction]\nviscous = [1.0, 1.0, 1.0]\n")
    assert main([str(log_csv), "--params", "friction.coulomb[2]", "--out", str(foreign), "--quiet"]) == 2
    assert "not written by identify" in _err(capsys)
    assert foreign.read_text() == "[friction]\nviscous = [1.0, 1.0, 1.0]\n"


def test_a_fit_writes_a_config_that_every_command_can_load(log_csv, tmp_path, capsys):
    out = tmp_path / "calibrated.toml"
    code = main([str(log_csv), "--params", "friction.coulomb[2]", "--fit", "0:1.5", "--max-iterations", "6",
                 "--workers", "1", "--out", str(out), "--figure", str(tmp_path / "val.png"), "--quiet"])
    text = capsys.readouterr().out
    assert code == 0
    assert "friction.coulomb[2] (joint 3)" in text and "validation on" in text
    cfg = load_config(out)
    assert cfg.friction.coulomb[2] == pytest.approx(4.8, rel=0.03)
    assert cfg.friction.coulomb[:2] == (4.0, 4.0)
    assert (tmp_path / "val.png").stat().st_size > 0
    (tmp_path / "photo.png").write_bytes(b"\x89PNG not ours")
    assert main([str(log_csv), "--params", "friction.coulomb[2]", "--figure", str(tmp_path / "photo.png"),
                 "--quiet"]) == 2
    assert "not written by identify" in _err(capsys)
    assert (tmp_path / "photo.png").read_bytes() == b"\x89PNG not ours"
    # run.py takes it
    from hydromj.cli.run import main as run_main

    assert run_main(["--ctrl", "pid", "--scenario", "exp", "--duration", "0.2", "--config", str(out),
                     "--out", str(tmp_path / "run"), "--quiet"]) == 0


#: The same bad request at both doors: command-line arguments and the API's keyword arguments.
SAME_RULE = [
    (["--segment", "-1"], {"options": {"segment": -1.0}}),
    (["--segment", "0"], {"options": {"segment": 0.0}}),
    (["--segment", "0.015"], {"options": {"segment": 0.015}}),  # shorter than two sampling periods
    (["--workers", "0"], {"options": {"workers": 0}}),
    (["--max-iterations", "0"], {"options": {"max_iterations": 0}}),
    (["--burn-in", "-2"], {"options": {"burn_in": -2}}),
    (["--pressure-noise", "nan"], {"options": {"pressure_noise": float("nan")}}),
    (["--encoder-resolution=-1e-3"], {"options": {"encoder_resolution": -1e-3}}),
    (["--encoder-blur", "0"], {"options": {"encoder_blur": 0.0}}),
    (["--warm-start=-1"], {"options": {"warm_start": -1.0}}),
    (["--warm-start", "0.01"], {"options": {"warm_start": 0.01}}),
    (["--first-pass", "hydraulics.bulk_modulus"], {"options": {"first_pass": "hydraulics.bulk_modulus"}}),
    (["--first-pass", "friction.sticky"], {"options": {"first_pass": "friction.sticky"}}),
    (["--fit", "0:50"], {"fit_window": (0.0, 50.0)}),
    (["--fit=-1:1"], {"fit_window": (-1.0, 1.0)}),
    (["--validate", "1:3"], {"validation_window": (1.0, 3.0)}),
    (["--fit", "1.5:0.5"], {"fit_window": (1.5, 0.5)}),
]


def _api_error(data_path, call):
    from hydromj.analysis.identify import FitOptions, identify, load_data

    call = dict(call)
    try:
        if "options" in call:
            call["options"] = FitOptions(**call["options"])
        identify(load_data(data_path), "friction.coulomb", **call)
    except ValueError as exc:
        return str(exc)
    raise AssertionError(f"the API took {call}")


@pytest.mark.parametrize("extra, call", SAME_RULE)
def test_the_api_and_the_command_line_refuse_the_same_request_in_the_same_words(log_csv, tmp_path, capsys,
                                                                                  extra, call):
    assert main([str(log_csv), "--params", "friction.coulomb", *extra, "--out", str(tmp_path / "c.toml"),
                 "--quiet"]) == 2
    line = _err(capsys)
    assert not (tmp_path / "c.toml").exists()
    assert line == f"identify.py: error: {_api_error(log_csv, call)}"


def test_a_sampling_period_of_no_whole_number_of_physics_steps_is_refused_at_both_doors(tmp_path, capsys):
    path = tmp_path / "odd.csv"
    path.write_text("time,command_1,command_2,command_3,position_1,position_2,position_3\n"
                    + "".join(f"{k * 0.01005:.5f},0,0,0,0,0.3,0.8\n" for k in range(30)))
    assert main([str(path), "--params", "friction.coulomb", "--out", str(tmp_path / "c.toml"), "--quiet"]) == 2
    line = _err(capsys)
    assert "is not a whole number of physics steps" in line and not (tmp_path / "c.toml").exists()
    assert line == f"identify.py: error: {_api_error(path, {})}"


def test_angles_logged_in_degrees_are_refused_at_both_doors(log_csv, tmp_path, capsys):
    """A log whose angles are degrees replays a pose the arm cannot take: the fit moved nothing and called its
    estimates certain (a new user's try). Both doors refuse it, naming the column, the row and the range."""
    import numpy as np
    import pandas as pd

    frame = pd.read_csv(log_csv)
    for j in (1, 2, 3):
        frame[f"position_{j}"] = np.degrees(frame[f"position_{j}"])
    path = tmp_path / "log_deg.csv"
    frame.to_csv(path, index=False)
    assert main([str(path), "--params", "friction.viscous", "--out", str(tmp_path / "c.toml"), "--quiet"]) == 2
    line = _err(capsys)
    assert "position_1 is 1.894 rad at data row 62 (t = 0.61 s)" in line and "outside joint 1's range [-1.5, 1.5] rad" in line
    assert "angles are in radians" in line and not (tmp_path / "c.toml").exists()
    assert line == f"identify.py: error: {_api_error(path, {})}"
    # a radian log a little past a joint's range (the limits are soft) is no degree log
    from hydromj.analysis.identify import FitOptions, load_data
    from hydromj.analysis.identify.fit import ANGLE_MARGIN, check_request

    frame = pd.read_csv(log_csv)
    frame.loc[5, "position_3"] = 3.1 + 0.8 * ANGLE_MARGIN
    frame.to_csv(path, index=False)
    check_request(load_data(path), PlantConfig(), FitOptions())
    frame.loc[5, "position_3"] = 3.1 + 1.2 * ANGLE_MARGIN
    frame.to_csv(path, index=False)
    with pytest.raises(ValueError, match="position_3 is 3.4 rad at data row 6"):
        check_request(load_data(path), PlantConfig(), FitOptions())


def test_a_base_config_its_physics_step_cannot_integrate_is_one_line_exit_2(log_csv, tmp_path, capsys):
    """A review found a traceback (exit 1) here: the angle check builds the base config's plant, which refuses."""
    config = tmp_path / "cm2.toml"
    config.write_text("[hydraulics]\nhead_area = [0.5, 0.5, 0.5]\n")  # plausible in m^2, too stiff for the step
    assert main([str(log_csv), "--params", "friction.viscous", "--config", str(config), "--out",
                 str(tmp_path / "c.toml"), "--quiet"]) == 2
    assert "cannot be integrated" in _err(capsys) and not (tmp_path / "c.toml").exists()


def test_the_command_line_estimates_null_offsets_with_other_parameters(offsets_run, tmp_path, capsys):
    out = tmp_path / "valves.toml"
    assert main([str(offsets_run), "--params", "hydraulics.valve_null_offset,friction.coulomb[2]", "--fit", "0:1.5",
                 "--max-iterations", "6", "--workers", "1", "--out", str(out), "--quiet"]) == 0
    assert "hydraulics.valve_null_offset[1] (joint 2)" in capsys.readouterr().out
    cfg = load_config(out)
    assert cfg.hydraulics.valve_null_offset == pytest.approx(OFFSETS, abs=1e-3)
    assert cfg.friction.coulomb[2] == pytest.approx(4.8, rel=0.03)


@pytest.mark.parametrize("args, needle", [
    (["--segment", "-1"], "segment (--segment) must be a positive number of seconds"),
    (["--warm-start", "nan", "--limit"], "warm_start (--warm-start) must be a number >= 0"),
    (["--position-noise", "0"], "position_noise (--position-noise) must be a positive number"),
    (["--period", "0.00015", "--limit"], "sim.ctrl_dt must be a whole multiple of sim.physics_dt"),
])
def test_identify_outcome_checks_the_fit_options_by_the_fits_own_rule(args, needle, capsys):
    """identify_outcome.py refuses what identify.py and FitOptions refuse, before any run (it ran the
    30 s experiment and then failed with a traceback)."""
    from hydromj.cli import identify_outcome

    assert identify_outcome.main(args) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and needle in err[0], err


def test_pressures_logged_in_bar_are_refused_at_both_doors(log_csv, tmp_path, capsys):
    """A log in bar fitted the bulk modulus onto its bound and called it certain to 10 % (a rig engineer's try):
    every logged pressure below the tank pressure is no absolute pascal."""
    import pandas as pd

    frame = pd.read_csv(log_csv)
    for side in ("head", "rod"):
        for j in (1, 2, 3):
            frame[f"{side}_pressure_{j}"] /= 1e5
    path = tmp_path / "log_bar.csv"
    frame.to_csv(path, index=False)
    assert main([str(path), "--params", "hydraulics.bulk_modulus", "--out", str(tmp_path / "c.toml"), "--quiet"]) == 2
    line = _err(capsys)
    assert "every logged pressure is below the tank pressure (3e+05 Pa" in line and "absolute pascals" in line
    assert line == f"identify.py: error: {_api_error(path, {})}" and not (tmp_path / "c.toml").exists()


def test_a_runs_parquet_file_is_replayed_with_the_ramp_it_ran_under(tmp_path):
    """RunResult.to_parquet keeps the run's meta, but the loader dropped its command ramp: joints 1-2 replayed as
    held, and the fit's estimates left their truth with intervals that excluded it (a rig engineer's try)."""
    from hydromj.analysis.identify import load_data

    run = simulate("bsmc", "exp", duration=0.3)
    assert run.meta["command_ramp_s"][0] > 0
    folder = load_data(run.save(tmp_path / "run"))
    for wide in (True, False):
        table = load_data(run.to_parquet(tmp_path / f"run_{wide}.parquet", wide=wide))
        assert table.command_ramp == folder.command_ramp and table.command_before == folder.command_before


@pytest.mark.parametrize("given, expected", [("0.01", (0.01, 0.01, 0.01)), ("0.01,0.01,0", (0.01, 0.01, 0.0))])
def test_command_ramp_sets_how_a_csv_is_replayed(log_csv, tmp_path, monkeypatch, given, expected):
    """A CSV carries no ramp: --command-ramp says what the rig did (the tuned presets ramp joints 1-2)."""
    import hydromj.cli.identify as cli

    seen = {}

    def stop_after_loading(data, *args, **kwargs):
        seen["ramp"] = data.command_ramp
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "identify", stop_after_loading)
    assert main([str(log_csv), "--params", "friction.viscous", "--command-ramp", given, "--quiet"]) == 130
    assert seen["ramp"] == expected
    assert main([str(log_csv), "--params", "friction.viscous", "--command-ramp", "-1", "--quiet"]) == 2


def test_a_held_out_fit_at_or_below_zero_is_warned_of_and_written_into_the_config(log_csv, tmp_path, monkeypatch,
                                                                                  capsys):
    """A log without its payload column fitted joint 3's friction 68 % off with a "1 %" interval, and nothing
    said the model did not explain the data (a rig engineer's try)."""
    from types import SimpleNamespace

    import numpy as np

    import hydromj.cli.identify as cli

    def poor_fit(data, pset, base, options, **kwargs):
        validation = SimpleNamespace(time=np.array([1.0, 2.0]), signals=["position_1", "position_3"],
                                     fit=np.array([97.5, -21.9]), table=lambda: "position_1 97.50%  position_3 -21.90%")
        return SimpleNamespace(table=lambda: "(estimates)", n_segments=1, n_residuals=10, evaluations=3,
                               rms_residual=1.0, status="ok", validation=validation, names=["friction.viscous"],
                               overrides={"friction.viscous": [1.0, 1.0, 1.0]})

    monkeypatch.setattr(cli, "identify", poor_fit)
    out = tmp_path / "rig.toml"
    assert main([str(log_csv), "--params", "friction.viscous", "--out", str(out), "--quiet"]) == 0
    said = capsys.readouterr().out
    assert "WARNING: the held-out fit of position_3 is at or below 0 %" in said and "position_1 is" not in said
    assert "WARNING: the held-out fit of position_3" in out.read_text()
    load_config(out)  # still a config every command loads


def test_a_csv_log_with_a_byte_order_mark_or_a_repeated_column(log_csv, tmp_path):
    """As a scenario CSV: Excel's byte-order mark is read past, and a repeated column is refused (the last copy
    had silently won)."""
    from hydromj.analysis.identify import DataError, load_data

    text = log_csv.read_text()
    bom = tmp_path / "bom.csv"
    bom.write_text(text, encoding="utf-8-sig")
    import numpy as np

    assert np.array_equal(load_data(bom).position, load_data(log_csv).position)
    lines = text.splitlines()
    head = lines[0].split(",")
    k = head.index("position_1")
    doubled = [",".join(r.split(",") + [r.split(",")[k]]) for r in lines]
    doubled[0] = lines[0] + ",position_1"
    path = tmp_path / "doubled.csv"
    path.write_text("\n".join(doubled) + "\n")
    with pytest.raises(DataError, match="column 'position_1' appears more than once"):
        load_data(path)
