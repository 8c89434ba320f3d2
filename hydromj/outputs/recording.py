"""Rerun recordings of saved runs: time series, controller signals and the arm in 3D.

Everything is logged after the run, from its :class:`~hydromj.sim.simulator.RunResult`,
in batches (``rr.send_columns``) on a ``sim_time`` timeline (a duration in
seconds), so recording never touches the simulation loop. The 3D arm is
replayed from the logged joint positions (:class:`hydromj.outputs.video.Replay`,
kinematics only) and drawn with ``rerun-loader-mjcf`` from the MJCF that ran (:func:`arm_model`: the
stock arm without its scene, or a user's ``--model`` as given); the reference pose is a translucent
ghost arm.

Controllers come in :mod:`hydromj.outputs.style`'s order and colours; every series is
named with its unit (``BSMC q1 [deg]``; the reference is ``reference``), head
pressures in the controller's colour and rod pressures in a lighter shade of it.
The blueprint's 3D views look at the space the arm and the payload sweep over
the run (from the model's geometry, :func:`hydromj.outputs.video.swept_points`) along
the video's default camera, and each plot's legend sits in the corner its
curves leave free.

Entity layout, per controller ``c`` (``pid``, ``bsmc``, ``absmc``, ...) and joint ``j`` = 1..3::

    /c/joint<j>/reference, position, error      deg
    /c/joint<j>/torque                          N m   (actual, J F)
    /c/joint<j>/torque_error                    N m   (signal torque_desired - torque, when the controller has it)
    /c/joint<j>/head_pressure, rod_pressure     bar
    /c/joint<j>/command                         V     (valve command)
    /c/payload                                  N
    /c/signals/<name>[/<component>]             the controller's signals, as logged (SI), each series named
                                                with its unit where the controller declares it
                                                (``signal_units``); 3-vectors as joint1..3, other shapes as 1..k
    /c/scene/arm/...                            the arm (geometry once, body transforms every logged instant, <= 100 Hz)
    /c/scene/reference/...                      the ghost arm at the reference pose

Open a saved recording with ``rerun run.rrd`` (``pip install rerun-sdk`` ships the viewer).
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import socket
import sys
import urllib.parse
from pathlib import Path
from typing import Iterator, Sequence

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..physics.plant import DEFAULT_MODEL, load_model
from ..sim.simulator import RunResult, named_runs
from .style import color_of, display_name, order_key, rgb255
from .render import ARM_MODEL, DEFAULT_CAMERA, GHOST_RGBA, Replay, camera_forward, run_config, swept_points

__all__ = ["viewer_problem", "arm_model", "save_rrd", "stream", "log_runs", "log_run", "blueprint", "signal_components", "signal_unit",
           "TIMELINE", "JOINT_SERIES", "viewer_url", "scene_eye", "legend_corner", "series_name", "REFERENCE_NAME"]

TIMELINE = "sim_time"
APP_ID = "hydromj"
RAD2DEG = 180.0 / math.pi
PA2BAR = 1e-5
#: Highest rate (Hz) of the 3D body transforms.
TRANSFORM_RATE = 100.0

#: Per-joint series: entity leaf -> (label, unit, function of the run giving (n, 3) values in that unit).
JOINT_SERIES = {
    "reference": ("q_d", "deg", lambda r: r.reference * RAD2DEG),
    "position": ("q", "deg", lambda r: r.position * RAD2DEG),
    "error": ("e", "deg", lambda r: r.error * RAD2DEG),
    "torque": ("tau", "N m", lambda r: r.torque),
    "head_pressure": ("head pressure P1", "bar", lambda r: r.head_pressure * PA2BAR),
    "rod_pressure": ("rod pressure P2", "bar", lambda r: r.rod_pressure * PA2BAR),
    "command": ("u", "V", lambda r: r.command),
}
DESIRED_TORQUE = "torque_desired"
#: The name of the reference series (the same for every controller).
REFERENCE_NAME = "reference"
#: The reference's line colour (grey).
REFERENCE_COLOR = (90, 90, 90)
#: Opacity of the ghost (reference) arm in the 3D views.
GHOST_OPACITY = 0.45


# ---------------------------------------------------------------------- helpers

def arm_model(model_path: str | Path | None = None, result: RunResult | None = None) -> Path:
    """The MJCF the 3D views draw, so that the recording shows the arm that ran: ``model_path``, else the
    model ``result`` records it ran on (where that file still is), else the stock one. The stock model is
    drawn as its arm alone, without its scene's floor and light; a user's ``--model`` as it is (its world's
    geoms too: which of its files holds the arm is the user's)."""
    if model_path is None and result is not None:
        recorded = result.meta.get("model")
        model_path = recorded if recorded and Path(recorded).is_file() else None
    if model_path is None or Path(model_path).resolve() == DEFAULT_MODEL.resolve():
        return ARM_MODEL
    return Path(model_path)


def _as_runs(results) -> dict[str, RunResult]:
    """The runs by entity prefix, in :mod:`hydromj.outputs.style`'s order."""
    return dict(sorted(named_runs(results), key=lambda nr: order_key(nr[0])))


def _color(name: str, index: int) -> tuple[int, int, int]:
    return rgb255(color_of(name, index))


def _lighter(color, share: float = 0.55) -> tuple[int, int, int]:
    """``color`` mixed with white (the rod pressure beside the head pressure's full colour)."""
    return tuple(int(round(c + (255 - c) * share)) for c in color)


def series_name(prefix: str, leaf: str, joint: int, who: str | None = None) -> str:
    """A series' legend name, with its unit: ``reference``, ``BSMC q1 [deg]``, ``BSMC rod pressure P2 [bar]``;
    ``who`` (default the display name of ``prefix``) names the run, e.g. with its form (``RunResult.label``)."""
    if leaf == "reference":
        return REFERENCE_NAME
    label, unit, _ = JOINT_SERIES[leaf]
    who = who or display_name(prefix)
    if leaf in ("head_pressure", "rod_pressure"):
        return f"{who} {label} [{unit}]"
    return f"{who} {label}{joint} [{unit}]"


def signal_unit(units: dict, name: str, index: int, count: int) -> str:
    """The unit of component ``index`` of ``count`` of signal ``name`` (``meta["signal_units"]``: one unit for
    all, or one per joint), "" where the controller declared none."""
    unit = units.get(name, "")
    if isinstance(unit, str):
        return unit
    return str(unit[index]) if len(unit) == count else ""


def signal_components(name: str, values: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Entity path (under ``signals/``) and (n,) column of every scalar in a signal."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return [(name, values)]
    flat = values.reshape(len(values), -1)
    if flat.shape[1] == 3 and values.ndim == 2:
        return [(f"{name}/joint{i + 1}", flat[:, i]) for i in range(3)]
    return [(f"{name}/{i + 1}", flat[:, i]) for i in range(flat.shape[1])]


def transform_stride(result: RunResult) -> int:
    """Every how many logged instants the 3D transforms are logged (<= TRANSFORM_RATE)."""
    if len(result.time) < 2:
        return 1
    dt = float(result.time[1] - result.time[0])
    return max(1, int(math.ceil(1.0 / (TRANSFORM_RATE * dt) - 1e-9)))


@contextlib.contextmanager
def _no_control_callback() -> Iterator[None]:
    """rerun-loader-mjcf calls mj_forward once on its own MjData: keep the plant's callback out of it."""
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(previous)


def _scalars(rec: rr.RecordingStream, path: str, times: rr.TimeColumn, values: np.ndarray,
             label: str, color) -> None:
    rec.log(path, rr.SeriesLines(names=label, colors=[color]), static=True)
    rr.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=np.asarray(values, float)),
                    recording=rec)


# ---------------------------------------------------------------------- logging

def log_run(rec: rr.RecordingStream, result: RunResult, prefix: str, color=(31, 119, 180),
            arm: bool = True, model_path: str | Path | None = None) -> None:
    """Send one run's series, signals and (with ``arm``) its 3D replay to ``rec`` under ``/<prefix>``."""
    times = rr.TimeColumn(TIMELINE, duration=np.asarray(result.time, float))
    shade = {"reference": REFERENCE_COLOR, "rod_pressure": _lighter(color)}
    for leaf, (label, unit, get) in JOINT_SERIES.items():
        values = get(result)
        for j in range(3):
            _scalars(rec, f"/{prefix}/joint{j + 1}/{leaf}", times, values[:, j],
                     series_name(prefix, leaf, j + 1, result.meta.get("label")),
                     shade.get(leaf, color))
    desired = result.signals.get(DESIRED_TORQUE)
    who = result.meta.get("label") or display_name(prefix)
    rec.log(f"/{prefix}/form", rr.TextDocument(who), static=True)  # what ran, named without the README
    if desired is not None and np.shape(desired) == np.shape(result.torque):
        for j in range(3):
            _scalars(rec, f"/{prefix}/joint{j + 1}/torque_error", times, desired[:, j] - result.torque[:, j],
                     f"{who} tau_d{j + 1} - tau{j + 1} [N m]", color)
    _scalars(rec, f"/{prefix}/payload", times, result.payload, f"{who} payload [N]", color)
    units = result.meta.get("signal_units") or {}
    for name, values in result.signals.items():
        parts = signal_components(name, values)
        for i, (sub, column) in enumerate(parts):
            unit = signal_unit(units, name, i, len(parts))
            _scalars(rec, f"/{prefix}/signals/{sub}", times, column, f"{who} {sub}" + (f" [{unit}]" if unit else ""),
                     color)
    if arm:
        log_arm(rec, result, f"/{prefix}/scene", model_path)


def log_arm(rec: rr.RecordingStream, result: RunResult, root: str, model_path: str | Path | None = None) -> None:
    """The arm at the logged positions and the ghost at the reference, as 3D geometry plus body transforms
    (of :func:`arm_model`'s MJCF)."""
    import rerun_loader_mjcf as mjcf

    replay = Replay(run_config(result), arm_model(model_path, result))
    stride = transform_stride(result)
    idx = np.arange(0, len(result.time), stride)
    times = rr.TimeColumn(TIMELINE, duration=np.asarray(result.time[idx], float))
    rec.set_time(TIMELINE, duration=float(result.time[0]) if len(result.time) else 0.0)
    for leaf, qs, opacity in (("arm", result.position, None), ("reference", result.reference, GHOST_OPACITY)):
        model = replay.model if opacity is None else _ghost_model(replay.model)
        logger = mjcf.MJCFLogger(model, entity_path_prefix=f"{root}/{leaf}".lstrip("/"), opacity=opacity)
        with _no_control_callback():
            logger.log_model(recording=rec)
        xpos, xquat = replay.body_poses(qs[idx])
        for b in range(replay.model.nbody):
            name = replay.model.body(b).name or f"body_{b}"
            q = xquat[:, b]
            rr.send_columns("/" + logger.paths.body_path(name), indexes=[times],
                            columns=rr.Transform3D.columns(translation=xpos[:, b],
                                                           quaternion=np.column_stack([q[:, 1], q[:, 2], q[:, 3], q[:, 0]])),
                            recording=rec)
    rec.reset_time()


def _ghost_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` whose geoms are all the ghost's pale cyan (no materials): the reference arm then
    stands out from the arm instead of being a fainter copy of it."""
    ghost = copy.copy(model)
    ghost.geom_matid[:] = -1
    ghost.geom_rgba[:] = (*GHOST_RGBA[:3], 1.0)
    return ghost


def log_runs(rec: rr.RecordingStream, results, arm: bool = True,
             model_path: str | Path | None = None) -> dict[str, RunResult]:
    """Send every run to ``rec``, each under ``/<controller>``; returns the runs by entity prefix."""
    runs = _as_runs(results)
    for i, (name, r) in enumerate(runs.items()):
        log_run(rec, r, name, _color(name, i), arm=arm, model_path=model_path)
    return runs


# ---------------------------------------------------------------------- blueprint

def scene_eye(results, camera: str = DEFAULT_CAMERA, fov_deg: float = 40.0, model_path: str | Path | None = None):
    """Eye position and look target (m, world) that hold the arm and payload over every run: the sphere
    around the space their geoms sweep (arm and reference), seen along the video's ``camera`` (of the drawn
    model, or the stock scene's where it has none of that name)."""
    runs = _as_runs(results)
    first = next(iter(runs.values()))
    drawn = arm_model(model_path, first)
    replay = Replay(run_config(first), drawn)
    poses = [r.position for r in runs.values()] + [r.reference for r in runs.values()]
    pts = swept_points(replay, poses)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(pts - centre, axis=1).max())
    try:  # the drawn model's camera (the replay's model); the stock arm's cameras are its scene's
        forward = camera_forward(load_model(DEFAULT_MODEL) if drawn == ARM_MODEL else replay.model, camera)
    except ValueError:  # a user's model without that camera: the stock scene's
        forward = camera_forward(load_model(DEFAULT_MODEL), camera)
    distance = radius / math.sin(math.radians(fov_deg) / 2)
    return centre - distance * forward / np.linalg.norm(forward), centre


def legend_corner(curves: Sequence[tuple[np.ndarray, np.ndarray]], share: float = 0.3) -> rrb.Corner2D:
    """The corner of a plot that its curves ((time, values) pairs, auto-scaled together) cross least."""
    curves = [(np.asarray(t, float), np.asarray(v, float)) for t, v in curves if len(t)]
    corners = {rrb.Corner2D.RightTop: (1, 1), rrb.Corner2D.LeftTop: (0, 1), rrb.Corner2D.RightBottom: (1, 0),
               rrb.Corner2D.LeftBottom: (0, 0)}
    if not curves:
        return rrb.Corner2D.RightTop
    t_all = np.concatenate([t for t, _ in curves])
    v_all = np.concatenate([v for _, v in curves])
    finite = np.isfinite(v_all)
    t_lo, t_hi = t_all.min(), t_all.max()
    v_lo, v_hi = (v_all[finite].min(), v_all[finite].max()) if finite.any() else (0.0, 1.0)
    x = (t_all - t_lo) / ((t_hi - t_lo) or 1.0)
    y = (v_all - v_lo) / ((v_hi - v_lo) or 1.0)

    def crossing(cx, cy):
        inx = x >= 1 - share if cx else x <= share
        iny = y >= 1 - share if cy else y <= share
        return int(np.sum(inx & iny & finite))

    return min(corners, key=lambda c: crossing(*corners[c]))  # ties: the first, right top


def blueprint(results, model_path: str | Path | None = None) -> rrb.Blueprint:
    """Tabs like the paper's figures (joint responses, errors, torques, torque errors, commands,
    pressures, payload and signals), one 3D view per controller beside them."""
    runs = _as_runs(results)
    names = list(runs)

    def curves(paths: Sequence[tuple[str, str, int]]):
        out = []
        for n, leaf, j in paths:
            r = runs[n]
            if leaf in JOINT_SERIES:
                out.append((r.time, JOINT_SERIES[leaf][2](r)[:, j - 1]))
            elif leaf == "torque_error" and DESIRED_TORQUE in r.signals:
                out.append((r.time, r.signals[DESIRED_TORQUE][:, j - 1] - r.torque[:, j - 1]))
            elif leaf == DESIRED_TORQUE and DESIRED_TORQUE in r.signals:
                out.append((r.time, r.signals[DESIRED_TORQUE][:, j - 1]))
        return out

    def per_joint(title: str, leaves: Sequence[str], reference: bool = False, desired: bool = False):
        views = []
        for j in range(1, 4):
            shown = [(n, leaf, j) for n in names for leaf in leaves]
            contents = [f"/{n}/joint{j}/{leaf}" for n, leaf, _ in shown]
            if reference:
                contents.insert(0, f"/{names[0]}/joint{j}/reference")
                shown.insert(0, (names[0], "reference", j))
            if desired:
                have = [n for n in names if DESIRED_TORQUE in runs[n].signals]
                contents += [f"/{n}/signals/{DESIRED_TORQUE}/joint{j}" for n in have]
                shown += [(n, DESIRED_TORQUE, j) for n in have]
            views.append(rrb.TimeSeriesView(name=f"{title}: joint {j}", origin="/", contents=contents,
                                            plot_legend=rrb.PlotLegend(legend_corner(curves(shown)))))
        return rrb.Vertical(*views, name=title)

    signal_names = sorted({s for r in runs.values() for s in r.signals if s != DESIRED_TORQUE})
    signal_views = [rrb.TimeSeriesView(name=s, origin="/", contents=[f"/{n}/signals/{s}/**" for n in names])
                    for s in signal_names]
    payload = rrb.TimeSeriesView(name="payload [N]", origin="/", contents=[f"/{n}/payload" for n in names],
                                 plot_legend=rrb.PlotLegend(legend_corner([(r.time, r.payload) for r in runs.values()])))
    tabs = [
        per_joint("Joint responses [deg]", ["position"], reference=True),
        per_joint("Joint errors [deg]", ["error"]),
        per_joint("Torques [N m]", ["torque"], desired=True),
        per_joint("Torque errors [N m]", ["torque_error"]),
        per_joint("Commands [V]", ["command"]),
        per_joint("Pressures [bar]", ["head_pressure", "rod_pressure"]),
        rrb.Grid(payload, *signal_views, name="Payload and signals"),
    ]
    eye, target = scene_eye(runs, model_path=model_path)
    controls = rrb.EyeControls3D(position=eye.tolist(), look_target=target.tolist(), eye_up=[0.0, 0.0, 1.0])
    scenes = [rrb.Spatial3DView(name=f"{display_name(n)} (ghost: reference)", origin=f"/{n}/scene",
                                eye_controls=controls) for n in names]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(*tabs), rrb.Vertical(*scenes), column_shares=[3, 2]),
        collapse_panels=False,
    )


# ---------------------------------------------------------------------- sinks

def new_recording(recording_id: str | None = None) -> rr.RecordingStream:
    return rr.RecordingStream(APP_ID, recording_id=recording_id)


def save_rrd(results, path: str | Path, arm: bool = True, model_path: str | Path | None = None) -> Path:
    """Write the runs (one RunResult, a list, or a dict by name) and the default blueprint to an .rrd file;
    the 3D views draw ``model_path``'s arm (default: the MJCF each run records it ran on, see :func:`arm_model`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")  # never a truncated file under the final name
    try:
        rec = new_recording()
        rec.save(partial, default_blueprint=blueprint(results, model_path))
        log_runs(rec, results, arm=arm, model_path=model_path)
        rec.flush()
        rec.disconnect()
        os.replace(partial, path)
    except BaseException:  # Ctrl-C included: drop the unfinished file
        partial.unlink(missing_ok=True)
        raise
    return path


def stream(results, *, spawn: bool = False, connect: str | None = None, arm: bool = True,
           flush_timeout: float = 10.0, model_path: str | Path | None = None) -> rr.RecordingStream:
    """Send the same content to a viewer: a spawned one (``spawn``) or one at ``connect``
    (``rerun+http://HOST:PORT/proxy``; a bare ``HOST:PORT`` is completed); ``model_path`` as for
    :func:`save_rrd`."""
    if not spawn and not connect:
        raise ValueError("stream needs spawn=True or connect=ADDR")
    rec = new_recording()
    bp = blueprint(results, model_path)
    if spawn:
        rec.spawn(default_blueprint=bp)
    else:
        rec.connect_grpc(viewer_url(connect), default_blueprint=bp)
    log_runs(rec, results, arm=arm, model_path=model_path)
    try:
        rec.flush(timeout_sec=flush_timeout)
    except Exception as exc:  # noqa: BLE001 - rerun raises its own error type on a timeout
        rec.disconnect()
        raise ConnectionError(f"no Rerun viewer took the recording within {flush_timeout:g} s "
                              f"({'spawned viewer' if spawn else viewer_url(connect)}): {exc}") from None
    return rec


def viewer_problem(spawn: bool = False, connect: str | None = None, timeout: float = 1.0) -> str:
    """Why :func:`stream` could not reach a viewer, found in about a second ("" when none is seen).

    ``connect``: the address must parse as HOST:PORT (or a rerun+http URL) and something must
    listen there. ``spawn``: on Linux a viewer window needs a display (DISPLAY or WAYLAND_DISPLAY).
    """
    if connect:
        url = urllib.parse.urlsplit(viewer_url(connect))
        try:
            host, port = url.hostname, url.port
        except ValueError:  # a port that is not a number
            host, port = None, None
        if not host or port is None:
            return f"'{connect}' is not a viewer address (HOST:PORT or rerun+http://HOST:PORT/proxy)"
        try:
            socket.create_connection((host, port), timeout=timeout).close()
        except OSError as exc:
            return f"no Rerun viewer listens at {host}:{port} ({exc.strerror or type(exc).__name__})"
    if spawn and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                           or os.environ.get("WAYLAND_DISPLAY")):
        return ("there is no display to open a Rerun viewer on (DISPLAY is not set); save the recording "
                "with --rerun and open run.rrd where there is one")
    return ""


def viewer_url(addr: str) -> str:
    """``HOST:PORT`` -> ``rerun+http://HOST:PORT/proxy``; full URLs pass through."""
    if "://" in addr:
        return addr
    return f"rerun+http://{addr}/proxy"


