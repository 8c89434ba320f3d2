"""The report builds from saved runs alone: figures in the paper's manner and report.md, in the CLI's order."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydromj.cli import report as report_cli
from hydromj.outputs import figures, report, style
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import RunResult

import matplotlib  # noqa: E402,F401


def synthetic(controller: str, lag: float, desired: bool, duration: float = 2.0) -> RunResult:
    ref = get_scenario("sim").reference
    t = np.arange(int(round(duration / 0.01)) + 1) * 0.01
    q_d = np.array([ref(x).position for x in t])
    q = np.array([ref(max(x - lag, 0.0)).position for x in t])
    tau = np.sin(t)[:, None] * np.array([10.0, 20.0, 5.0])
    z = np.zeros_like(q)
    signals = {"torque_desired": tau * 1.1, "w1_norm": np.abs(q)} if desired else {"integral": q - q_d}
    return RunResult(controller, "sim", time=t, reference=q_d, reference_velocity=z, position=q, velocity=z,
                     head_pressure=z + 5e6, rod_pressure=z + 4e6, actuator_force=tau, torque=tau,
                     command=np.cos(t)[:, None] * np.array([1.0, 2.0, 3.0]), payload=np.full(len(t), 20.0),
                     signals=signals, meta={"ctrl_dt": 0.01, "payload_schedule": [[0.0, 20.0]]})


@pytest.fixture()
def saved(tmp_path):
    """A --ctrl all style folder (controller subfolders + summary.json) and one single run elsewhere."""
    all_dir = tmp_path / "all"
    runs = {"pid": synthetic("pid", 0.3, False), "absmc": synthetic("absmc", 0.05, True)}
    for name, r in runs.items():
        r.save(all_dir / name)
    (all_dir / "summary.json").write_text(json.dumps({n: {"status": "ok"} for n in runs}))
    single = synthetic("bsmc", 0.1, True).save(tmp_path / "single")
    return all_dir, single, runs


def test_finds_run_folders_recursively(saved):
    all_dir, single, _ = saved
    found = report.find_runs([all_dir, single, all_dir / "pid"])
    assert [f.name for f in found] == ["absmc", "pid", "single"]
    with pytest.raises(FileNotFoundError):
        report.find_runs([all_dir / "missing"])


def test_report_from_saved_runs_alone(saved, tmp_path, monkeypatch):
    all_dir, single, runs = saved
    import hydromj.sim.simulator as sim

    def no_simulation(*a, **k):
        raise AssertionError("the report must not simulate")

    monkeypatch.setattr(sim, "simulate", no_simulation)
    out = tmp_path / "rep"
    md = report.build_report([all_dir, single], out)
    assert md == out / "report.md"
    text = md.read_text()
    for key in report.FIGURES:
        png = out / f"{key}.png"
        assert png.is_file() and png.stat().st_size > 5000, key
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({key}.png)" in text
    # the headline table: RMS after 1 s per joint, and every metric in JOINT_METRICS order, then the time at the
    # valve limit (left out, although it says whether the valves rather than the controller set the tracking)
    from hydromj.sim.metrics import JOINT_METRICS

    assert report.REPORT_METRICS == (*JOINT_METRICS, "valve_limit_fraction")
    for name, r in runs.items():
        m = r.metrics()
        assert f"| {name.upper()} | ok | " + " | ".join(f"{v:.3g}" for v in m["rms_error_after_1s_deg"]) + " |" in text
        row = " | ".join(report._num(m[k][0], 4) for k in report.REPORT_METRICS)
        assert f"| {name.upper()} | 1 | " + row + " |" in text
    heads = [report.METRIC_LABELS[k] for k in report.REPORT_METRICS]
    assert all(text.index(a) < text.index(b) for a, b in zip(heads, heads[1:]))
    assert "start-up transient" in text and text.index("after the first 1 s") < text.index("## All metrics")
    assert "| BSMC |" in text
    # one sentence per figure, between its heading and its image
    for key in report.FIGURES:
        block = text.split(f"({key}.png)")[0].rsplit("### ", 1)[1]
        sentence = block.split("\n\n")[1]
        assert sentence.endswith(".") and sentence.count(". ") == 0 and len(sentence) > 30, (key, sentence)


def test_runs_in_the_clis_order_whatever_the_folders(tmp_path):
    """Folders sort absmc, bsmc, pid; the report lists and draws pid, bsmc, absmc (hydromj.outputs.style)."""
    for name, lag in (("absmc", 0.02), ("bsmc", 0.03), ("pid", 0.3)):
        synthetic(name, lag, name != "pid").save(tmp_path / "all" / name)
    text = report.build_report([tmp_path / "all"], tmp_path / "out").read_text()
    runs_table = text.split("## Runs")[1].split("##")[0]
    order = [ln.split("|")[1].strip() for ln in runs_table.splitlines() if ln.startswith("| ") and "controller" not in ln]
    assert order == ["PID", "BSMC", "ABSMC"]
    headline = text.split("## Tracking after")[1].split("##")[0]
    assert [ln.split("|")[1].strip() for ln in headline.splitlines() if ln.startswith("| ") and "status" not in ln] \
        == ["PID", "BSMC", "ABSMC"]


def test_formats_and_dpi_from_the_command_line(saved, tmp_path):
    all_dir, _, _ = saved
    assert report_cli.main([str(all_dir), "--out", str(tmp_path / "svg"), "--format", "svg"]) == 0
    assert (tmp_path / "svg" / "joint_errors.svg").read_bytes()[:5] == b"<?xml"
    assert "(joint_errors.svg)" in (tmp_path / "svg" / "report.md").read_text()
    assert report_cli.main([str(all_dir), "--out", str(tmp_path / "lo"), "--dpi", "40"]) == 0
    import matplotlib.image as mpimg

    h, w = mpimg.imread(tmp_path / "lo" / "joint_errors.png").shape[:2]
    assert (w, h) == (8.0 * 40, 7.5 * 40)  # the figure's size in inches at 40 dots an inch


@pytest.mark.parametrize("dpi", ["5000", "1e6"])
def test_a_dpi_beyond_print_quality_is_one_line(saved, tmp_path, capsys, dpi):
    """Issue 20 items 7-8: 1e6 was a traceback, 5000 accepted (100-megapixel figures)."""
    all_dir, _, _ = saved
    assert report_cli.main([str(all_dir), "--out", str(tmp_path / "hi"), "--dpi", dpi]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at most 1200" in err[0] and not (tmp_path / "hi").exists()


@pytest.mark.parametrize("metrics", ['{"controller": "pid", "scenario": "exp", "status": "ok", "message": "", '
                                     '"meta": {}}', '{"controller": 5}', "[]"])
def test_a_malformed_saved_run_is_one_line(saved, tmp_path, capsys, metrics):
    all_dir, _, _ = saved
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metrics.json").write_text(metrics)
    np.savez(bad / "series.npz", time=np.zeros(3))
    assert report_cli.main([str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("report.py: error: ") and "bad" in err[0]


def test_without_desired_torque_there_is_no_torque_error_figure(saved, tmp_path):
    all_dir, _, _ = saved
    md = report.build_report([all_dir / "pid"], tmp_path / "pid_only")
    assert not (tmp_path / "pid_only" / "torque_errors.png").exists()
    assert "torque_desired" in md.read_text()


def test_script_entry_point(saved, capsys):
    all_dir, _, _ = saved
    assert report_cli.main([str(all_dir)]) == 0
    assert (all_dir / "report.md").is_file()
    assert report_cli.main([str(all_dir / "nothing_here")]) == 2


def test_run_py_outputs_after_the_run(tmp_path, capsys):
    """scripts/run.py --rerun --video --report writes run.rrd, run.mp4 and report.md into the run folder."""
    from hydromj.cli.run import main

    out = tmp_path / "run"
    code = main(["--ctrl", "pid", "--duration", "0.3", "--quiet", "--out", str(out), "--rerun", "--video",
                 "--width", "96", "--height", "64", "--fps", "10", "--report"])
    assert code == 0, capsys.readouterr().err
    for name in ("run.rrd", "run.mp4", "report.md", "joint_errors.png"):
        assert (out / name).is_file(), name
    from hydromj.sim.run_folder import out_folder_problem

    assert out_folder_problem(out) == ""  # the outputs joined the run's manifest: a later run may replace it
    assert main(["--ctrl", "pid", "--duration", "0.1", "--out", str(tmp_path / "x"), "--video",
                 "--camera", "nope"]) == 2
    assert "unknown camera" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_after_1s_figure_leaves_out_the_runs_that_dwarf_the_others(tmp_path):
    runs = [synthetic("pid", 0.5, False), synthetic("bsmc", 0.01, True), synthetic("absmc", 0.012, True)]
    assert figures.dwarfing_runs(runs) == [0]  # the PID-like run is 50 times the best
    fig = figures.plot_joint_errors_after_1s(runs, ["pid", "bsmc", "absmc"], style.colors_for(["pid", "bsmc", "absmc"]))
    assert [ln.get_label() for ln in fig.axes[0].get_lines()] == ["BSMC", "ABSMC"]
    figures._pyplot().close(fig)
    # comparable runs only: every run is drawn
    assert figures.dwarfing_runs(runs[1:]) == []
    fig = figures.plot_joint_errors_after_1s(runs[1:], ["bsmc", "absmc"], ["g", "r"])
    assert len(fig.axes[0].get_lines()) == 2
    figures._pyplot().close(fig)


def test_a_run_shorter_than_a_second_among_longer_ones(tmp_path):
    for name, lag, d in (("pid", 0.3, 2.0), ("bsmc", 0.02, 0.5), ("absmc", 0.01, 2.0)):
        synthetic(name, lag, name != "pid", duration=d).save(tmp_path / "mix" / name)
    text = report.build_report([tmp_path / "mix"], tmp_path / "out").read_text()
    assert "| BSMC | ok | n/a | n/a | n/a |" in text
    assert (tmp_path / "out" / "joint_errors_after_1s.png").is_file()


def test_runs_not_run_alike_say_what_differs(tmp_path):
    """Issue 20 item 16: a 5 s / 0.1 ms / scheduled run overlaid with a 20 s / 10 ms / 20 N run, one legend."""
    a = synthetic("pid", 0.3, False, duration=5.0)
    b = synthetic("bsmc", 0.1, True)
    a.meta.update(ctrl_dt=1e-4, duration=5.0, payload_schedule=[[0.0, 20.0], [4.0, 40.0]])
    b.meta.update(ctrl_dt=0.01, duration=20.0, payload_schedule=[[0.0, 20.0]])
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    assert report.run_differences([a, b]) == ["duration", "control period", "payload"]
    labels = report.label_runs([tmp_path / "a", tmp_path / "b"], [a, b])
    assert labels == ["pid (5 s, 0.1 ms, schedule 20/40 N)", "bsmc (20 s, 10 ms, 20 N)"]
    md = report.build_report([tmp_path / "a", tmp_path / "b"], tmp_path / "rep").read_text()
    assert "not run alike" in md and "duration, control period, payload" in md
    alike = synthetic("absmc", 0.1, True)
    alike.meta.update(b.meta)
    assert report.run_differences([b, alike]) == []
    # a label that says its rate does not say it twice (a new user's try: "..., every 10 ms) (10 ms)")
    a.meta["label"], b.meta["label"] = "PID (retuned, every 0.1 ms)", "BSMC (sampled-data, every 10 ms)"
    assert report.label_runs([tmp_path / "a", tmp_path / "b"], [a, b]) == [
        "PID (retuned, every 0.1 ms) (5 s, schedule 20/40 N)", "BSMC (sampled-data, every 10 ms) (20 s, 20 N)"]
    b.meta["duration"], b.meta["payload_schedule"] = 5.0, a.meta["payload_schedule"]
    b.time = a.time
    assert report.label_runs([tmp_path / "a", tmp_path / "b"], [a, b]) == [
        "PID (retuned, every 0.1 ms)", "BSMC (sampled-data, every 10 ms)"]


def test_the_torque_error_sentence_explains_an_open_force_loop():
    """Issue 20 item 16: the desired-vs-actual torque gap of a form that leaves the force loop open is
    explained where the figure is described; a form that closes it gets no such sentence."""
    open_run = synthetic("bsmc", 0.1, True)
    open_run.meta["label"] = "BSMC (sampled-data: force loop open, every 10 ms)"
    closed_run = synthetic("bsmc", 0.1, True)
    closed_run.meta["label"] = "BSMC (paper form, Table 2, continuous)"
    said = report.describe_figure("torque_errors", [open_run], [open_run.label])
    assert "force loop open" in said and "by design" in said
    assert "by design" not in report.describe_figure("torque_errors", [closed_run], [closed_run.label])


def test_report_into_a_users_folder_replaces_nothing_it_did_not_write(saved, tmp_path, capsys):
    """`--out` at a folder of the user's holding a report.md of their own: one line, exit 2, the file
    untouched; an earlier report of report.py's own in that folder is replaced as before."""
    all_dir, _, _ = saved
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "report.md").write_text("my thesis notes\n")
    assert report_cli.main([str(all_dir), "--out", str(mine)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not written by report.py" in err[0]
    assert sorted(p.name for p in mine.iterdir()) == ["report.md"]
    assert (mine / "report.md").read_text() == "my thesis notes\n"
    ours = tmp_path / "ours"
    assert report_cli.main([str(all_dir), "--out", str(ours)]) == 0
    assert report_cli.main([str(all_dir), "--out", str(ours)]) == 0  # its own earlier report: replaced


def test_the_error_caption_gives_each_joints_unit_as_the_figure_draws_it():
    """The caption said "in °" from the largest error of all joints while the figure drew joints 1-2 in m°
    (an engineer's read of a report: a factor of 1000 misread)."""
    run = synthetic("bsmc", 0.0, True)
    run.position[:, 2] += np.radians(0.3)  # joint 3 off by 0.3°, joints 1-2 on the reference
    run.position[:, :2] += np.radians(0.002)
    said = report.describe_figure("joint_errors_after_1s", [run], ["BSMC"])
    fig = figures.plot_joint_errors_after_1s([run], ["BSMC"], style.colors_for(["bsmc"]))
    drawn = [ax.get_ylabel().split("[")[1].rstrip("]") for ax in fig.axes]
    figures._pyplot().close(fig)
    assert drawn == ["m°", "m°", "°"] and "joints 1/2/3 in m°/m°/°" in said


def test_the_torque_error_rms_is_over_the_span_the_figure_scales_to():
    """The figure's y scale is the values after the first second; its caption's RMS was over the whole run,
    start-up included, and did not say so."""
    run = synthetic("bsmc", 0.1, True)
    run.signals["torque_desired"][run.time < 1.0] += 50.0  # a start-up gap
    said = report.describe_figure("torque_errors", [run], ["BSMC"])
    late = run.time >= 1.0
    rms = np.sqrt(np.mean((run.signals["torque_desired"] - run.torque)[late] ** 2, axis=0))
    assert "RMS after the first 1 s" in said and report._per_joint(rms, "N m") in said
    short = synthetic("bsmc", 0.1, True, duration=0.5)
    assert "RMS over the whole run" in report.describe_figure("torque_errors", [short], ["BSMC"])


def test_the_metrics_table_gives_the_time_each_valve_sat_at_its_limit():
    run = synthetic("pid", 0.1, False)
    run.meta["config"] = {"hydraulics": {"valve_limit": 1.5}}  # commands cos(t) x (1, 2, 3) V
    at_limit = np.mean(np.abs(run.command) >= 1.5, axis=0)
    assert at_limit[0] == 0.0 and 0.0 < at_limit[1] < at_limit[2] < 1.0
    table = report.metrics_table(["PID"], [run])
    rows = [line for line in table.splitlines() if line.startswith("| PID |") or line.startswith("|  |")]
    assert table.splitlines()[0].rstrip(" |").endswith("at the valve limit [fraction of control instants]")
    assert [float(r.rstrip(" |").rsplit("|", 1)[1]) for r in rows] == pytest.approx(at_limit, abs=5e-5)


def test_a_studys_folder_is_told_where_its_summary_is(tmp_path, capsys):
    """A new user's try: report.py on a sweep's folder said only that it held no run folder."""
    from hydromj.studies import RESULTS_CSV, SUMMARY_MD

    study = tmp_path / "sw"
    study.mkdir()
    (study / RESULTS_CSV).write_text("controller,status\npid,ok\n")
    before = sorted(p.name for p in study.iterdir())
    assert report_cli.main([str(study)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"is a study's folder: sweep.py wrote its {SUMMARY_MD}" in err[0], err
    assert sorted(p.name for p in study.iterdir()) == before
    (study / RESULTS_CSV).unlink()
    assert report_cli.main([str(study)]) == 2
    assert "a study's folder" not in capsys.readouterr().err
