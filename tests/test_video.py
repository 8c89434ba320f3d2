"""Headless video: frame count and size, frames not blank and moving, the reference ghost visible."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from hydromj.scenarios import get_scenario
from hydromj.simulator import RunResult
from hydromj.video import GHOST_RGBA, ArmRenderer, Replay, frame_times, render_video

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


def test_render_frames_returns_the_video_frames_in_memory(run, renderer):
    from hydromj.video import render_frames

    other = dataclasses.replace(run, controller="other", position=run.reference.copy())
    frames = render_frames({"pid": run, "other": other}, width=W, height=H, fps=FPS)
    assert frames.shape == (16, H, 2 * W, 3) and frames.dtype == np.uint8
    # panel k of frame 5 is what the renderer draws at that instant's pose, ghost and label
    t = frame_times(run.time, FPS)[5]
    q = np.array([np.interp(t, run.time, run.position[:, j]) for j in range(3)])
    qr = np.array([np.interp(t, run.time, run.reference[:, j]) for j in range(3)])
    err = np.abs(q - qr) * 180.0 / np.pi
    label2 = f"t = {t:5.2f} s   |e| = {err[0]:.1f} {err[1]:.1f} {err[2]:.1f} deg"
    close = lambda a, b: np.abs(a.astype(int) - b).max() <= 2  # noqa: E731 (llvmpipe's blending varies by 1)
    assert close(frames[5, :, :W], renderer.render(q, qr, "PID", label2))
    assert close(frames[5, :, W:], renderer.render(qr, qr, "OTHER", label2.replace(
        f"{err[0]:.1f} {err[1]:.1f} {err[2]:.1f}", "0.0 0.0 0.0")))
    assert not close(frames[5, :, :W], frames[5, :, W:])
    wide = render_frames(run, width=2048, height=64, fps=2.0)  # wider than the model's 1920 buffer
    assert wide.shape == (4, 64, 2048, 3) and wide.std() > 0


def test_ctrl_c_during_a_video_leaves_no_file_under_the_final_name(run, tmp_path):
    def interrupt_after_two_frames(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_video(run, tmp_path / "run.mp4", width=W, height=H, fps=FPS, progress=interrupt_after_two_frames)
    assert list(tmp_path.iterdir()) == []  # neither a truncated run.mp4 nor its partial file
