"""The Rerun recording: read the saved .rrd back and find every entity with the run's own values."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest


import rerun.chunk as rrc  # noqa: E402

from hydromj import recording  # noqa: E402
from hydromj.controllers import make_controller  # noqa: E402
from hydromj.params import PlantConfig  # noqa: E402
from hydromj.plant import Plant  # noqa: E402
from hydromj.scenarios import get_scenario  # noqa: E402
from hydromj.simulator import RunResult, simulate  # noqa: E402
from hydromj.video import ARM_MODEL, Replay  # noqa: E402
from hydromj.nominal import NominalModel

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

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    server = rr.RecordingStream("hydromj-test-server")
    url = server.serve_grpc(grpc_port=port)
    rec = recording.stream(runs["pid"], connect=url, arm=False, flush_timeout=20)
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
