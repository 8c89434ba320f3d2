"""Headless videos of saved runs: one panel per controller, side by side, with the error shown.

Each panel is the arm replayed at its logged positions with the reference as a
ghost (:mod:`hydromj.outputs.render`: the view fitted to the space the arms sweep,
along the ``iso`` camera that shows the cylinder), and
:class:`hydromj.outputs.overlay.Overlay`: the controller (in its
:mod:`hydromj.outputs.style` colour and order), the time, the error per joint in m°
or degrees, and, where the error is below a pixel, a magnified inset.

Frames are rendered in ``workers`` processes (chunks of consecutive frames,
each encoded on its own and joined without re-encoding), one llvmpipe thread
each; a panel whose pose and time did not change since the previous frame
(a run that stopped early) is not rendered again. ffmpeg comes from
``imageio-ffmpeg`` where none is on the PATH.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before any GL context is made

import math
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..params import PlantConfig
from ..physics.plant import DEFAULT_MODEL
from .render import (ARM_MODEL, DEFAULT_CAMERA, DEFAULT_HEIGHT, DEFAULT_WIDTH, GHOST_GROWTH, GHOST_RGBA,
                     ArmRenderer, Replay, View, camera_forward, camera_names, fit_view, pixel_angle_deg,
                     run_config, swept_points)
from ..sim.simulator import RAD2DEG, RunResult, named_runs
from .style import colors_for, display_name, order_key
from .overlay import Overlay, nice_ceiling

__all__ = ["render_video", "render_frames", "frame_times", "sample", "default_workers", "Replay", "ArmRenderer", "View", "fit_view",
           "swept_points", "pixel_angle_deg", "run_config", "camera_names", "GHOST_RGBA", "GHOST_GROWTH",
           "ARM_MODEL", "DEFAULT_CAMERA"]

DEFAULT_FPS = 30.0
#: Frames per chunk of parallel rendering (each chunk is encoded on its own).
CHUNK_FRAMES = 60


def frame_times(time: np.ndarray, fps: float) -> np.ndarray:
    """Video frame instants: every 1/fps from the run's first to its last logged instant."""
    if len(time) == 0:
        return np.zeros(0)
    span = float(time[-1] - time[0])
    return time[0] + np.arange(int(math.floor(span * fps + 1e-9)) + 1) / fps


def sample(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (n, k) at instants ``at``."""
    return np.stack([np.interp(at, time, values[:, j]) for j in range(values.shape[1])], axis=1)


# ---------------------------------------------------------------------- video

_MEDIAPY_DEFAULT_FFMPEG = "ffmpeg"  # mediapy's own setting until someone calls mediapy.set_ffmpeg


def _ensure_ffmpeg():
    """mediapy, pointed at imageio-ffmpeg's ffmpeg only where it would find none: a user's own
    mediapy.set_ffmpeg choice, or an ffmpeg on PATH, is left as it is."""
    import mediapy

    setting = getattr(getattr(mediapy, "_config", None), "ffmpeg_name_or_path", _MEDIAPY_DEFAULT_FFMPEG)
    if setting == _MEDIAPY_DEFAULT_FFMPEG and shutil.which("ffmpeg") is None:
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy


def _ffmpeg_exe() -> str:
    exe = shutil.which("ffmpeg")
    if exe is None:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
    return exe


@dataclass
class _Job:
    """What a worker needs to render frames [start, stop) of every panel into ``path``."""

    config: PlantConfig
    model_path: str
    camera: str
    view: View | None
    width: int
    height: int
    fps: float
    shadows: bool
    ghost: bool
    overlays: list[Overlay]
    times: np.ndarray  # (panels, frames): the instant each panel shows
    q: np.ndarray  # (panels, frames, 3) rad
    q_ref: np.ndarray  # (panels, frames, 3) rad
    path: str
    threads: int = 0  # ffmpeg and llvmpipe threads (0: their defaults)


_WORKER: dict = {}


def _renderer_for(job: _Job) -> ArmRenderer:
    """One renderer per worker process and setting (a GL context is costly to make)."""
    key = (job.model_path, job.camera, job.view, job.width, job.height, job.shadows, repr(job.config))
    r = _WORKER.get("renderer")
    if _WORKER.get("key") != key:
        if r is not None:
            r.close()
        replay = Replay(job.config, job.model_path)
        vis = replay.model.vis.global_  # a frame larger than the model's off-screen buffer enlarges it
        vis.offwidth, vis.offheight = max(vis.offwidth, job.width), max(vis.offheight, job.height)
        r = ArmRenderer(replay, job.width, job.height, job.camera, job.shadows, job.view)
        _WORKER.update(key=key, renderer=r)
    return r


def _frames(job: _Job):
    """Every frame of the job's chunk (all panels side by side, overlays drawn), in order."""
    renderer = _renderer_for(job)
    npanel, nframe = job.times.shape
    last: list = [None] * npanel
    for k in range(nframe):
        panels = []
        for p in range(npanel):
            state = (job.times[p, k], job.q[p, k].tobytes(), job.q_ref[p, k].tobytes())
            if last[p] is not None and last[p][0] == state:  # nothing moved: the same picture
                panels.append(last[p][1])
                continue
            rgb = renderer.render(job.q[p, k], job.q_ref[p, k] if job.ghost else None)
            err = (job.q[p, k] - job.q_ref[p, k]) * RAD2DEG
            img = job.overlays[p].draw(rgb, float(job.times[p, k]), err)
            last[p] = (state, img)
            panels.append(img)
        yield np.concatenate(panels, axis=1)


def _render_chunk(job: _Job, progress=None, first: int = 0, total: int = 0) -> int:
    """Render and encode one chunk of frames; returns the number of frames written."""
    mediapy = _ensure_ffmpeg()
    npanel, nframe = job.times.shape
    args = ["-preset", "veryfast"] + (["-threads", str(job.threads)] if job.threads else [])
    with mediapy.VideoWriter(job.path, shape=(job.height, job.width * npanel), fps=job.fps,
                             ffmpeg_args=args) as writer:
        for k, frame in enumerate(_frames(job)):
            writer.add_image(frame)
            if progress is not None:
                progress(first + k + 1, total)
    return nframe


def _worker_main(jobs_file: str) -> None:
    """A rendering process: render the pickled chunks, printing 1 for each frame as it is done."""
    import pickle
    import sys

    with open(jobs_file, "rb") as fh:
        jobs = pickle.load(fh)
    for job in jobs:  # one line per frame, so that the parent's bar moves frame by frame
        _render_chunk(job, progress=lambda done, total: print(1, flush=True))
    sys.stdout.flush()


def _join_segments(parts: Sequence[Path], path: Path) -> None:
    """Concatenate H.264 segments of one encoding into ``path`` without re-encoding.

    Each mp4 segment is remuxed to MPEG-TS and the streams are joined with ffmpeg's concat protocol: joining
    the mp4s with the concat demuxer gave 123 decoded frames for 121 written and a 29.51 fps header.
    """
    streams = [p.with_suffix(".ts") for p in parts]
    try:
        for part, ts in zip(parts, streams):
            _ffmpeg(["-i", str(part), "-c", "copy", "-bsf:v", "h264_mp4toannexb", "-f", "mpegts", str(ts)])
        _ffmpeg(["-i", "concat:" + "|".join(str(ts) for ts in streams), "-c", "copy", "-movflags", "+faststart",
                 str(path)])
    finally:
        for ts in streams:
            ts.unlink(missing_ok=True)


def _ffmpeg(args: list[str]) -> None:
    proc = subprocess.run([_ffmpeg_exe(), "-y", "-loglevel", "error", *args], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"ffmpeg could not join the video segments: {proc.stderr.strip().splitlines()[-1:]}")


def default_workers(frames: int) -> int:
    """Worker processes for ``frames`` frames: one per core, none for a video of one chunk or less."""
    return 1 if frames <= CHUNK_FRAMES else max(1, min(os.cpu_count() or 1, math.ceil(frames / CHUNK_FRAMES)))


def render_video(results: RunResult | Mapping[str, RunResult] | Sequence[RunResult], path: str | Path, *,
                 camera: str = DEFAULT_CAMERA, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 fps: float = DEFAULT_FPS, ghost: bool = True, shadows: bool = False, fit: bool = True,
                 inset: bool | None = None, workers: int | None = None,
                 model_path: str | Path = DEFAULT_MODEL, progress=None) -> Path:
    """Write an mp4 of one run, or of several side by side (each panel ``width`` x ``height``).

    Frames are at :func:`frame_times` of the first run; panels come in
    :mod:`hydromj.outputs.style`'s order. Every panel shows its arm at the logged
    position and, with ``ghost``, the reference as a translucent skin, with the
    controller's name, the time and the error per joint. ``fit``: frame the
    space the arms sweep (:func:`fit_view`) along ``camera``'s direction
    (otherwise the camera as the model has it). ``inset``: the magnified error
    bars; None shows them on the panels whose error after the first second is
    below a pixel (:func:`pixel_angle_deg`). ``workers``: rendering processes
    (default: :func:`default_workers`; 1 renders here). ``progress(done,
    total)`` is called as frames are done.
    """
    if width <= 0 or height <= 0 or width % 2 or height % 2:
        raise ValueError(f"frame size must be positive and even (H.264), got {width}x{height}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    job, at, qs, qrs = _plan(results, camera, width, height, fps, ghost, shadows, fit, inset, model_path)
    _ensure_ffmpeg()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = at.shape[1]
    nworkers = default_workers(n) if workers is None else min(workers, n)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")  # never a truncated file under the final name
    try:
        if nworkers <= 1:
            _render_chunk(_Job(times=at, q=qs, q_ref=qrs, path=str(partial), **job), progress, 0, n)
        else:
            _render_parallel(job, at, qs, qrs, partial, nworkers, progress)
        os.replace(partial, path)
    except BaseException:  # Ctrl-C included: drop the unfinished file
        partial.unlink(missing_ok=True)
        raise
    return path


def render_frames(results: RunResult | Mapping[str, RunResult] | Sequence[RunResult], *,
                  camera: str = DEFAULT_CAMERA, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                  fps: float = DEFAULT_FPS, ghost: bool = True, shadows: bool = False, fit: bool = True,
                  inset: bool | None = None, model_path: str | Path = DEFAULT_MODEL, progress=None) -> np.ndarray:
    """The frames :func:`render_video` would write, as a ``(frames, height, width * runs, 3)`` uint8 array.

    For notebooks, with nothing written to disk: ``mediapy.show_video(render_frames(result), fps=30)``.
    A 20 s run at 30 fps and 640x480 is about 550 MB of frames; pass a smaller size or fps, or a clipped
    run, for long runs. A frame larger than the model's off-screen buffer enlarges the buffer. Rendered
    in this process.
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"need a positive frame size and fps, got {width}x{height} at {fps}")
    _ensure_ffmpeg()  # mediapy.show_video, the frames' next stop, needs an ffmpeg and the machines have none
    job, at, qs, qrs = _plan(results, camera, width, height, fps, ghost, shadows, fit, inset, model_path)
    n = at.shape[1]
    frames = np.empty((n, height, width * at.shape[0], 3), dtype=np.uint8)
    for k, frame in enumerate(_frames(_Job(times=at, q=qs, q_ref=qrs, path="", **job))):
        frames[k] = frame
        if progress is not None:
            progress(k + 1, n)
    return frames


def _plan(results, camera, width, height, fps, ghost, shadows, fit, inset, model_path):
    """What every frame needs: the job's settings, and per panel the instants, poses and reference poses
    ((panels, frames) and (panels, frames, 3) arrays), panels in style order."""
    runs = named_runs(results)
    if not runs:
        raise ValueError("no run to render")
    runs = sorted(runs, key=lambda nr: order_key(nr[0]))
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps must be positive, got {fps}")
    first = runs[0][1]
    times = frame_times(first.time, fps)
    at, qs, qrs = [], [], []
    for _, r in runs:
        a = np.clip(times, r.time[0], r.time[-1]) if len(r.time) else times
        at.append(a)
        qs.append(sample(r.time, r.position, a))
        qrs.append(sample(r.time, r.reference, a))
    config = run_config(first)
    replay = Replay(config, model_path)
    if camera != "free":
        camera_forward(replay.model, camera)  # an unknown camera fails here, before anything is written
    view = fit_view(replay, camera, qs + qrs, width, height) if fit and camera != "free" else None
    overlays = _overlays(runs, qs, qrs, at, replay.model, view, width, height, inset)
    job = dict(config=config, model_path=str(model_path), camera=camera, view=view, width=width, height=height,
               fps=fps, shadows=shadows, ghost=ghost, overlays=overlays)
    return job, np.stack(at), np.stack(qs), np.stack(qrs)


def _overlays(runs, qs, qrs, at, model, view, width, height, inset) -> list[Overlay]:
    """One overlay per panel; the inset's per-joint full scale is shared by the panels that show it."""
    names = [n for n, _ in runs]
    colors = colors_for([r.controller if n == r.controller else n for n, r in runs])
    late_max = []
    for q, qr, a in zip(qs, qrs, at):
        late = a >= a[0] + 1.0
        e = np.abs(q - qr)[late] * RAD2DEG if late.any() else np.abs(q - qr) * RAD2DEG
        late_max.append(e.max(axis=0) if len(e) else np.zeros(3))
    if inset is None:  # per joint and frame: where the error is below a pixel (see Overlay.inset_below_deg)
        threshold = pixel_angle_deg(model, view, height) if view is not None else 0.0
        shows = [bool(np.any(m < threshold)) for m in late_max]
    else:
        threshold = math.inf
        shows = [bool(inset)] * len(runs)
    scale = None
    if any(shows):  # each joint's full scale: the largest sub-pixel error any panel shows on it
        peak = np.max([np.minimum(m, threshold) for m, s in zip(late_max, shows) if s], axis=0)
        scale = tuple(nice_ceiling(float(v)) for v in peak)
    return [Overlay(display_name(n), c, width, height, scale if s else None, threshold)
            for n, c, s in zip(names, colors, shows)]


def _render_parallel(job: dict, at, qs, qrs, path: Path, nworkers: int, progress) -> Path:
    """Chunks of frames in ``nworkers`` fresh Python processes (one llvmpipe thread each), joined in order.

    Plain subprocesses rather than multiprocessing: nothing of the caller's
    ``__main__`` is imported again, and no GL state is forked.
    """
    import pickle
    import sys

    n = at.shape[1]
    size = max(1, min(CHUNK_FRAMES, math.ceil(n / nworkers)))
    bounds = [(k, min(k + size, n)) for k in range(0, n, size)]
    env = dict(os.environ, LP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[2])]
                                          + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    with tempfile.TemporaryDirectory(prefix=f".{path.name}.", dir=path.parent) as tmp:
        parts = [Path(tmp) / f"part{i:05d}.mp4" for i in range(len(bounds))]
        jobs = [_Job(times=at[:, a:b], q=qs[:, a:b], q_ref=qrs[:, a:b], path=str(p), threads=1, **job)
                for (a, b), p in zip(bounds, parts)]
        procs = []
        for w in range(nworkers):
            jobs_file = Path(tmp) / f"jobs{w}.pkl"
            jobs_file.write_bytes(pickle.dumps(jobs[w::nworkers]))  # interleaved: the workers finish together
            procs.append(subprocess.Popen([sys.executable, "-c", "import sys; from hydromj.outputs.video import "
                                           "_worker_main; _worker_main(sys.argv[1])", str(jobs_file)],
                                          env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        done = 0
        try:
            import selectors

            sel = selectors.DefaultSelector()
            for proc in procs:
                sel.register(proc.stdout, selectors.EVENT_READ)
            open_ = len(procs)
            pending: dict[int, bytes] = {}
            while open_:
                for key, _ in sel.select():
                    # the raw pipe, not readline(): a buffered reader would hold lines select() cannot see
                    fd = key.fileobj.fileno()
                    chunk = os.read(fd, 65536)
                    if not chunk:
                        sel.unregister(key.fileobj)
                        open_ -= 1
                        continue
                    *lines, pending[fd] = (pending.get(fd, b"") + chunk).split(b"\n")
                    for line in lines:
                        if line.strip():
                            done += int(line)
                            if progress is not None:
                                progress(done, n)
            for proc in procs:
                err = proc.stderr.read()
                if proc.wait() != 0:
                    raise RuntimeError(f"a video worker failed: {(err.strip().splitlines() or ['?'])[-1]}")
        finally:
            for proc in procs:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        tmp_out = Path(tmp) / path.name
        _join_segments(parts, tmp_out)
        os.replace(tmp_out, path)
    return path
