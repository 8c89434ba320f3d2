"""The tuned presets on what a rig differs in: leak-free oil at every control rate, real sensors,
a wrong nominal leak, and the torque's ringing between the control instants (physics rate).

Short runs with the power of the long ones: the leak-free failures these guard against appeared
within 4 s (joint 1 at 1e-4 s diverged at 3.8 s), and growth is checked over the run's periods; the
600 s runs are scripts/endurance.py (docs/results.md).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from hydromj import NominalModel, PlantConfig
from hydromj.controllers import make_controller
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate

CONTROLLERS = ("pid", "bsmc", "absmc")


@lru_cache(maxsize=None)
def run(ctrl: str, dt: float = 0.01, duration: float = 4.0, payload: float = 20.0, **cfg):
    config = PlantConfig().replace(**{"sim.ctrl_dt": dt, **{k.replace("__", "."): v for k, v in cfg.items()}})
    c = make_controller(ctrl, NominalModel.from_config(config), dt)
    return simulate(c, get_scenario("exp"), config, duration=duration, payload_schedule=((0.0, payload),))


@pytest.mark.parametrize("ctrl", CONTROLLERS)
@pytest.mark.parametrize("dt", [1e-2, 1e-3, 1e-4])
def test_bounded_without_leakage_at_every_rate(ctrl, dt):
    """Leakage off, 40 N, two periods of the trajectory: no divergence, no loss of tracking, and the second
    period's max error no more than 1.5 times the first's (after 1 s; a growing oscillation would be)."""
    r = run(ctrl, dt=dt, duration=20.0, payload=40.0, leakage__enabled=False)
    assert r.status == "ok", r.message
    err = np.degrees(np.abs(r.error))
    first, second = err[(r.time >= 1.0) & (r.time < 10.0)].max(axis=0), err[r.time >= 11.0].max(axis=0)
    assert np.all(second <= 1.5 * first + 1e-3), (first, second)


@pytest.mark.parametrize("ctrl", ["bsmc", "absmc"])
def test_no_ringing_without_leakage_at_the_papers_rate(ctrl):
    """At 1e-4 s the closed force loop damps the leak-free oil columns: the torque's step-to-step change
    stays below 0.3 N m on joints 1-2 (it was about 1e3 N m before joint 1 diverged)."""
    m = run(ctrl, dt=1e-4, duration=20.0, payload=40.0, leakage__enabled=False).metrics()
    assert max(m["torque_increment_physics_rms_Nm"][:2]) <= 0.3, m["torque_increment_physics_rms_Nm"]


@pytest.mark.parametrize("ctrl", CONTROLLERS)
def test_no_ringing_between_the_samples_at_10ms(ctrl):
    """The command ramp over the period: the actuator torque's change per physics step <= 0.05 N m RMS on
    joints 1-2 (ramped 0.0012/0.0099; a stepped command's 200 Hz ringing gives 0.17/0.10, which the issue's
    0.3 N m bound, set on another measure of that ringing, would not catch)."""
    m = run(ctrl).metrics()
    assert max(m["torque_increment_physics_rms_Nm"][:2]) <= 0.05, m["torque_increment_physics_rms_Nm"]


def test_the_ramp_is_what_removes_the_ringing():
    """The same run with a stepped command rings between the samples (the measure can fail)."""
    config = PlantConfig().replace(**{"payload.newtons": 20.0})
    c = make_controller("bsmc", NominalModel.from_config(config), 0.01, command_ramp=0.0)
    stepped = simulate(c, get_scenario("exp"), config, duration=3.0).metrics()
    ramped = run("bsmc", duration=3.0).metrics()
    assert np.all(np.array(stepped["torque_increment_physics_rms_Nm"][:2])
                  > 4 * np.array(ramped["torque_increment_physics_rms_Nm"][:2]))


@pytest.mark.parametrize("ctrl", CONTROLLERS)
def test_real_sensors_behind_the_measurement_filter(ctrl):
    """The README's sensors (0.0015 rad counts, 1e4 Pa noise): smooth commands (reversals <= 20 %, torque
    increments <= 1 N m) and joints 1-2 within half of the unfiltered error (0.012-0.014 deg)."""
    r = run(ctrl, duration=5.0, sensors__encoder_resolution=0.0015, sensors__pressure_noise=1e4)
    assert r.status == "ok", r.message
    m = r.metrics()
    assert max(m["command_reversal_fraction"]) <= 0.2, m["command_reversal_fraction"]
    assert max(m["torque_increment_rms_Nm"]) <= 1.0, m["torque_increment_rms_Nm"]
    assert max(m["rms_error_after_1s_deg"][:2]) <= 0.006, m["rms_error_after_1s_deg"]


@pytest.mark.parametrize("ctrl", ["bsmc", "absmc"])
def test_sliding_mode_no_worse_than_pid_behind_real_sensors(ctrl):
    """The README's sensors, joints 1-2: BSMC and ABSMC no worse than the tuned PID (issue 18, item 1). With
    the first-order position correction (no count interval) BSMC trailed PID on joint 1 by 12 % here: the
    error was the estimate's low-passed quantisation, not the loop's (docs/paper-notes.md)."""
    sensors = dict(duration=5.0, sensors__encoder_resolution=0.0015, sensors__pressure_noise=1e4)
    ours, pid = (run(name, **sensors).metrics()["rms_error_after_1s_deg"][:2] for name in (ctrl, "pid"))
    assert np.all(np.array(ours) <= np.array(pid)), (ours, pid)


@pytest.mark.parametrize("ctrl", ["bsmc", "absmc"])
@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_a_wrong_nominal_leak_neither_diverges_nor_loses_tracking(ctrl, scale):
    r = run(ctrl, duration=5.0, payload=40.0, mismatch__leakage_scale=(scale, scale, scale))
    assert r.status == "ok", r.message
    assert max(r.metrics()["max_error_after_1s_deg"]) < 1.0
