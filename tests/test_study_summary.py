"""Study summaries: controllers in the fixed order and colours, a log axis where the errors span decades."""

from __future__ import annotations

import numpy as np

from hydromj.outputs import style
from hydromj.studies.spec import study_from_dict
from hydromj.studies.summary import plot_summary, spans_decades, summary_figure, summary_markdown


def _rows(study, rms):
    rows = []
    for ctrl in study.controllers:
        for n in study.grid["payload.newtons"]:
            row = {"controller": ctrl, "payload.newtons": n, "status": "ok"}
            for j in (1, 2, 3):
                row[f"rms_error_after_1s_deg_j{j}"] = rms[ctrl] * j * (1 + n / 100)
            rows.append(row)
    return rows


def test_log_axis_where_the_errors_span_decades(tmp_path):
    study = study_from_dict({"controllers": ["absmc", "pid", "bsmc"], "scenario": "exp", "duration": 2.0,
                             "grid": {"payload.newtons": [0, 20, 40]}})
    rows = _rows(study, {"pid": 5.0, "bsmc": 0.01, "absmc": 0.004})
    fig = summary_figure(study, rows)
    for ax in fig.axes:
        assert ax.get_yscale() == "log"
        lines = ax.get_lines()
        assert [ln.get_color() for ln in lines] == [style.CONTROLLER_COLORS[c] for c in ("pid", "bsmc", "absmc")]
        lo, hi = ax.get_ylim()
        smallest = min(np.min(ln.get_ydata()) for ln in lines)
        assert lo < smallest  # ABSMC's line is on the axis, not flattened at zero
    # the legend sits below the panels, not over the first (a new user's try: it had covered a panel)
    assert fig.axes[0].get_legend() is None and len(fig.legends) == 1
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["PID", "BSMC", "ABSMC"]
    assert "(lines: the mean over the other keys' values)" in fig._suptitle.get_text()  # no dashed line here
    import matplotlib.pyplot as plt

    plt.close(fig)
    # comparable values: a linear axis
    fig = summary_figure(study, _rows(study, {"pid": 0.02, "bsmc": 0.01, "absmc": 0.015}))
    assert all(ax.get_yscale() == "linear" for ax in fig.axes)
    plt.close(fig)
    assert plot_summary(study, rows, tmp_path / "summary.png").read_bytes()[:4] == b"\x89PNG"
    md = summary_markdown(study, rows)
    assert md.index("| pid |") < md.index("| bsmc |") < md.index("| absmc |")


def test_spans_decades():
    assert spans_decades([0.001, 0.5, 2.0]) and not spans_decades([1.0, 5.0])
    assert not spans_decades([0.0, np.nan, 3.0])  # zeros and NaN are not on a log axis


def test_the_table_keeps_small_errors_readable_and_says_what_its_cells_are():
    """Three significant digits, not three decimals (BSMC's joints sit at 1e-4 deg and read 0.000; a new user's
    try); the per-case form's columns are per joint, the pivot's cells the worst joint."""
    one_key = study_from_dict({"controllers": ["pid", "bsmc"], "scenario": "exp", "duration": 2.0,
                               "grid": {"payload.newtons": [0, 20]}})
    md = summary_markdown(one_key, _rows(one_key, {"pid": 0.00057, "bsmc": 0.00022}))
    assert "per joint" in md.splitlines()[0] and "worst joint" not in md
    assert "| bsmc |" in md
    assert "0.00022 | 0.00044 | 0.00066 |" in md and "0.000 |" not in md
    two_keys = study_from_dict({"controllers": ["bsmc"], "scenario": "exp", "duration": 2.0,
                                "grid": {"payload.newtons": [0, 20], "leakage_scale": [1, 10]}})
    rows = [{"controller": "bsmc", "payload.newtons": n, "leakage_scale": k, "status": "ok",
             "rms_error_after_1s_deg_j1": 0.00022, "rms_error_after_1s_deg_j2": 0.00031,
             "rms_error_after_1s_deg_j3": 0.0123 * k} for n in (0, 20) for k in (1, 10)]
    md = summary_markdown(two_keys, rows)
    assert "worst joint" in md.splitlines()[0] and "| 0.0123 | 0.123 |" in md


def test_a_monte_carlo_table_names_each_draw_and_gives_each_points_mean_and_worst():
    """A new user's try: the per-case table of a Monte Carlo study had no draw index (a row could not be found
    again) and no mean over a point's draws (the comparison a reader wants)."""
    study = study_from_dict({"controllers": ["bsmc"], "scenario": "exp", "duration": 2.0,
                             "grid": {"payload.newtons": [0, 20]},
                             "montecarlo": {"n": 3, "hydraulics.leakage_coeff": {"uniform": [1e-12, 2e-12]}}})
    rows = []
    for n in (0, 20):
        for k in range(3):
            rows.append({"controller": "bsmc", "payload.newtons": n, "sample": k, "hydraulics.leakage_coeff": 1e-12,
                         "status": "diverged" if (n, k) == (20, 2) else "ok",
                         "rms_error_after_1s_deg_j1": 0.001 * (k + 1), "rms_error_after_1s_deg_j2": 0.002,
                         "rms_error_after_1s_deg_j3": 0.01 * (1 + n / 20)})
    md = summary_markdown(study, rows)
    lines = md.splitlines()
    assert lines[2].startswith("| controller | draw | payload.newtons |")
    assert "| bsmc | 2 | 20 | 1e-12 | diverged |" in md
    assert "(`hydraulics.leakage_coeff` uniform [1e-12, 2e-12], in the key's SI unit" in md  # what was drawn
    assert "| bsmc | 0 | 3/3 | 0.002 | 0.002 | 0.01 | 0.003 | 0.002 | 0.01 |" in md
    assert "| bsmc | 20 | 2/3 | 0.0015 | 0.002 | 0.02 | 0.002 | 0.002 | 0.02 |" in md  # the diverged draw left out
    rows[1]["rms_error_after_1s_deg_j3"] = float("nan")  # a draw without the metric does not blank the point
    assert "| bsmc | 0 | 3/3 | 0.002 | 0.002 | 0.01 | 0.003 | 0.002 | 0.01 |" in summary_markdown(study, rows)
    grid_only = study_from_dict({"controllers": ["bsmc"], "scenario": "exp", "duration": 2.0,
                                 "grid": {"payload.newtons": [0, 20]}})
    plain = summary_markdown(grid_only, [dict(r, sample=None) for r in rows if r["sample"] == 0])
    assert "draw" not in plain and "Over the" not in plain
