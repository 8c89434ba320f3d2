"""Ablation studies (hydromj.studies.ablation, scripts/ablation.py): file checks, runs, the table, the command line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj.studies.ablation import ablation_markdown, load_ablation, run_ablation, table_written_here
from hydromj.cli.ablation import main
from hydromj.params import ConfigError

ROOT = Path(__file__).resolve().parent.parent
SMALL = '''
name = "small"
duration = 3.0
rates = [0.01]
cases = [["exp", 20]]

[variants."BSMC + integral"]
controller = "bsmc"

[variants.BSMC]
controller = "bsmc"
gains = { lam_i = 0.0, ki_valve = 0.0 }
'''


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("abl") / "small.toml"
    path.write_text(SMALL)
    study = load_ablation(path)
    return path, study, run_ablation(study)


def test_the_shipped_study_loads():
    study = load_ablation(ROOT / "examples" / "ablation.toml")
    assert len(study.variants) == 10 and study.rates == (0.01, 1e-4)
    assert ("sim", -1.0) in study.cases and ("exp", 40.0) in study.cases
    # a variant that turns the torque-loop network off turns its constant node off with it
    for v in study.variants:
        if v.gains.get("gamma_w2") == 0.0:
            assert v.gains.get("gamma_constant2") == 0.0, v.name


@pytest.mark.parametrize("text, match", [
    ('name = "x"\n', "no \\[variants"),
    ('[variants.a]\ngains = {}\n', "needs controller"),
    ('[variants.a]\ncontroller = "nope"\n', "unknown controller"),
    ('cases = [["moon", 0]]\n[variants.a]\ncontroller = "pid"\n', "each case"),
    ('duration = 0.5\n[variants.a]\ncontroller = "pid"\n', "duration above 1 s"),
    ('colour = 1\n[variants.a]\ncontroller = "pid"\n', "unknown key 'colour'"),
    # issue 20 items 7-8: tracebacks, or accepted where run.py refuses
    ('variants = 5\n', "variants must be tables"),
    ('rates = ["a"]\n[variants.a]\ncontroller = "pid"\n', "rates must be a list"),
    ('rates = 0.01\n[variants.a]\ncontroller = "pid"\n', "rates must be a list"),
    ('rates = [1.0]\n[variants.a]\ncontroller = "pid"\n', "rates must be a list"),
    ('duration = "x"\n[variants.a]\ncontroller = "pid"\n', "duration above 1 s"),
    ('duration = 1e9\n[variants.a]\ncontroller = "pid"\n', "at most 3600 s"),
    ('cases = 5\n[variants.a]\ncontroller = "pid"\n', "cases must be a list"),
    ('cases = [["exp", 1e6]]\n[variants.a]\ncontroller = "pid"\n', "each case"),
    ('[variants.a]\ncontroller = 5\n', "needs controller"),
    ('[variants.a]\ncontroller = "pid"\ngains = {kp = nan}\n', "gain 'kp' must be finite"),
    ('[variants.a]\ncontroller = "pid"\ngains = {kp = true}\n', "gain 'kp' must be a number"),
    ('[variants.a]\ncontroller = "pid"\ngains = {u_max = -1.0}\n', "'u_max' must be positive"),
    ('[variants.a]\ncontroller = "pid"\ngains = 5\n', "must be a table"),
    ('[variants.a]\ncontroller = "pid"\ngains = {kq = 1.0}\n', "unknown parameter 'kq'"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        load_ablation(path)
    assert "\n" not in str(info.value)


def test_rows_measure_each_variant_and_the_integral_matters(small):
    _, study, rows = small
    assert [(r["variant"], r["scenario"], r["payload"]) for r in rows] == [
        ("BSMC + integral", "exp", 20.0), ("BSMC", "exp", 20.0)]
    with_i, without = (np.asarray(r["rms_error_after_1s_deg"]) for r in rows)
    assert all(r["status"] == "ok" for r in rows)
    # without its integral action BSMC leaves the steady flow disturbances uncorrected: the leakage a held load
    # drives on joints 1-2 (0.0032/0.0064 against 0.00025/0.00031 deg in these 3 s), and on joint 3 what the
    # leak estimators do not supply (0.023 against 0.013)
    assert np.all(without[:2] > 3.0 * with_i[:2]) and without[2] > 1.5 * with_i[2]


def test_the_table_names_every_variant_with_its_ratio(small):
    _, study, rows = small
    text = ablation_markdown(study, rows)
    assert "**Control every 10 ms**" in text and "| variant | exp 20 N | ratio max / min |" in text
    line = next(l for l in text.splitlines() if l.startswith("| BSMC |"))
    ratio_max = float(line.split("|")[-2].split("/")[0])
    rms = np.asarray(rows[1]["rms_error_after_1s_deg"]) / np.asarray(rows[0]["rms_error_after_1s_deg"])
    assert ratio_max == pytest.approx(rms.max(), abs=0.01)
    assert next(l for l in text.splitlines() if l.startswith("| BSMC + integral |")).endswith("1.00 / 1.00 |")


def test_command_line_writes_the_table_and_refuses_bad_input(small, tmp_path, capsys):
    path, _, _ = small
    out = tmp_path / "table.md"
    assert main([str(path), "--out", str(out), "--quiet", "--duration", "2"]) == 0
    assert out.read_text().startswith("Ablation `small`: 2 s runs")
    assert "| BSMC |" in capsys.readouterr().out
    assert not list(tmp_path.glob(".*partial"))
    assert main([str(path), "--out", str(tmp_path / "missing" / "t.md")]) == 2
    assert main([str(path), "--duration", "0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("ablation.py: error:") for line in err)
    assert not (tmp_path / "missing").exists()


def test_out_replaces_its_own_table_and_nothing_else(small, tmp_path, capsys):
    """--out replaces a table ablation.py wrote (docs/ablation.md is one) and refuses, before running, a file it
    did not write or a folder: nothing a user wrote is overwritten."""
    path, _, _ = small
    assert table_written_here(ROOT / "docs" / "ablation.md")
    notes = tmp_path / "notes.md"
    notes.write_text("my notes\n")
    assert main([str(path), "--out", str(notes), "--quiet", "--duration", "2"]) == 2
    assert notes.read_text() == "my notes\n"
    assert main([str(path), "--out", str(tmp_path), "--quiet", "--duration", "2"]) == 2
    err = capsys.readouterr()
    assert err.out == "" and len(err.err.strip().splitlines()) == 2
    assert "was not written by ablation.py" in err.err and "is a folder" in err.err
    table = tmp_path / "table.md"
    assert main([str(path), "--out", str(table), "--quiet", "--duration", "2"]) == 0
    table.write_text(table.read_text().replace("| BSMC |", "| edited |"))
    assert main([str(path), "--out", str(table), "--quiet", "--duration", "2"]) == 0  # its own table: replaced
    assert "| BSMC |" in table.read_text() and sorted(f.name for f in tmp_path.iterdir()) == ["notes.md", "table.md"]


def test_script_is_one_line_and_exit_2_on_a_missing_file(tmp_path):
    proc = subprocess.run([sys.executable, "scripts/ablation.py", str(tmp_path / "none.toml")], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "not found" in proc.stderr and proc.stdout == ""


def test_a_user_controller_raising_in_its_constructor_is_one_line(tmp_path):
    """Issue 20 item 7: an ablation variant naming a user controller whose __init__ raises (anything, not only
    ValueError/TypeError) is one line naming the variant's controller, through run.py's check."""
    user = tmp_path / "broken.py"
    user.write_text("from hydromj.controllers import Controller\n\n"
                    "class Broken(Controller):\n    name = 'broken'\n"
                    "    def __init__(self, *a, **k):\n        raise RuntimeError('no valve today')\n")
    path = tmp_path / "bad.toml"
    path.write_text(f'[variants.a]\ncontroller = "{user}:Broken"\n')
    with pytest.raises(ConfigError, match="no valve today") as info:
        load_ablation(path)
    assert "\n" not in str(info.value)
