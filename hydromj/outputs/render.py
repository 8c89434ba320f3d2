"""The 3D picture of the arm: the kinematic replay of logged poses, the off-screen GL context, the view
fitted to the arm, and the renderer with the reference ghost (:mod:`hydromj.outputs.video` and the Rerun recording
use them).

A run is *replayed*: its logged joint positions are set on a model and an
``MjData`` of its own (``mj_kinematics`` + ``mj_camlight`` only: no
``mj_forward``/``mj_step``, so the process-global hydraulics callback of a
:class:`~hydromj.physics.plant.Plant` is never triggered and the simulation is never
touched). The reference pose is drawn as a translucent ghost arm, a slightly
larger skin (every geom grown by :data:`GHOST_GROWTH`): where it coincides with
the arm it lies just outside the arm's surfaces and tints them evenly instead
of z-fighting.

:func:`fit_view` looks along a named camera (``iso`` by default: the side of
the arm's plane that shows the joint-3 cylinder) from the distance at which
the space the arm sweeps fills the frame. Without shadows, nothing the arm
does changes the rest of the picture, so :class:`ArmRenderer` renders the
background once and then, each frame, only the rectangle around the arm and
the ghost (through a frustum cut to it).

Rendering is off-screen: ``MUJOCO_GL=egl`` by default (Mesa's llvmpipe on a
CPU-only machine), ``osmesa`` as a fallback. The GL context is made here
rather than by ``mujoco.Renderer``, whose backend is fixed when ``mujoco`` is
first imported.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before any GL context is made

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from ..params import PlantConfig, config_from_dict, plant_config
from ..physics.linkage import linkage_coordinates
from ..physics.model_params import apply_arm
from ..physics.plant import DEFAULT_MODEL, JOINTS, MODELS_DIR, ModelError, load_model
from ..sim.simulator import RunResult

__all__ = ["Replay", "ArmRenderer", "View", "fit_view", "swept_points", "pixel_angle_deg", "run_config",
           "camera_names", "camera_forward", "GHOST_RGBA", "GHOST_GROWTH", "ARM_MODEL", "DEFAULT_CAMERA"]

#: The arm without floor, light or cameras (what the Rerun recording shows).
ARM_MODEL = MODELS_DIR / "hydro3dof.xml"
#: Colour of the reference ("ghost") arm: pale cyan, translucent.
GHOST_RGBA = (0.55, 0.9, 1.0, 0.3)
#: The ghost's skin: every geom grown by this fraction plus this many metres (outside the arm's surfaces).
GHOST_GROWTH = (0.03, 0.002)
DEFAULT_CAMERA = "iso"
#: Share of the frame the fitted view leaves around the swept arm (each side).
FRAME_MARGIN = 0.06
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480
GL_BACKENDS = ("egl", "osmesa")


# ---------------------------------------------------------------------- replay

def run_config(result: RunResult) -> PlantConfig:
    """The plant configuration a run was made with (Table 1 defaults if it was not recorded)."""
    cfg = result.meta.get("config") if result.meta else None
    return config_from_dict(cfg) if cfg else PlantConfig()


class Replay:
    """Poses a model at logged joint positions, on an ``MjData`` of its own, kinematics only.

    The cylinder linkage (barrel hinge and slide) is placed consistently with
    joint 3 by :func:`hydromj.physics.linkage.linkage_coordinates`, as :meth:`Plant.set_joint_state` does.
    """

    def __init__(self, config: PlantConfig | None = None, model_path: str | Path = DEFAULT_MODEL,
                 model: mujoco.MjModel | None = None):
        self.config = plant_config(config)
        self.model = model if model is not None else load_model(model_path)
        if model is None:  # drawn as simulated: the configured link lengths and linkage, not the MJCF's defaults
            try:
                apply_arm(self.model, self.config.arm, {})
            except KeyError as exc:
                raise ModelError(f"model lacks a named element the plant needs: {exc}") from None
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


@dataclass(frozen=True)
class View:
    """A free camera: looking at ``lookat`` (m) from ``distance`` (m), ``azimuth`` and ``elevation`` (deg)."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float

    def apply(self, camera: mujoco.MjvCamera) -> None:
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.lookat
        camera.distance, camera.azimuth, camera.elevation = self.distance, self.azimuth, self.elevation


def camera_forward(model: mujoco.MjModel, camera: str) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam < 0:
        raise ValueError(f"unknown camera '{camera}' (choose from: {', '.join(camera_names(model))}, free)")
    return -data.cam_xmat[cam].reshape(3, 3)[:, 2]  # a MuJoCo camera looks along its -z


def swept_points(replay: Replay, poses: Sequence[np.ndarray], most: int = 60, geoms=None) -> np.ndarray:
    """Corners (k, 3) of the bounding boxes of ``geoms`` (default: the arm's, the pedestal included, not the
    world's) at up to ``most`` of ``poses``."""
    m = replay.model
    geoms = np.flatnonzero(m.geom_bodyid > 0) if geoms is None else np.asarray(geoms)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = m.geom_aabb[geoms, None, :3] + signs[None] * m.geom_aabb[geoms, None, 3:]  # (g, 8, 3)
    qs = np.concatenate([np.asarray(p, float) for p in poses])
    qs = qs[np.linspace(0, len(qs) - 1, min(most, len(qs))).astype(int)] if len(qs) else np.zeros((1, 3))
    data = mujoco.MjData(m)
    out = []
    for q in qs:
        d = replay.pose(q, data)
        rot = d.geom_xmat[geoms].reshape(-1, 3, 3)
        out.append((np.einsum("gij,gkj->gki", rot, local) + d.geom_xpos[geoms, None, :]).reshape(-1, 3))
    return np.concatenate(out)


def fit_view(replay: Replay, camera: str, poses: Sequence[np.ndarray], width: int, height: int,
             margin: float = FRAME_MARGIN) -> View:
    """The free view along ``camera``'s direction that just holds the arm at every pose of ``poses``.

    The look-at point centres the swept geoms' projection; the distance is the
    least at which every corner of every geom's bounding box projects inside
    the frame less ``margin`` on each side (vertical field of view from the
    model, horizontal from the aspect ratio).
    """
    m = replay.model
    fwd = camera_forward(m, camera)
    fwd = fwd / np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.cross(right, fwd)
    pts = swept_points(replay, poses)
    basis = np.stack([right, up])
    flat = pts @ basis.T
    centre = pts.mean(axis=0)
    lookat = centre + ((flat.max(axis=0) + flat.min(axis=0)) / 2 - centre @ basis.T) @ basis
    ty = math.tan(math.radians(m.vis.global_.fovy) / 2) * (1 - 2 * margin)
    tx = ty * width / height
    for _ in range(4):  # centre the perspective projection: near parts look larger than far ones
        rel = pts - lookat
        x, y, z = rel @ right, rel @ up, rel @ fwd
        dist = float(np.max(np.maximum(np.abs(x) / tx, np.abs(y) / ty) - z))
        u, v = x / (dist + z), y / (dist + z)
        lookat = lookat + dist * ((u.max() + u.min()) / 2 * right + (v.max() + v.min()) / 2 * up)
    rel = pts - lookat
    x, y, z = rel @ right, rel @ up, rel @ fwd
    dist = float(np.max(np.maximum(np.abs(x) / tx, np.abs(y) / ty) - z))
    azimuth = math.degrees(math.atan2(fwd[1], fwd[0]))
    elevation = math.degrees(math.asin(float(np.clip(fwd[2], -1, 1))))
    return View(tuple(float(v) for v in lookat), dist, azimuth, elevation)


def pixel_angle_deg(model: mujoco.MjModel, view: View, height: int, lever: float = 0.7) -> float:
    """The joint rotation (deg) that moves a point ``lever`` metres from the joint by one pixel at the
    view's distance: errors below it do not show in the pose."""
    pixel = 2 * view.distance * math.tan(math.radians(model.vis.global_.fovy) / 2) / height
    return math.degrees(pixel / lever)


class ArmRenderer:
    """Renders the arm at a pose, optionally with a translucent ghost (a slightly larger skin) at another.

    ``camera`` is a camera of the model, or ``free`` (MuJoCo's default free
    camera); ``view`` (a :class:`View`, e.g. from :func:`fit_view`) overrides both.
    """

    def __init__(self, replay: Replay, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 camera: str = DEFAULT_CAMERA, shadows: bool = False, view: View | None = None):
        m = replay.model
        if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
            raise ValueError(f"frame {width}x{height} exceeds the model's off-screen buffer "
                             f"{m.vis.global_.offwidth}x{m.vis.global_.offheight}")
        self.replay, self.width, self.height = replay, int(width), int(height)
        self.ghost_data = mujoco.MjData(m)
        self.camera = mujoco.MjvCamera()
        if view is not None:
            view.apply(self.camera)
        elif camera == "free":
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
        self._sub = np.empty(self.height * self.width * 3, dtype=np.uint8)
        self._background: np.ndarray | None = None
        self._background_key: tuple | None = None
        self._moving = np.flatnonzero(m.body_weldid[m.geom_bodyid] != 0)  # geoms that move with a joint

    def _update(self, q, q_ghost) -> None:
        """The scene at ``q``, with the ghost at ``q_ghost`` as a slightly larger translucent skin."""
        m = self.replay.model
        d = self.replay.pose(q)
        mujoco.mjv_updateScene(m, d, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.scene)
        if q_ghost is not None:
            n0 = self.scene.ngeom
            self.replay.pose(q_ghost, self.ghost_data)
            mujoco.mjv_addGeoms(m, self.ghost_data, self.option, self.pert, mujoco.mjtCatBit.mjCAT_DYNAMIC,
                                self.scene)
            grow, margin = GHOST_GROWTH
            for i in range(n0, self.scene.ngeom):
                g = self.scene.geoms[i]
                g.size[:] = np.asarray(g.size) * (1.0 + grow) + margin
                g.rgba[:] = GHOST_RGBA
                g.matid = -1

    def render(self, q, q_ghost=None, label: str = "", label2: str = "") -> np.ndarray:
        """One RGB frame (height, width, 3) of the arm at ``q`` and the ghost at ``q_ghost``
        (``label``/``label2``: an optional text in MuJoCo's own overlay font).

        Without shadows (nothing the arm does changes the rest of the picture)
        only the rectangle around the arm and the ghost is rendered, through a
        frustum cut to it, and pasted on the background rendered once.
        """
        self._gl.make_current()
        if label or label2 or not self._background_ok():
            return self._render_full(q, q_ghost, label, label2)
        key = self._view_key()
        if self._background is None or self._background_key != key:  # the camera or the options moved
            self._background, self._background_key = self._render_background(), key
        self._update(q, q_ghost)
        rect = self._arm_rect(q, q_ghost)
        if rect is None:
            mujoco.mjr_render(self.viewport, self.scene, self.context)
            mujoco.mjr_readPixels(self._rgb, None, self.viewport, self.context)
            return self._rgb[::-1].copy()
        x0, y0, x1, y1 = rect
        cams = [self.scene.camera[0], self.scene.camera[1]]
        bottom, top, center = cams[0].frustum_bottom, cams[0].frustum_top, cams[0].frustum_center
        pix = (top - bottom) / self.height  # one pixel at the near plane
        left = center - pix * self.width / 2
        for c in cams:
            c.frustum_bottom, c.frustum_top = bottom + y0 * pix, bottom + y1 * pix
            c.frustum_center = left + (x0 + x1) / 2 * pix
        sub = mujoco.MjrRect(0, 0, x1 - x0, y1 - y0)
        mujoco.mjr_render(sub, self.scene, self.context)
        out = self._background.copy()
        buf = self._sub[: (y1 - y0) * (x1 - x0) * 3].reshape(y1 - y0, x1 - x0, 3)
        mujoco.mjr_readPixels(buf, None, sub, self.context)
        out[self.height - y1: self.height - y0, x0:x1] = buf[::-1]
        return out

    def _render_full(self, q, q_ghost=None, label: str = "", label2: str = "") -> np.ndarray:
        self._update(q, q_ghost)
        mujoco.mjr_render(self.viewport, self.scene, self.context)
        if label or label2:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT, self.viewport,
                               label, label2, self.context)
        mujoco.mjr_readPixels(self._rgb, None, self.viewport, self.context)
        return self._rgb[::-1].copy()

    def _view_key(self) -> tuple:
        """What the background depends on: the camera, the visualisation options and the render flags."""
        c = self.camera
        return (int(c.type), int(c.fixedcamid), tuple(c.lookat), float(c.distance), float(c.azimuth),
                float(c.elevation), bytes(np.asarray(self.option.geomgroup, np.uint8)),
                bytes(np.asarray(self.option.flags, np.uint8)), bytes(np.asarray(self.scene.flags, np.uint8)))

    def _background_ok(self) -> bool:
        """Whether the picture outside the moving arm is the same in every frame: no shadows or reflections."""
        flags = self.scene.flags
        return not (flags[mujoco.mjtRndFlag.mjRND_SHADOW] or flags[mujoco.mjtRndFlag.mjRND_REFLECTION])

    def _render_background(self) -> np.ndarray:
        """The picture without the moving geoms (the floor, the sky, the pedestal): made fully transparent."""
        self._update(np.zeros(len(JOINTS)), None)
        moving = set(self._moving.tolist())
        for i in range(self.scene.ngeom):
            g = self.scene.geoms[i]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid in moving:
                g.rgba[3] = 0.0
        mujoco.mjr_render(self.viewport, self.scene, self.context)
        mujoco.mjr_readPixels(self._rgb, None, self.viewport, self.context)
        return self._rgb[::-1].copy()

    def _arm_rect(self, q, q_ghost, pad: int = 3):
        """The pixel rectangle (x0, y0, x1, y1; GL's bottom-left origin) holding the arm and the ghost, from
        their geoms' bounding boxes; None when it is most of the frame anyway."""
        c0, c1 = self.scene.camera[0], self.scene.camera[1]
        pos = (np.asarray(c0.pos) + np.asarray(c1.pos)) / 2
        fwd, up = np.asarray(c0.forward, float), np.asarray(c0.up, float)
        right = np.cross(fwd, up)
        poses = [q] if q_ghost is None else [q, q_ghost]
        pts = swept_points(self.replay, [np.asarray(poses, float)], geoms=self._moving) - pos
        depth = pts @ fwd
        if np.any(depth <= c0.frustum_near):
            return None
        near, bottom, top, center = c0.frustum_near, c0.frustum_bottom, c0.frustum_top, c0.frustum_center
        pix = (top - bottom) / self.height
        x = ((pts @ right) / depth * near - (center - pix * self.width / 2)) / pix
        y = ((pts @ up) / depth * near - bottom) / pix
        x0, x1 = max(0, int(np.floor(x.min())) - pad), min(self.width, int(np.ceil(x.max())) + pad)
        y0, y1 = max(0, int(np.floor(y.min())) - pad), min(self.height, int(np.ceil(y.max())) + pad)
        if x1 <= x0 or y1 <= y0 or (x1 - x0) * (y1 - y0) > 0.8 * self.width * self.height:
            return None
        return x0, y0, x1, y1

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
