"""The outputs ``scripts/run.py`` makes after its runs: the Rerun recording or stream, the video, the report.

Their options are checked before anything runs (:func:`check_output_args`), so a bad camera or frame
rate is one line and exit 2 with nothing written; :func:`publish` makes them from the saved runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..physics.plant import ModelError
from ..sim.simulator import RunResult
from .common import UsageError, progress_bar

#: The highest video frame rate accepted (frames are drawn from the logged control instants).
MAX_FPS = 120.0
#: Video defaults (the options are None when not given, so that giving one without --video is an error).
VIDEO_DEFAULTS = {"camera": "iso", "width": 640, "height": 480, "fps": 30.0}


def check_output_args(args: argparse.Namespace, model: Path) -> None:
    """Validate the output options before anything runs (UsageError); fill in the video defaults.

    ``model``: the run's MJCF file, whose cameras and off-screen buffer bound the video options.
    """
    if args.rerun_spawn or args.rerun_connect:
        from ..outputs.recording import viewer_problem

        problem = viewer_problem(spawn=args.rerun_spawn, connect=args.rerun_connect)
        if problem:
            raise UsageError(f"--rerun-{'spawn' if args.rerun_spawn else 'connect'}: {problem}")
    given = [f"--{k}" for k in VIDEO_DEFAULTS if getattr(args, k) is not None]
    if not args.video:
        if given:
            raise UsageError(f"{'/'.join(given)} only apply with --video")
        return
    for key, value in VIDEO_DEFAULTS.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.fps > MAX_FPS:
        raise UsageError(f"--fps must be at most {MAX_FPS:g}, got {args.fps:g}")
    if args.width % 2 or args.height % 2:
        raise UsageError(f"--width/--height must be even for H.264, got {args.width}x{args.height}")
    try:
        from ..physics.plant import load_model

        model = load_model(model)
    except ModelError as exc:
        raise UsageError(str(exc)) from None
    cameras = [model.camera(i).name for i in range(model.ncam)] + ["free"]
    if args.camera not in cameras:
        raise UsageError(f"--camera: unknown camera '{args.camera}' (choose from: {', '.join(cameras)})")
    g = model.vis.global_
    if args.width > g.offwidth or args.height > g.offheight:
        raise UsageError(f"--width/--height {args.width}x{args.height} exceed the model's off-screen buffer "
                         f"{g.offwidth}x{g.offheight}")


def publish(args: argparse.Namespace, out: Path, model: Path, results: dict[str, RunResult]) -> int:
    """The outputs asked for after the runs, into the run folder ``out``: recording, viewer stream, video,
    report. 0, or 1 if one failed."""
    status = 0
    if args.rerun or args.rerun_spawn or args.rerun_connect:
        from ..outputs import recording

        if args.rerun:
            print(f"recording: {recording.save_rrd(results, out / 'run.rrd')}")
        if args.rerun_spawn or args.rerun_connect:
            try:
                recording.stream(results, spawn=args.rerun_spawn, connect=args.rerun_connect)
                print(f"streamed to {'a spawned viewer' if args.rerun_spawn else args.rerun_connect}")
            except Exception as exc:  # noqa: BLE001 - no viewer is not fatal: the runs are saved
                print(f"run.py: error: cannot stream to a Rerun viewer: {str(exc).splitlines()[0]}", file=sys.stderr)
                status = 1
    if args.video:
        from ..outputs.video import render_video

        update, close = progress_bar("video", args.quiet, unit="frame")
        try:
            path = render_video(results, out / "run.mp4", camera=args.camera, width=args.width,
                                height=args.height, fps=args.fps, model_path=model, progress=update,
                                shadows=args.shadows)
            close()
            print(f"video: {path}")
        except (RuntimeError, ValueError, OSError) as exc:
            print(f"run.py: error: video: {str(exc).splitlines()[0]}", file=sys.stderr)
            status = 1
    if args.report:
        from ..outputs.report import build_report

        print(f"report: {build_report([out], out)}")
    return status
