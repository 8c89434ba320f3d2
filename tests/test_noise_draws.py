"""examples/noise_draws.py: the ratios over noise draws that docs/results.md and the README quote for item 5's
1.05x bound, from a study's rows."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from script_helpers import load_example

COLS = [f"rms_error_after_1s_deg_j{j}" for j in (1, 2, 3)]


def _rows(absmc_j2):
    """One cell, four draws: BSMC's joint 2 at 1, 2, 3, 4 and ABSMC's at ``absmc_j2``; joints 1 and 3 at 1."""
    rows = []
    for sample, (b, a) in enumerate(zip([1.0, 2.0, 3.0, 4.0], absmc_j2)):
        for ctrl, j2 in (("bsmc", b), ("absmc", a)):
            rows.append({"controller": ctrl, "sample": sample, "hydraulics.spool_bandwidth": 0.0, COLS[0]: 1.0,
                         COLS[1]: j2, COLS[2]: 1.0})
    return pd.DataFrame(rows)


def test_the_ratio_is_of_the_means_and_the_draws_range_is_draw_by_draw():
    example = load_example("noise_draws")
    (r,) = example.draw_ratios(_rows([2.0, 2.0, 3.0, 3.0]), ["hydraulics.spool_bandwidth"])
    np.testing.assert_allclose(r["ratio"], [1.0, 1.0, 1.0])  # joint 2: 10/4 over 10/4
    assert r["draws"] == pytest.approx((0.75, 2.0))            # 3/4 and 2/1: not the ratio of the means
    assert r["bsmc"] == (1.0, 4.0)
    low, high = r["interval"]
    assert low <= 1.0 <= high and high < 2.0
    assert example.draw_ratios(_rows([2.0, 2.0, 3.0, 3.0]), ["hydraulics.spool_bandwidth"])[0]["interval"] == (low, high)


def test_a_cell_missing_a_controllers_draw_is_refused_and_a_missing_study_is_exit_2(tmp_path, capsys):
    example = load_example("noise_draws")
    rows = _rows([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match="4 BSMC and 3 ABSMC draws"):
        example.draw_ratios(rows.drop(index=7), ["hydraulics.spool_bandwidth"])
    assert example.main([str(tmp_path)]) == 2
    assert "run python scripts/sweep.py examples/robustness-fidelity-seeds.toml first" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_the_cells_are_the_studys_own_grid_points(tmp_path, capsys):
    """The script had its own copy of the study's grid keys; it reads them from the study sweep.py kept, by the keys
    that take several values."""
    example = load_example("noise_draws")
    (tmp_path / "study.toml").write_text('controllers = ["bsmc", "absmc"]\nscenario = "exp"\nduration = 2.0\n'
                                         '[grid]\n"payload.newtons" = [20]\n"hydraulics.spool_bandwidth" = [0.0, 100.0]\n')
    rows = pd.concat([_rows([2.0, 2.0, 3.0, 3.0]),
                      _rows([1.0, 2.0, 3.0, 4.0]).assign(**{"hydraulics.spool_bandwidth": 100.0})])
    rows.assign(status="ok", **{"payload.newtons": 20.0}).to_parquet(tmp_path / "results.parquet")
    assert example.main([str(tmp_path)]) == 0
    header, *cells = capsys.readouterr().out.splitlines()
    assert header.startswith("hydraulics.spool_bandwidth ") and "payload" not in header
    assert [line.split()[:2] for line in cells] == [["0", "1.000/1.000/1.000"], ["100", "1.000/1.000/1.000"]]
