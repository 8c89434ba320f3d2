"""The benchmark: its scorecard numbers on responses known by construction, and the command line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import lsim

from hydromj.studies import benchmark as B
from hydromj.studies.run import read_results

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "scripts" / "benchmark.py"
DT = 0.01


def _fake_run(scenario, position_of):
    """A result-like object whose joints respond to the scenario's reference as ``position_of(t, ref)``."""
    t = np.arange(0, scenario.duration + 1e-9, DT)
    ref = scenario.reference(t[:, None]).position
    q = position_of(t, ref)
    nan3 = [math.nan] * 3
    metrics = {"command_increment_rms_V": nan3, "command_reversal_fraction": nan3,
               "peak_command_after_1s_V": [1.0, 1.0, 1.0], "rms_error_after_1s_deg": nan3,
               "max_error_after_1s_deg": nan3}
    return SimpleNamespace(time=t, position=q, reference=ref, metrics=lambda: metrics)


def test_step_metrics_of_a_first_order_joint():
    """Joints that follow the raw steps as first-order lags (tau = 0.1 s): rise 0.1 ln 9, settling 0.1 ln 50."""
    sc = B.suite_scenario("step")
    tau = 0.1
    ref = sc.reference

    def first_order(t, _):
        q = np.empty((len(t), 3))
        for j in range(3):
            s = np.maximum(t - ref.time[j], 0.0)
            q[:, j] = ref.initial[j] + (ref.final[j] - ref.initial[j]) * (1 - np.exp(-s / tau))
        return q

    row = B.case_metrics("step", sc, _fake_run(sc, first_order), 10.0)
    for j in (1, 2, 3):
        assert row[f"rise_time_s_j{j}"] == pytest.approx(tau * math.log(9), abs=DT)
        assert row[f"settling_time_s_j{j}"] == pytest.approx(tau * math.log(50), abs=DT)
        assert row[f"overshoot_pct_j{j}"] == 0.0
    assert row["valve_ok"] is True


def test_chirp_metrics_of_a_first_order_joint():
    """A first-order lag on the suite's chirp: bandwidth 1/(2 pi tau), lag atan(2 pi tau) at 1 Hz."""
    sc = B.suite_scenario("chirp")
    taus = (0.02, 0.05, 0.1)

    def lag(t, r):
        return np.stack([r[0, j] + lsim(([1.0], [tau, 1.0]), r[:, j] - r[0, j], t)[1]
                         for j, tau in enumerate(taus)], axis=1)

    row = B.case_metrics("frequency", sc, _fake_run(sc, lag), 10.0)
    for j, tau in enumerate(taus, start=1):
        assert row[f"bandwidth_hz_j{j}"] == pytest.approx(1 / (2 * math.pi * tau), rel=0.06)
        assert row[f"phase_lag_1hz_deg_j{j}"] == pytest.approx(math.degrees(math.atan(2 * math.pi * tau)), abs=1.0)


def test_the_disturbance_case_on_the_plant_recovers():
    case = B.benchmark_cases(["bsmc"], B.PlantConfig(), ["tool_force"])[0]
    row = B.run_benchmark_case(case)
    assert row["status"] == "ok" and row["loop"] == "compiled"
    assert row["peak_deviation_deg_j3"] > 0.01 and 0 < row["recovery_time_s_j3"] < 3.0


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_command_line_writes_the_scorecard_and_resumes(tmp_path):
    out = tmp_path / "bench"
    p = _run("--ctrl", "pid,examples/my_controller.py:MyController", "--cases", "step,tool_force", "--serial",
             "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    assert "## Steps of 3 deg" in p.stdout and "my_controller (every 10 ms)" in p.stdout  # the form that ran
    for name in ("scorecard.md", "scorecard.png", "results.parquet", "results.csv", "benchmark.json"):
        assert (out / name).is_file()
    rows = read_results(out)
    assert len(rows) == 4 and {r["case"] for r in rows} == {"step", "tool_force"}
    assert {r["payload_schedule"] for r in rows} == {"[[0.0, 0.0]]"}     # the case's own loads, recorded
    again = _run("--ctrl", "pid,examples/my_controller.py:MyController", "--cases", "step,tool_force",
                 "--serial", "--out", str(out))
    assert again.returncode == 0 and "4 already done; 0 to run" in again.stderr


@pytest.mark.parametrize("args, needle", [
    (["--ctrl", "lqr"], "lqr"),
    (["--cases", "moonwalk"], "unknown case 'moonwalk'"),
    (["--ctrl-dt", "-1"], "positive"),
    (["--config", "/nonexistent.toml"], "not found"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, needle):
    out = tmp_path / "bench"
    p = _run(*args, "--out", str(out))
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and needle in p.stderr
    assert not out.exists()


def test_a_foreign_out_folder_is_refused(tmp_path):
    (tmp_path / "mine.txt").write_text("keep")
    p = _run("--out", str(tmp_path))
    assert p.returncode == 2 and "not a benchmark" in p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["mine.txt"]


def test_a_folder_with_a_users_own_benchmark_json_is_refused(tmp_path):
    """The benchmark's folder rule is run.py's (a manifest listing every file), not one file's name: a
    user's folder that happens to hold a benchmark.json (and a scorecard.md) is left alone."""
    (tmp_path / "benchmark.json").write_text("{}")
    (tmp_path / "scorecard.md").write_text("my own notes")
    p = _run("--out", str(tmp_path))
    assert p.returncode == 2 and "not a benchmark" in p.stderr
    assert (tmp_path / "scorecard.md").read_text() == "my own notes"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["benchmark.json", "scorecard.md"]


@pytest.mark.parametrize("cases", [("exp",), ("exp", "sim")])
def test_every_scorecard_row_has_its_headers_cells(cases):
    """A table's rows carry the case cell exactly where its header has a case column (with one tracking case
    the rows had dropped it while the header kept it, so every number sat a column off)."""
    from hydromj.studies.scorecard import scorecard_markdown

    metrics = ("rms_error_after_1s_deg", "max_error_after_1s_deg", "command_increment_rms_V",
               "command_reversal_fraction", "peak_command_after_1s_V")
    rows = [{"controller": "bsmc", "case": case, "status": "ok", "label": "BSMC",
             **{f"{m}_j{j}": 0.1 * j for m in metrics for j in (1, 2, 3)}} for case in cases]
    card = scorecard_markdown(rows, 0.01, 10.0)
    assert "- `exp`: Section 4.2, 20 N" in card                    # the cases say what they run (their loads)
    tables = [line for line in card.splitlines() if line.startswith("|")]
    header = None
    for line in tables:
        if line.startswith("|---"):
            continue
        if header is None or line.startswith("| case |") or line.startswith("| controller |"):
            header = line
            continue
        assert line.count("|") == header.count("|"), (header, line)
        assert line.startswith("| exp |") or line.startswith("| sim |") or not header.startswith("| case |")


def test_an_overshoot_below_the_tables_resolution_is_said_as_such():
    """A new user's try: the scorecard printed a filtered step's asymptotic overshoot as 2.01e-11 %."""
    from hydromj.studies.scorecard import scorecard_markdown

    row = {"controller": "bsmc", "case": "step", "status": "ok", "label": "BSMC",
           "overshoot_pct_j1": 2.01e-11, "overshoot_pct_j2": 0.0, "overshoot_pct_j3": 1.8,
           **{f"{m}_j{j}": 0.2 for m in ("rise_time_s", "settling_time_s", "command_increment_rms_V",
                                          "command_reversal_fraction", "peak_command_after_1s_V") for j in (1, 2, 3)}}
    card = scorecard_markdown([row], 0.01, 10.0)
    assert "| BSMC | 0.2/0.2/0.2 | <0.01/0/1.8 | 0.2/0.2/0.2 |" in card
    place = {**row, "case": "pick_place", "final_error_deg_j1": 8.08e-16, "final_error_deg_j2": 5.1e-10,
             "final_error_deg_j3": 2.42e-05, **{f"settling_after_arrival_s_j{j}": 0.0 for j in (1, 2, 3)}}
    assert "| BSMC | <1e-06/<1e-06/2.42e-05 | 0/0/0 |" in scorecard_markdown([place], 0.01, 10.0)
