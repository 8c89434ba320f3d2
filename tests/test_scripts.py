"""The scripts as a user runs them: bad input is one line on stderr, exit 2 and nothing written;
Ctrl-C is one line and exit 130; a run folder is never left empty, stale or half-written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj.cli import run as cli
from hydromj.sim.simulator import RunResult
from script_helpers import ROOT, assert_nothing_written, script, stderr_lines

# (arguments, the message); the first of each kind runs run.py as a subprocess, its variants (IN_PROCESS)
# call cli.main in this process, which is the same code without the interpreter's start-up.
RUN_BAD_INPUT = [
    (["--duration", "1e9"], "at most 3600 s"),                       # was a 26-line _ArrayMemoryError
    (["--duration", "1e5"], "at most 3600 s"),                       # ran silently for hours
    (["--duration", "1e-9"], "at least 10 control periods"),         # one sample reported as 'ok'
    (["--ctrl-dt", "30"], "at most 0.05 s"),                         # longer than the run
    (["--ctrl-dt", "1.0", "--duration", "5"], "at most 0.05 s"),    # 'ok' with 60-87 deg of error
    (["--payload", "1e308"], "at most 200 N"),                       # ran, wrote MUJOCO_LOG.TXT, tabulated nan
    (["--payload-schedule", "0:0,5:1e308"], "200 N limit"),
    (["--config", "nan_gain.toml", "--ctrl", "bsmc"], "gain 'k2' must be finite"),
    (["--payload-schedule", ""], "empty"),                           # meant the scenario's schedule
    (["--payload-schedule", "0:0,0:20"], "given twice"),
    (["--payload-schedule", "5:20,0:0"], "out of order"),
    (["--camera", "top"], "only apply with --video"),                # was ignored silently
    (["--video", "--fps", "1e6"], "at most 120"),                    # started rendering 500,001 frames
    (["--rerun-connect", "not-an-addr"], "not a viewer address"),   # took 21-27 s and coloured log lines
    (["--config", "a_folder"], "is a folder"),                       # said "config file not found"
    (["--config", "/dev/null"], "not a regular file"),
    (["--model", "bad.xml"], "Line number=3: XMLElement name=body"),  # MuJoCo's second line was dropped
    (["--out", "not_a_run"], "holds files that are not a run"),
]
IN_PROCESS = [
    (["--duration", "0.05"], "at least 10 control periods"),
    (["--config", "slow.toml"], "at most 0.05 s"),
    (["--config", "cm2.toml", "--ctrl", "bsmc"], "head_area: 15 is outside 1e-07 to 1, the plausible range in m^2"),
    (["--config", "gpa.toml", "--ctrl", "bsmc"], "bulk_modulus: 1.25 is outside 1e+07 to 1e+11, the plausible range in Pa"),
    (["--config", "stiff.toml", "--ctrl", "bsmc"], "cannot be integrated at its physics step of 0.0001 s"),  # was a run
    (["--config", "heavy.toml"], "200 N limit"),
    (["--config", "inf_gain.toml", "--ctrl", "pid"], "gain 'kp' must be finite"),
    (["--fps", "60"], "only apply with --video"),
    (["--video", "--camera", "top"], "unknown camera 'top'"),
    (["--rerun-connect", "127.0.0.1:1"], "no Rerun viewer listens at 127.0.0.1:1"),
]


@pytest.mark.parametrize("args, needle", RUN_BAD_INPUT, ids=[" ".join(a) for a, _ in RUN_BAD_INPUT])
def test_run_bad_input_is_one_line_exit_2_nothing_written(inputs, args, needle):
    folder, before = inputs
    if "--out" not in args:
        args = args + ["--out", "run"]
    proc = script("run.py", *args, "--quiet", cwd=folder)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert needle in lines[0] and lines[0].startswith("run.py: error: ")
    assert_nothing_written(folder, before)


@pytest.mark.parametrize("args, needle", IN_PROCESS, ids=[" ".join(a) for a, _ in IN_PROCESS])
def test_run_bad_input_variants_in_process(inputs, args, needle, capsys, monkeypatch):
    folder, before = inputs
    monkeypatch.chdir(folder)
    assert cli.main(args + ["--out", "run", "--quiet"]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("run.py: error: "), lines
    assert_nothing_written(folder, before)


def test_rerun_spawn_without_a_display_says_so_before_running(inputs):
    folder, before = inputs
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = script("run.py", "--rerun-spawn", "--out", "run", "--quiet", cwd=folder, env=env, timeout=20)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and "no display" in lines[0], proc.stderr
    assert_nothing_written(folder, before)


@pytest.mark.parametrize("cls, needle", [
    ("Boom", "ZeroDivisionError: float division by zero (ctrls.py:8)"),  # the user's file and line
    ("Shape", "returned shape (2,)"),
    ("Scalar", "returned shape ()"),
    ("Text", "could not convert string to float"),
])
def test_failing_user_controller_leaves_no_run_folder(inputs, cls, needle):
    """(with issue 20 items 7-8's cases, in process below)"""
    folder, before = inputs
    proc = script("run.py", "--ctrl", f"ctrls.py:{cls}", "--duration", "0.2", "--out", "run", "--quiet", cwd=folder)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
    assert_nothing_written(folder, before)


@pytest.mark.parametrize("ctrl, needle", [
    (":", "expected path/file.py:ClassName"), (":X", "expected path/file.py:ClassName"),
    (".x:Y", "expected path/file.py:ClassName"), ("ctrls.py:", "expected path/file.py:ClassName"),
    ("ctrls.py:InitBoom", "building it raised RuntimeError: no hardware"),
    ("ctrls.py:ResetBoom", "failed in reset(): KeyError"),
    ("ctrls.py:SignalsBoom", "signals() failed at t = 0.0000 s: RuntimeError: no signals"),
    ("ctrls.py:SignalsText", "signals() failed at t = 0.0000 s: ValueError"),
    ("ctrls.py:Exits", "failed at t = 0.0000 s: SystemExit"),  # exit 0 with nothing saved
    ("ctrls.py:NoName", "'name' must be a plain name"),
    ("ctrls.py:BadPresets", "'PRESETS' must map preset names"),
])
def test_bad_controller_specs_and_user_code_are_one_line_exit_2(inputs, ctrl, needle, capsys, monkeypatch):
    """Issue 20 items 7-8: tracebacks, or sys.exit passing straight through."""
    folder, before = inputs
    monkeypatch.chdir(folder)
    assert cli.main(["--ctrl", ctrl, "--duration", "0.2", "--out", "run", "--quiet"]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith("run.py: error: "), lines
    assert_nothing_written(folder, before)


@pytest.mark.parametrize("table, needle", [
    ("[controller.pid]\nkp = true\n", "pid: gain 'kp' must be a number or a list of numbers, got True"),
    ("[controller.pid]\nkp = [1.0, true, 2.0]\n", "gain 'kp' must be a number"),
    ("[controller.pid]\nkp = \"x\"\n", "gain 'kp' must be a number"),
    ("[controller.bsmc]\nu_max = -1.0\n", "gain 'u_max' must be positive"),
    ("[controller.pid]\nfeedforward = [1, 2]\n", "gain 'feedforward'"),
])
def test_gain_tables_are_checked_by_kind_naming_the_key(inputs, table, needle, capsys, monkeypatch):
    """Issue 20 item 8: `true` ran as 1.0, u_max = -1 ran, a wrong type named no key."""
    folder, before = inputs
    monkeypatch.chdir(folder)
    (folder / "gains.toml").write_text(table)
    assert cli.main(["--ctrl", "pid", "--config", "gains.toml", "--duration", "0.2", "--out", "run", "--quiet"]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], lines
    (folder / "gains.toml").unlink()
    assert_nothing_written(folder, before)


def test_inf_is_taken_where_a_preset_uses_it_and_refused_elsewhere(inputs, capsys, monkeypatch):
    """One rule at every door: a gate or bound the presets switch off with inf (ABSMC's learn_accel_max) may be
    switched off so from a config file or the API; a gain no preset makes infinite may not, and NaN never (the
    API had taken both)."""
    from hydromj.controllers import ControllerLoadError, check_controller, make_controller
    from hydromj.controllers.nominal import NominalModel
    from hydromj.params import PlantConfig

    folder, _ = inputs
    monkeypatch.chdir(folder)
    (folder / "gate_off.toml").write_text("[controller.absmc]\nlearn_accel_max = [inf, inf, inf]\n")
    assert cli.main(["--ctrl", "absmc", "--config", "gate_off.toml", "--duration", "0.2", "--out", "run",
                     "--quiet"]) == 0, capsys.readouterr().err
    nominal = NominalModel.from_config(PlantConfig())
    check_controller("absmc", nominal, 0.01, gains={"weight_max2": float("inf")})
    make_controller("absmc", nominal, 0.01, weight_max2=float("inf"))         # the API door: the same rule
    for gains, needle in (({"learn_accel_max": float("nan")}, "must be finite"),
                          ({"gamma_w2": float("inf")}, "inf only where a preset uses it"),
                          ({"kp": [0.0, float("inf"), 0.0]}, "inf only where a preset uses it")):
        name = "pid" if "kp" in gains else "absmc"
        with pytest.raises(ControllerLoadError, match=needle):
            check_controller(name, nominal, 0.01, gains=gains)
        with pytest.raises(ValueError, match=needle):
            make_controller(name, nominal, 0.01, **gains)


def test_compiling_message_on_a_cold_numba_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run.py"), "--ctrl", "pid", "--duration", "0.1",
                             "--out", str(tmp_path / "run")], cwd=tmp_path, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        first = proc.stdout.readline()  # printed before numba starts compiling
    finally:
        proc.kill()
        proc.wait()
    assert first.startswith("compiling (first run only")


def test_no_compiling_message_on_a_warm_cache(tmp_path, capsys):
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(tmp_path / "a"), "--quiet"]) == 0  # warms it
    capsys.readouterr()
    proc = script("run.py", "--ctrl", "pid", "--duration", "0.1", "--out", "b", cwd=tmp_path)
    assert proc.returncode == 0 and "compiling" not in proc.stdout, proc.stdout


def test_help_shows_model_and_the_limits(tmp_path):
    proc = script("run.py", "--help", cwd=tmp_path)
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    assert "--model FILE.xml" in text and "up to 200 N" in text and "at least 10 control periods" in text
    assert "replacing an earlier run's folder" in text


# ------------------------------------------------------------------ sweep.py, endurance.py, report.py

def test_sweep_out_that_cannot_be_made_is_one_line_exit_2(tmp_path):
    proc = script("sweep.py", str(ROOT / "examples" / "robustness.toml"), "--out", "/proc/x", "--serial",
                  "--quiet", cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and "cannot write the study folder /proc/x" in lines[0], \
        proc.stderr
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("args, needle", [(["--duration", "1e9"], "--duration: must be finite and at most 3600 s"),
                                          # the flag is at fault, not the file (it named the file)
                                          (["--duration", "0.01"], "error: --duration: must cover at least 10 control")])
def test_sweep_duration_out_of_bounds_is_one_line_exit_2(tmp_path, args, needle):
    proc = script("sweep.py", str(ROOT / "examples" / "robustness.toml"), *args, "--out", "study", "--serial",
                  "--quiet", cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
    assert os.listdir(tmp_path) == []


def test_endurance_help_gives_the_period_and_minimum_its_check_uses(tmp_path):
    """The help said "period 10 s", so 4 x 10 = 40 s read as enough; the check uses 10.005 s (a new user's try)."""
    text = " ".join(script("endurance.py", "--help", cwd=tmp_path).stdout.split())
    assert "10.005 s" in text and "at least 4 periods (40.03 s)" in text and "period 10 s" not in text


@pytest.mark.parametrize("args, needle", [
    (["--ctrl", "ctrls.py:Boom", "--duration", "50"], "ZeroDivisionError"),  # was a traceback, exit 1
    (["--duration", "40"], "at least 4 periods of 10.005 s (40.03 s), got 40"),  # said the minimum was 40.0 s
    (["--ctrl", "all", "--duration", "10"], "at least 4 periods"),        # 'all' was listed but refused
    (["--ctrl", "pid,bsmc", "--duration", "10"], "at least 4 periods"),   # comma-separated, as run.py's --ctrl
    (["--ctrl", "pid,nosuch"], "unknown controller 'nosuch'"),
    (["--duration", "1e9"], "at most 3600 s"),                            # refused before memory is estimated
])
def test_endurance_bad_input_is_one_line_exit_2(inputs, args, needle):
    folder, before = inputs
    proc = script("endurance.py", *args, "--quiet", cwd=folder)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
    assert_nothing_written(folder, before)


def saved_run(folder: Path) -> Path:
    t = np.arange(11) * 0.01
    z = np.zeros((11, 3))
    RunResult("pid", "exp", time=t, reference=z, reference_velocity=z, position=z, velocity=z, head_pressure=z,
              rod_pressure=z, actuator_force=z, torque=z, command=z, payload=np.zeros(11),
              meta={"ctrl_dt": 0.01}).save(folder)
    return folder


@pytest.mark.parametrize("damage, needle", [
    ("metrics", "metrics.json: not valid JSON"),  # was a bare JSON error without the file
    ("series", "series.npz: corrupt"),             # was an allow_pickle hint
    ("out_file", "exists and is not a folder"),    # was [Errno 17]
    ("no_args", "the following arguments are required: RUN_DIR"),  # was two lines of usage
])
def test_report_bad_input_is_one_line_exit_2(tmp_path, damage, needle):
    run = saved_run(tmp_path / "run")
    args = [str(run)]
    if damage == "metrics":
        (run / "metrics.json").write_text("{not json")
    elif damage == "series":
        (run / "series.npz").write_bytes(b"PK\x03\x04 truncated")
    elif damage == "out_file":
        (tmp_path / "a_file").write_text("x")
        args += ["--out", str(tmp_path / "a_file")]
    else:
        args = []
    before = sorted(p.name for p in run.iterdir())
    proc = script("report.py", *args, cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and needle in lines[0], proc.stderr
    assert "allow_pickle" not in lines[0]
    assert sorted(p.name for p in run.iterdir()) == before


def test_a_lost_run_says_tracking_lost_once(inputs, capsys, monkeypatch):
    """Issue 20 item 10: 'tracking lost: tracking lost:'."""
    folder, _ = inputs
    monkeypatch.chdir(folder)
    assert cli.main(["--ctrl", "ctrls.py:Away", "--duration", "1.5", "--out", "run", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "away: tracking lost: max error after 1 s" in err and "tracking lost: tracking lost" not in err


def test_a_huge_config_value_is_not_echoed_whole(inputs, capsys, monkeypatch):
    """Issue 20 item 10: a 10 MB value came back whole in the one error line."""
    folder, before = inputs
    monkeypatch.chdir(folder)
    (folder / "big.toml").write_text(f'[hydraulics]\nbulk_modulus = "{"x" * 10_000_000}"\n')
    assert cli.main(["--config", "big.toml", "--out", "run", "--quiet"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and len(lines[0]) < 500 and "hydraulics.bulk_modulus: expected a number" in lines[0]
    (folder / "big.toml").unlink()
    assert_nothing_written(folder, before)


def test_a_mujoco_warning_is_divergence_and_writes_no_log_file_here(inputs):
    """Issue 20 items 8 and 10: MuJoCo's 'the simulation is unstable' was an "ok" run, and MuJoCo wrote
    MUJOCO_LOG.TXT into the current folder."""
    folder, before = inputs
    proc = script("run.py", "--ctrl", "ctrls.py:Huge", "--duration", "0.5", "--out", "run", "--quiet", cwd=folder)
    assert proc.returncode == 1, proc.stderr
    assert "huge: diverged: MuJoCo found the simulation unstable (a non-finite or huge actuator force" in proc.stderr
    assert sorted(os.listdir(folder)) == sorted(before + ["run"])  # no MUJOCO_LOG.TXT


def test_a_model_whose_joint_range_excludes_the_start_is_one_line(tmp_path, capsys, monkeypatch):
    """Issue 20 item 7: a traceback from Plant.reset."""
    import shutil

    shutil.copytree(ROOT / "models", tmp_path / "m")
    xml = tmp_path / "m" / "hydro3dof.xml"
    xml.write_text(xml.read_text().replace('name="joint1" axis="0 0 1" range="-1.5 1.5"',
                                           'name="joint1" axis="0 0 1" range="1.0 1.5"'))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["--model", "m/scene.xml", "--duration", "0.5", "--out", "run", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "starts outside the model's joint range" in err[0] and not (tmp_path / "run").exists()


def test_a_run_at_the_valve_limit_says_so_in_the_table_metrics_and_a_notice(tmp_path, capsys):
    """Issue 20 item 14: 10 V valves under `sim` (which needs 21 V) left PID at 13.6 deg with no notice; and
    item 13: the table's peak is the headline's (after 1 s), under one name."""
    (tmp_path / "rig.toml").write_text("[hydraulics]\nvalve_limit = 10.0\n")
    out = tmp_path / "run"
    assert cli.main(["--ctrl", "pid", "--config", str(tmp_path / "rig.toml"), "--duration", "2", "--out", str(out),
                     "--quiet"]) in (0, 1)
    captured = capsys.readouterr()
    assert "peak u>1s [V]" in captured.out and "at limit" in captured.out and "peak u [V]" not in captured.out
    assert "pid: notice: the command sat at the 10 V valve limit" in captured.err
    fraction = json.loads((out / "metrics.json").read_text())["metrics"]["valve_limit_fraction"]
    assert fraction[0] > 0.05 and all(0.0 <= f <= 1.0 for f in fraction)
    r = RunResult.load(out)
    assert fraction == pytest.approx(np.mean(np.abs(r.command) >= 10.0 * (1 - 1e-9), axis=0).tolist())


def test_help_names_the_real_example_the_figures_per_scenario_and_the_payloads():
    """Issue 20 item 15."""
    text = " ".join(cli.build_parser().format_help().split())
    assert "examples/my_controller.py:MyController" in text and (ROOT / "examples" / "my_controller.py").is_file()
    assert "Figs. 4-8 for sim, Figs. 10-14 for exp" in text
    assert "payload 0 N unless --payload" in text and "40/0/30/20 N at 4/8/12/16 s" in text


def test_the_custom_controller_example_tracks_names_its_folder_and_takes_its_table(tmp_path, capsys, monkeypatch):
    """Issue 20 item 14: joint 3 at 11 deg; the folder said MyController where the table said my_controller; and
    its docstring's [controller.my_controller] table was refused as an unknown controller."""
    spec = f"{ROOT / 'examples' / 'my_controller.py'}:MyController"
    monkeypatch.setattr(cli, "RENDERS", tmp_path)
    assert cli.main(["--ctrl", spec, "--duration", "3", "--quiet"]) == 0
    out = tmp_path / "sim_my_controller_sched_10ms"
    assert RunResult.load(out).controller == "my_controller"
    assert RunResult.load(out).metrics()["rms_error_after_1s_deg"][2] < 1.0
    (tmp_path / "gains.toml").write_text("[controller.my_controller]\nkp = [20.0, 20.0, 50.0]\n")
    assert cli.main(["--ctrl", spec, "--duration", "0.5", "--config", str(tmp_path / "gains.toml"),
                     "--out", str(tmp_path / "g"), "--quiet"]) == 0
    (tmp_path / "bad.toml").write_text("[controller.my_controller]\nkp = true\n")
    capsys.readouterr()
    assert cli.main(["--ctrl", spec, "--duration", "0.5", "--config", str(tmp_path / "bad.toml"),
                     "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "gain 'kp' must be a number" in capsys.readouterr().err


def test_bench_bad_input_is_one_line(inputs):
    """Issue 20 item 10: bench.py's usage (checked: one line, exit 2)."""
    folder, before = inputs
    proc = script("bench.py", "--bogus", cwd=folder)
    assert proc.returncode == 2 and stderr_lines(proc) == ["bench.py: error: unrecognized arguments: --bogus"]
    assert_nothing_written(folder, before)


def test_a_reference_that_leaves_a_joints_range_is_refused_before_the_run(tmp_path):
    """Only a start outside the range was caught: a CSV whose joint 2 swung to 170 deg ran and ended 'diverged:
    chamber pressure above the relief limit', naming neither the file nor the cause (a user's try)."""
    t = np.arange(0, 3.0001, 0.01)
    rows = "\n".join(f"{x:.2f},0,{20 + 150 * np.sin(np.pi * x / 3):.6f},40" for x in t)
    (tmp_path / "swing.csv").write_text("time,q1_deg,q2_deg,q3_deg\n" + rows + "\n")
    proc = script("run.py", "--ctrl", "bsmc", "--scenario", "swing.csv", "--duration", "2", "--out", "out", cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "the reference leaves joint 2's range [-1.5, 1.5] rad at t = 0.44 s (q2 = 1.513 rad)" in lines[0]
    assert sorted(os.listdir(tmp_path)) == ["swing.csv"]
    from hydromj import simulate

    with pytest.raises(ValueError, match="the reference leaves joint 2's range"):  # the API's door, the same rule
        simulate("bsmc", str(tmp_path / "swing.csv"), duration=2.0)
    assert simulate("bsmc", str(tmp_path / "swing.csv"), duration=0.4).status == "ok"  # before it leaves


def test_a_model_without_the_arms_joints_is_one_line_exit_2(tmp_path):
    """The start-pose check read the joint ranges before any plant was built: a KeyError traceback."""
    import shutil

    shutil.copy(ROOT / "models" / "scene.xml", tmp_path / "scene.xml")
    xml = (ROOT / "models" / "hydro3dof.xml").read_text()
    (tmp_path / "hydro3dof.xml").write_text(xml.replace('name="joint3"', 'name="elbow"', 1))
    proc = script("run.py", "--ctrl", "pid", "--duration", "1", "--model", "scene.xml", "--out", "out", cwd=tmp_path)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1 and "model lacks a named element the plant needs" in lines[0]
    assert not (tmp_path / "out").exists()
