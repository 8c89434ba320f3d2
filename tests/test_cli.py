"""scripts/run.py: validation (one line, exit 2, nothing written), outputs, user controllers."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj.cli import run as cli
from hydromj.cli import run_table
from hydromj.sim.simulator import RunResult

ROOT = Path(__file__).resolve().parent.parent


def run_main(args, capsys):
    code = cli.main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("args, needle", [
    (["--ctrl", "nosuch"], "unknown controller 'nosuch'"),
    (["--payload", "-5"], "non-negative"),
    (["--payload", "nan"], "non-negative"),
    (["--payload", "inf"], "non-negative"),
    (["--duration", "0"], "positive"),
    (["--duration", "-1"], "positive"),
    (["--ctrl-dt", "0"], "positive"),
    (["--ctrl-dt", "1.5e-4"], "whole multiple"),
    (["--scenario", "moon"], "unknown scenario 'moon'"),
    (["--ctrl", "pid", "--preset", "nosuch"], "unknown preset"),
    (["--payload-schedule", "0:1,zz"], "time:newtons"),
    (["--ctrl", "missing_file.py:Cls"], "not found"),
    (["--model", "nowhere.xml"], "model file not found"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, args, needle):
    out = tmp_path / "run"
    code, stdout, stderr = run_main(args + ["--out", str(out), "--quiet"], capsys)
    assert code == 2
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert needle in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("text, needle", [
    ("[hydraulics]\nbetta = 1.0\n", "unknown key 'hydraulics.betta'"),
    ("[hydraulics]\nbulk_modulus = 'stiff'\n", "expected a number"),
    ("[hydraulics]\nbulk_modulus = -1.0\n", "must be positive"),
    ("[hydraulics\n", "not valid TOML"),
    ("[plant]\nx = 1\n", "unknown section 'plant'"),
    ("[controller.pid]\nkq = [1.0, 2.0, 3.0]\n", "unknown parameter 'kq'"),
])
def test_broken_config_is_one_line_exit_2(tmp_path, capsys, text, needle):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "run"
    code, _, stderr = run_main(["--ctrl", "pid", "--config", str(cfg), "--out", str(out), "--quiet"], capsys)
    assert code == 2
    assert len(stderr.strip().splitlines()) == 1
    assert needle in stderr
    assert not out.exists()


def test_run_saves_series_and_metrics_and_prints_table(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, _ = run_main(["--ctrl", "pid", "--payload", "20", "--duration", "0.5", "--out", str(out),
                                "--quiet"], capsys)
    assert code == 0
    assert "RMS>1s [deg]" in stdout and "RMS all [deg]" in stdout and "pid" in stdout
    result = RunResult.load(out)
    assert result.controller == "pid"
    assert len(result.time) == 51
    assert np.all(result.payload == 20.0)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["meta"]["config"]["hydraulics"]["bulk_modulus"] == 1.25e9
    # the printed RMS error of joint 1 is the saved one
    assert f"{doc['metrics']['rms_error_deg'][0]:.4g}" in stdout


def test_config_file_reaches_the_plant_and_controller(tmp_path, capsys):
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[hydraulics]\nbulk_modulus = 1.0e9\n[controller.pid]\nkp = [10.0, 10.0, 10.0]\n")
    out = tmp_path / "run"
    code, _, _ = run_main(["--ctrl", "pid", "--preset", "paper", "--config", str(cfg), "--duration", "0.2",
                           "--out", str(out), "--quiet"], capsys)
    assert code == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["meta"]["config"]["hydraulics"]["bulk_modulus"] == 1.0e9
    r = RunResult.load(out)
    e0 = r.reference[0] - r.position[0]
    de0 = r.reference_velocity[0] - r.velocity[0]
    kd = np.array([0.4, 0.2, 0.1])  # the preset's, not overridden
    assert np.allclose(r.command[0], 10.0 * e0 + kd * de0)  # the integral is zero at the first instant
    e1 = r.reference[1] - r.position[1]
    assert not np.allclose(r.command[1], 60.0 * e1 + kd * (r.reference_velocity[1] - r.velocity[1]))


USER_CONTROLLER = '''
import numpy as np
from hydromj.controllers import Controller

class Hold(Controller):
    name = "hold"
    def step(self, t, reference, measurements):
        return np.zeros(3)

class Wild(Controller):
    name = "wild"
    def step(self, t, reference, measurements):
        return np.array([0.0, 0.0, 1e4])
'''


def test_user_controller_from_file(tmp_path, capsys):
    path = tmp_path / "mine.py"
    path.write_text(USER_CONTROLLER)
    out = tmp_path / "run"
    code, stdout, _ = run_main(["--ctrl", f"{path}:Hold", "--duration", "0.2", "--out", str(out), "--quiet"], capsys)
    assert code == 0
    assert RunResult.load(out).controller == "hold"
    assert np.all(RunResult.load(out).command == 0.0)


def test_user_class_that_is_not_a_controller(tmp_path, capsys):
    path = tmp_path / "mine.py"
    path.write_text("class NotOne:\n    pass\n")
    code, _, stderr = run_main(["--ctrl", f"{path}:NotOne", "--out", str(tmp_path / "x"), "--quiet"], capsys)
    assert code == 2 and "not a subclass" in stderr


def test_divergence_keeps_log_names_time_and_joint(tmp_path, capsys):
    path = tmp_path / "mine.py"
    path.write_text(USER_CONTROLLER)
    out = tmp_path / "run"
    code, _, stderr = run_main(["--ctrl", f"{path}:Wild", "--duration", "2", "--out", str(out), "--quiet"], capsys)
    assert code == 1
    assert "joint 3" in stderr and "t = " in stderr
    r = RunResult.load(out)
    assert r.status == "diverged" and "joint 3" in r.message
    assert 0 < len(r.time) < 201


def test_script_help_and_exit_status():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "run.py"), "--help"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0
    for flag in ("--ctrl", "--payload", "--scenario", "--duration", "--ctrl-dt", "--preset", "--config", "--out",
                 "--seed"):
        assert flag in proc.stdout
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "run.py"), "--payload", "-1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_default_out_folder_name():
    assert cli._default_out("abmsc", "sim", "20N", 0.01).name == "sim_absmc_20N_10ms"  # the user's spelling
    assert cli._default_out("x/y/mine.py:Cls", "exp", "0N", 1e-4).name == "exp_Cls_0N_0.1ms"


def test_negative_seed_is_one_line_exit_2(tmp_path, capsys):
    code, _, stderr = run_main(["--ctrl", "pid", "--seed", "-1", "--out", str(tmp_path / "x"), "--quiet"], capsys)
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and "negative" in stderr
    assert not (tmp_path / "x").exists()


def test_payload_from_config_file_applies_even_zero(tmp_path, capsys):
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[payload]\nnewtons = 0.0\n")
    code, _, _ = run_main(["--ctrl", "pid", "--config", str(cfg), "--duration", "0.2", "--out", str(tmp_path / "r"),
                           "--quiet"], capsys)
    assert code == 0
    assert np.all(RunResult.load(tmp_path / "r").payload == 0.0)  # not the sim scenario's 20 N schedule
    cfg.write_text("[payload]\nschedule = [[5.0, 20.0]]\n")
    code, _, stderr = run_main(["--ctrl", "pid", "--config", str(cfg), "--out", str(tmp_path / "s"), "--quiet"], capsys)
    assert code == 2 and "start at time 0" in stderr and not (tmp_path / "s").exists()


FAILING_CONTROLLERS = '''
import numpy as np
from hydromj.controllers import Controller

class Raises(Controller):
    name = "raises"
    def step(self, t, reference, measurements):
        raise KeyError("gain")

class WrongShape(Controller):
    name = "wrong_shape"
    def step(self, t, reference, measurements):
        return np.zeros(2)
'''


@pytest.mark.parametrize("cls, needle", [("Raises", "failed at t = 0.0000 s: KeyError"),
                                         ("WrongShape", "returned shape (2,)")])
def test_a_failing_user_controller_is_one_line_exit_2(tmp_path, capsys, cls, needle):
    path = tmp_path / "bad.py"
    path.write_text(FAILING_CONTROLLERS)
    code, _, stderr = run_main(["--ctrl", f"{path}:{cls}", "--duration", "0.1", "--out", str(tmp_path / "r"),
                                "--quiet"], capsys)
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and needle in stderr
    assert not (tmp_path / "r" / "series.npz").exists()


def test_every_controller_table_of_a_config_is_checked(tmp_path, capsys):
    cfg = tmp_path / "rig.toml"
    cfg.write_text("[controller.bsmc]\nK2 = [1.0, 1.0, 1.0]\n")  # wrong case, and not the controller run
    code, _, stderr = run_main(["--ctrl", "pid", "--config", str(cfg), "--out", str(tmp_path / "r"), "--quiet"],
                               capsys)
    assert code == 2 and "unknown parameter 'K2'" in stderr and not (tmp_path / "r").exists()
    cfg.write_text("[controller.bsmcc]\nk2 = [1.0, 1.0, 1.0]\n")
    code, _, stderr = run_main(["--ctrl", "pid", "--config", str(cfg), "--out", str(tmp_path / "r"), "--quiet"],
                               capsys)
    assert code == 2 and "unknown controller" in stderr


def test_unwritable_run_folder_is_one_line_exit_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, stderr = run_main(["--ctrl", "pid", "--duration", "0.1", "--out", str(blocker / "sub"), "--quiet"], capsys)
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and "cannot create the run folder" in stderr


def test_table_columns_stay_apart_for_wide_values():
    """--ctrl-dt 1.0 once printed 128.23701759937.034: a wide value switches to %g, a space always separates."""
    t = np.arange(301) * 0.01
    n = len(t)
    z = np.zeros((n, 3))
    err = np.tile(np.deg2rad([128.237017, 87.0, 60.0]), (n, 1))
    cmd = np.tile([3.7e6, -1.2e5, 9.99e9], (n, 1))
    cmd[::2] *= -1
    r = RunResult("absmc", "sim", t, z, z, err, z, z, z, z, z, cmd, np.zeros(n))
    lines = run_table.format_table({"absmc": r}).splitlines()
    assert [len(line.split()) for line in lines[2:]] == [12, 11, 11]  # name, joint and 10 numbers, each apart
    for line in lines[2:]:
        for field in line.split()[-10:]:
            if field != "n/a":  # the physics-rate increment: no callback sums in a hand-made result
                float(field)  # every field is one number


def test_all_runs_in_the_fixed_order_and_the_shadows_flag():
    from hydromj.cli.run import build_parser, plan_from_args
    from hydromj.outputs.style import CONTROLLER_ORDER

    args = build_parser().parse_args(["--ctrl", "all", "--duration", "0.1", "--shadows"])
    assert args.shadows is True
    assert plan_from_args(args).controllers == list(CONTROLLER_ORDER)
    assert build_parser().parse_args([]).shadows is False


def test_the_table_names_each_form_once_and_says_what_its_columns_are(tmp_path, capsys):
    """A new user's try: the table was 230 characters wide (each row led by the whole form) and its columns
    (dU rev, at limit, ...) were explained nowhere near it; the banner did not name the --config in use."""
    config = tmp_path / "weak.toml"
    config.write_text("[hydraulics]\nsupply_pressure = 8.0e6\n")
    code, out, err = run_main(["--ctrl", "all", "--scenario", "exp", "--duration", "0.3", "--config", str(config),
                               "--out", str(tmp_path / "run"), "--quiet"], capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].endswith(f", config {config}")
    table = lines[1:lines.index(next(line for line in lines if line.startswith("PID:")))]
    assert max(len(line) for line in table) < 150 and [line.split()[0] for line in table[2::3]] == ["PID", "BSMC", "ABSMC"]
    saved = {n: RunResult.load(tmp_path / "run" / n).label for n in ("pid", "bsmc", "absmc")}
    for name, label in saved.items():  # the form that ran, under the table, by the name the rows use
        assert f"{name.upper() + ':':<7}{label}" in lines
    key = " ".join(lines[lines.index(next(line for line in lines if line.startswith("key: "))):-1])
    for heading in ("RMS>1s", "dU rms", "dU rev", "dTq 1e-4", "at limit"):
        assert heading in key


def test_a_tool_force_is_said_in_the_banner_and_the_report_and_one_after_the_end_is_counted(tmp_path, capsys):
    """A new user's try: a tool force was in neither the banner nor report.md, and one starting after the run's
    end was accepted silently."""
    code, out, err = run_main(["--scenario", "tool_force", "--ctrl", "pid", "--duration", "2.5", "--out",
                               str(tmp_path / "run"), "--quiet", "--report"], capsys)
    assert code == 0, err
    assert out.splitlines()[0].startswith("scenario tool_force, payload 0 N, tool force (30, 30, -100) N from 2 s, "
                                          "duration 2.5 s")
    assert "notice: the run ends" not in err
    report = (tmp_path / "run" / "report.md").read_text()
    assert "- PID (retuned baseline: flow feed-forward, every 10 ms): tool force (30, 30, -100) N from 2 s" in report
    # the reference holds still: no start-up transient to speak of (a new user's try: the stock sentence had said
    # the reference already moves)
    assert "the reference holds still then" in report and "already moves" not in report
    code, out, err = run_main(["--scenario", "tool_force", "--ctrl", "pid", "--duration", "1", "--out",
                               str(tmp_path / "short"), "--quiet"], capsys)
    assert code == 0, err
    assert out.splitlines()[0].startswith("scenario tool_force, payload 0 N, 1 tool wrench after the run's end, "
                                          "not applied, duration 1 s")
    short = RunResult.load(tmp_path / "short")
    assert short.tool_wrenches() == ([], 1) and short.events_after_end() == [2.0]
    at_end = dataclasses.replace(short, time=short.time + 1.0)  # the wrench at the last instant meets no step
    assert at_end.tool_wrenches() == ([], 1) and at_end.events_after_end() == [2.0]
    assert "notice: the run ends at 1 s, before 1 of the scenario's events (the first at 2 s)" in err


def test_payload_changes_after_a_shortened_runs_end_are_not_reported_as_acting(tmp_path, capsys):
    """A new user's try: a 5 s run of a scenario whose payload changes at 6.8 s printed and reported the whole
    schedule, as if the later changes had acted."""
    code, out, err = run_main(["--ctrl", "pid", "--duration", "0.3", "--out", str(tmp_path / "run"), "--quiet",
                               "--report"], capsys)
    assert code == 0, err
    assert out.splitlines()[0].startswith("scenario sim, payload 20 N (4 later changes after the run's end), "
                                          "duration 0.3 s")
    run = RunResult.load(tmp_path / "run")
    assert run.payload_changes() == ([(0.0, 20.0)], 4) and len(run.meta["payload_schedule"]) == 5
    assert "20 N (4 later changes of the schedule after the run's end)" in (tmp_path / "run" / "report.md").read_text()
    whole = dataclasses.replace(run, time=run.time + 19.0)  # a run that reaches every change
    assert whole.payload_changes() == ([tuple(map(float, p)) for p in run.meta["payload_schedule"]], 0)
