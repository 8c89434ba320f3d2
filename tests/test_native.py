"""The native (numba cfunc) hydraulics engine against the Python reference callback."""

import ctypes
import dataclasses

import mujoco
import numpy as np
import pytest

from hydromj.params import PlantConfig
from hydromj.physics.plant import Plant

import numba  # noqa: E402,F401  (a declared dependency: missing it must fail, not skip)
from hydromj.physics import native  # noqa: E402


def _config() -> PlantConfig:
    """Friction and leakage on, 20 N payload."""
    cfg = PlantConfig()
    return dataclasses.replace(
        cfg,
        friction=dataclasses.replace(cfg.friction, enabled=True),
        leakage=dataclasses.replace(cfg.leakage, enabled=True),
        payload=dataclasses.replace(cfg.payload, newtons=20.0, schedule=()),
    )


def _run(engine: str, seconds: float = 2.0, hold: int = 100, seed: int = 7):
    """Random valve commands (V), each held 10 ms; pressures and joint angles at every hold."""
    plant = Plant(_config(), engine=engine)
    assert plant.engine == engine
    rng = np.random.default_rng(seed)
    n = int(round(seconds / (hold * plant.model.opt.timestep)))
    pressures, angles = [], []
    for _ in range(n):
        plant.set_valve_commands(rng.uniform(-6.0, 6.0, 3))
        plant.step(hold)
        pressures.append(np.concatenate([plant.head_pressures, plant.rod_pressures]))
        angles.append(plant.joint_positions)
    return plant, np.array(pressures), np.array(angles)


@pytest.fixture(scope="module")
def runs():
    return {e: _run(e) for e in ("python", "native")}


def test_engines_agree_on_pressures_and_angles(runs):
    _, p_py, q_py = runs["python"]
    _, p_nat, q_nat = runs["native"]
    assert np.all(np.isfinite(p_py)) and np.all(np.isfinite(q_py))
    assert np.ptp(q_py, axis=0).min() > 1e-3  # the input really moves every joint
    np.testing.assert_allclose(p_nat, p_py, rtol=1e-9, atol=0)
    np.testing.assert_allclose(q_nat, q_py, rtol=1e-9, atol=1e-12)


def test_native_is_installed_as_a_ctypes_pointer():
    plant = Plant(_config())
    assert plant.engine == "native"
    plant.step(1)
    cb = mujoco.get_mjcb_control()
    assert isinstance(cb, ctypes._CFuncPtr)
    assert native.is_native(cb)
    assert cb is not plant._callback


def test_python_engine_when_forced():
    plant = Plant(_config(), engine="python")
    assert plant.engine == "python"
    plant.step(1)
    assert mujoco.get_mjcb_control() is plant._callback
    assert not native.is_native(mujoco.get_mjcb_control())


def test_fallback_to_python_with_a_warning(monkeypatch):
    def broken():
        raise native.NativeUnavailable("forced for the test")

    monkeypatch.setattr(native, "load", broken)
    with pytest.warns(RuntimeWarning, match="forced for the test"):
        plant = Plant(_config())
    assert plant.engine == "python"
    plant.step(10)
    assert mujoco.get_mjcb_control() is plant._callback


def test_unknown_engine_is_an_error():
    with pytest.raises(ValueError, match="unknown engine"):
        Plant(engine="fortran")


def test_native_runs_are_bit_for_bit_deterministic(runs):
    _, p1, q1 = runs["native"]
    _, p2, q2 = _run("native")
    assert np.array_equal(p1, p2) and np.array_equal(q1, q2)


def test_two_native_plants_interleaved_keep_their_own_state():
    """Each mjData has its own table row: stepping two plants alternately equals stepping each alone."""
    a, b = Plant(_config()), Plant(engine="native")
    ref_a, ref_b = Plant(_config()), Plant(engine="native")
    for _ in range(20):
        for p in (a, b):
            p.set_valve_commands([2.0, -1.0, 3.0])
            p.step(5)
    for p in (ref_a, ref_b):
        p.set_valve_commands([2.0, -1.0, 3.0])
        p.step(100)
    assert np.array_equal(a.get_state(), ref_a.get_state())
    assert np.array_equal(b.get_state(), ref_b.get_state())


def test_checkpoint_restore_with_native():
    plant = Plant(_config())
    plant.set_valve_commands([1.0, 2.0, -3.0])
    plant.step(50)
    state = plant.get_state()
    plant.step(200)
    after = plant.get_state()
    plant.set_state(state)
    plant.step(200)
    assert np.array_equal(plant.get_state(), after)
