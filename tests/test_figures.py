"""Figures in the paper's manner: rendered and checked through their artists (order, colours, scales, titles,
labels that never overlap)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from hydromj.outputs import figures, style
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import RAD2DEG, RunResult


def synthetic(controller: str, steady_deg: float, scenario: str = "sim", payload: float = 20.0,
              duration: float = 2.0, spike_deg: float = 5.0) -> RunResult:
    """A run whose error is a start-up spike decaying within 0.3 s, then a steady ripple of ``steady_deg``."""
    ref = get_scenario(scenario).reference
    t = np.arange(int(round(duration / 0.01)) + 1) * 0.01
    q_d = np.array([ref(x).position for x in t])
    err_deg = spike_deg * np.exp(-t / 0.05)[:, None] + steady_deg * np.sin(2 * np.pi * t)[:, None] * [1, 2, 3]
    q = q_d + err_deg / RAD2DEG
    tau = np.sin(t)[:, None] * np.array([10.0, 20.0, 5.0])
    z = np.zeros_like(q)
    signals = {"torque_desired": tau * 1.1} if controller != "pid" else {}
    return RunResult(controller, scenario, time=t, reference=q_d, reference_velocity=z, position=q, velocity=z,
                     head_pressure=z + 5e6, rod_pressure=z + 4e6, actuator_force=tau, torque=tau,
                     command=np.cos(t)[:, None] * np.array([1.0, 2.0, 3.0]), payload=np.full(len(t), payload),
                     signals=signals, meta={"ctrl_dt": 0.01})


@pytest.fixture(scope="module")
def trio():
    runs = [synthetic("pid", 2.0), synthetic("bsmc", 0.004), synthetic("absmc", 0.002)]
    names = [r.controller for r in runs]
    return runs, names, style.colors_for(names)


def _texts(fig):
    """Every text a drawn figure shows (titles, axis labels, tick labels in view, legends) with its extent."""
    renderer = fig.canvas.get_renderer()
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for leg in fig.legends:
        texts += leg.get_texts()
    for ax in fig.axes:
        texts += [ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label,
                  ax.xaxis.get_offset_text(), ax.yaxis.get_offset_text()]
        for axis, k in ((ax.xaxis, 0), (ax.yaxis, 1)):
            lo, hi = sorted(axis.get_view_interval())
            span = hi - lo
            texts += [t for t in axis.get_ticklabels() if lo - 1e-9 * span <= t.get_position()[k] <= hi + 1e-9 * span]
        if ax.get_legend() is not None:
            texts += ax.get_legend().get_texts()
    out = []
    for t in texts:
        if t.get_visible() and t.get_text().strip():
            bb = t.get_window_extent(renderer)
            if bb.width > 0 and bb.height > 0:
                out.append((t.get_text(), bb))
    return out


def assert_no_overlapping_labels(fig):
    fig.canvas.draw()
    texts = _texts(fig)
    assert len(texts) > 10
    width, height = fig.canvas.get_width_height()
    for text, bb in texts:
        assert bb.x0 >= -1 and bb.y0 >= -1 and bb.x1 <= width + 1 and bb.y1 <= height + 1, f"'{text}' cut off"
    for (ta, a), (tb, b) in itertools.combinations(texts, 2):
        assert not a.overlaps(b), f"'{ta}' overlaps '{tb}'"


def test_the_overlap_check_sees_colliding_labels():
    plt = figures._pyplot()
    fig, axes = plt.subplots(3, 3, figsize=(4, 3))  # no layout engine: long labels run into the neighbours
    for ax in axes.flat:
        ax.set_ylabel("a long label that needs room [N m]")
        ax.set_title("a title as long as the panel is wide, or longer")
    with pytest.raises(AssertionError, match="overlaps|cut off"):
        assert_no_overlapping_labels(fig)
    plt.close(fig)


@pytest.mark.parametrize("key", list(figures.PLOTS))
def test_no_label_overlaps_any_other(trio, key):
    runs, names, colors = trio
    fig = figures.PLOTS[key](runs, names, colors)
    assert fig is not None
    assert_no_overlapping_labels(fig)
    figures._pyplot().close(fig)


@pytest.mark.parametrize("key", list(figures.PLOTS))
def test_controllers_named_with_their_forms_fit_the_legend(trio, key):
    """The real labels (a controller with the form that ran, up to 95 characters) stay inside the figure: a
    legend row of two of them ran off both edges, and in the one-panel-per-controller figures the panel titles
    ran into each other and off the right edge (an engineer's read of a report)."""
    from hydromj.controllers import ABSMC, BSMC, PID

    runs, _, colors = trio
    labels = [f"{cls.TITLE} ({cls.FORMS['tuned-10ms']}, every 10 ms)" for cls in (PID, BSMC, ABSMC)]
    assert max(map(len, labels)) > 90
    fig = figures.PLOTS[key](runs, labels, colors)
    assert_no_overlapping_labels(fig)
    figures._pyplot().close(fig)


def test_overlaid_lines_in_the_fixed_order_and_colours(trio):
    runs, names, colors = trio
    fig = figures.plot_joint_errors(runs, names, colors)
    for ax in fig.axes:
        lines = ax.get_lines()
        assert [ln.get_label() for ln in lines] == ["PID", "BSMC", "ABSMC"]  # ABSMC drawn last, on top
        got = [ln.get_color() for ln in lines]
        assert got == [style.CONTROLLER_COLORS[n] for n in names] and len(set(got)) == 3
        widths = [ln.get_linewidth() for ln in lines]
        assert widths == sorted(widths, reverse=True)  # the ones beneath are wider, so they show around the top
    figures._pyplot().close(fig)


def test_one_panel_per_controller_like_the_papers_subfigures(trio):
    runs, names, colors = trio
    fig = figures.plot_control_signals(runs, names, colors)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == ["(a) PID", "(b) BSMC", "(c) ABSMC"]
    assert len(fig.axes) == 9
    # each panel holds only its controller's curve, in its colour
    for c, name in enumerate(names):
        for j in range(3):
            ax = fig.axes[3 * j + c]
            (line,) = ax.get_lines()
            assert line.get_color() == style.CONTROLLER_COLORS[name]
            np.testing.assert_array_equal(line.get_ydata(), runs[c].command[:, j])
    figures._pyplot().close(fig)
    # torque errors: only the controllers that log a desired torque
    fig = figures.plot_torque_errors(runs, names, colors)
    assert [ax.get_title() for ax in fig.axes if ax.get_title()] == ["(a) BSMC", "(b) ABSMC"]
    figures._pyplot().close(fig)


def test_errors_after_the_first_second_on_their_own_scale(trio):
    runs, names, colors = trio
    whole = figures.plot_joint_errors(runs, names, colors)
    late = figures.plot_joint_errors_after_1s(runs, names, colors)
    assert "left out" in late._suptitle.get_text() and "PID (x" in late._suptitle.get_text()
    for j in range(3):
        ax = late.axes[j]
        assert ax.get_ylabel().endswith("[m°]")  # 0.002-0.012 deg: millidegrees
        labels = [ln.get_label() for ln in ax.get_lines()]
        assert labels == ["BSMC", "ABSMC"]  # PID dwarfs them and is left out
        assert min(ln.get_xdata().min() for ln in ax.get_lines()) >= 1.0
        lo, hi = ax.get_ylim()
        steady = 0.004 * (j + 1) * 1e3  # BSMC's ripple amplitude in m°
        assert hi - lo < 4 * steady  # the scale is the steady error's, not the 5 deg start-up spike's
        wlo, whi = whole.axes[j].get_ylim()
        assert (whi - wlo) > 100 * (hi - lo) / 1e3
    figures._pyplot().close(whole)
    figures._pyplot().close(late)
    short = [synthetic("bsmc", 0.01, duration=0.8)]
    assert figures.plot_joint_errors_after_1s(short, ["bsmc"], ["k"]) is None


@pytest.mark.parametrize("scenario,payload,key,number", [
    ("sim", 20.0, "torque_errors", "Fig. 7"), ("sim", 20.0, "joint_responses", "Fig. 4"),
    ("exp", 0.0, "joint_errors", "Fig. 11"), ("exp", 20.0, "joint_errors", "Fig. 13"),
    ("exp", 0.0, "control_signals", "Fig. 12"), ("exp", 20.0, "control_signals", "Fig. 14"),
    ("exp", 0.0, "joint_responses", "Fig. 10")])
def test_titles_name_the_papers_figure_for_the_scenario(scenario, payload, key, number):
    title = figures.figure_title(key, [synthetic("bsmc", 0.01, scenario=scenario, payload=payload)])
    assert number in title and ("Section 4.1" if scenario == "sim" else "Section 4.2") in title
    exp_torque = figures.figure_title("torque_responses", [synthetic("bsmc", 0.01, scenario="exp")])
    assert "not in the paper's Section 4.2" in exp_torque


def test_formats_and_resolution(trio, tmp_path):
    runs, names, colors = trio
    sizes = {}
    for fmt, magic in (("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")):
        p = figures.save_figure(figures.plot_joint_responses(runs, names, colors), tmp_path / f"f.{fmt}", dpi=50)
        assert p.read_bytes()[:len(magic)] == magic
    import matplotlib.image as mpimg

    for dpi in (50, 100):
        p = figures.save_figure(figures.plot_joint_responses(runs, names, colors), tmp_path / f"d{dpi}.png", dpi)
        sizes[dpi] = mpimg.imread(p).shape[:2]
    assert sizes[100][0] == pytest.approx(2 * sizes[50][0], abs=2)
    with pytest.raises(ValueError, match="format"):
        figures.save_figure(figures.plot_joint_responses(runs, names, colors), tmp_path / "f.gif")


def test_units_are_one_symbol_and_each_joint_has_its_own_error_scale(trio):
    """Issue 20 item 16: '[deg]' on one figure, '[°]' on the next; m° chosen from the largest joint."""
    runs, names, colors = trio
    for plot in (figures.plot_joint_responses, figures.plot_joint_errors, figures.plot_joint_errors_after_1s):
        fig = plot(runs, names, colors)
        assert all("[deg]" not in ax.get_ylabel() for ax in fig.axes)
        figures._pyplot().close(fig)
    big = [synthetic("bsmc", 0.004), synthetic("absmc", 0.004)]
    for r in big:
        r.position[:, 2] += np.radians(0.5)  # joint 3 off by half a degree, joints 1-2 in millidegrees
    fig = figures.plot_joint_errors_after_1s(big, ["bsmc", "absmc"], colors[1:])
    assert [ax.get_ylabel().split("[")[-1] for ax in fig.axes] == ["m°]", "m°]", "°]"]
    figures._pyplot().close(fig)


def test_torque_figures_are_scaled_to_the_steady_torque(trio):
    """Issue 20 item 16: the start-up spike set the scale and the steady torque read as flat."""
    runs, names, colors = trio
    spiked = []
    for r in runs:
        r = dataclasses.replace(r, torque=r.torque.copy())
        r.torque[:5] += 80.0
        spiked.append(r)
    fig = figures.plot_torque_responses(spiked, names, colors)
    late = spiked[0].time >= 1.0
    for j in range(3):
        lo, hi = fig.axes[3 * j].get_ylim()
        assert hi < 80.0 and hi >= max(float(np.max(r.torque[late, j])) for r in spiked)
    assert "y scale: after the first 1 s" in fig._suptitle.get_text()
    figures._pyplot().close(fig)


def test_the_open_force_loop_is_named_only_for_forms_that_leave_it_open(trio):
    """The clipped torque figure explained every run set as "force loop open", paper forms and the
    1e-4 s presets (which close it) included: it now follows the form that ran."""
    runs, names, colors = trio
    for label, said in (("BSMC (sampled-data: force loop open, every 10 ms)", True),
                        ("BSMC (paper form, Table 2, continuous)", False)):
        spiked = []
        for r in runs:
            r = dataclasses.replace(r, torque=r.torque.copy(), meta={**r.meta, "label": label})
            r.torque[:5] += 80.0
            spiked.append(r)
        fig = figures.plot_torque_responses(spiked, names, colors)
        assert ("force loop open" in fig._suptitle.get_text()) is said
        figures._pyplot().close(fig)


def test_runs_of_different_scenarios_each_show_their_reference():
    """A new user's try: report.py over runs of three scenarios drew only the first run's reference."""
    runs = [synthetic("pid", 0.01, scenario="exp"), synthetic("bsmc", 0.01, scenario="sim"),
            synthetic("absmc", 0.01, scenario="exp")]
    names = [r.controller for r in runs]
    fig = figures.plot_joint_responses(runs, names, style.colors_for(names))
    for ax, j in zip(fig.axes[:3], range(3)):
        drawn = {line.get_label(): line for line in ax.get_lines() if line.get_label().startswith("reference")}
        assert sorted(drawn) == ["reference (exp)", "reference (sim)"]
        for scenario, run in (("exp", runs[0]), ("sim", runs[1])):
            np.testing.assert_allclose(drawn[f"reference ({scenario})"].get_ydata(), run.reference[:, j] * RAD2DEG)
        assert drawn["reference (exp)"].get_linestyle() != drawn["reference (sim)"].get_linestyle()
    one = figures.plot_joint_responses(runs[::2], names[::2], style.colors_for(names[::2]))
    assert [line.get_label() for line in one.axes[0].get_lines()].count("reference") == 1


def test_a_legend_label_too_long_for_the_figure_is_wrapped():
    """A label of the form that ran plus what differs between runs ran off both sides of the image."""
    runs = [synthetic("pid", 0.01), synthetic("absmc", 0.01)]
    long = "ABSMC (sampled-data: force loop open, valve-offset network and direction offset, every 10 ms), " \
           "payload schedule 0/20/0/30/20 N"
    fig = figures.plot_joint_errors(runs, ["pid", long], style.colors_for(["pid", "absmc"]))
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert all(max(map(len, t.splitlines())) <= 100 for t in texts) and any("\n" in t for t in texts)
    assert " ".join(max(texts, key=len).split()) == long


def _event_lines(ax):
    """The x of every dotted event line on ``ax``."""
    return sorted(float(line.get_xdata()[0]) for line in ax.get_lines()
                  if line.get_linestyle() != "-" and line.get_color() == figures.EVENT_STYLE["color"])


def test_events_are_marked_on_every_panel_and_named_in_the_legend():
    """A new user's try: a tool force's instant and a payload change were nowhere in the figures. Each is a dotted
    line on every panel, the legend names it with its time, and the after-1 s figure leaves off what came before."""
    events = {"payload_schedule": [[0.0, 20.0], [0.5, 0.0], [1.5, 40.0]],
              "events": [{"start": 1.2, "force": [0.0, 0.0, -100.0], "torque": [0.0, 0.0, 0.0], "duration": 0.4},
                         {"start": 9.0, "force": [1.0, 0.0, 0.0], "torque": [0.0, 0.0, 0.0], "duration": float("inf")}]}
    runs = [synthetic(c, 0.01) for c in ("pid", "bsmc")]
    for r in runs:
        r.meta.update(events)
    assert runs[0].event_times() == [(0.5, "payload 0 N"), (1.2, "tool force (0, 0, -100) N on"),
                                     (1.5, "payload 40 N"), (1.6, "tool force (0, 0, -100) N off")]
    colors = style.colors_for(["pid", "bsmc"])
    for key, plot in figures.PLOTS.items():
        fig = plot(runs, ["pid", "bsmc"], colors)
        want = [1.2, 1.5, 1.6] if key == "joint_errors_after_1s" else [0.5, 1.2, 1.5, 1.6]
        for ax in fig.axes:
            assert _event_lines(ax) == pytest.approx(want), key
        legend = " ".join(t.get_text() for leg in fig.legends for t in leg.get_texts()).replace("\n", " ")
        assert "tool force (0, 0, -100) N on at 1.2 s" in legend, key
        assert ("payload 0 N at 0.5 s" in legend) == (key != "joint_errors_after_1s"), key
        assert "9 s" not in legend  # after the run's end: never acted
        figures._pyplot().close(fig)
    plain = synthetic("pid", 0.01)  # no events: nothing drawn, no legend entry
    fig = figures.plot_control_signals([plain], ["pid"], colors[:1])
    assert not any(_event_lines(ax) for ax in fig.axes) and not fig.legends
    figures._pyplot().close(fig)
    # one panel per run: a run's column shows its own events only (a review: another run's lines had shown there)
    for plot in (figures.plot_control_signals, figures.plot_torque_responses):
        fig = plot([plain, runs[1]], ["pid", "bsmc"], colors)
        columns = [[_event_lines(ax) for k, ax in enumerate(fig.axes) if k % 2 == c] for c in (0, 1)]
        assert all(lines == [] for lines in columns[0]) and all(lines == [0.5, 1.2, 1.5, 1.6] for lines in columns[1])
        assert any("tool force (0, 0, -100) N on at 1.2 s" in t.get_text().replace("\n", " ")
                   for leg in fig.legends for t in leg.get_texts())
        figures._pyplot().close(fig)
    # a wrench from the start is the run's setting, not an event; its end is one
    start = synthetic("pid", 0.01)
    start.meta["events"] = [{"start": 0.0, "force": [0.0, 0.0, -10.0], "torque": [0.0, 0.0, 0.0], "duration": 1.0}]
    assert start.event_times() == [(1.0, "tool force (0, 0, -10) N off")]
