"""The identification outcome check of issue 22: recover parameters the fit does not know, from the excitation.

:func:`outcome` draws the true plant at random within +-30 % of Table 1 (bulk modulus, leakage,
viscous and Coulomb friction, head and rod flow gains: 16 scalars), runs the excitation experiment
(:mod:`hydromj.scenarios.excitation`, sampled at 1 kHz: :data:`EXPERIMENT_PERIOD`) under the tuned PID
built on Table 1's nominal model (a rig's controller does not know the truth either), fits the first
``fit_seconds`` from Table 1 as the start, and validates on the ``hold_seconds`` after them. With
``sensors`` the controller runs on the README's sensor set and the fit sees the log as those sensors
give it (encoder counts, pressure noise, no velocities). ``scripts/identify_outcome.py`` prints it;
docs/identification.md has the numbers.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from ...controllers import make_controller
from ...controllers.nominal import NominalModel
from ...params import PlantConfig, SensorParams
from ...scenarios.excitation import excitation_scenario
from ...sim.simulator import simulate
from .data import from_run, with_sensors
from .fit import identify
from .parameters import parse_parameters
from .segments import FitOptions

__all__ = ["OUTCOME_KEYS", "README_SENSORS", "EXPERIMENT_PERIOD", "OUTCOME_FIT", "experiment_config", "run_experiment",
           "draw_truth", "outcome", "information_limit"]

#: The parameters the outcome is judged on.
OUTCOME_KEYS = ("hydraulics.bulk_modulus,hydraulics.leakage_coeff,friction.viscous,friction.coulomb,"
                "hydraulics.flow_gain_head,hydraulics.flow_gain_rod")
#: The README's sensor set (hydromj.physics.sensors): encoder counts of 0.0015 rad, 1e4 Pa pressure noise.
README_SENSORS = SensorParams(encoder_resolution=0.0015, pressure_noise=1e4)
#: The excitation experiment's sample period (s): its controller runs and its log is taken at 1 kHz, as a
#: rig's data logger samples an identification run. Each sample carries the sensors' full noise, so the
#: information in 20 s grows with the rate: at the control rig's 10 ms the Cramer-Rao bound of joints
#: 1-2's friction and leakage is 16-51 % (15 % out of reach), at 1 ms 0.8-8.2 % (docs/identification.md).
EXPERIMENT_PERIOD = 1e-3
#: The outcome's fit: the flow gains and bulk modulus alone first, over 0.25 s segments (they set the
#: motion; fitted with the rest from Table 1, friction and leakage bend by 10-15 times to make up for
#: 30 % errors in them), then all 16 over 1 s segments; 40 evaluations, 20 in each pass (with 25, seed
#: 0 left joint 1's leakage at +243 %; docs/identification.md).
OUTCOME_FIT = {"first_pass": "hydraulics.bulk_modulus,hydraulics.flow_gain_head,hydraulics.flow_gain_rod",
               "warm_start": 0.25}


def experiment_config(truth: PlantConfig, sensors: bool, period: float) -> PlantConfig:
    """The drawn plant as the experiment runs it: at ``period`` (s), on the README's sensors if ``sensors``."""
    cfg = truth.replace(**{"sim.ctrl_dt": period})
    return cfg.replace(sensors=README_SENSORS) if sensors else cfg


def run_experiment(truth: PlantConfig, sensors: bool, period: float, seconds: float, speed_sweeps: bool,
                   seed: int):
    """The excitation experiment on the drawn plant under the tuned PID on Table 1's nominal model: its log's
    true states (:func:`~.data.from_run`; the fit's view of them is :func:`~.data.with_sensors`')."""
    cfg = experiment_config(truth, sensors, period)
    controller = make_controller("pid", NominalModel.from_config(PlantConfig()), cfg.sim.ctrl_dt)
    run = simulate(controller, excitation_scenario(seconds, speed_sweeps=speed_sweeps), cfg, seed=seed)
    if run.status != "ok":
        raise RuntimeError(f"the excitation experiment failed on the drawn plant: {run.message or run.status}")
    return from_run(run, "excitation")


def draw_truth(seed: int, keys: str = OUTCOME_KEYS, spread: float = 0.3) -> PlantConfig:
    """Table 1 with every scalar of ``keys`` scaled by a factor drawn uniformly in [1 - spread, 1 + spread]."""
    pset = parse_parameters(keys)
    factors = np.random.default_rng(seed).uniform(1 - spread, 1 + spread, len(pset))
    return pset.config(pset.start() * factors)


def outcome(seed: int = 0, sensors: bool = False, fit_seconds: float = 20.0, hold_seconds: float = 10.0,
            keys: str = OUTCOME_KEYS, workers: int = 2, max_iterations: int = 40,
            progress: Callable[[int, int], None] | None = None, speed_sweeps: bool = False,
            encoder_aware: bool = False, period: float = EXPERIMENT_PERIOD, **fit_options) -> dict:
    """Run the check; returns truth, estimates, relative errors (%), intervals, validation fits and timings.

    ``speed_sweeps`` runs the friction-weighted experiment (constant-speed sweeps on joints 1-2);
    ``encoder_aware`` (with sensors) compares the simulated angles as the README's encoder reads them;
    ``period`` is the experiment's control and log period (s; :data:`EXPERIMENT_PERIOD`).
    """
    truth = draw_truth(seed, keys)
    t0 = time.perf_counter()
    clean = run_experiment(truth, sensors, period, fit_seconds + hold_seconds, speed_sweeps, seed)
    data = with_sensors(clean, README_SENSORS, seed=seed + 1000) if sensors else clean
    if encoder_aware and sensors:
        fit_options["encoder_resolution"] = README_SENSORS.encoder_resolution
    for key, value in OUTCOME_FIT.items():
        fit_options.setdefault(key, value)
    t1 = time.perf_counter()
    result = identify(data, keys, PlantConfig(), FitOptions(workers=workers, max_iterations=max_iterations, **fit_options),
                      fit_window=(0.0, fit_seconds), validation_window=(fit_seconds, fit_seconds + hold_seconds),
                      progress=progress)
    t2 = time.perf_counter()
    true_values = parse_parameters(keys).to_values_of(truth)
    return {"seed": seed, "sensors": sensors, "names": result.names, "truth": true_values, "estimate": result.value,
            "error_percent": 100.0 * (result.value / true_values - 1.0), "ci95": result.ci95,
            "validation_fit": dict(zip(result.validation.signals, result.validation.fit.tolist())),
            "experiment_s": t1 - t0, "fit_s": t2 - t1, "result": result}


def information_limit(seed: int = 0, fit_seconds: float = 20.0, keys: str = OUTCOME_KEYS, workers: int = 2,
                      speed_sweeps: bool = False, period: float = EXPERIMENT_PERIOD, **fit_options) -> dict:
    """The best 1-sigma a fit of this data can give each parameter: the Cramer-Rao bound at the truth.

    The README-sensor log of the drawn plant, its Jacobian evaluated at the true parameters and the true
    initial angles and velocities of each segment (everything else as the fit has it), with the
    residuals weighted as the fit weighs them (the pressures by their noise, the angles by
    :func:`~.segments.quantised_angle_noise`): the covariance (J^T J)^-1 of an unbiased
    estimate from white sensor noise, the initial states' share included. Returns the relative
    1-sigma (%) per parameter; the precision grows as the square root of the data's length.
    """
    from .fit import cut_segments, stack_jacobian
    from .segments import Evaluator, SegmentModel

    truth = draw_truth(seed, keys)
    clean = run_experiment(truth, True, period, fit_seconds, speed_sweeps, seed)
    data = with_sensors(clean, README_SENSORS, seed=seed + 1000)
    options = FitOptions(workers=workers, **fit_options)
    pset = parse_parameters(keys)  # scaled by Table 1, as the fit is
    model = SegmentModel(data, pset, options, cut_segments(len(data), int(round(options.segment / data.dt))))
    k0 = np.array([k for k, _ in model.segments])
    local = np.hstack([clean.position[k0], clean.velocity[k0]])
    x = pset.to_values_of(truth) / pset.scale
    with Evaluator(model, workers) as ev:
        _, jg, jl = ev.evaluate(x, local, True)
    p = len(pset)
    J = stack_jacobian(jg, jl, list(range(len(model.segments))), p, model.n_local)
    cov = np.linalg.pinv(J.T @ J)[:p, :p]
    sigma = np.sqrt(np.diag(cov)) / x  # relative to the true value (x is in units of the scale)
    return {"seed": seed, "names": pset.names, "sigma_percent": 100.0 * sigma,
            "correlation": cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov)))}
