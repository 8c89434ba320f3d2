"""The Rerun recording: read the saved .rrd back and find every entity with the run's own values."""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
import pytest


import rerun.chunk as rrc  # noqa: E402

from hydromj.outputs import recording  # noqa: E402
from hydromj.controllers import make_controller  # noqa: E402
from hydromj.params import PlantConfig  # noqa: E402
from hydromj.physics.plant import Plant  # noqa: E402
from hydromj.scenarios import get_scenario  # noqa: E402
from hydromj.sim.simulator import RunResult, simulate  # noqa: E402
from hydromj.outputs.video import ARM_MODEL, Replay  # noqa: E402
from hydromj.controllers.nominal import NominalModel

DEG = 180.0 / math.pi


def _run(name: str, duration: float = 0.5) -> RunResult:
    cfg = PlantConfig()
    ctrl = make_controller(name, NominalModel.from_config(cfg), cfg.sim.ctrl_dt)
    return simulate(ctrl, get_scenario("sim"), cfg, duration=duration)


@pytest.fixture(scope="module")
def runs() -> dict[str, RunResult]:
    return {"pid": _run("pid"), "absmc": _run("absmc")}


def read_rrd(path) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, list]]:
    """Temporal data per entity: {'time': seconds, '<component>': values}; static chunks separately."""
    temporal: dict[str, dict[str, list]] = collections.defaultdict(lambda: collections.defaultdict(list))
    static: dict[str, list] = collections.defaultdict(list)
    for chunk in rrc.RrdReader(str(path)).stream():
        path_ = str(chunk.entity_path)
        batch = chunk.to_record_batch()
        if chunk.is_static:
            static[path_].append(batch)
            continue
        cols = {f.name: batch.column(i) for i, f in enumerate(batch.schema)}
        if recording.TIMELINE not in cols:
            continue
        ns = cols[recording.TIMELINE].cast("int64").to_numpy(zero_copy_only=False)
        temporal[path_]["time"].append(ns * 1e-9)
        temporal[path_]["row"].append(np.array(cols["rerun.controls.RowId"].to_pylist(), dtype=object))
        for name, col in cols.items():
            if name.startswith(("Scalars:", "Transform3D:")):
                temporal[path_][name].append(np.array([np.asarray(v, float).reshape(-1) for v in col.to_pylist()],
                                                      dtype=object))
    out = {}
    for p, comps in temporal.items():
        out[p] = {}
        t = np.concatenate(comps["time"])
        rows = np.concatenate(comps["row"])
        order = sorted(range(len(t)), key=lambda i: (t[i], rows[i]))  # by time, then row id (log order)
        out[p]["time"] = t[order]
        for name, parts in comps.items():
            if name not in ("time", "row") and len(parts) == len(comps["time"]):
                vals = np.concatenate(parts)
                out[p][name] = vals[order]
    return out, static


def _scalar_values(entity: dict[str, np.ndarray]) -> np.ndarray:
    return np.array([v[0] for v in entity["Scalars:scalars"]], dtype=float)


@pytest.fixture(scope="module")
def rrd(runs, tmp_path_factory):
    path = recording.save_rrd(runs, tmp_path_factory.mktemp("rrd") / "run.rrd")
    assert path.is_file() and path.stat().st_size > 0
    return read_rrd(path)


def test_every_series_entity_has_the_runs_values(runs, rrd):
    temporal, _ = rrd
    for name, r in runs.items():
        n = len(r.time)
        expected = {"reference": r.reference * DEG, "position": r.position * DEG, "error": r.error * DEG,
                    "torque": r.torque, "head_pressure": r.head_pressure * 1e-5, "rod_pressure": r.rod_pressure * 1e-5,
                    "command": r.command}
        assert set(expected) == set(recording.JOINT_SERIES)
        for leaf, values in expected.items():
            for j in range(3):
                e = temporal[f"/{name}/joint{j + 1}/{leaf}"]
                assert len(e["time"]) == n, (name, leaf, j)
                np.testing.assert_allclose(e["time"], r.time, atol=1e-9)
                np.testing.assert_allclose(_scalar_values(e), values[:, j], rtol=1e-12, atol=1e-12)
        payload = temporal[f"/{name}/payload"]
        assert len(payload["time"]) == n
        np.testing.assert_array_equal(_scalar_values(payload), r.payload)


def test_every_controller_signal_is_logged_generically(runs, rrd):
    temporal, _ = rrd
    absmc = runs["absmc"]
    for want in ("torque_desired", "eta1", "eta2", "w1_norm", "w2_norm", "d1_hat", "d2_hat"):
        assert want in absmc.signals, want  # the adaptive gains, weight norms and estimates exist
    for name, r in runs.items():
        assert r.signals
        for sig, values in r.signals.items():
            for sub, column in recording.signal_components(sig, values):
                e = temporal[f"/{name}/signals/{sub}"]
                assert len(e["time"]) == len(r.time)
                np.testing.assert_array_equal(_scalar_values(e), column)
    # desired torque and its error, where the controller has it
    for j in range(3):
        e = temporal[f"/absmc/joint{j + 1}/torque_error"]
        np.testing.assert_allclose(_scalar_values(e), absmc.signals["torque_desired"][:, j] - absmc.torque[:, j])
    assert "/pid/joint1/torque_error" not in temporal


def test_3d_arm_and_ghost_follow_the_logged_positions(runs, rrd):
    temporal, static = rrd
    replay = Replay(model_path=ARM_MODEL)
    nbody = replay.model.nbody
    for name, r in runs.items():
        assert any(p.startswith(f"/{name}/scene/arm/visual_geometries/") for p in static), "geometry logged once"
        assert any(p.startswith(f"/{name}/scene/reference/visual_geometries/") for p in static)
        for leaf, qs in (("arm", r.position), ("reference", r.reference)):
            xpos, xquat = replay.body_poses(qs)
            for b in range(nbody):
                body = replay.model.body(b).name
                e = temporal[f"/{name}/scene/{leaf}/bodies/{body}"]
                # one transform per logged instant (plus the loader's initial pose at t0)
                assert np.unique(e["time"]).size == len(r.time)
                last = {}
                for k, t in enumerate(e["time"]):
                    last[round(t, 9)] = k  # the latest-logged row wins at equal times, as in the viewer
                idx = [last[round(t, 9)] for t in r.time]
                tr = np.stack(e["Transform3D:translation"][idx]).astype(float)
                qu = np.stack(e["Transform3D:quaternion"][idx]).astype(float)
                np.testing.assert_allclose(tr, xpos[:, b], atol=1e-6)
                np.testing.assert_allclose(qu, xquat[:, b][:, [1, 2, 3, 0]], atol=1e-6)
    # the arm moves: link3's position changes over the run
    link3 = temporal["/pid/scene/arm/bodies/link3"]
    assert np.ptp(np.stack(link3["Transform3D:translation"]).astype(float), axis=0).max() > 1e-4


def test_transforms_are_thinned_to_100_hz_for_fast_control():
    r = _run("pid", duration=0.05)
    fast = RunResult(r.controller, r.scenario, time=np.arange(101) * 1e-3, **{
        k: np.repeat(getattr(r, k)[:1], 101, axis=0) for k in RunResult.SERIES if k != "time"})
    assert recording.transform_stride(fast) == 10
    assert recording.transform_stride(r) == 1


def test_blueprint_is_saved_with_the_recording(runs, tmp_path):
    path = recording.save_rrd(runs["pid"], tmp_path / "bp.rrd", arm=False)
    reader = rrc.RrdReader(str(path))
    assert [b.kind for b in reader.blueprints()] == ["blueprint"]
    assert sum(1 for _ in reader.stream(store=reader.blueprints()[0])) > 10  # tabs, views, containers
    assert recording.viewer_url("127.0.0.1:9876") == "rerun+http://127.0.0.1:9876/proxy"


def test_stream_to_a_viewer_address(runs):
    """--rerun-connect: the same content goes to a gRPC endpoint (an in-process server stands in for a viewer)."""
    import rerun as rr
    import socket

    for attempt in range(3):  # a free port, then served: another test worker may take it in between
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            port = sock.getsockname()[1]
        try:
            server = rr.RecordingStream("hydromj-test-server")
            url = server.serve_grpc(grpc_port=port)
            rec = recording.stream(runs["pid"], connect=url, arm=False, flush_timeout=20)
            break
        except (ConnectionError, RuntimeError, OSError):
            if attempt == 2:
                raise
    rec.disconnect()
    with pytest.raises(ValueError):
        recording.stream(runs["pid"])


def test_recording_leaves_the_control_callback_alone(runs, tmp_path):
    plant = Plant(PlantConfig())
    plant.step(1)
    import mujoco

    before = mujoco.get_mjcb_control()
    recording.save_rrd(runs["pid"], tmp_path / "one.rrd")
    assert mujoco.get_mjcb_control() is before


def test_ctrl_c_while_saving_leaves_no_file_under_the_final_name(runs, tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(recording, "log_runs", interrupted)
    with pytest.raises(KeyboardInterrupt):
        recording.save_rrd(runs["pid"], tmp_path / "run.rrd")
    assert list(tmp_path.iterdir()) == []


def test_viewer_address_is_checked_in_a_second(monkeypatch):
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        assert recording.viewer_problem(connect=f"127.0.0.1:{port}") == ""
        assert recording.viewer_problem(connect=f"rerun+http://127.0.0.1:{port}/proxy") == ""
    assert "no Rerun viewer listens" in recording.viewer_problem(connect=f"127.0.0.1:{port}")
    assert "not a viewer address" in recording.viewer_problem(connect="host:port")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(recording.sys, "platform", "linux")
    assert "no display" in recording.viewer_problem(spawn=True)
    monkeypatch.setenv("DISPLAY", ":0")
    assert recording.viewer_problem(spawn=True) == ""


def _blueprint_rows(path):
    """Blueprint components by view entity: {entity: {component: value}} (as logged, first row)."""
    reader = rrc.RrdReader(str(path))
    rows: dict[str, dict] = collections.defaultdict(dict)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if len(batch) == 0:
            continue
        for f in batch.schema:
            if ":" in f.name:
                rows[str(chunk.entity_path)][f.name] = batch.column(f.name).to_pylist()[0]
    return rows


@pytest.fixture(scope="module")
def three(runs):
    """Three runs given out of order (absmc, pid, bsmc)."""
    return {"absmc": runs["absmc"], "pid": runs["pid"], "bsmc": _run("bsmc")}


def test_3d_views_frame_the_arm_and_payload_and_come_in_the_fixed_order(three, tmp_path):
    path = recording.save_rrd(three, tmp_path / "three.rrd", arm=False)
    rows = _blueprint_rows(path)
    scenes = {p: r["ViewBlueprint:display_name"][0] for p, r in rows.items()
              if r.get("ViewBlueprint:class_identifier") == ["3D"]}
    (column,) = [r["ContainerBlueprint:contents"] for r in rows.values()
                 if set("/" + c for c in r.get("ContainerBlueprint:contents", [])) == set(scenes)]
    assert [scenes["/" + c] for c in column] == ["PID (ghost: reference)", "BSMC (ghost: reference)",
                                                 "ABSMC (ghost: reference)"]
    eyes = [r for p, r in rows.items() if p.endswith("EyeControls3D")]
    assert len(eyes) == 3
    replay = Replay(model_path=ARM_MODEL)
    from hydromj.outputs.video import swept_points

    pts = swept_points(replay, [r.position for r in three.values()] + [r.reference for r in three.values()])
    for e in eyes:
        eye = np.array(e["EyeControls3D:position"][0])
        target = np.array(e["EyeControls3D:look_target"][0])
        assert e["EyeControls3D:eye_up"][0] == [0.0, 0.0, 1.0]
        axis = (target - eye) / np.linalg.norm(target - eye)
        rays = (pts - eye) / np.linalg.norm(pts - eye, axis=1)[:, None]
        angles = np.degrees(np.arccos(np.clip(rays @ axis, -1, 1)))
        assert angles.max() <= 20.0 + 1e-6  # every corner of every geom in a 40 deg view: nothing cropped
        assert angles.max() > 8.0  # and the arm is not a speck in the middle
        # the payload (top of the arm) in particular
        payload_top = max(pts[:, 2])
        assert payload_top > target[2]


def test_series_names_units_colours_and_legends(three, tmp_path):
    path = recording.save_rrd(three, tmp_path / "names.rrd", arm=False)
    _, static = read_rrd(path)

    def series(entity):
        batch = static[entity][0]
        cols = {f.name: batch.column(i).to_pylist()[0] for i, f in enumerate(batch.schema)}
        return cols["SeriesLines:names"][0], cols["SeriesLines:colors"][0]

    assert series("/pid/joint1/reference")[0] == "reference"
    head, head_c = series("/bsmc/joint2/head_pressure")
    rod, rod_c = series("/bsmc/joint2/rod_pressure")
    who = three["bsmc"].label  # the controller with the form that ran, e.g. "BSMC (sampled-data: ...)"
    assert who.startswith("BSMC (") and "sampled-data" in who
    assert head == f"{who} head pressure P1 [bar]" and rod == f"{who} rod pressure P2 [bar]"
    assert head_c != rod_c
    assert series("/absmc/joint3/position")[0] == f"{three['absmc'].label} q3 [deg]"
    colours = {series(f"/{n}/joint1/position")[1] for n in three}
    assert len(colours) == 3
    rows = _blueprint_rows(path)
    corners = [r["PlotLegend:corner"] for r in rows.values() if "PlotLegend:corner" in r]
    assert len(corners) >= 18  # every per-joint plot places its legend


def test_controller_signals_are_named_with_their_units(three, tmp_path):
    """A review: the controllers' signals had no units in the recording (d2_hat is volts in the 10 ms form, a force
    rate in the paper's; joint 3's actuator force is in N where joints 1-2's is in N m)."""
    runs = dict(three)
    runs["user"] = dataclasses.replace(three["pid"], controller="user",
                                       meta={**three["pid"].meta, "signal_units": {}, "label": "user"})
    path = recording.save_rrd(runs, tmp_path / "units.rrd", arm=False)
    _, static = read_rrd(path)

    def name(entity):
        batch = static[entity][0]
        return {f.name: batch.column(i).to_pylist()[0] for i, f in enumerate(batch.schema)}["SeriesLines:names"][0]

    absmc, pid = three["absmc"].label, three["pid"].label
    assert name("/absmc/signals/force_error/joint1") == f"{absmc} force_error/joint1 [N m]"
    assert name("/absmc/signals/force_error/joint3") == f"{absmc} force_error/joint3 [N]"
    assert name("/absmc/signals/d2_hat/joint2") == f"{absmc} d2_hat/joint2 [V]"
    assert name("/absmc/signals/s1/joint3") == f"{absmc} s1/joint3 [rad/s]"
    assert name("/pid/signals/integral/joint1") == f"{pid} integral/joint1 [rad s]"
    assert name("/user/signals/integral/joint1") == "user integral/joint1"  # none declared: none shown
    for r in three.values():  # every signal of the shipped controllers has its unit
        assert set(r.meta["signal_units"]) == set(r.signals), r.controller
    paper = make_controller("absmc", NominalModel.from_config(PlantConfig()), 0.01, preset="paper")
    assert paper.signal_units()["d2_hat"] == ("N m/s", "N m/s", "N/s")


def test_legend_goes_to_the_corner_the_curves_leave_free():
    import rerun.blueprint as rrb

    t = np.linspace(0, 10, 200)
    rising = [(t, t)]  # from bottom left to top right: the other two corners are free
    assert recording.legend_corner(rising) in (rrb.Corner2D.LeftTop, rrb.Corner2D.RightBottom)
    high_right = [(t, np.where(t > 5, 10.0, 0.0)), (t, np.full_like(t, 5.0))]
    assert recording.legend_corner(high_right) != rrb.Corner2D.RightTop
    assert recording.legend_corner([]) == rrb.Corner2D.RightTop


def test_the_ghost_is_one_pale_translucent_colour_apart_from_the_arm(runs, tmp_path):
    from hydromj.outputs.video import GHOST_RGBA

    path = recording.save_rrd(runs["pid"], tmp_path / "ghost.rrd")
    colours = collections.defaultdict(set)
    for chunk in rrc.RrdReader(str(path)).stream():
        p = str(chunk.entity_path)
        if "/visual_geometries/" not in p:
            continue
        batch = chunk.to_record_batch()
        for f in batch.schema:
            if f.name.endswith(":colors"):
                for c in batch.column(f.name).to_pylist()[0]:
                    colours["reference" if "/scene/reference/" in p else "arm"].add(c)
    want = (*[round(v * 255) for v in GHOST_RGBA[:3]], round(recording.GHOST_OPACITY * 255))
    got = {((c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255, c & 255) for c in colours["reference"]}
    assert got and all(max(abs(a - b) for a, b in zip(g, want)) <= 1 for g in got), got
    assert len(colours["arm"]) > 3 and not colours["arm"] & colours["reference"]


def _static_paths(path) -> set[str]:
    return {str(c.entity_path) for c in rrc.RrdReader(str(path)).stream() if c.is_static}


def test_the_3d_views_draw_the_users_model_that_ran(tmp_path, monkeypatch, capsys):
    """run.py --model: the recording drew the stock arm whatever model had run; it draws the user's."""
    import shutil

    from hydromj.cli import run as cli
    from hydromj.physics.plant import MODELS_DIR

    shutil.copytree(MODELS_DIR, tmp_path / "m")
    arm = tmp_path / "m" / "hydro3dof.xml"
    pedestal = '<geom name="pedestal" type="cylinder" size="0.09 0.25" pos="0 0 -0.25" material="base"/>'
    assert pedestal in arm.read_text()
    arm.write_text(arm.read_text().replace(pedestal, pedestal + '\n      <geom name="user_marker" type="box" '
                                           'size="0.05 0.05 0.05" pos="0.3 0 -0.4" mass="0" contype="0" conaffinity="0"/>'))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["--ctrl", "pid", "--model", "m/scene.xml", "--duration", "0.2", "--rerun", "--out", "user",
                     "--quiet"]) == 0
    assert cli.main(["--ctrl", "pid", "--duration", "0.2", "--rerun", "--out", "stock", "--quiet"]) == 0
    user, stock = _static_paths(tmp_path / "user" / "run.rrd"), _static_paths(tmp_path / "stock" / "run.rrd")
    for leaf in ("arm", "reference"):  # the arm and its ghost
        assert f"/pid/scene/{leaf}/visual_geometries/base/user_marker" in user
        assert f"/pid/scene/{leaf}/visual_geometries/base/pedestal" in stock
    assert not any("user_marker" in p for p in stock)
    assert not any("floor" in p for p in stock)  # the stock arm is drawn without its scene
    assert recording.arm_model(None) == recording.arm_model(MODELS_DIR / "scene.xml") == ARM_MODEL
    saved = RunResult.load(tmp_path / "user")  # a saved run, recorded again from the API
    assert "/pid/scene/arm/visual_geometries/base/user_marker" in _static_paths(recording.save_rrd(saved, "again.rrd"))
    assert recording.arm_model(None, saved) == (tmp_path / "m" / "scene.xml").resolve()
    scene = tmp_path / "m" / "scene.xml"
    eye, target = recording.scene_eye(saved)
    assert np.allclose(recording.scene_eye(saved, model_path=ARM_MODEL)[0], eye)  # the same iso camera
    scene.write_text(scene.read_text().replace('<camera name="iso" pos="1.35 1.2 1.4" xyaxes="-0.737 0.676 0 '
                                               '-0.234 -0.255 0.938"/>', '<camera name="iso" pos="0 -2 1" '
                                               'xyaxes="1 0 0 0 0 1"/>'))
    turned, same = recording.scene_eye(saved)  # the user's iso camera looks along +y
    np.testing.assert_allclose(same, target)
    np.testing.assert_allclose((target - turned) / np.linalg.norm(target - turned), [0.0, 1.0, 0.0], atol=1e-12)
    scene.unlink()  # a run folder moved away from its model: the stock arm
    assert recording.arm_model(None, saved) == ARM_MODEL
