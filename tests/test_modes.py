"""hydromj.analysis.modes and scripts/modes.py: the coupled modes along the trajectories, the table, the plot."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj import PlantConfig
from hydromj import linearize
from hydromj.analysis import modes as hm
from hydromj.cli import modes as modes_cli
from hydromj.analysis.linearize import LinearModel

ROOT = Path(__file__).resolve().parent.parent


def run_main(args, capsys):
    code = modes_cli.main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("args, needle", [
    (["--scenario", "moon"], "invalid choice"),
    (["--poses", "0"], "from 1 to 1000"),
    (["--poses", "1000000000"], "from 1 to 1000"),          # issue 20 item 8: accepted
    (["--payload", "1e6"], "at most 200 N"),                # issue 20 item 8: run.py's limit
    (["--plot", "/proc/modes.png"], "--plot: cannot write in /proc"),  # issue 20 item 7: found after the survey
    (["--poses", "many"], "whole number"),
    (["--payload", "-5"], "non-negative"),
    (["--payload", "nan"], "non-negative"),
    (["--plot", "--pose", "10,20"], "three"),
    (["--plot", "--pose", "a,b,c"], "three"),
    (["--plot", "--pose", "0,inf,3"], "finite"),
    (["--pose", "0,40,50"], "give --plot too"),
    (["--plot", "--pose", "0,40,200"], "--pose: joint 3 at 200 deg is outside its range [1.719, 177.6] deg"),
    (["--plot", "--pose", "0,400,50"], "--pose: joint 2 at 400 deg is outside its range [-85.94, 85.94] deg"),
    (["--plot", "figure.jpg"], "not a .png"),
    (["--config", "missing.toml"], "missing.toml"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    code, stdout, stderr = run_main(args, capsys)
    assert code == 2 and stdout == ""
    assert stderr.count("\n") == 1 and stderr.startswith("modes.py: error:") and needle in stderr
    assert list(tmp_path.iterdir()) == []


def test_a_plant_its_step_cannot_integrate_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    """A review found a traceback here: the plant's integrability probe raises ModelError at the door."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cm2.toml").write_text("[hydraulics]\nhead_area = [0.5, 0.5, 0.5]\n")  # plausible, too stiff
    before = sorted(p.name for p in tmp_path.iterdir())
    code, stdout, stderr = run_main(["--config", "cm2.toml", "--plot", "m.png"], capsys)
    assert code == 2 and stdout == "" and stderr.count("\n") == 1 and "cannot be integrated" in stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_broken_config_is_one_line_exit_2(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[hydraulics]\nbulk_modulus = -1\n")
    code, _, stderr = run_main(["--config", str(cfg)], capsys)
    assert code == 2 and stderr.count("\n") == 1 and "bulk_modulus" in stderr


def test_survey_is_the_linearisation_at_the_reference_poses():
    cfg = PlantConfig()
    (s,) = hm.survey(cfg, "exp", n_poses=4)
    assert s.payload == 0.0 and s.poses.shape == (4, 3)
    q = s.poses[1]  # a quarter period in: 30 sin(pi/2) on joint 1
    np.testing.assert_allclose(np.degrees(q), [30.0, 20.0, 20.0], atol=1e-9)
    lin = linearize(cfg, q)
    m = lin.modes()
    found = s.frequency_hz[1][np.isfinite(s.frequency_hz[1])]
    np.testing.assert_array_equal(np.sort(found), m.frequency_hz[-found.size:])
    off = linearize(cfg.replace(**{"friction.enabled": False, "leakage.enabled": False}), q).modes()
    np.testing.assert_array_equal(np.sort(s.undamped_hz[1]), off.frequency_hz[-3:])
    assert s.fastest[1] == np.abs(np.linalg.eigvals(lin.A)).max()


def test_modes_are_named_after_the_chambers_that_hold_their_energy():
    """Joint 1 is inertially decoupled from joints 2 and 3 at rest, so its undamped mode lives in its own
    chambers alone; the joint 2-3 block's two modes share theirs. Shares sum to one."""
    cfg = PlantConfig().replace(**{"friction.enabled": False, "leakage.enabled": False})
    lin = linearize(cfg, np.radians([0.0, 40.0, 50.0]))
    shares = hm.oil_energy_shares(lin, cfg)
    np.testing.assert_allclose(shares.sum(axis=0), 1.0)
    f, zeta = hm.actuator_modes(lin, cfg)
    j1 = int(np.argmin(np.abs(lin.modes().frequency_hz - f[0])))
    assert shares[0, j1] > 0.999
    assert np.all(np.isfinite(f)) and np.all(np.abs(zeta) < 1e-3)
    assert f[2] < f[1]  # joint 3's cylinder mode is the block's lower one here (88.8 and 212 Hz)


def test_modes_over_the_papers_trajectory_are_in_the_plausible_band():
    """The chosen chamber volumes put every coupled mode between 40 and 900 Hz with omega*dt < 0.6 at the
    1e-4 s physics step (issue 2); the undamped table of docs/paper-notes.md (scripts/modes.py prints it)."""
    surveys = hm.survey(None, "sim", n_poses=36, payloads=[0.0, 20.0])
    for s in surveys:
        assert np.all(s.undamped_hz > 40.0) and np.all(s.undamped_hz < 900.0)
        assert 2 * math.pi * s.undamped_hz.max() * 1e-4 < 0.6
    lo = [s.undamped_hz.min(axis=0) for s in surveys]
    hi = [s.undamped_hz.max(axis=0) for s in surveys]
    np.testing.assert_allclose(lo, [[178, 168, 55], [156, 152, 47]], atol=1.0)  # the paper-notes table
    np.testing.assert_allclose(hi, [[779, 230, 101], [657, 222, 86]], atol=1.0)


def test_table_reports_the_survey():
    (s,) = hm.survey(None, "sim", n_poses=6, payloads=[20.0])
    table = hm.format_table([s])
    undamped_row = next(line for line in table.splitlines() if line.startswith("| sim | 20 |"))
    cells = [c.strip() for c in undamped_row.strip("|").split("|")]
    for j in range(3):
        assert cells[2 + j] == f"{s.undamped_hz[:, j].min():.0f}–{s.undamped_hz[:, j].max():.0f}"
    assert cells[5] == f"{2 * math.pi * s.undamped_hz.max() * 1e-4:.2f}"


def _second_order(w: float, zeta: float) -> LinearModel:
    a = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
    return LinearModel(a, np.array([[0.0], [w * w]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)),
                       ("x", "v"), ("u",), ("x",), np.zeros(2), np.zeros(1), 0.0, np.zeros(2))


def test_frequency_response_of_a_second_order_system():
    w, zeta = 2 * math.pi * 80.0, 0.1
    f = np.array([1.0, 80.0, 800.0])
    g = hm.frequency_response(_second_order(w, zeta), f)[:, 0, 0]
    s = 2j * math.pi * f
    np.testing.assert_allclose(g, w * w / (s * s + 2 * zeta * w * s + w * w), rtol=1e-12)
    assert abs(g[1]) == pytest.approx(1 / (2 * zeta))


def test_frequency_response_agrees_with_python_control():
    control = pytest.importorskip("control")
    lin = linearize(None, np.radians([0.0, 40.0, 50.0]))
    f = np.array([0.5, 20.0, 150.0, 600.0])
    ours = hm.frequency_response(lin, f)
    theirs = control.frequency_response(lin.to_statespace(), 2 * math.pi * f)
    np.testing.assert_allclose(ours, np.moveaxis(theirs.complex, -1, 0), rtol=1e-8)


def test_script_prints_the_table_and_saves_the_plot(tmp_path):
    png = tmp_path / "modes.png"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "modes.py"), "--scenario", "exp", "--poses", "3",
                           "--plot", str(png), "--pose", "10,30,60"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "| exp | 0 |" in done.stdout and f"saved {png}" in done.stdout
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
