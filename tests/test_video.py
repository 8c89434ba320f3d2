"""Headless video: frames, the ghost (visible, never z-fighting), the overlay and inset, the framing, the camera
that shows the cylinder, shadows, and the shortcuts (worker processes, the arm's rectangle, unchanged panels)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import RunResult
from hydromj.outputs import style, video
from hydromj.outputs.video import ArmRenderer, Replay, fit_view, frame_times, render_video
from hydromj.outputs.overlay import Overlay, format_error, nice_ceiling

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


def _mask(a, b, threshold=30):
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > threshold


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


def test_bad_sizes_are_refused(run, tmp_path):
    with pytest.raises(ValueError, match="even"):
        render_video(run, tmp_path / "x.mp4", width=161, height=120)
    with pytest.raises(ValueError, match="camera"):
        ArmRenderer(Replay(), W, H, camera="nope")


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
    from hydromj.outputs.overlay import _layout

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
    # issue 20 item 12: the bar moved per frame, not 0 -> 60 -> 121 (one report per worker chunk)
    assert [d for d, _ in calls] == list(range(1, len(a) + 1))
    # issue 20 item 17: the joined video decodes to the frames written, at the frame rate asked for
    assert len(b) == len(video.frame_times(run.time, FPS)) == len(a)
    meta = next(imageio_ffmpeg.read_frames(str(two)))
    assert meta["fps"] == pytest.approx(FPS)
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


def test_render_frames_returns_the_video_frames_in_memory(run, tmp_path):
    from hydromj.outputs.video import render_frames

    other = dataclasses.replace(run, controller="other", position=run.reference.copy())
    runs = {"pid": run, "other": other}
    frames = render_frames(runs, width=W, height=H, fps=FPS)
    assert frames.shape == (16, H, 2 * W, 3) and frames.dtype == np.uint8
    # what render_video writes, up to the encoder's loss
    written, _ = read_frames(render_video(runs, tmp_path / "same.mp4", width=W, height=H, fps=FPS, workers=1))
    assert np.abs(written.astype(int) - frames).mean() < 3.0
    assert np.abs(frames[5, :, :W].astype(int) - frames[5, :, W:]).mean() > 1.0  # the panels differ
    wide = render_frames(run, width=2048, height=64, fps=2.0)  # wider than the model's 1920 buffer
    assert wide.shape == (4, 64, 2048, 3) and wide.std() > 0


def test_render_frames_leaves_mediapy_able_to_show_them(run, monkeypatch, tmp_path):
    """The README's notebook recipe, mediapy.show_video(render_frames(...)): show_video encodes with ffmpeg, which
    the machines do not have; render_frames points mediapy at imageio-ffmpeg's (it did so only when writing a
    video, so the recipe failed with "Program 'ffmpeg' is not found"; a new user's try)."""
    import mediapy

    from hydromj.outputs.video import render_frames

    mediapy.set_ffmpeg("ffmpeg")  # mediapy's default: whatever is on PATH
    monkeypatch.setenv("PATH", str(tmp_path))  # a machine with no ffmpeg on PATH, whatever this one has
    frames = render_frames(run, width=W, height=H, fps=FPS)
    encoded = mediapy.compress_video(frames, fps=FPS)  # what show_video does before it displays
    assert isinstance(encoded, bytes) and len(encoded) > 100


def test_a_users_own_ffmpeg_setting_is_left_alone(monkeypatch, tmp_path):
    """mediapy.set_ffmpeg is the user's: only mediapy's default with no ffmpeg on PATH is pointed at
    imageio-ffmpeg's (it was overridden whenever PATH had none)."""
    import mediapy

    from hydromj.outputs.video import _ensure_ffmpeg

    monkeypatch.setenv("PATH", str(tmp_path))
    users_choice = str(tmp_path / "my-ffmpeg")
    mediapy.set_ffmpeg(users_choice)
    try:
        _ensure_ffmpeg()
        assert mediapy._config.ffmpeg_name_or_path == users_choice
        mediapy.set_ffmpeg("ffmpeg")
        _ensure_ffmpeg()
        assert mediapy._config.ffmpeg_name_or_path == imageio_ffmpeg.get_ffmpeg_exe()
    finally:
        mediapy.set_ffmpeg("ffmpeg")


def test_ctrl_c_during_a_video_leaves_no_file_under_the_final_name(run, tmp_path):
    def interrupt_after_two_frames(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_video(run, tmp_path / "run.mp4", width=W, height=H, fps=FPS, progress=interrupt_after_two_frames)
    assert list(tmp_path.iterdir()) == []  # neither a truncated run.mp4 nor its partial file


def test_inset_decided_per_joint_and_frame():
    """Issue 20 item 17: decided once per run from joint 3's maximum, the inset never appeared where joints
    1-2 were below a pixel and joint 3 was not."""
    small = synthetic_run(duration=1.5, lag=0.0005)
    mixed = dataclasses.replace(small, position=small.position.copy())
    mixed.position[:, 2] += np.radians(5.0)  # joint 3 visibly off, joints 1-2 below a pixel
    replay = Replay()
    runs = [("pid", mixed)]
    view = fit_view(replay, "iso", [mixed.position, mixed.reference], W, H)
    (overlay,) = video._overlays(runs, [mixed.position], [mixed.reference], [mixed.time], replay.model, view, W, H,
                                 None)
    assert overlay.inset_scale_deg is not None and 0 < overlay.inset_below_deg < 5.0
    o = Overlay("PID", "#1f77b4", 320, 240, (0.01, 0.01, 0.01), inset_below_deg=0.05)
    blank = np.zeros((240, 320, 3), np.uint8)
    corner = slice(240 - 80, 240), slice(0, 200)  # the inset's place, bottom left
    with_inset = o.draw(blank.copy(), 1.0, np.array([0.001, 0.002, 3.0]))
    without = o.draw(blank.copy(), 1.0, np.array([1.0, 2.0, 3.0]))  # every error visible: no inset this frame
    assert with_inset[corner].any() and not without[corner].any()
