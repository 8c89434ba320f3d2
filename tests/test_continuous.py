"""The continuous-time mode (the paper's simulation), the paper-form presets in it, and the forms' names."""

import json

import numpy as np
import pytest

from hydromj.controllers import controller_class, make_controller
from hydromj.controllers.base import FunctionController
from hydromj.controllers.nominal import NominalModel
from hydromj.params import PlantConfig
from hydromj.scenarios import get_scenario
from hydromj.sim.continuous import CONTINUOUS_DT, continuous_config
from hydromj.sim.simulator import simulate

CFG = continuous_config()
NOM = NominalModel.from_config(CFG)


def _run(name, cfg=CFG, duration=1.3, scenario="sim", preset="paper", **kw):
    c = make_controller(name, NominalModel.from_config(cfg), cfg.sim.controller_dt, preset=preset)
    return simulate(c, get_scenario(scenario), cfg, duration=duration, **kw)


def test_the_controller_runs_at_every_physics_step_and_logs_at_ctrl_dt():
    calls = []
    ctrl = FunctionController(NOM, CFG.sim.controller_dt, command=lambda t, ref, m: calls.append(t) or np.zeros(3))
    r = simulate(ctrl, get_scenario("sim"), CFG, duration=0.01)
    assert len(r.time) == 101                       # logged every 1e-4 s
    steps = round(0.01 / CONTINUOUS_DT)
    assert len(calls) == steps + 1                   # called before each physics step, and at the end
    assert np.allclose(np.diff(calls), CONTINUOUS_DT)
    assert r.meta["continuous"] is True and r.meta["physics_dt"] == CONTINUOUS_DT


def test_compiled_and_python_loops_agree_bit_for_bit():
    a = _run("absmc", duration=0.05, loop="compiled")
    b = _run("absmc", duration=0.05, loop="python")
    assert np.array_equal(a.position, b.position) and np.array_equal(a.command, b.command)
    assert np.array_equal(a.signals["eta2"], b.signals["eta2"])


@pytest.mark.parametrize("name", ["pid", "bsmc", "absmc"])
def test_halving_the_step_changes_the_rms_after_1s_by_under_2_percent(name):
    coarse = np.asarray(_run(name).metrics()["rms_error_after_1s_deg"])
    fine = np.asarray(_run(name, cfg=continuous_config(physics_dt=CONTINUOUS_DT / 2)).metrics()["rms_error_after_1s_deg"])
    assert np.all(np.abs(fine - coarse) < 0.02 * fine), (coarse, fine)


def test_paper_ordering_absmc_bsmc_pid_and_peak_commands():
    runs = {n: _run(n, duration=3.0) for n in ("pid", "bsmc", "absmc")}
    assert all(r.status == "ok" for r in runs.values())
    rms = {n: np.asarray(r.metrics()["rms_error_after_1s_deg"]) for n, r in runs.items()}
    assert np.all(rms["bsmc"] < rms["pid"] / 100)
    assert np.all(rms["absmc"] < 0.8 * rms["bsmc"])             # every joint: eq 42's gains act (joint 1 by its loop)
    peak = {n: np.max(np.abs(r.command[r.time >= 1.0]), axis=0) for n, r in runs.items()}  # after 1 s
    assert np.all(peak["absmc"] <= 1.5 * peak["bsmc"])


def test_eq42_grows_outside_eps_and_stays_in_its_projection():
    """A tracking error the robust gain must fight (|s| far outside eps): eta-hat rises, up to 2 eta and no further;
    near the surface (|s| inside [eps0, eps]) it falls back, to BSMC's eta and no lower."""
    r = _run("absmc", duration=0.3)
    eta1, eta2 = r.signals["eta1"], r.signals["eta2"]
    assert np.all(eta1 >= 50.0) and np.all(eta1 <= 100.0) and np.all(eta2 >= 100.0) and np.all(eta2 <= 200.0)
    assert eta2[-1, 2] == 200.0 and eta1[-1, 2] > 50.0           # joint 3's |s| stays outside eps: grown


def test_eq42_grows_joint_1s_gain_while_its_loop_is_outside_eps():
    """Joint 1's |s1| sits inside eps1 = 0.02 rad/s, joints 2-3's outside their 1e-4: loop 1 is outside (eq 42 with
    the proof's cases), so joint 1's robust gain grows too, at its own kappa Gamma4 |s1|; per joint it would not."""
    r = _run("absmc", duration=0.6)
    late = r.time > 0.3
    s1 = np.abs(r.signals["s1"][late])
    assert np.all(s1[:, 0] < 0.02) and np.all(np.any(s1[:, 1:] > 1e-4, axis=1))
    assert r.signals["eta1"][-1, 0] == 100.0
    c = make_controller("absmc", NOM, CFG.sim.controller_dt, preset="paper", eps_loop=0)
    per_joint = simulate(c, get_scenario("sim"), CFG, duration=0.6)
    assert per_joint.signals["eta1"][-1, 0] == 50.0


def test_paper_exp_gains_diverge_at_10ms_where_1_minus_k2_ts_leaves_the_unit_circle():
    from hydromj.controllers.bsmc import PAPER_EXP_BSMC

    ts = 0.01
    assert np.all(np.abs(1.0 - np.asarray(PAPER_EXP_BSMC["k2"]) * ts) > 1.0)   # -9, -9, -499
    cfg = PlantConfig()
    r = _run("bsmc", cfg=cfg, duration=1.0, scenario="exp", preset="paper-exp")
    assert r.status == "diverged"


def test_the_form_is_named_beside_the_controller_everywhere(tmp_path):
    assert controller_class("abmsc") is controller_class("absmc")
    c = make_controller("abmsc", NOM, CFG.sim.controller_dt, preset="paper")
    assert c.label(True) == "ABSMC (paper form, Table 2, eta projected, continuous)"
    t = make_controller("bsmc", NOM, 0.01)
    assert t.label() == "BSMC (sampled-data: force loop open, every 10 ms)"
    r = _run("bsmc", duration=0.01)
    assert r.label == "BSMC (paper form, Table 2, continuous)"
    r.save(tmp_path)
    assert json.loads((tmp_path / "metrics.json").read_text())["label"] == r.label


def test_the_command_line_names_the_form_in_its_table_and_summary(tmp_path, capsys):
    from hydromj.cli.run import main

    assert main(["--ctrl", "all", "--preset", "paper", "--continuous", "--duration", "0.02", "--quiet",
                 "--out", str(tmp_path / "all")]) == 0
    out = capsys.readouterr().out
    assert "continuous mode (controller and physics every 1.25e-05 s" in out
    assert "BSMC (paper form, Table 2, continuous)" in out and "PID (Table 2 gains, continuous)" in out
    summary = json.loads((tmp_path / "all" / "summary.json").read_text())
    assert summary["absmc"]["label"] == "ABSMC (paper form, Table 2, eta projected, continuous)"
    assert main(["--ctrl", "abmsc", "--duration", "0.1", "--quiet", "--out", str(tmp_path / "one")]) == 0
    doc = json.loads((tmp_path / "one" / "metrics.json").read_text())
    assert doc["label"] == ("ABSMC (sampled-data: force loop open, valve-offset network and direction offset, "
                            "every 10 ms)")


@pytest.mark.parametrize("law", ["gamma_m1", "gamma_s1"])
def test_centre_and_width_laws_move_d1hat_the_way_the_weights_do(law):
    """Eqs 37-38: with fixed (non-zero) weights, moving the centres or widths along sgn s W dmu/d(.) changes
    D1hat by Gamma sgn s |W dmu/d(.)|^2: a lagging joint (s1 < 0) gets more torque, as with eq 36."""
    from hydromj.measurements import Measurements, Reference

    m0 = Measurements(0.0, np.array([0.1, 0.5, 0.9]), np.array([0.2, -0.1, 0.3]),
                      np.array([40e5, 45e5, 55e5]), np.array([35e5, 40e5, 30e5]))
    lag = Reference(m0.joint_positions + 0.005, m0.joint_velocities + 0.02, np.zeros(3))
    frozen = dict(gamma_w1=0.0, gamma_m1=0.0, gamma_s1=0.0, gamma_w2=0.0, gamma_m2=0.0, gamma_s2=0.0,
                  kappa1=(0.0, 0.0, 0.0), kappa2=(0.0, 0.0, 0.0))
    c = make_controller("absmc", NOM, 1e-3, preset="paper", **dict(frozen, **{law: 5.0}))
    c.weights[:3] = np.linspace(-1.0, 1.0, c.weights.shape[1])[None, :]
    c.step(0.0, lag, m0)
    first = c.signals()["d1_hat"].copy()
    for _ in range(30):
        c.step(0.0, lag, m0)
    sig = c.signals()
    assert np.all(sig["s1"] < 0)
    assert np.all(sig["d1_hat"] > first)


def test_a_ramping_preset_in_continuous_mode_steps_its_commands_alike_in_both_loops():
    """The tuned presets ramp each new command over their 10 ms period; in continuous mode the controller
    updates at every physics step, so there is no ramp, and the two loops agree bit for bit."""
    import numpy as np

    from hydromj import PlantConfig, get_scenario, simulate
    from hydromj.sim.continuous import continuous_config

    cfg = continuous_config(PlantConfig())
    runs = {loop: simulate("bsmc", get_scenario("exp"), cfg, duration=0.03, loop=loop) for loop in ("compiled", "python")}
    assert all(r.meta["command_ramp_s"] == [0.0, 0.0, 0.0] for r in runs.values())
    assert runs["compiled"].meta["loop"] == "compiled" and runs["python"].meta["loop"] == "python"
    assert np.array_equal(runs["compiled"].position, runs["python"].position)
    assert np.array_equal(runs["compiled"].command, runs["python"].command)


@pytest.mark.parametrize("kwargs, needle", [({"log_dt": 0.0}, "log_dt: must be positive"),
                                            ({"physics_dt": -1.0}, "physics_dt: must be positive"),
                                            ({"log_dt": 1.3e-5}, "log_dt must be a whole multiple of physics_dt")])
def test_continuous_config_names_its_own_arguments(kwargs, needle):
    """It said sim.ctrl_dt for a log_dt the user passed."""
    from hydromj.params import ConfigError
    from hydromj.sim.continuous import continuous_config

    with pytest.raises(ConfigError, match=needle):
        continuous_config(**kwargs)
