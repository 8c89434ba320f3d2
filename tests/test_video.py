"""Headless video: frames, the ghost (visible, never z-fighting), the overlay and inset, the framing, the camera
that shows the cylinder, shadows, and the shortcuts (worker processes, the arm's rectangle, unchanged panels)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hydromj.scenarios import get_scenario
from hydromj.simulator import RunResult
from hydromj import render, style, video
from hydromj.video import GHOST_RGBA, ArmRenderer, Replay, fit_view, frame_times, render_video
from hydromj.video_overlay import Overlay, format_error, nice_ceiling

import imageio_ffmpeg  # noqa: E402

W, H, FPS = 160, 120, 10.0


def read_frames(path) -> tuple[np.ndarray, float]:
    """Decode with imageio-ffmpeg's reader (mediapy's reader passes -vsync, which ffmpeg >= 7 dropped)."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])
    return frames, meta["fps"]


def synthetic_run(duration: float = 1.5, lag: float = 0.2) -> RunResult:
    """A run whose arm follows the scenario's reference ``lag`` seconds late (no simulation needed)."""
    ref = get_scenario("sim").reference
    t = np.arange(int(round(duration / 0.01)) + 1) * 0.01
    q_d = np.array([ref(x).position for x in t])
    q = np.array([ref(max(x - lag, 0.0)).position for x in t])
    z = np.zeros_like(q)
    return RunResult("pid", "sim", time=t, reference=q_d, reference_velocity=z, position=q, velocity=z,
                     head_pressure=z, rod_pressure=z, actuator_force=z, torque=z, command=z, payload=np.zeros(len(t)))


@pytest.fixture(scope="module")
def run() -> RunResult:
    return synthetic_run()


@pytest.fixture(scope="module")
def renderer():
    r = ArmRenderer(Replay(), W, H)  # off-screen GL (EGL on the CPU) must work here
    yield r
    r.close()


def test_frame_times():
    t = np.arange(0, 151) * 0.01
    np.testing.assert_allclose(frame_times(t, 10.0), np.arange(16) / 10.0)
    assert len(frame_times(np.arange(2001) * 0.01, 30.0)) == 601


def test_video_has_the_expected_frames(run, tmp_path, renderer):
    before = mujoco.get_mjcb_control()
    path = render_video(run, tmp_path / "run.mp4", width=W, height=H, fps=FPS)
    assert mujoco.get_mjcb_control() is before  # replay never touches the simulation's callback
    frames, fps = read_frames(path)
    assert frames.shape == (len(frame_times(run.time, FPS)), H, W, 3) == (16, H, W, 3)
    assert fps == pytest.approx(FPS)
    for f in frames:
        assert f.std() > 10.0, "blank frame"
    # the arm moves: consecutive frames differ, first and last differ clearly
    diffs = [np.abs(frames[k + 1].astype(int) - frames[k]).mean() for k in range(len(frames) - 1)]
    assert min(diffs) > 0.0
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 1.0


def test_side_by_side_for_several_runs(run, tmp_path, renderer):
    other = dataclasses.replace(run, controller="other", position=run.reference.copy())
    path = render_video({"pid": run, "other": other}, tmp_path / "all.mp4", width=W, height=H, fps=FPS)
    frames, _ = read_frames(path)
    assert frames.shape == (16, H, 2 * W, 3)


def test_ghost_is_visible_where_the_error_is_large(renderer):
    renderer = ArmRenderer(Replay(), 320, 240, camera="front")
    q = np.array([0.0, 0.35, 0.9])
    off = q + np.array([0.5, -0.4, 0.5])  # a large tracking error
    bare = renderer.render(q).astype(int)
    same = renderer.render(q, q).astype(int)
    far = renderer.render(q, off).astype(int)
    on_arm = np.abs(same - bare).sum(axis=2) > 30  # a coinciding ghost only tints the arm itself
    changed = np.abs(far - bare).sum(axis=2) > 30
    assert (changed & ~on_arm).sum() > 150, (changed & ~on_arm).sum()  # an offset ghost shows beside the arm
    # where it shows, the ghost tints the frame toward its pale cyan
    mask = np.abs(far - bare).sum(axis=2) > 30
    tint = (far[mask] - bare[mask]).mean(axis=0)
    ghost = np.array(GHOST_RGBA[:3]) * 255
    assert np.dot(tint, ghost - ghost.mean()) > 0
    renderer.close()


def test_bad_sizes_are_refused(run, tmp_path):
    with pytest.raises(ValueError, match="even"):
        render_video(run, tmp_path / "x.mp4", width=161, height=120)
    with pytest.raises(ValueError, match="camera"):
        ArmRenderer(Replay(), W, H, camera="nope")


def _mask(a, b, threshold=30):
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > threshold


def _without_pedestal() -> Replay:
    """The replay model with the pedestal (static: it has no ghost) invisible."""
    replay = Replay()
    replay.model.geom_rgba[replay.model.geom("pedestal").id, 3] = 0.0
    replay.model.geom_matid[replay.model.geom("pedestal").id] = -1
    return replay


def test_a_coinciding_ghost_tints_the_whole_arm_evenly_instead_of_z_fighting():
    with ArmRenderer(_without_pedestal(), 320, 240, camera="front") as r:
        q = np.array([0.2, 0.4, 0.8])
        background = r._render_background()
        bare = r.render(q)
        arm = _mask(bare, background)
        same = r.render(q, q)
        tinted = _mask(same, bare, 12)
        assert arm.sum() > 1000
        # every arm pixel is under the ghost's skin (z-fighting leaves a random part of them untinted)
        assert tinted[arm].mean() > 0.997, tinted[arm].mean()
        # and the skin does not flicker between nearly equal poses
        again = r.render(q + 1e-7, q - 1e-7)
        assert np.abs(again.astype(int) - same).max() <= 8


def test_the_skin_is_what_stops_the_z_fighting(monkeypatch):
    """Without the growth the same test fails: the ghost coincides with the arm and z-fights."""
    monkeypatch.setattr(render, "GHOST_GROWTH", (0.0, 0.0))
    with ArmRenderer(_without_pedestal(), 320, 240, camera="front") as r:
        q = np.array([0.2, 0.4, 0.8])
        bare = r.render(q)
        arm = _mask(bare, r._render_background())
        assert _mask(r.render(q, q), bare, 12)[arm].mean() < 0.995


def test_ghost_and_arm_pixels_both_present_when_apart():
    with ArmRenderer(Replay(), 320, 240, camera="side") as r:
        q = np.array([0.0, 0.35, 0.9])
        frame = r.render(q, q + np.array([0.0, -0.4, 0.5])).astype(int)
    payload = np.array([0.75, 0.15, 0.15]) * 255
    ghost = np.array(GHOST_RGBA[:3]) * 255
    red = (frame[..., 0] > 120) & (frame[..., 1] < 70) & (frame[..., 2] < 70)
    assert red.sum() > 30  # the arm's payload, untinted where the ghost is elsewhere
    bluish = (frame[..., 2] > frame[..., 0] + 25) & (frame[..., 1] > frame[..., 0] + 15)
    assert bluish.sum() > 150  # the pale cyan ghost over the floor
    assert payload[0] > ghost[0]


def test_only_the_arms_rectangle_is_rendered_and_it_matches_a_full_render():
    with ArmRenderer(Replay(), 320, 240) as r:
        for q in (np.zeros(3), np.array([0.5, 0.2, 1.2]), np.array([-0.4, 0.6, 0.3])):
            r._update(q, q + 0.1)
            rect = r._arm_rect(q, q + 0.1)
            assert rect is not None
            x0, y0, x1, y1 = rect
            assert (x1 - x0) * (y1 - y0) < 0.8 * 320 * 240
            fast, full = r.render(q, q + 0.1), r._render_full(q, q + 0.1)
            assert np.abs(fast.astype(int) - full).max() <= 6


def test_default_camera_shows_the_cylinder():
    replay = Replay()
    with ArmRenderer(replay, 320, 240) as r:  # the default camera, iso
        q = np.array([0.0, 0.4, 0.9])
        shown = r._render_full(q)
        barrel = replay.model.geom("barrel").id
        replay.model.geom_rgba[barrel, 3] = 0.0
        replay.model.geom_matid[barrel] = -1
        hidden = r._render_full(q)
    assert _mask(shown, hidden).sum() > 100  # the barrel covers pixels of its own in the default view


def test_framing_fits_the_arms_reach():
    run = synthetic_run(duration=3.0)
    replay = Replay()
    view = fit_view(replay, "iso", [run.position, run.reference], 320, 240)
    with ArmRenderer(replay, 320, 240, view=view) as r:
        background = r._render_background()
        rows, cols = np.zeros(240, bool), np.zeros(320, bool)
        for q in run.position[::10]:
            m = _mask(r._render_full(q), background)
            rows |= m.any(axis=1)
            cols |= m.any(axis=0)
    # the swept arm fills the frame (up to the margin) in one direction, and is cut off in none
    assert max(rows.mean(), cols.mean()) > 0.7
    assert not (rows[0] or rows[-1] or cols[0] or cols[-1])


def test_shadows_change_the_picture():
    q = np.array([0.0, 0.4, 0.9])
    with ArmRenderer(Replay(), 160, 120, shadows=False) as r:
        plain = r.render(q)
    with ArmRenderer(Replay(), 160, 120, shadows=True) as r:
        shaded = r.render(q)
    assert _mask(plain, shaded, 20).sum() > 50


def test_error_units_fit_the_error():
    assert format_error(0.00271) == "+2.71 m°"
    assert format_error(-0.0999) == "-99.90 m°"
    assert format_error(1.25) == "+1.25°" and format_error(-0.1) == "-0.10°"
    assert [nice_ceiling(v) for v in (0.0031, 0.02, 0.021, 7.0)] == [0.005, 0.02, 0.05, 10.0]


def test_overlay_text_is_present_and_changes_with_time_and_error():
    grey = np.full((240, 320, 3), 128, np.uint8)
    ov = Overlay("BSMC", style.CONTROLLER_COLORS["bsmc"], 320, 240, (0.005, 0.02, 0.05))
    a = ov.draw(grey.copy(), 1.0, np.array([0.001, 0.002, 0.003]))
    b = ov.draw(grey.copy(), 2.5, np.array([0.001, 0.002, 0.003]))
    c = ov.draw(grey.copy(), 1.0, np.array([-0.004, 0.002, 0.003]))
    assert _mask(a, grey).sum() > 500  # a text box
    assert 0 < _mask(a, b).sum() < 0.1 * 320 * 240  # the time changes a little of it
    assert _mask(a, c).sum() > 20  # so does the error (text and inset bar)
    name_color = np.array(style.rgb255(style.CONTROLLER_COLORS["bsmc"]))
    assert (np.abs(a[:40, :80].astype(int) - name_color).sum(axis=2) < 60).sum() > 10  # the name, in its colour
    no_inset = Overlay("BSMC", "#E69F00", 320, 240, None).draw(grey.copy(), 1.0, np.zeros(3))
    assert _mask(no_inset[120:], grey[120:]).sum() == 0  # the inset only where asked for


def test_video_overlay_changes_between_frames(run, tmp_path):
    path = render_video(run, tmp_path / "o.mp4", width=W, height=H, fps=FPS, workers=1)
    frames, _ = read_frames(path)
    from hydromj.video_overlay import _layout

    tw, th = _layout(W, H, "PID")[3]
    box = frames[:, :th, :tw].astype(int)  # the top-left text box: dark, with bright text
    assert (box.sum(axis=3) > 450).sum(axis=(1, 2)).min() > 20
    assert all(_mask(box[k], box[k + 5], 60).sum() > 5 for k in range(0, len(box) - 5, 5))  # time and error


def test_inset_only_where_the_error_is_below_a_pixel():
    big, small = synthetic_run(duration=1.5, lag=0.2), synthetic_run(duration=1.5, lag=0.0005)
    small = dataclasses.replace(small, controller="absmc")
    replay = Replay()
    runs = [("pid", big), ("absmc", small)]
    qs = [r.position for _, r in runs]
    qrs = [r.reference for _, r in runs]
    ats = [r.time for _, r in runs]
    view = fit_view(replay, "iso", qs + qrs, W, H)
    overlays = video._overlays(runs, qs, qrs, ats, replay.model, view, H, H, None)
    assert overlays[0].inset_scale_deg is None and overlays[1].inset_scale_deg is not None
    late = np.abs(small.error[small.time >= 1.0]).max(axis=0) * 180 / np.pi
    assert all(s >= e for s, e in zip(overlays[1].inset_scale_deg, late))  # the bars' full scale holds the error
    forced = video._overlays(runs, qs, qrs, ats, replay.model, view, W, H, False)
    assert all(o.inset_scale_deg is None for o in forced)


def test_worker_processes_give_the_same_video(run, tmp_path):
    one = render_video(run, tmp_path / "one.mp4", width=W, height=H, fps=FPS, workers=1)
    calls = []
    two = render_video(run, tmp_path / "two.mp4", width=W, height=H, fps=FPS, workers=2,
                       progress=lambda d, t: calls.append((d, t)))
    a, _ = read_frames(one)
    b, _ = read_frames(two)
    assert a.shape == b.shape
    assert np.abs(a.astype(int) - b).mean() < 2.0
    assert calls and calls[-1] == (len(a), len(a))
    assert not list(tmp_path.glob(".two.mp4*"))  # the segments are gone


def test_panels_in_the_fixed_order_and_unchanged_panels_not_rendered_again(run, tmp_path, monkeypatch):
    short = dataclasses.replace(run, controller="absmc", **{k: getattr(run, k)[:51] for k in ("time", "position",
                                "reference", "reference_velocity", "velocity", "head_pressure", "rod_pressure",
                                "actuator_force", "torque", "command", "payload")})
    count = {"n": 0}
    real = ArmRenderer.render

    def counting(self, *a, **k):
        count["n"] += 1
        return real(self, *a, **k)

    monkeypatch.setattr(ArmRenderer, "render", counting)
    path = render_video({"absmc": short, "pid": run}, tmp_path / "p.mp4", width=W, height=H, fps=FPS, workers=1)
    n = len(frame_times(run.time, FPS))
    assert count["n"] == n + len(frame_times(short.time, FPS))  # the stopped run's panel is reused
    frames, _ = read_frames(path)
    pid_green = np.array(style.rgb255(style.CONTROLLER_COLORS["pid"]))
    left, right = frames[0, :30, :W // 2].astype(int), frames[0, :30, W: W + W // 2].astype(int)
    assert (np.abs(left - pid_green).sum(axis=2) < 90).sum() > (np.abs(right - pid_green).sum(axis=2) < 90).sum()
