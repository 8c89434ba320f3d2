"""The controller benchmark: a fixed, versioned suite of scenarios and the scorecard of each controller on it.

Suite :data:`SUITE_VERSION` (bump it when a case changes; it is in every case id), at the configuration's
control period (10 ms by default), each case a :class:`~hydromj.scenarios.Scenario` and what is measured:

- ``sim``, ``exp`` (20 N): the paper's two; ``exp_fast``: ``exp``'s shape at 0.5 Hz; ``exp_large``:
  ``exp``'s at twice the amplitudes (joint 1 +-60 deg, joint 2 0..60 deg, joint 3 10..70 deg). Per joint
  the RMS and max error after the first second (deg).
- ``step``: 3 deg steps through the third-order filter at 3 Hz (:class:`~hydromj.scenarios.Step`), joint 1
  at 1 s, joint 2 at 3 s, joint 3 at 5 s: rise time (10-90 %), overshoot and 2 % settling of each joint's
  own step, measured on the joint angle from the step's instant.
- ``pick_place``: minimum-jerk moves through three poses, 20 N picked up in the dwell at the second and
  set down at the third: the final error (deg, at the end of the last dwell) and the settling time after
  the last arrival (within :data:`P2P_BAND_DEG` of the reference for good; the 2 % of a 25 deg move,
  0.5 deg, is never left by these controllers, so the band is a precision one).
- ``tool_force``: the arm held at ``exp``'s start pose, a step of (30, 30, -100) N at the tool at 2 s: peak
  deviation (deg) and recovery time (back within 10 % of the peak).
- ``chirp``: 0.1/0.1/0.5 deg on joints 1/2/3 about ``exp``'s start, 0.2 -> 20 Hz over 20 s: closed-loop
  bandwidth (-3 dB of ``q/q_d``; NaN: above the 19 Hz the estimate reaches) and phase lag at 1 Hz (deg).
- every case: chatter (``command_increment_rms_V``, ``command_reversal_fraction``) and the peak command
  after the first second; ``valve_ok`` is whether that stays within the valve rating (the configuration's
  ``hydraulics.valve_limit``, else :data:`DEFAULT_VALVE_RATING_V`). The plant runs the configured valve.

Cases run like a study's (:func:`hydromj.studies.cluster.run_cases` on local cores, stored per case, resumed
by case id and code fingerprint).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import time
from typing import Any

import numpy as np

from ..params import PlantConfig, config_from_dict, to_dict
from ..scenarios import Scenario, get_scenario
from .plan import Case, _canonical
from .run import code_fingerprint

__all__ = ["SUITE_VERSION", "SUITE", "suite_scenario", "benchmark_cases", "run_benchmark_case",
           "DEFAULT_VALVE_RATING_V", "KIND"]

SUITE_VERSION = 1
#: The rating the command is judged against when the configuration's valve is unlimited (V): the
#: common +-10 V servo-valve input (the README's configuration example).
DEFAULT_VALVE_RATING_V = 10.0
DEG = math.pi / 180.0
RAD2DEG = 180.0 / math.pi

_EXP = get_scenario("exp").reference
#: Settled after a point-to-point move: within this band (deg) of the reference for good.
P2P_BAND_DEG = 0.01

#: case -> (what it measures, scenario); the scenarios beyond the paper's are the library's
#: (:mod:`hydromj.scenarios.library`), so ``run.py --scenario step`` runs a case alone.
SUITE: dict[str, tuple[str, Scenario]] = {
    "sim": ("tracking", get_scenario("sim")),
    "exp": ("tracking", Scenario("exp", "Section 4.2, 20 N", _EXP, 20.0, ((0.0, 20.0),))),
    "exp_fast": ("tracking", get_scenario("exp_fast")),
    "exp_large": ("tracking", get_scenario("exp_large")),
    "step": ("step", get_scenario("step")),
    "pick_place": ("point_to_point", get_scenario("pick_place")),
    "tool_force": ("disturbance", get_scenario("tool_force")),
    "chirp": ("frequency", get_scenario("chirp")),
}
KIND = {name: kind for name, (kind, _) in SUITE.items()}
#: Frequencies (Hz) at which the chirp's response is estimated.
CHIRP_FREQUENCIES = np.geomspace(0.3, 19.0, 80)


def suite_scenario(name: str) -> Scenario:
    return SUITE[name][1]


def benchmark_cases(controllers: list[str], config: PlantConfig, cases: list[str] | None = None) -> list[Case]:
    """One Case per controller and suite case (ids from the suite version, case, controller, configuration)."""
    out = []
    cfg = json.loads(_canonical(to_dict(config)))
    for controller in controllers:
        for name in (cases or list(SUITE)):
            base = {"benchmark": SUITE_VERSION, "case": name, "controller": controller, "config": cfg}
            case_id = hashlib.sha256(_canonical(base).encode()).hexdigest()[:16]
            sc = suite_scenario(name)
            out.append(Case(case_id, 0, controller, name, sc.duration, "", {}, cfg, None, {"case": name}, None, 0))
    return out


def valve_rating(config: PlantConfig) -> float:
    return config.hydraulics.valve_limit if config.hydraulics.valve_limit > 0 else DEFAULT_VALVE_RATING_V


def _per_joint(row: dict, name: str, values) -> None:
    for j, v in enumerate(values):
        row[f"{name}_j{j + 1}"] = float(v)


def within_rating(row: dict, rating: float) -> bool:
    """Whether a row's peak command after the first second stays within ``rating`` (V) on every joint."""
    return bool(np.nanmax([row[f"peak_command_after_1s_V_j{j}"] for j in (1, 2, 3)]) <= rating)


def case_metrics(kind: str, scenario: Scenario, result, rating: float) -> dict[str, float]:
    """The scorecard's numbers of one run (per joint columns ``<name>_j1..3``)."""
    from ..analysis import response as R

    t, q, qd = result.time, result.position, result.reference
    e = (q - qd) * RAD2DEG
    m = result.metrics()
    row: dict[str, float] = {}
    _per_joint(row, "command_increment_rms_V", m["command_increment_rms_V"])
    _per_joint(row, "command_reversal_fraction", m["command_reversal_fraction"])
    _per_joint(row, "peak_command_after_1s_V", m["peak_command_after_1s_V"])
    row["valve_ok"] = within_rating(row, rating)  # against the configuration's rating; the scorecard re-judges
    if kind == "tracking":
        _per_joint(row, "rms_error_after_1s_deg", m["rms_error_after_1s_deg"])
        _per_joint(row, "max_error_after_1s_deg", m["max_error_after_1s_deg"])
    elif kind == "step":
        ref = scenario.reference
        for j in range(3):
            t0 = ref.time[j]
            window = (t >= t0 - 0.5) & (t < (ref.time[j + 1] if j < 2 else t[-1] + 1))
            s = R.step_response(t[window], q[window, j] * RAD2DEG, t0, ref.initial[j] * RAD2DEG,
                                ref.final[j] * RAD2DEG)
            for k, v in s.items():
                row[f"{k}_j{j + 1}"] = v
    elif kind == "point_to_point":
        ref = scenario.reference
        arrive = ref.phases()[-1][0]
        _per_joint(row, "final_error_deg", np.abs(e[-1]))
        for j in range(3):
            row[f"settling_after_arrival_s_j{j + 1}"] = R.settling_time(t, e[:, j], P2P_BAND_DEG, arrive)
    elif kind == "disturbance":
        t0 = min(w.start for w in scenario.events)
        for j in range(3):
            d = R.disturbance_response(t, e[:, j], t0)
            row[f"peak_deviation_deg_j{j + 1}"] = d["peak_deviation"]
            row[f"recovery_time_s_j{j + 1}"] = d["recovery_time_s"]
    elif kind == "frequency":
        ref = scenario.reference
        sweep = (t >= ref.start_time) & (t <= ref.start_time + ref.sweep_time)
        frequencies = np.r_[CHIRP_FREQUENCIES, 1.0]  # the band, and 1 Hz for the lag: one estimate
        for j in range(3):
            h = R.frequency_response(t[sweep], qd[sweep, j], q[sweep, j], frequencies)
            row[f"bandwidth_hz_j{j + 1}"] = R.bandwidth(CHIRP_FREQUENCIES, h[:-1])
            row[f"phase_lag_1hz_deg_j{j + 1}"] = R.phase_lag_deg(h[-1])
    return row


def run_benchmark_case(case: Case) -> dict[str, Any]:
    """Run one benchmark case; its row (inputs, status, message, scorecard numbers, wall time). Never raises."""
    from ..controllers import make_controller
    from ..controllers.nominal import NominalModel
    from ..sim.simulator import simulate
    from .run import _RUN_LOCK

    row: dict[str, Any] = {"case_id": case.case_id, "controller": case.controller, "case": case.scenario,
                           "kind": KIND.get(case.scenario, ""), "suite_version": SUITE_VERSION}
    start = time.perf_counter()
    try:
        config = config_from_dict(case.config)
        scenario = suite_scenario(case.scenario)
        row["payload_schedule"] = json.dumps(scenario.payload_schedule)   # the case's own loads (s, N)
        with _RUN_LOCK:
            controller = make_controller(case.controller, NominalModel.from_config(config), config.sim.controller_dt)
            result = simulate(controller, scenario, config, duration=scenario.duration)
        row.update(status=result.status, message=result.message, controller_name=controller.name,
                   preset=str(result.meta.get("preset")), label=result.label, loop=result.meta["loop"])
        row.update(case_metrics(row["kind"], scenario, result, valve_rating(config)))
    except Exception as exc:  # a case can fail in any way; it is recorded, not dropped
        text = str(exc).splitlines()[0] if str(exc) else ""
        row.update(status="error", message=f"{type(exc).__name__}: {text}".rstrip(": "))
    row["wall_s"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["code"] = code_fingerprint()
    row["inputs"] = _canonical(case.inputs())
    return row
