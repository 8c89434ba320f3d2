"""The scripts interrupted or failing mid-run: Ctrl-C, SIGTERM and SIGINT, a fatal MuJoCo error, a second
run on the same folder; and the run folder's ownership: a run replaces only a run, never a user's file,
and is never left empty, stale or half-written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydromj.cli import run as cli
from hydromj.sim.simulator import RunResult
from script_helpers import ROOT, assert_nothing_written, script, stderr_lines


def test_ctrl_c_during_the_run_is_one_line_exit_130_nothing_half_written(inputs):
    folder, before = inputs
    proc = script("run.py", "--ctrl", "ctrls.py:Interrupt", "--duration", "0.2", "--out", "run", "--quiet",
                  cwd=folder)
    lines = stderr_lines(proc)
    assert proc.returncode == 130 and len(lines) == 1 and "interrupted" in lines[0], proc.stderr
    assert_nothing_written(folder, before)


def test_ctrl_c_keeps_the_controllers_runs_that_finished(tmp_path, capsys, monkeypatch):
    real = cli.simulate

    def interrupted_at_absmc(controller, *args, **kwargs):
        if controller.name == "absmc":
            raise KeyboardInterrupt
        return real(controller, *args, **kwargs)

    real_save = RunResult.save

    def interrupted_while_saving_bsmc(self, folder):
        if self.controller == "bsmc":
            (Path(folder) / "series.npz").parent.mkdir(parents=True)
            (Path(folder) / "series.npz").write_text("half")
            raise KeyboardInterrupt
        return real_save(self, folder)

    monkeypatch.setattr(cli, "simulate", interrupted_at_absmc)
    out = tmp_path / "all"
    try:
        code = cli.main(["--ctrl", "all", "--duration", "0.1", "--out", str(out), "--quiet"])
    except KeyboardInterrupt:
        pytest.fail("Ctrl-C escaped run.py's main as a traceback")
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130 and len(err) == 1 and "kept the finished runs (pid, bsmc)" in err[0]
    assert sorted(p.name for p in out.iterdir()) == [".hydromj-manifest.json", "bsmc", "pid", "summary.json"]
    assert set(json.loads((out / "summary.json").read_text())) == {"pid", "bsmc"}
    assert RunResult.load(out / "bsmc").controller == "bsmc"
    assert [p.name for p in tmp_path.iterdir()] == ["all"]  # no staging folder left
    # interrupted while saving the second run: the first is kept, not the half-saved second
    monkeypatch.setattr(RunResult, "save", interrupted_while_saving_bsmc)
    assert cli.main(["--ctrl", "all", "--duration", "0.1", "--out", str(out), "--quiet"]) == 130
    assert "kept the finished runs (pid)" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [".hydromj-manifest.json", "pid", "summary.json"]


def test_a_run_replaces_an_earlier_run_folder_whole(tmp_path, capsys):
    out = tmp_path / "X"  # as left by an earlier `--ctrl all` run
    assert cli.main(["--ctrl", "all", "--duration", "0.1", "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [".hydromj-manifest.json", "absmc", "bsmc", "pid", "summary.json"]
    capsys.readouterr()
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(out), "--quiet"]) == 0
    # issue 20 item 13: said, not silent, and --quiet silences progress, not what happens to files
    assert f"replacing the earlier run in {out}" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [".hydromj-manifest.json", "metrics.json", "series.npz"]
    assert [p.name for p in tmp_path.iterdir()] == ["X"]
    from hydromj.outputs.report import find_runs

    assert find_runs([out]) == [out]  # report.py X tabulates this run alone


@pytest.mark.parametrize("beside", ["metrics.json", "summary.json"])
def test_a_folder_with_a_run_file_name_beside_a_users_file_is_refused_untouched(tmp_path, capsys, beside):
    """Issue 20 item 1: one file named like a run's made the whole folder replaceable (thesis.tex lost)."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / beside).write_text("{}")
    (out / "thesis.tex").write_text("years of work")
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds files that are not a run" in err[0]
    assert sorted(p.name for p in out.iterdir()) == [beside, "thesis.tex"]
    assert (out / "thesis.tex").read_text() == "years of work" and [p.name for p in tmp_path.iterdir()] == ["mine"]


def test_a_run_folder_with_a_users_file_added_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(out), "--quiet"]) == 2
    assert "(notes.txt)" in capsys.readouterr().err and (out / "notes.txt").read_text() == "mine"


def test_a_symlinked_out_is_refused_and_the_link_kept(tmp_path, capsys):
    """Issue 20 item 4: the link was replaced by a real folder."""
    target = tmp_path / "target"
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(target), "--quiet"]) == 0
    (tmp_path / "link").symlink_to(target)
    capsys.readouterr()
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(tmp_path / "link"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a symbolic link" in err[0] and (tmp_path / "link").is_symlink()
    assert "symbolic link" in cli.build_parser().format_help()


@pytest.mark.parametrize("out, needle", [("x" * 300, "longer than 255 bytes"), ("X/new/..", "'..' after a folder")])
def test_impossible_out_paths_are_one_line(tmp_path, capsys, out, needle):
    """Issue 20 item 7: tracebacks."""
    (tmp_path / "X").mkdir()
    (tmp_path / "X" / "thesis.tex").write_text("x")
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(tmp_path / out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X"] and os.listdir(tmp_path / "X") == ["thesis.tex"]


def _start_long_run(folder: Path, *extra: str) -> subprocess.Popen:
    """run.py at 10 ms for 3600 s (minutes of wall time), returned once its run folder is staged."""
    import time

    proc = subprocess.Popen([sys.executable, str(ROOT / "scripts" / "run.py"), "--ctrl", "pid", "--duration", "3600",
                             "--out", "run", "--quiet", *extra], cwd=folder, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300  # a loaded machine takes long to import and compile
    while not any(p.name.startswith(".run.partial-") for p in folder.iterdir()):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"run.py did not start: {proc.communicate()}")
        time.sleep(0.05)
    return proc


def test_sigterm_mid_run_is_one_line_exit_143_nothing_written(tmp_path):
    """Issue 20 item 5: SIGTERM left the staging folder for good and said nothing."""
    import signal

    proc = _start_long_run(tmp_path)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 143 and lines == ["run.py: terminated; nothing saved"], err
    assert os.listdir(tmp_path) == []


def test_sigterm_while_the_staging_folder_is_made_leaves_nothing(tmp_path, capsys, monkeypatch):
    """A SIGTERM that lands inside Staging(), after its folder exists (the window a loaded CI machine hit: the
    folder stayed and the line said only "terminated"), is held until the run can discard the folder."""
    import signal

    from hydromj.sim import run_folder

    real = run_folder._mark

    def mark_then_terminate(folder):
        real(folder)
        os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(run_folder, "_mark", mark_then_terminate)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", "run", "--quiet"]) == 143
    assert capsys.readouterr().err.strip().splitlines() == ["run.py: terminated; nothing saved"]
    assert os.listdir(tmp_path) == []


def test_a_second_run_py_writing_the_same_out_is_refused(tmp_path):
    """Issue 20 item 6: the last of two runs silently replaced the first."""
    first = _start_long_run(tmp_path)
    try:
        second = script("run.py", "--ctrl", "pid", "--duration", "0.1", "--out", "run", "--quiet", cwd=tmp_path,
                        timeout=300)
    finally:
        first.kill()
        first.communicate()
    lines = stderr_lines(second)
    assert second.returncode == 2 and len(lines) == 1, second.stderr
    assert f"another run.py (pid {first.pid}) is writing run" in lines[0]
    # the killed first run left its staging folder and lock file: the next run removes the folder (it can
    # prove it is its own and stale: the marker names a dead process of this machine), and takes the lock
    assert any(p.name.startswith(".run.partial-") for p in tmp_path.iterdir())
    third = script("run.py", "--ctrl", "pid", "--duration", "0.1", "--out", "run", "--quiet", cwd=tmp_path,
                   timeout=300)
    assert third.returncode == 0, third.stderr
    assert os.listdir(tmp_path) == ["run"]


def small_arena_model(folder: Path) -> Path | None:
    """scene.xml with the smallest <size memory> that holds the arm at its start, if that is too small
    for joints 1 and 2 at their limits (two more constraint rows): then a run into the limits overflows."""
    import re
    import shutil

    import mujoco

    from hydromj.physics.plant import ModelError, Plant

    xml = (ROOT / "models" / "hydro3dof.xml").read_text()
    shutil.copy(ROOT / "models" / "scene.xml", folder / "scene.xml")
    for memory in range(2000, 8001, 100):
        (folder / "hydro3dof.xml").write_text(re.sub(r"<size ", f'<size memory="{memory}" ', xml, count=1))
        try:
            plant = Plant(model_path=folder / "scene.xml", engine="python")
        except ModelError:
            continue
        plant.set_joint_state([1.55, -1.55, 0.8], within_range=False)  # against the stops
        try:
            mujoco.mj_forward(plant.model, plant.data)
        except mujoco.FatalError:
            return folder / "scene.xml"
        return None
    return None


@pytest.mark.parametrize("engine, where", [("native", "in the compiled loop at t = "), ("python", "after t = ")])
def test_a_fatal_mujoco_error_mid_run_is_one_line_exit_2_nothing_written(tmp_path, engine, where):
    """MuJoCo's default for a fatal error is to print, write MUJOCO_LOG.TXT here and exit; inside the
    compiled loop it cannot be raised as an exception either."""
    model_dir = tmp_path / "model"
    model_dir.mkdir()
    model = small_arena_model(model_dir)
    if model is None:
        pytest.skip("no <size memory> holds the start but not the joint limits for this model")
    work = tmp_path / "work"
    work.mkdir()
    (work / "into_limits.toml").write_text("[controller.pid]\nkp = [-200.0, -200.0, 15.0]\nki = [0.0, 0.0, 8.0]\n")
    proc = script("run.py", "--ctrl", "pid", "--scenario", "exp", "--model", str(model), "--config", "into_limits.toml",
                  "--duration", "2", "--engine", engine, "--out", "run", "--quiet", cwd=work)
    lines = stderr_lines(proc)
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert "MuJoCo failed " + where in lines[0] and "increase <size memory" in lines[0]
    assert os.listdir(work) == ["into_limits.toml"]  # no run folder, no staging folder, no MUJOCO_LOG.TXT


def test_a_real_sigint_mid_run_is_one_line_exit_130_nothing_written(tmp_path):
    """The signal itself, sent once the run folder is staged. Robust on a loaded machine: the run lasts
    minutes (it cannot finish first), the waits are generous, and run.py remembers the signal, so one
    that lands in a C callback (which swallows the exception) still stops the run at the next report."""
    import signal

    proc = _start_long_run(tmp_path)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == 130 and lines == ["run.py: interrupted; nothing saved"], err
    assert os.listdir(tmp_path) == []


def test_sigterm_during_the_commit_says_the_run_was_saved(tmp_path, capsys, monkeypatch):
    """A SIGTERM inside the commit's held section is raised once the run is in place: the line says the run
    is saved there (it said "terminated" alone), and the folder is the whole run."""
    import signal

    from hydromj.sim import run_folder

    real = run_folder.os.replace
    sent = []

    def replace_then_terminate(src, dst):
        if not sent and os.path.basename(dst) == "run":  # the commit's move, not a file saved into the run
            sent.append(True)
            os.kill(os.getpid(), signal.SIGTERM)
        real(src, dst)

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(run_folder.os, "replace", replace_then_terminate)
    assert cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", "run", "--quiet"]) == 143
    monkeypatch.undo()
    assert sent
    assert capsys.readouterr().err.strip().splitlines() == [
        "run.py: terminated; the runs are saved in run, no outputs were made"]
    assert os.listdir(tmp_path) == ["run"]
    assert RunResult.load(tmp_path / "run").status == "ok"
