"""The paper's claims on short runs: RMS error per joint PID > BSMC > ABSMC, and ABSMC's error
grows less than BSMC's when the payload changes. Tuned presets, both rates, sim and exp @ 20 N.

Full-length (20 s) tables: docs/paper-notes.md. Short runs keep this file near a minute.
"""

import dataclasses
from functools import lru_cache

import numpy as np
import pytest

from hydromj.controllers import make_controller
from hydromj.params import PlantConfig, SimParams
from hydromj.scenarios import get_scenario
from hydromj.simulator import simulate
from hydromj.nominal import NominalModel

#: (control period, duration): 10 ms runs 5 s; one update per physics step runs 1.5 s.
RATES = {"10ms": (1e-2, 5.0), "1e-4": (1e-4, 1.5)}
CASES = {"sim": None, "exp20": 20.0}


@lru_cache(maxsize=None)
def rms(ctrl: str, rate: str, scenario: str, payload: float | None) -> np.ndarray:
    dt, duration = RATES[rate]
    cfg = dataclasses.replace(PlantConfig(), sim=SimParams(ctrl_dt=dt))
    c = make_controller(ctrl, NominalModel.from_config(cfg), dt)
    assert c.preset == ("tuned-10ms" if rate == "10ms" else "tuned-1e-4") or ctrl == "pid"
    sched = None if payload is None else ((0.0, payload),)
    r = simulate(c, get_scenario(scenario), cfg, duration=duration, payload_schedule=sched)
    assert r.status == "ok", f"{ctrl} {rate} {scenario}: {r.message}"
    return np.asarray(r.metrics()["rms_error_deg"])


@pytest.mark.parametrize("rate", list(RATES))
@pytest.mark.parametrize("case", list(CASES))
def test_rms_error_ordered_pid_bsmc_absmc(rate, case):
    scenario = "sim" if case == "sim" else "exp"
    pid, bsmc, absmc = (rms(c, rate, scenario, CASES[case]) for c in ("pid", "bsmc", "absmc"))
    assert np.all(pid > bsmc), (pid, bsmc)
    assert np.all(bsmc > absmc), (bsmc, absmc)


@pytest.mark.parametrize("rate", list(RATES))
def test_absmc_error_grows_less_with_payload(rate):
    """exp at 0 N and 40 N. Asserted on joints 2 and 3, which carry the load's gravity torque;
    joint 1 (vertical axis, inertia only) grows about equally for both (docs/paper-notes.md)."""
    growth = {c: rms(c, rate, "exp", 40.0) - rms(c, rate, "exp", 0.0) for c in ("bsmc", "absmc")}
    assert np.all(growth["bsmc"][1:] > 0)
    assert np.all(growth["absmc"][1:] < growth["bsmc"][1:]), growth
