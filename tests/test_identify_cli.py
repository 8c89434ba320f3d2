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
    (["--params", "friction.coulomb", "--figure", "v.png"], "give --validate"),  # nothing to plot: said, not skipped
])
def test_bad_options_are_one_line_exit_2(log_csv, tmp_path, capsys, extra, needle):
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
