"""Studies (scripts/sweep.py): determinism serial / cluster / alone, resume after a kill, bad input, failed runs."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from hydromj import studies as S  # noqa: E402
from hydromj.params import ConfigError, PlantConfig  # noqa: E402

SWEEP = ROOT / "scripts" / "sweep.py"

SMALL = """
name = "small"
controllers = ["pid"]
scenario = "exp"
duration = 1.0
ctrl_dt = 0.01
seed = 7

[grid]
"payload.newtons" = [0, 20]
leakage_scale = [1, 5]
"""


def _study(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _canon(rows):
    """Rows without timing/placement, as exact text: float equality bit for bit (NaN included)."""
    return [json.dumps(S.deterministic_part(r), sort_keys=True, allow_nan=True) for r in rows]


def test_plan_is_stable_and_keys_resolve(tmp_path):
    study = S.load_study(_study(tmp_path, SMALL))
    cases = S.plan(study)
    assert len(cases) == 4
    again = S.plan(S.load_study(_study(tmp_path, SMALL, "copy.toml")))
    assert [(c.case_id, c.seed) for c in cases] == [(c.case_id, c.seed) for c in again]
    assert len({c.case_id for c in cases}) == 4 and len({c.seed for c in cases}) == 4
    for c in cases:  # the seed comes from the study seed and the case's plant side, nothing else
        assert c.seed == S.case_seed(7, S.plant_key(c.inputs()))
    base = PlantConfig().hydraulics.leakage_coeff
    by_point = {(c.point["payload.newtons"], c.point["leakage_scale"]): c for c in cases}
    assert by_point[(0, 5)].config["hydraulics"]["leakage_coeff"] == [5 * v for v in base]
    assert by_point[(0, 1)].payload_schedule == [[0.0, 0.0]]  # 0 N is 0 N, not the scenario's schedule
    assert by_point[(20, 1)].config["payload"]["newtons"] == 20.0
    # a different study seed changes every case id and seed
    other = S.plan(S.load_study(_study(tmp_path, SMALL.replace("seed = 7", "seed = 8"), "s8.toml")))
    assert not {c.case_id for c in other} & {c.case_id for c in cases}


def test_controllers_of_one_point_share_its_seed_common_random_numbers(tmp_path):
    # two controllers at each of two points: the seed is the point's, whichever controller runs it
    text = SMALL.replace('controllers = ["pid"]', 'controllers = ["pid", "bsmc"]').replace(
        'leakage_scale = [1, 5]', 'leakage_scale = [1]')
    cases = S.plan(S.load_study(_study(tmp_path, text)))
    assert len(cases) == 4 and len({c.case_id for c in cases}) == 4
    seeds = {}
    for c in cases:
        seeds.setdefault(c.point["payload.newtons"], set()).add(c.seed)
    assert all(len(v) == 1 for v in seeds.values()) and len(set.union(*seeds.values())) == 2


def test_montecarlo_samples_are_seeded_and_prefix_stable(tmp_path):
    text = """
    controllers = ["pid"]
    duration = 1.0
    [montecarlo]
    n = {n}
    seed = 3
    "hydraulics.bulk_modulus" = {{ uniform = [0.8e9, 1.5e9] }}
    "friction.viscous" = {{ normal = [4.0, 1.0], clip = [0.0, 10.0] }}
    "leakage.enabled" = {{ choice = [true, false] }}
    "controller.pid.kp" = {{ uniform = [40.0, 80.0] }}
    """
    five = S.plan(S.load_study(_study(tmp_path, text.format(n=5), "a.toml")))
    eight = S.plan(S.load_study(_study(tmp_path, text.format(n=8), "b.toml")))
    assert [c.case_id for c in eight[:5]] == [c.case_id for c in five]
    c = five[0]
    assert c.config["hydraulics"]["bulk_modulus"] == c.point["hydraulics.bulk_modulus"]
    assert 0.8e9 <= c.point["hydraulics.bulk_modulus"] <= 1.5e9
    assert c.config["friction"]["viscous"] == [c.point["friction.viscous"]] * 3  # scalar broadcast
    assert c.gains["kp"] == [c.point["controller.pid.kp"]] * 3


def test_cluster_rows_equal_serial_rows(tmp_path):
    """A small study on a local two-worker cluster (loopback only) gets exactly the rows a serial run gets."""
    from dask.distributed import Client, LocalCluster

    study = S.load_study(_study(tmp_path, SMALL))
    cases = S.plan(study)
    serial_out, cluster_out = tmp_path / "serial", tmp_path / "cluster"
    S.run_cases(cases, serial_out, serial=True)
    serial = S.merge_results(serial_out, cases)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        S.run_cases(list(reversed(cases)), cluster_out, client=client)  # another order, other processes
    on_cluster = S.merge_results(cluster_out, cases)
    assert len(serial) == len(on_cluster) == 4
    assert all(r["status"] == "ok" for r in serial + on_cluster), [r["message"] for r in serial + on_cluster]
    assert _canon(serial) == _canon(on_cluster)
    assert _canon(S.read_results(serial_out)) == _canon(S.read_results(cluster_out))  # through Parquet too
    assert {r["worker"] for r in on_cluster}.isdisjoint({r["worker"] for r in serial})
    alone = S.run_case(cases[2])  # run alone, in this process
    assert _canon([alone]) == _canon([serial[2]])


def test_an_interrupt_while_the_results_are_written_leaves_a_study_that_resumes(tmp_path, monkeypatch, capsys):
    """A new user's try: Ctrl-C after every case had run, while the results were merged and plotted, left
    results and a summary the folder's manifest did not list, and the rerun refused the folder as not a study."""
    from hydromj.cli import sweep as sweep_cli

    path = _study(tmp_path, SMALL.replace("duration = 1.0", "duration = 0.2"))
    out = tmp_path / "out"

    def interrupted(*args, **kwargs):
        (out / S.SUMMARY_PNG).write_bytes(b"\x89PNG cut short")
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_cli.S, "plot_summary", interrupted)
    assert sweep_cli.main([str(path), "--out", str(out), "--serial", "--quiet"]) == 130
    assert "interrupted while writing the results" in capsys.readouterr().err
    assert (out / S.RESULTS_CSV).is_file() and (out / S.SUMMARY_MD).is_file()
    monkeypatch.undo()
    assert sweep_cli.main([str(path), "--out", str(out), "--serial", "--quiet"]) == 0, capsys.readouterr().err
    assert "4 already done, 0 to run" in capsys.readouterr().err
    assert (out / S.SUMMARY_PNG).read_bytes().startswith(b"\x89PNG\r\n")  # written whole this time


def test_kill_midway_then_resume_runs_each_case_once(tmp_path):
    text = SMALL.replace('"payload.newtons" = [0, 20]', '"payload.newtons" = [0, 10, 20, 30, 40]')
    path = _study(tmp_path, text)
    out = tmp_path / "out"
    cases = S.plan(S.load_study(path))
    assert len(cases) == 10
    # --keep-stale: a code edit between the runs (another session at work) must not rerun cases here
    cmd = [sys.executable, str(SWEEP), str(path), "--out", str(out), "--serial", "--quiet", "--no-plot",
           "--keep-stale"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    folder = out / S.CASES_DIR
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(folder.glob("*.json"))) < 3:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in folder.glob("*.json")}
    assert 3 <= len(before) < len(cases), "the study must be killed midway"
    (folder / ".deadbeef.json.123.tmp").write_text('{"case_id": "dead')  # a write cut short
    time.sleep(0.05)

    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(before)} already done, {len(cases) - len(before)} to run" in resumed.stderr
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in folder.glob("*.json")}
    assert sorted(after) == sorted(f"{c.case_id}.json" for c in cases)
    for name, stamp in before.items():  # the finished ones were not run again
        assert after[name] == stamp
    rows = S.read_results(out)
    assert [r["case_id"] for r in rows] == [c.case_id for c in cases]  # each once, in plan order
    assert all(r["status"] == "ok" for r in rows)
    # a third run has nothing left to do
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and f"{len(cases)} already done, 0 to run" in again.stderr
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in folder.glob("*.json")} == after


@pytest.mark.parametrize("text, expected", [
    ("controllers = [\"pid\"\n", "not valid TOML"),
    ("controllers = [\"pid\"]\n[grid]\n\"hydraulics.bulk_modul\" = [1e9]\n", "unknown key 'hydraulics.bulk_modul'"),
    ("controllers = [\"pid\"]\n[grid]\n\"payload.newtons\" = [0, -5]\n", "must not be negative"),
    ("controllers = [\"pidd\"]\n", "unknown controller 'pidd'"),
    ("controllers = [\"pid\"]\nduraton = 3\n", "unknown key 'duraton'"),
    ("controllers = [\"pid\"]\n[grid]\n\"controller.pid.kq\" = [1.0]\n", "unknown parameter 'kq'"),
    ("controllers = [\"pid\"]\n[montecarlo]\nn = 4\nleakage_scale = { uniform = [2, 1] }\n", "lo <= hi"),
    # issue 20 item 3: a name is a name, not a path (it wrote outside renders/studies, or into it)
    ("name = \"../../../o/x\"\ncontrollers = [\"pid\"]\n", "a name, not a path"),
    ("name = \"\"\ncontrollers = [\"pid\"]\n", "expected a non-empty name"),
    ("name = \"..\"\ncontrollers = [\"pid\"]\n", "may not start with '.'"),
    ("name = 5\ncontrollers = [\"pid\"]\n", "expected a non-empty name"),
    # issue 20 item 8: what run.py refuses
    ("controllers = [\"pid\"]\n[controller.pid]\nkp = nan\n", "gain 'kp' must be finite"),
    ("controllers = [\"pid\"]\n[controller.pid]\nkp = true\n", "gain 'kp' must be a number"),
    ("controllers = [\"pid\"]\n[controller.pidd]\nkp = 1.0\n", "[controller.pidd]: unknown controller"),
    ("controllers = [\"pid\"]\n[grid]\n\"payload.newtons\" = [0, 1e6]\n", "200 N"),
    ("controllers = [\"pid\"]\n[grid]\n\"controller.pid.kp\" = [nan]\n", "must be finite"),
    ("controllers = [\"pid\"]\n[montecarlo]\nn = 100000000\nleakage_scale = { uniform = [1, 2] }\n",
     "at most 100000 samples"),
])
def test_bad_study_file_is_one_line_exit_2_nothing_written(tmp_path, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(SWEEP), str(path), "--out", str(out), "--serial"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("sweep.py: error: ")
    assert expected in proc.stderr
    assert proc.stdout == ""
    assert not out.exists()


@pytest.mark.parametrize("mine", [["notes.txt", "results.csv"], ["summary.md"]])
def test_sweep_out_holding_other_files_is_refused_untouched(tmp_path, mine):
    """Issue 20 item 2: summary.md, results.csv, results.parquet and study.toml were overwritten in any folder."""
    path = _study(tmp_path, SMALL)
    out = tmp_path / "out"
    out.mkdir()
    for name in mine:
        (out / name).write_text("mine")
    proc = subprocess.run([sys.executable, str(SWEEP), str(path), "--out", str(out), "--serial", "--quiet"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "holds files that are not a study written by sweep.py" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(mine)
    assert all((out / name).read_text() == "mine" for name in mine)


def test_sweep_out_refuses_a_run_folder_and_a_run_refuses_a_study_folder(tmp_path, capsys):
    from hydromj.cli import run as run_cli

    run_dir = tmp_path / "run"
    assert run_cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(run_dir), "--quiet"]) == 0
    path = _study(tmp_path, SMALL.replace("duration = 1.0", "duration = 0.1").replace("[0, 20]", "[0]")
                  .replace("[1, 5]", "[1]"))
    proc = subprocess.run([sys.executable, str(SWEEP), str(path), "--out", str(run_dir), "--serial", "--quiet"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "not a study" in proc.stderr
    study_dir = tmp_path / "study"
    proc = subprocess.run([sys.executable, str(SWEEP), str(path), "--out", str(study_dir), "--serial", "--quiet",
                           "--no-plot"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    capsys.readouterr()
    assert run_cli.main(["--ctrl", "pid", "--duration", "0.1", "--out", str(study_dir), "--quiet"]) == 2
    assert "holds files that are not a run" in capsys.readouterr().err


def test_diverged_and_failed_runs_are_rows(tmp_path):
    path = _study(tmp_path, """
    controllers = ["pid"]
    duration = 1.0
    [grid]
    "controller.pid.kp" = [60.0, 30000.0]  # 30000: diverges within 0.1 s whatever the payload
    [montecarlo]
    n = 3
    seed = 0
    "payload.newtons" = { normal = [0.0, 30.0] }
    """)
    study = S.load_study(path)
    cases = S.plan(study)
    out = tmp_path / "out"
    S.run_cases(cases, out, serial=True)
    rows = S.merge_results(out, cases)
    assert len(rows) == len(cases) == 6
    by = {}
    for r in rows:
        by.setdefault(r["status"], []).append(r)
    assert by.get("diverged"), rows
    assert all(r["controller.pid.kp"] == 30000.0 and "beyond" in r["message"] for r in by["diverged"])
    assert by.get("error"), "a negative payload draw is recorded, not dropped"
    assert all(r["message"].startswith("invalid sample: payload.newtons") for r in by["error"])
    md = S.summary_markdown(study, rows)
    assert "diverged" in md and "error" in md
    S.plot_summary(study, rows, out / S.SUMMARY_PNG)
    assert (out / S.SUMMARY_PNG).stat().st_size > 1000


def test_resume_reruns_cases_finished_by_other_code(tmp_path):
    study = S.load_study(_study(tmp_path, SMALL))
    cases = S.plan(study)[:2]
    out = tmp_path / "out"
    S.run_cases(cases, out, serial=True)
    assert S.pending(cases, out) == ([], 2, 0)
    path = out / S.CASES_DIR / f"{cases[0].case_id}.json"
    row = json.loads(path.read_text())
    assert row["code"] == S.code_fingerprint()
    row["code"] = "0" * 12  # as if an older checkout had computed it
    path.write_text(json.dumps(row))
    todo, done, stale = S.pending(cases, out)
    assert [c.case_id for c in todo] == [cases[0].case_id] and (done, stale) == (1, 1)
    assert S.pending(cases, out, keep_stale=True) == ([], 2, 0)
    # --retry-errors reruns a case recorded as an error
    row.update(code=S.code_fingerprint(), status="error", message="RuntimeError: boom")
    path.write_text(json.dumps(row))
    assert S.pending(cases, out)[1] == 2
    assert [c.case_id for c in S.pending(cases, out, retry_errors=True)[0]] == [cases[0].case_id]


@pytest.mark.parametrize("name, cells", [("robustness-mismatch", 9), ("robustness-plant", 16)])
def test_the_mismatch_study_files_plan_their_cells(name, cells):
    """The studies of docs/results.md's mismatch tables: every cell for each of the three controllers, and
    the weaker pump reaching the plant while the nominal model keeps the full supply."""
    study = S.load_study(ROOT / "examples" / f"{name}.toml")
    cases = S.plan(study)
    assert len(cases) == 3 * cells
    if name == "robustness-plant":
        from hydromj.controllers.nominal import NominalModel
        from hydromj.params import config_from_dict

        (weak,) = [c for c in cases if c.controller == "pid" and c.point == {
            "payload.newtons": 20, "scale.hydraulics.supply_pressure": 0.8, "mismatch.supply_pressure_scale": 1.25,
            "scale.friction.viscous": 1.0, "scale.friction.coulomb": 1.0}]
        cfg = config_from_dict(weak.config)
        full = PlantConfig().hydraulics.supply_pressure
        assert cfg.hydraulics.supply_pressure == pytest.approx(0.8 * full)
        assert NominalModel.from_config(cfg).hydraulics.supply_pressure == pytest.approx(full)


def test_a_study_refuses_the_durations_the_simulator_refuses(tmp_path):
    """One rule for one input: 7200 s is refused by run.py and simulate, so by a study too (every case
    would have failed)."""
    from hydromj.params import ConfigError

    with pytest.raises(ConfigError, match="at most 3600 s"):
        S.study_from_dict({"controllers": ["pid"], "duration": 7200.0})


def test_a_scale_past_a_plausible_range_is_refused_as_the_scale_the_user_gave():
    """The plausibility rule asks whether a value is in another unit; a study's user gave a factor, and is told
    which key made which value."""
    from hydromj.params import ConfigError

    with pytest.raises(ConfigError) as caught:
        S.study_from_dict({"controllers": ["pid"], "duration": 0.5, "grid": {"leakage_scale": [1, 1000]}})
    message = str(caught.value)
    assert message.startswith("leakage_scale = 1000 makes hydraulics.leakage_coeff 2e-07/1.5e-07/1.5e-08, outside 0 "
                              "to 1e-07"), message
    assert "another unit" not in message
    with pytest.raises(ConfigError, match=r"^scale.hydraulics.supply_pressure = -1 makes hydraulics.supply_pressure "
                                          r"-1e\+07: must be positive"):
        S.study_from_dict({"controllers": ["pid"], "duration": 0.5,
                           "grid": {"scale.hydraulics.supply_pressure": [1, -1]}})
    with pytest.raises(ConfigError, match=r"^scale.hydraulics.bulk_modulus = 0.001 makes hydraulics.bulk_modulus "
                                          r"1.25e\+06, outside 1e\+07 to 1e\+11, .*: use a larger scale$"):
        S.study_from_dict({"controllers": ["pid"], "duration": 0.5,
                           "grid": {"scale.hydraulics.bulk_modulus": [1, 0.001]}})
    with pytest.raises(ConfigError, match=r"^hydraulics.leakage_coeff = 1e-09, leakage_scale = 200 makes "
                                          r"hydraulics.leakage_coeff 2e-07/2e-07/2e-07, .*smaller scale$"):
        S.study_from_dict({"controllers": ["pid"], "duration": 0.5,
                           "grid": {"hydraulics.leakage_coeff": [1e-9], "leakage_scale": [1, 200]}})
    with pytest.raises(ConfigError, match=r"^hydraulics.leakage_coeff: 0.001 is outside .*another unit\?$"):
        S.study_from_dict({"controllers": ["pid"], "duration": 0.5,  # the value set is wrong, not the scale
                           "grid": {"hydraulics.leakage_coeff": [1e-3], "leakage_scale": [1]}})
    S.study_from_dict({"controllers": ["pid"], "duration": 0.5, "grid": {"leakage_scale": [0, 10, 400]}})


def test_a_scenario_file_with_an_upper_case_suffix_runs(tmp_path):
    """`HOLD.TOML` was recognised as a file when loaded and then looked up as a scenario name per case."""
    import shutil

    shutil.copyfile(ROOT / "examples" / "scenarios" / "pick_and_place.toml", tmp_path / "HOLD.TOML")
    study = S.study_from_dict({"controllers": ["pid"], "scenario": "HOLD.TOML", "duration": 1.0}, base_dir=tmp_path)
    (case,) = S.plan(study)
    assert S.run_case(case)["status"] == "ok"


USER_CONTROLLER = """
import numpy as np
from hydromj.controllers import Controller


class PDG(Controller):
    name = "pdg"
    PRESETS = {"default": {"kp": [10.0, 10.0, 10.0]}}

    def step(self, t, reference, measurements):
        return self.params["kp"] * (reference.position - measurements.joint_positions)


class Unnamed(Controller):
    def step(self, t, reference, measurements):
        return np.zeros(3)
"""


def test_a_user_controllers_gains_reach_its_cases_from_every_table_a_user_would_write(tmp_path, monkeypatch):
    """A study ignored a user controller's [controller.<name>] gains from its config file (the cases ran on the
    preset's, silently), refused the same table in the study file, could not sweep its gains, and read its file
    from wherever sweep.py ran (a user's workflow try). Its table name is its class's ``name``, as in run.py."""
    (tmp_path / "pdg.py").write_text(USER_CONTROLLER)
    (tmp_path / "rig.toml").write_text("[controller.pdg]\nkp = [40.0, 40.0, 100.0]\n")
    path = _study(tmp_path, """
        controllers = ["bsmc", "pdg.py:PDG"]
        scenario = "exp"
        duration = 0.5
        config = "rig.toml"

        [grid]
        "controller.pdg.kp" = [20.0, 30.0]
        """)
    monkeypatch.chdir(ROOT)  # not the study's folder: the controller file is found beside the study all the same
    study = S.load_study(path)
    user = study.controllers[1]
    assert user == f"{(tmp_path / 'pdg.py').resolve()}:PDG" and S.table_name(user) == "pdg"
    cases = [c for c in S.plan(study) if c.controller == user]
    assert [c.gains["kp"] for c in cases] == [[20.0] * 3, [30.0] * 3]  # the grid's, broadcast
    assert all(c.gains == {} for c in S.plan(study) if c.controller == "bsmc")
    config_only = S.load_study(_study(tmp_path, """
        controllers = ["pdg.py:PDG"]
        duration = 0.5
        config = "rig.toml"
        """, "config_only.toml"))
    (case,) = S.plan(config_only)
    assert case.gains == {"kp": [40.0, 40.0, 100.0]}
    row = S.run_case(case)
    assert row["status"] == "ok" and "gains changed: kp" in row["label"]
    inline = S.load_study(_study(tmp_path, """
        controllers = ["pdg.py:PDG"]
        duration = 0.5
        [controller.pdg]
        kp = 5.0
        """, "inline.toml"))
    assert S.plan(inline)[0].gains == {"kp": 5.0}
    with pytest.raises(ConfigError, match=r"controller 'nosuch' is not in the study's controllers \(pdg\)"):
        S.study_from_dict({"controllers": ["pdg.py:PDG"], "duration": 0.5,
                           "grid": {"controller.nosuch.kp": [1.0]}}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"\[controller.other\]: unknown controller \(choose from: pid, bsmc, "
                                            r"absmc, pdg\)"):
        S.study_from_dict({"controllers": ["pdg.py:PDG"], "duration": 0.5, "controller": {"other": {"kp": 1}}},
                          base_dir=tmp_path)


def test_a_user_controller_without_a_name_is_named_after_its_class(tmp_path):
    """Two unnamed user controllers had both read "controller" in tables, folders and studies."""
    from hydromj.controllers import controller_class

    (tmp_path / "pdg.py").write_text(USER_CONTROLLER)
    assert controller_class(f"{tmp_path / 'pdg.py'}:Unnamed").name == "Unnamed"
    with pytest.raises(ConfigError, match="two share the table name 'pdg'"):
        (tmp_path / "pdg2.py").write_text(USER_CONTROLLER)
        S.study_from_dict({"controllers": ["pdg.py:PDG", "pdg2.py:PDG"], "duration": 0.5}, base_dir=tmp_path)


def test_a_study_whose_reference_leaves_a_joints_range_is_refused_when_read(tmp_path):
    """simulate refuses such a reference; a study ran every case into that refusal, one error row each."""
    import numpy as np

    t = np.arange(0, 3.0001, 0.01)
    rows = "\n".join(f"{x:.2f},0,{20 + 150 * np.sin(np.pi * x / 3):.6f},40" for x in t)
    (tmp_path / "swing.csv").write_text("time,q1_deg,q2_deg,q3_deg\n" + rows + "\n")
    with pytest.raises(ConfigError, match="scenario: the reference leaves joint 2's range"):
        S.study_from_dict({"controllers": ["pid"], "scenario": "swing.csv", "duration": 2.0}, base_dir=tmp_path)
    S.study_from_dict({"controllers": ["pid"], "scenario": "swing.csv", "duration": 0.4}, base_dir=tmp_path)


def test_the_seeds_study_gives_each_draw_its_own_noise_and_both_controllers_the_same():
    """docs/results.md's 1.05x comparison over noise draws: 8 encoder cells x 12 draws, one seed per draw shared
    by BSMC and ABSMC (common random numbers), and the README's sensors in every draw."""
    study = S.load_study(ROOT / "examples" / "robustness-fidelity-seeds.toml")
    cases = S.plan(study)
    assert len(cases) == 8 * 12 * 2
    seeds = {}
    for case in cases:
        cell = tuple(sorted(case.point.items()))
        seeds.setdefault((cell, case.sample), set()).add(case.seed)
        assert case.config["sensors"]["encoder_resolution"] == 0.0015
        assert case.config["sensors"]["pressure_noise"] == 1.0e4
    assert all(len(s) == 1 for s in seeds.values())  # both controllers of a draw meet the same noise
    assert len({s for v in seeds.values() for s in v}) == 8 * 12  # every draw of every cell its own
