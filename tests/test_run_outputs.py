"""hydromj.cli.run_outputs: the output options are checked before anything runs, one line each, and a
failing output is reported and turns the exit status to 1 while the runs stay saved."""

from __future__ import annotations

import argparse

import pytest

from hydromj.cli.common import UsageError
from hydromj.cli.run_outputs import MAX_FPS, VIDEO_DEFAULTS, check_output_args, publish
from hydromj.physics.plant import DEFAULT_MODEL, load_model


def _args(**given) -> argparse.Namespace:
    values = dict(rerun=False, rerun_spawn=False, rerun_connect=None, video=False, camera=None, width=None,
                  height=None, fps=None, shadows=False, quiet=True, report=False)
    values.update(given)
    return argparse.Namespace(**values)


def test_video_defaults_are_filled_in_only_with_video():
    args = _args(video=True)
    check_output_args(args, DEFAULT_MODEL)
    assert {k: getattr(args, k) for k in VIDEO_DEFAULTS} == VIDEO_DEFAULTS
    quiet = _args()
    check_output_args(quiet, DEFAULT_MODEL)
    assert quiet.camera is None and quiet.fps is None


@pytest.mark.parametrize("given, needle", [
    ({"fps": 60.0}, "only apply with --video"),
    ({"video": True, "fps": MAX_FPS * 2}, f"at most {MAX_FPS:g}"),
    ({"video": True, "width": 641}, "must be even"),
    ({"video": True, "camera": "top"}, "unknown camera 'top'"),
])
def test_bad_output_options_are_one_line(given, needle):
    with pytest.raises(UsageError) as err:
        check_output_args(_args(**given), DEFAULT_MODEL)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_video_larger_than_the_models_offscreen_buffer_is_refused():
    g = load_model(DEFAULT_MODEL).vis.global_
    with pytest.raises(UsageError, match="exceed the model's off-screen buffer"):
        check_output_args(_args(video=True, width=2 * g.offwidth, height=2 * g.offheight), DEFAULT_MODEL)


def test_a_failing_video_is_one_line_and_status_1(tmp_path, capsys, monkeypatch):
    from hydromj.outputs import video

    def broken(*_a, **_k):
        raise RuntimeError("no OpenGL context\nsecond line")

    monkeypatch.setattr(video, "render_video", broken)
    args = _args(video=True)
    check_output_args(args, DEFAULT_MODEL)
    assert publish(args, tmp_path, DEFAULT_MODEL, {}) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert err == ["run.py: error: video: no OpenGL context"]


def test_nothing_asked_is_nothing_made(tmp_path):
    assert publish(_args(), tmp_path, DEFAULT_MODEL, {}) == 0
    assert list(tmp_path.iterdir()) == []
