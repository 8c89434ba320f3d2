"""Tests for the bugs a mutation survey planted and the suite missed (issue 20, item 21).

Each test states the property the planted bug breaks; docs/mutation-testing.md lists the bug beside
the test. The pattern they close: failure paths never injected, options never combined, unit tests
at symmetric points (equal pressures, equal volumes) where a swap cannot show.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from hydromj import PlantConfig, simulate
from hydromj import _jit
from hydromj.analysis import modes as hm
from hydromj.analysis.linearize import Modes, linearize
from hydromj.controllers import make_controller
from hydromj.controllers.nominal import NominalModel
from hydromj.measurements import Measurements, Reference
from hydromj.params import config_from_dict
from hydromj.physics.hydraulics import chamber_volumes
from hydromj.physics.linkage import cylinder_position, linkage_coordinates
from hydromj.physics.plant import Plant
from hydromj.scenarios import get_scenario
from hydromj.sim import metrics

CFG = PlantConfig()
NOM = NominalModel.from_config(CFG)


# ----------------------------------------------------------------------------- linkage rates

@pytest.mark.parametrize("theta3", [0.3, 0.9, 1.6, 2.4])
def test_linkage_rates_are_the_derivatives_of_its_angles(theta3):
    """The barrel's angular rate and the slide's rate are d/dt of phi and x3a (the d2^2 term's sign)."""
    arm = CFG.arm
    rate, h = 0.7, 1e-6
    phi, x, dphi, dx = linkage_coordinates(theta3, rate, arm)
    phi_p, x_p, _, _ = linkage_coordinates(theta3 + h, rate, arm)
    phi_m, x_m, _, _ = linkage_coordinates(theta3 - h, rate, arm)
    assert dphi == pytest.approx((phi_p - phi_m) / (2 * h) * rate, rel=1e-6)
    assert dx == pytest.approx((x_p - x_m) / (2 * h) * rate, rel=1e-6)
    assert x == pytest.approx(cylinder_position(theta3, arm.d0, arm.d1, arm.d2), rel=1e-14)


# ----------------------------------------------------------------------------- the engine that runs

@pytest.mark.skipif(not _jit.ENABLED, reason="needs numba")
def test_the_native_engine_runs_with_the_spool_on():
    """With a spool lag the native engine must pass its self-check and run (not fall back with a warning)."""
    cfg = CFG.replace(**{"hydraulics.spool_bandwidth": 100.0})
    with _no_runtime_warning():
        plant = Plant(cfg, engine="native")
    assert plant.engine == "native"
    plant.reset(q0=(0.0, 0.5, 0.8))
    plant.set_valve_commands([1.0, -1.0, 0.5])
    plant.step(50)
    # the spool lags the command: its opening is between 0 and the command after 5 ms at 100 rad/s
    assert np.all(np.abs(plant.valve_openings) < np.abs([1.0, -1.0, 0.5]))
    assert np.all(np.abs(plant.valve_openings) > 0.0)


class _no_runtime_warning:
    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("error", RuntimeWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


# ----------------------------------------------------------------------------- PID's flow feed-forward

def test_pid_feedforward_reads_head_and_rod_pressures_in_their_places():
    """u_ff = -F1 qd_d / F2(p_head, p_rod) at unequal pressures, where swapping them changes F2."""
    c = make_controller("pid", NOM, 0.01, preset="paper", kp=0.0, ki=0.0, kd=0.0, feedforward=1.0)
    q = np.array([0.1, 0.4, 0.9])
    qd_ref = np.array([0.3, -0.2, 0.1])
    p_head, p_rod = np.array([120e5, 30e5, 90e5]), np.array([25e5, 110e5, 40e5])
    m = Measurements(0.0, q, qd_ref.copy(), p_head, p_rod)
    u = c.step(0.0, Reference(q, qd_ref, np.zeros(3)), m)
    flow = -np.diag(NOM.force_velocity_gain(q)) * qd_ref
    expected = flow / NOM.force_valve_gain(q, p_head, p_rod, np.sign(flow))
    swapped = flow / NOM.force_valve_gain(q, p_rod, p_head, np.sign(flow))
    np.testing.assert_allclose(u, expected, rtol=1e-12)
    assert np.all(np.abs(swapped - expected) > 1e-3 * np.abs(expected))  # the test can tell a swap


# ----------------------------------------------------------------------------- the reversal fraction

def test_zero_increments_are_not_reversals():
    """A command that holds (zero increments) reverses on no step; an alternating one on every step."""
    t = np.arange(300) * 0.01
    zero = np.zeros((300, 3))
    held = np.repeat(np.array([[1.0, -2.0, 0.5]]), 300, axis=0)
    held[::7] += 0.1  # a few steps up and back: some reversals, many zero increments
    m = metrics.run_metrics(t, zero, held, zero)
    du = np.diff(held[t >= 1.0], axis=0)  # the increments after the transient, as the metric takes them
    reversals = np.mean(du[1:] * du[:-1] < 0, axis=0)
    np.testing.assert_allclose(m["command_reversal_fraction"], reversals)
    steady = metrics.run_metrics(t, zero, np.ones((300, 3)), zero)
    assert steady["command_reversal_fraction"] == [0.0, 0.0, 0.0]
    alternating = metrics.run_metrics(t, zero, np.repeat(((-1.0) ** np.arange(300))[:, None], 3, 1), zero)
    assert alternating["command_reversal_fraction"] == [1.0, 1.0, 1.0]


# ----------------------------------------------------------------------------- the mode table's oil energy

def test_oil_energy_weights_each_chamber_by_its_own_volume(monkeypatch):
    """A mode with rod-chamber pressure on actuator 1 alone and head pressure on actuator 2 alone:
    their shares are dP^2 V_rod1 : dP^2 V_head2, with the volumes where the chambers differ most."""
    pose = np.radians([40.0, 60.0, 100.0])
    lin = linearize(CFG, pose)
    x_a = np.array([pose[0], pose[1], cylinder_position(float(pose[2]), CFG.arm.d0, CFG.arm.d1, CFG.arm.d2)])
    v_head, v_rod = chamber_volumes(x_a, CFG.hydraulics)
    assert abs(v_head[0] - v_rod[0]) > 0.05 * v_rod[0]  # an asymmetric pose, or a head/rod swap cannot show
    vec = np.zeros((lin.A.shape[0], 1), complex)
    vec[9, 0], vec[7, 0] = 2.0, 1.0j  # rod chamber of actuator 1; head chamber of actuator 2
    fake = Modes(np.array([100.0]), np.array([0.1]), np.array([-1 + 600j]), np.array([]), vec)
    monkeypatch.setattr(type(lin), "modes", lambda self: fake)
    shares = hm.oil_energy_shares(lin, CFG)
    e1, e2 = 4.0 * v_rod[0], 1.0 * v_head[1]
    np.testing.assert_allclose(shares[:, 0], [e1 / (e1 + e2), e2 / (e1 + e2), 0.0], rtol=1e-12)


# ----------------------------------------------------------------------------- studies: seeds and resume

def test_a_study_case_runs_with_its_own_seed():
    """With noisy sensors, the case's row equals a run with the case's seed and differs from seed 0."""
    from hydromj import studies as S

    study = S.study_from_dict({"name": "seeded", "controllers": ["pid"], "scenario": "exp", "duration": 1.2,
                               "ctrl_dt": 0.01, "seed": 11, "grid": {"payload.newtons": [20]},
                               "plant": {"sensors": {"encoder_resolution": 0.0015, "pressure_noise": 1e4}}})
    (case,) = S.plan(study)
    assert case.seed != 0
    row = S.run_case(case)
    assert row["status"] == "ok"
    cfg = config_from_dict(case.config)

    def rms(seed):
        r = simulate(make_controller("pid", NominalModel.from_config(cfg), cfg.sim.ctrl_dt), get_scenario("exp"),
                     cfg, duration=case.duration, payload_schedule=tuple(map(tuple, case.payload_schedule)),
                     seed=seed)
        return r.metrics()["rms_error_after_1s_deg"]

    ours = [row[f"rms_error_after_1s_deg_j{j + 1}"] for j in range(3)]
    assert ours == rms(case.seed)
    assert ours != rms(0)


def test_resume_with_retry_reruns_only_errors(tmp_path):
    """`--retry-errors` reruns cases that raised, never results: "diverged" and "tracking lost" stay."""
    from hydromj import studies as S

    study = S.study_from_dict({"name": "retry", "controllers": ["pid"], "scenario": "exp", "duration": 1.0,
                               "grid": {"payload.newtons": [0, 10, 20, 30]}})
    cases = S.plan(study)
    statuses = ["ok", "diverged", "tracking lost", "error"]
    for case, status in zip(cases, statuses):
        S.write_case_row(tmp_path, {"case_id": case.case_id, "status": status, "code": S.code_fingerprint()})
    todo, done, stale = S.pending(cases, tmp_path, retry_errors=True)
    assert [c.case_id for c in todo] == [cases[3].case_id] and done == 3 and stale == 0
    todo, done, _ = S.pending(cases, tmp_path, retry_errors=False)
    assert todo == [] and done == 4


# ----------------------------------------------------------------------------- failure paths of writers

def test_to_parquet_never_leaves_a_half_file_under_the_final_name(tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    r = simulate("pid", get_scenario("exp"), CFG, duration=0.2)
    final = tmp_path / "run.parquet"
    final.write_bytes(b"the previous good file")

    def broken(table, where, *a, **k):
        Path(where).write_bytes(b"half")
        raise OSError("disk full")

    monkeypatch.setattr(pq, "write_table", broken)
    with pytest.raises(OSError):
        r.to_parquet(final)
    assert final.read_bytes() == b"the previous good file"  # the old file intact, nothing half-written on it


def test_staging_commit_keeps_the_old_run_when_the_move_fails(tmp_path, monkeypatch):
    from hydromj.sim import run_folder

    out = tmp_path / "run"
    r = simulate("pid", get_scenario("exp"), CFG, duration=0.2)
    first = run_folder.Staging(out)  # an earlier run, written as run.py writes one (with its manifest)
    r.save(first.path)
    first.commit()
    first.release()
    before = sorted(p.name for p in out.iterdir())
    staging = run_folder.Staging(out)
    r.save(staging.path)
    real_replace = os.replace

    def failing_replace(src, dst):
        if Path(src) == staging.path:
            raise OSError("cross-device link")
        return real_replace(src, dst)

    monkeypatch.setattr(run_folder.os, "replace", failing_replace)
    with pytest.raises(OSError):
        staging.commit()
    assert out.is_dir() and sorted(p.name for p in out.iterdir()) == before  # the earlier run is still in place


# ----------------------------------------------------------------------------- ABSMC's learning at a limit

@pytest.mark.parametrize("limited", [0, 1, 2])
def test_absmc_networks_freeze_only_for_the_joint_at_its_limit(limited):
    """With one joint's command at its limit, that joint's networks (both loops) keep their state on the
    step and the other joints' networks learn: each network reads its own joint's flag."""
    u_max = [np.inf, np.inf, np.inf]
    u_max[limited] = 1e-6  # this joint is at the limit whatever the step asks
    c = make_controller("absmc", NOM, 1e-4, preset="paper", u_max=tuple(u_max))
    q = np.array([0.05, 0.45, 0.85])
    ref = Reference(q + np.array([2e-3, -3e-3, 4e-3]), np.array([0.1, -0.1, 0.05]), np.zeros(3))
    meas = Measurements(0.0, q, np.zeros(3), np.array([60e5, 50e5, 70e5]), np.array([45e5, 55e5, 30e5]))
    for k in range(3):  # the flag is the previous step's: learn from the second step on
        before = {name: np.array(getattr(c, name), copy=True) for name in ("weights", "centres", "widths")}
        u = c.step(k * 1e-4, ref, meas)
    assert abs(u[limited]) <= 1e-6
    for name in ("weights", "centres", "widths"):
        now = np.asarray(getattr(c, name))
        for row in range(6):
            moved = not np.array_equal(now[row], before[name][row])
            if row % 3 == limited:
                assert not moved, f"{name} of network {row} (joint {limited + 1}, at its limit) moved"
    others = [row for row in range(6) if row % 3 != limited]
    assert any(not np.array_equal(np.asarray(c.weights)[row], before["weights"][row]) for row in others)
