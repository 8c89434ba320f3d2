"""Headless videos of saved runs, and the kinematic replay that the Rerun recording shares.

A video is made by *replaying* a run's logged joint positions on a model and an
``MjData`` of its own (``mj_kinematics`` + ``mj_camlight`` only: no
``mj_forward``/``mj_step``, so the process-global hydraulics callback of a
:class:`~hydromj.plant.Plant` is never triggered and the simulation is never
touched). The reference pose is drawn as a translucent ghost arm so the
tracking error shows.

Rendering is off-screen: ``MUJOCO_GL=egl`` by default (Mesa's llvmpipe on a
CPU-only machine), ``osmesa`` as a fallback. The GL context is made here
rather than by ``mujoco.Renderer``, whose backend is fixed when ``mujoco`` is
first imported. ffmpeg comes from ``imageio-ffmpeg`` where none is on the PATH.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before any GL context is made

import math
import shutil
from pathlib import Path
from typing import Mapping, Sequence

import mujoco
import numpy as np

from .params import PlantConfig, config_from_dict
from .nominal import linkage_coordinates
from .plant import DEFAULT_MODEL, JOINTS, MODELS_DIR, load_model
from .simulator import RunResult, named_runs

#: The arm without floor, light or cameras (what the Rerun recording shows).
ARM_MODEL = MODELS_DIR / "hydro3dof.xml"
#: Colour of the reference ("ghost") arm: pale cyan, translucent.
GHOST_RGBA = (0.55, 0.9, 1.0, 0.3)
DEFAULT_CAMERA = "iso"
DEFAULT_WIDTH, DEFAULT_HEIGHT, DEFAULT_FPS = 640, 480, 30.0
GL_BACKENDS = ("egl", "osmesa")


# ---------------------------------------------------------------------- replay

def run_config(result: RunResult) -> PlantConfig:
    """The plant configuration a run was made with (Table 1 defaults if it was not recorded)."""
    cfg = result.meta.get("config") if result.meta else None
    return config_from_dict(cfg) if cfg else PlantConfig()


class Replay:
    """Poses a model at logged joint positions, on an ``MjData`` of its own, kinematics only.

    The cylinder linkage (barrel hinge and slide) is placed consistently with
    joint 3 by :func:`hydromj.nominal.linkage_coordinates`, as :meth:`Plant.set_joint_state` does.
    """

    def __init__(self, config: PlantConfig | None = None, model_path: str | Path = DEFAULT_MODEL,
                 model: mujoco.MjModel | None = None):
        self.config = config or PlantConfig()
        self.model = model if model is not None else load_model(model_path)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._jq = np.array([m.joint(n).qposadr[0] for n in JOINTS])
        self._barrel_q = int(m.joint("barrel_hinge").qposadr[0])
        self._cyl_q = int(m.joint("cylinder").qposadr[0])

    def pose(self, q, data: mujoco.MjData | None = None) -> mujoco.MjData:
        """Place the arm at joint positions ``q`` (rad) and update body, geom and camera poses."""
        d = self.data if data is None else data
        q = np.asarray(q, dtype=float)
        d.qpos[self._jq] = q
        phi, x, _, _ = linkage_coordinates(float(q[2]), 0.0, self.config.arm)
        d.qpos[self._barrel_q], d.qpos[self._cyl_q] = phi, x
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_camlight(self.model, d)
        return d

    def body_poses(self, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (n, nbody, 3) and quaternions (n, nbody, 4, w x y z) of every body."""
        qs = np.asarray(qs, dtype=float)
        xpos = np.empty((len(qs), self.model.nbody, 3))
        xquat = np.empty((len(qs), self.model.nbody, 4))
        for k, q in enumerate(qs):
            d = self.pose(q)
            xpos[k], xquat[k] = d.xpos, d.xquat
        return xpos, xquat


def frame_times(time: np.ndarray, fps: float) -> np.ndarray:
    """Video frame instants: every 1/fps from the run's first to its last logged instant."""
    if len(time) == 0:
        return np.zeros(0)
    span = float(time[-1] - time[0])
    return time[0] + np.arange(int(math.floor(span * fps + 1e-9)) + 1) / fps


def sample(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` (n, k) at instants ``at``."""
    return np.stack([np.interp(at, time, values[:, j]) for j in range(values.shape[1])], axis=1)


# ---------------------------------------------------------------------- GL

def _gl_context(width: int, height: int):
    """An off-screen GL context: ``$MUJOCO_GL`` (egl by default) first, then the other backend."""
    wanted = os.environ.get("MUJOCO_GL", "egl").lower().strip()
    order = [wanted] + [b for b in GL_BACKENDS if b != wanted]
    errors = []
    for backend in order:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            elif backend == "osmesa":
                if os.environ.get("PYOPENGL_PLATFORM", "osmesa") != "osmesa":
                    os.environ["PYOPENGL_PLATFORM"] = "osmesa"  # undo what a failed egl import set
                from mujoco.osmesa import GLContext
            elif backend == "glfw":
                from mujoco.glfw import GLContext
            else:
                errors.append(f"{backend}: not an off-screen backend")
                continue
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx, backend
        except Exception as exc:  # noqa: BLE001 - any failure means: try the next backend
            errors.append(f"{backend}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
    raise RuntimeError("no off-screen OpenGL backend works (" + "; ".join(errors) + ")")


class ArmRenderer:
    """Renders the arm at a pose, optionally with a translucent ghost at another pose."""

    def __init__(self, replay: Replay, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 camera: str = DEFAULT_CAMERA, shadows: bool = False):
        m = replay.model
        if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
            raise ValueError(f"frame {width}x{height} exceeds the model's off-screen buffer "
                             f"{m.vis.global_.offwidth}x{m.vis.global_.offheight}")
        self.replay, self.width, self.height = replay, int(width), int(height)
        self.ghost_data = mujoco.MjData(m)
        self.camera = mujoco.MjvCamera()
        if camera == "free":
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
            mujoco.mjv_defaultFreeCamera(m, self.camera)
        else:
            cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam_id < 0:
                raise ValueError(f"unknown camera '{camera}' (choose from: {', '.join(camera_names(m))}, free)")
            self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
            self.camera.fixedcamid = cam_id
        self.option = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        self.scene = mujoco.MjvScene(m, maxgeom=2 * m.ngeom + 100)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(shadows)
        self._gl, self.backend = _gl_context(self.width, self.height)
        self.context = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.viewport = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def render(self, q, q_ghost=None, label: str = "", label2: str = "") -> np.ndarray:
        """One RGB frame (height, width, 3) of the arm at ``q`` and the ghost at ``q_ghost``."""
        m = self.replay.model
        self._gl.make_current()
        d = self.replay.pose(q)
        mujoco.mjv_updateScene(m, d, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        if q_ghost is not None:
            n0 = self.scene.ngeom
            self.replay.pose(q_ghost, self.ghost_data)
            mujoco.mjv_addGeoms(m, self.ghost_data, self.option, self.pert, mujoco.mjtCatBit.mjCAT_DYNAMIC,
                                self.scene)
            for i in range(n0, self.scene.ngeom):
                g = self.scene.geoms[i]
                g.rgba[:] = GHOST_RGBA
                g.matid = -1
        mujoco.mjr_render(self.viewport, self.scene, self.context)
        if label or label2:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self.viewport,
                               label, label2, self.context)
        mujoco.mjr_readPixels(self._rgb, None, self.viewport, self.context)
        return self._rgb[::-1].copy()

    def close(self) -> None:
        if self._gl is not None:
            self.context.free()
            self._gl.free()
            self._gl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def camera_names(model: mujoco.MjModel) -> list[str]:
    return [model.camera(i).name for i in range(model.ncam)]


# ---------------------------------------------------------------------- video

def _ensure_ffmpeg():
    import mediapy

    if shutil.which("ffmpeg") is None:
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy


def render_video(results: RunResult | Mapping[str, RunResult] | Sequence[RunResult], path: str | Path, *,
                 camera: str = DEFAULT_CAMERA, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 fps: float = DEFAULT_FPS, ghost: bool = True, shadows: bool = False,
                 model_path: str | Path = DEFAULT_MODEL, progress=None) -> Path:
    """Write an mp4 of one run, or of several side by side (each panel ``width`` x ``height``).

    Frames are at :func:`frame_times` of the first run; every panel shows its
    arm at the logged position and, with ``ghost``, the reference as a
    translucent arm, labelled with the controller, the time and the error.
    ``progress(done, total)`` is called after every frame.
    """
    runs = named_runs(results)
    if not runs:
        raise ValueError("no run to render")
    if width <= 0 or height <= 0 or width % 2 or height % 2:
        raise ValueError(f"frame size must be positive and even (H.264), got {width}x{height}")
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps must be positive, got {fps}")
    mediapy = _ensure_ffmpeg()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    first = runs[0][1]
    times = frame_times(first.time, fps)
    tracks = []
    for name, r in runs:
        at = np.clip(times, r.time[0], r.time[-1]) if len(r.time) else times
        tracks.append((name, at, sample(r.time, r.position, at), sample(r.time, r.reference, at)))
    replay = Replay(run_config(first), model_path)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")  # never a truncated file under the final name
    try:
        with ArmRenderer(replay, width, height, camera, shadows) as renderer, \
                mediapy.VideoWriter(partial, shape=(height, width * len(runs)), fps=fps,
                                     ffmpeg_args=["-preset", "veryfast"]) as writer:
            for k, t in enumerate(times):
                panels = []
                for name, at, q, qr in tracks:
                    err = np.abs(q[k] - qr[k]) * 180.0 / math.pi
                    label2 = f"t = {at[k]:5.2f} s   |e| = {err[0]:.1f} {err[1]:.1f} {err[2]:.1f} deg"
                    panels.append(renderer.render(q[k], qr[k] if ghost else None, name.upper(), label2))
                writer.add_image(np.concatenate(panels, axis=1))
                if progress is not None:
                    progress(k + 1, len(times))
        os.replace(partial, path)
    except BaseException:  # Ctrl-C included: drop the unfinished file
        partial.unlink(missing_ok=True)
        raise
    return path


__all__ = ["Replay", "ArmRenderer", "render_video", "frame_times", "run_config", "GHOST_RGBA"]


def render_frames(results: RunResult | Mapping[str, RunResult] | Sequence[RunResult], *,
                  camera: str = DEFAULT_CAMERA, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                  fps: float = DEFAULT_FPS, ghost: bool = True, shadows: bool = False,
                  model_path: str | Path = DEFAULT_MODEL, progress=None) -> np.ndarray:
    """The frames :func:`render_video` would write, as a ``(frames, height, width * runs, 3)`` uint8 array.

    For notebooks, with nothing written to disk: ``mediapy.show_video(render_frames(result), fps=30)``.
    A 20 s run at 30 fps and 640x480 is about 550 MB of frames; pass a smaller size or fps, or a clipped
    run, for long runs. A frame larger than the model's off-screen buffer enlarges the buffer.
    """
    runs = named_runs(results)
    if not runs:
        raise ValueError("no run to render")
    if not (fps > 0 and math.isfinite(fps)) or width <= 0 or height <= 0:
        raise ValueError(f"need a positive frame size and fps, got {width}x{height} at {fps}")
    times = frame_times(runs[0][1].time, fps)
    replay = Replay(run_config(runs[0][1]), model_path)
    vis = replay.model.vis.global_
    vis.offwidth, vis.offheight = max(vis.offwidth, width), max(vis.offheight, height)
    frames = np.empty((len(times), height, width * len(runs), 3), dtype=np.uint8)
    with ArmRenderer(replay, width, height, camera, shadows) as renderer:
        for i, (name, r) in enumerate(runs):
            at = np.clip(times, r.time[0], r.time[-1]) if len(r.time) else times
            q, qr = sample(r.time, r.position, at), sample(r.time, r.reference, at)
            for k in range(len(times)):
                err = np.abs(q[k] - qr[k]) * 180.0 / math.pi
                label2 = f"t = {at[k]:5.2f} s   |e| = {err[0]:.1f} {err[1]:.1f} {err[2]:.1f} deg"
                frames[k, :, i * width:(i + 1) * width] = renderer.render(q[k], qr[k] if ghost else None,
                                                                           name.upper(), label2)
                if progress is not None:
                    progress(i * len(times) + k + 1, len(times) * len(runs))
    return frames


__all__ += ["render_frames"]
