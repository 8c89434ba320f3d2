"""The tuned controllers as a control engineer judges them at the rig's 10 ms (and at 1e-4 s):
no chatter, no divergence without leakage or at ten times it, no wind-up under a 10 V valve limit,
and a run that no longer follows the reference reported as ``tracking lost``.

Short runs keep this file near half a minute; the 20 s matrix is `examples/robustness.toml`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from hydromj import NominalModel, PlantConfig
from hydromj.controllers import make_controller
from hydromj.controllers.base import Controller
from hydromj.sim.metrics import TRACKING_LOST_DEG
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import simulate

CONTROLLERS = ("pid", "bsmc", "absmc")
LEAK = np.array(PlantConfig().hydraulics.leakage_coeff)


@lru_cache(maxsize=None)
def run(ctrl: str, dt: float = 0.01, duration: float = 5.0, scenario: str = "exp", payload: float | None = 20.0,
        **cfg):
    config = PlantConfig().replace(**{"sim.ctrl_dt": dt, **{k.replace("__", "."): v for k, v in cfg.items()}})
    c = make_controller(ctrl, NominalModel.from_config(config), dt)
    sched = None if payload is None else ((0.0, payload),)
    return c, simulate(c, get_scenario(scenario), config, duration=duration, payload_schedule=sched)


@pytest.mark.parametrize("ctrl", CONTROLLERS)
@pytest.mark.parametrize("payload", [0.0, 40.0])
def test_no_chatter_at_10ms(ctrl, payload):
    """After the first second: command increments <= 0.1 V RMS reversing on <= 20 % of the steps, actuator
    torque increments <= 2 N m RMS, on every joint (the issue's bounds)."""
    _, r = run(ctrl, payload=payload)
    assert r.status == "ok", r.message
    m = r.metrics()
    assert max(m["command_increment_rms_V"]) <= 0.1, m["command_increment_rms_V"]
    assert max(m["command_reversal_fraction"]) <= 0.2, m["command_reversal_fraction"]
    assert max(m["torque_increment_rms_Nm"]) <= 2.0, m["torque_increment_rms_Nm"]


@pytest.mark.parametrize("ctrl", CONTROLLERS)
@pytest.mark.parametrize("leakage", [0.0, 10.0])
@pytest.mark.parametrize("friction", [True, False])
def test_stable_without_leakage_and_at_ten_times_it(ctrl, leakage, friction):
    """The plant's leakage damps the oil columns; the controllers must not need it, nor fail with ten times it."""
    _, r = run(ctrl, payload=40.0, hydraulics__leakage_coeff=tuple(LEAK * leakage), friction__enabled=friction)
    assert r.status == "ok", r.message                  # neither diverged nor lost
    if friction or leakage == 0.0:
        assert max(r.metrics()["max_error_after_1s_deg"]) < 5.0
    # ten times the leakage without friction: joint 3's cylinder loses most of the valve's flow to the
    # leak and the viscous damping to hold its oscillation; bounded, with degrees of error (docs/paper-notes.md)


@pytest.mark.parametrize("dt", [1e-2, 1e-4])
def test_no_wind_up_under_a_10V_valve_limit(dt):
    """`sim` asks for about 21 V on joint 1 at its peak speed: with the valves limited to 10 V every
    controller stays bounded, its integral and adaptive states do not wind up, tracking recovers where
    the demand is back inside the limit, and BSMC's and ABSMC's max error is no larger than PID's."""
    worst = {}
    for ctrl in CONTROLLERS:
        c, r = run(ctrl, dt=dt, duration=6.0, scenario="sim", payload=None, hydraulics__valve_limit=10.0)
        assert r.status == "ok", r.message
        assert np.abs(r.command).max() <= 10.0 + 1e-12            # the controllers know the rig's limit
        late = r.time >= 1.0
        err = np.degrees(np.abs(r.error))
        worst[ctrl] = err[late].max(axis=0)
        # no wind-up: the integrals stay at the size of the steady offsets they hold
        if ctrl == "pid":
            assert np.abs(c.integral).max() < 0.05
        else:
            assert np.abs(c.z1).max() < 0.05
        if ctrl == "absmc":
            assert np.abs(r.signals["d2_hat"]).max() < 1.0         # volts of learned valve offset
            # the direction offset learns from whole reversal windows only (windows cut by the limit took it to 3 V)
            assert np.abs(r.signals["direction_offset"]).max() < 0.05
    for ctrl in ("bsmc", "absmc"):
        assert np.all(worst[ctrl] <= worst["pid"] * 1.001), (ctrl, worst[ctrl], worst["pid"])


@pytest.mark.parametrize("ctrl", CONTROLLERS)
def test_tracking_recovers_once_the_demand_is_back_inside_the_limit(ctrl):
    """`exp` needs about 10.4 V on joint 1 at its peak speed: with an 8 V limit the command saturates
    around each peak; where the demand has fallen back well inside the limit the error is as small
    as without the limit (no wind-up to unwind)."""
    _, free = run(ctrl, duration=10.0)
    _, limited = run(ctrl, duration=10.0, hydraulics__valve_limit=8.0)
    assert limited.status == "ok", limited.message
    assert np.abs(limited.command[:, 0]).max() == pytest.approx(8.0)     # it did saturate
    # instants at least 0.5 s after the command last touched the limit
    saturated = np.abs(limited.command[:, 0]) >= 8.0 - 1e-9
    last = np.maximum.accumulate(np.where(saturated, limited.time, -np.inf))
    inside = (limited.time >= 1.0) & (limited.time - last > 0.5) & np.isfinite(last)
    assert inside.sum() > 100
    err_free = np.degrees(np.abs(free.error[inside, 0])).max()
    err_limited = np.degrees(np.abs(limited.error[inside, 0])).max()
    assert err_limited < max(10.0 * err_free, 0.05), (err_limited, err_free)   # wind-up would cost degrees


class _RunAway(Controller):
    """Opens valve 1 and holds it: joint 1 runs to its stop while the reference swings."""

    name = "run_away"

    def step(self, t, reference, measurements):
        return np.array([3.0, 0.0, 0.0])


def test_tracking_lost_is_reported_and_not_ok():
    cfg = PlantConfig()
    c = _RunAway(NominalModel.from_config(cfg), cfg.sim.ctrl_dt)
    r = simulate(c, get_scenario("exp"), cfg, duration=3.0)
    assert r.status == "tracking lost"
    assert r.message.startswith("tracking lost") and f"{TRACKING_LOST_DEG:g} deg" in r.message
    assert max(r.metrics()["max_error_after_1s_deg"]) > TRACKING_LOST_DEG
    assert np.all(np.isfinite(r.position))                          # not a divergence: the run completed
    assert len(r.time) == 301


def test_tracking_lost_exits_1_from_the_command_line(tmp_path, capsys):
    from hydromj.cli.run import main

    path = tmp_path / "away.py"
    path.write_text("import numpy as np\nfrom hydromj.controllers import Controller\n"
                    "class Away(Controller):\n    name = 'away'\n"
                    "    def step(self, t, reference, measurements):\n        return np.array([3.0, 0.0, 0.0])\n")
    out = tmp_path / "run"
    code = main(["--ctrl", f"{path}:Away", "--scenario", "exp", "--duration", "3", "--out", str(out), "--quiet"])
    assert code == 1
    err = capsys.readouterr().err
    assert "tracking lost" in err
    import json
    assert json.loads((out / "metrics.json").read_text())["status"] == "tracking lost"
