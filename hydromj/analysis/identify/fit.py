"""The output-error fit: plant parameters that make the replayed segments match the log, with their uncertainty.

:func:`identify` cuts the fitting part of the data into segments (:mod:`.segments`), estimates the
chosen parameters (and each segment's initial angles and velocities where those are not logged) with
``scipy.optimize.least_squares`` inside bounds, and reports each estimate with a 95 % confidence
interval and the correlation matrix from the Jacobian at the solution, then validates the calibrated
plant on held-out data (:mod:`.validation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import csr_matrix

from ...params import PlantConfig, plant_config
from .data import DataError, IdentificationData
from .parameters import ParameterSet, describe, parse_parameters
from .segments import Evaluator, FitOptions, SegmentModel, burn_in_for, initial_states_free
from .validation import Validation, validate

__all__ = ["identify", "IdentificationResult", "cut_segments", "check_request", "first_pass_set", "stack_jacobian",
           "CORRELATED"]

#: |correlation| above which two estimates are reported as not separable by this data.
CORRELATED = 0.9
#: A pass ends when a step lowers the cost by less than this fraction of it. At a fit the cost is about half
#: the number of residuals N, so that is a change of chi-square of about FTOL N: 0.02 for the outcome's
#: 180 000, a small fraction of one standard deviation of any estimate (the first pass at 1 kHz went on for
#: 4 Jacobians, 20 s, after its cost had settled to 7 digits).
FTOL = 1e-7
#: Unknowns (parameters and initial states) up to which a pass uses least_squares' exact solver (else lsmr).
EXACT_SOLVER_MAX_UNKNOWNS = 200
#: z value of a two-sided 95 % interval.
Z95 = 1.959963984540054


def cut_segments(n: int, per_segment: int) -> list[tuple[int, int]]:
    """(k0, k1) index pairs of consecutive segments of ``per_segment`` periods covering 0..n-1 (the last may be longer)."""
    if n < 2:
        raise DataError("needs at least two samples to fit")
    per_segment = max(2, int(per_segment))
    bounds = list(range(0, n - 1, per_segment))
    if len(bounds) > 1 and (n - 1) - bounds[-1] < per_segment // 2:
        bounds.pop()  # fold a short tail into the last segment
    return [(k0, (bounds[i + 1] if i + 1 < len(bounds) else n - 1)) for i, k0 in enumerate(bounds)]


@dataclass
class IdentificationResult:
    """Estimates (SI), their 95 % intervals and correlations, the fit's figures and the validation."""

    names: list[str]
    descriptions: list[str]
    start: np.ndarray
    value: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    config: PlantConfig
    overrides: dict
    cost: float
    rms_residual: float
    n_residuals: int
    n_segments: int
    iterations: int
    evaluations: int
    status: str
    at_bound: list[str] = field(default_factory=list)
    validation: Validation | None = None

    @property
    def ci95(self) -> np.ndarray:
        """(n, 2) lower and upper ends of each estimate's 95 % interval (SI)."""
        return np.column_stack([self.value - Z95 * self.std, self.value + Z95 * self.std])

    def correlated_pairs(self, threshold: float = CORRELATED) -> list[tuple[str, str, float]]:
        """Pairs of estimates whose correlation exceeds ``threshold`` in magnitude: not separable here."""
        out = []
        n = len(self.names)
        for i in range(n):
            for j in range(i + 1, n):
                c = float(self.correlation[i, j])
                if abs(c) > threshold:
                    out.append((self.names[i], self.names[j], c))
        return out

    def table(self) -> str:
        """The estimates as a text table: start, estimate, 95 % interval (also relative)."""
        lines = [f"{'parameter':34s} {'start':>12s} {'estimate':>12s} {'95% interval':>27s} {'+-%':>7s}"]
        for d, s, v, (lo, hi), e in zip(self.descriptions, self.start, self.value, self.ci95, self.std):
            rel = 100 * Z95 * e / abs(v) if v else float("inf")
            lines.append(f"{d:34s} {s:12.5g} {v:12.5g} [{lo:12.5g}, {hi:12.5g}] {rel:7.2f}")
        pairs = self.correlated_pairs()
        if pairs:
            lines.append("not separable by this data (|correlation| > %.1f): " % CORRELATED
                         + "; ".join(f"{a} ~ {b} ({c:+.3f})" for a, b, c in pairs))
        if self.at_bound:
            lines.append("at a bound (interval not meaningful): " + ", ".join(self.at_bound))
        return "\n".join(lines)


#: rad: how far past its range a logged angle may lie (the joint limits are soft: full valve took joint 3 0.17 rad
#: past its 3.1 rad; an angle in degrees is 57 times its radians)
ANGLE_MARGIN = 0.25


def _check_angles(data: IdentificationData, base: PlantConfig) -> None:
    """DataError where a logged angle lies outside its joint's range in the model by more than ANGLE_MARGIN: the
    angles are radians (a log in degrees replays as a pose the arm cannot take, and the fit moved nothing with a
    "95 % interval" of 0)."""
    from ...physics.plant import joint_ranges
    from ..operating_point import plant_for

    for j, (lo, hi) in enumerate(joint_ranges(plant_for(base).model)):
        column = data.position[:, j]
        outside = np.flatnonzero((column < lo - ANGLE_MARGIN) | (column > hi + ANGLE_MARGIN))
        if len(outside):
            row = int(outside[0])
            raise DataError(f"{data.source}: position_{j + 1} is {column[row]:.4g} rad at data row {row + 1} "
                            f"(t = {data.time[row]:g} s), outside joint {j + 1}'s range [{lo:.4g}, {hi:.4g}] rad: "
                            "angles are in radians")


def _check_pressures(data: IdentificationData, base: PlantConfig) -> None:
    """DataError where every logged pressure lies below the tank pressure: the pressures are not absolute pascals
    (a log in bar fitted the bulk modulus onto its bound and called it certain to 10 %)."""
    if data.head_pressure is None:
        return
    highest = float(max(np.max(data.head_pressure), np.max(data.rod_pressure)))
    tank = base.hydraulics.tank_pressure
    if highest < tank:
        raise DataError(f"{data.source}: every logged pressure is below the tank pressure ({tank:.4g} Pa; the "
                        f"highest is {highest:.4g}): pressures are absolute pascals (1 bar = 1e5 Pa)")


def check_request(data: IdentificationData, base: PlantConfig, options: FitOptions,
                  fit_window: tuple[float, float] | None = None,
                  validation_window: tuple[float, float] | None = None) -> tuple[tuple[float, float], tuple | None]:
    """The fit's and validation's windows (s) for ``data``; DataError (one line) if the request cannot be fitted.

    The one rule for both doors (:func:`identify` and ``identify.py``, which checks before it fits so that
    nothing is written): angles inside the joints' ranges, pressures in pascals, a window inside the data, a sampling period that is a whole number of physics
    steps (the replay holds each command over whole steps), a segment of at least two sampling periods.
    By default the fit takes the first two thirds and the validation the last third; a fit window alone
    is validated on what follows it (nothing, if it reaches the end); a validation window alone is
    preceded by the fit.
    """
    t0, t1 = float(data.time[0]), float(data.time[-1])
    for name, flag, w in (("fit_window", "--fit", fit_window), ("validation_window", "--validate", validation_window)):
        if w is None:
            continue
        a, b = (float(v) for v in w)
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise DataError(f"{name} ({flag}) {a:g}:{b:g} must be START:STOP with START < STOP")
        if a < t0 - 1e-9 or b > t1 + 1e-9:
            raise DataError(f"{name} ({flag}) {a:g}:{b:g} lies outside the data's {t0:g}..{t1:g} s")
    _check_angles(data, base)
    _check_pressures(data, base)
    ratio = data.dt / base.sim.physics_dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise DataError(f"{data.source}: the sampling period {data.dt:g} s is not a whole number of physics "
                        f"steps ({base.sim.physics_dt:g} s)")
    for name, flag, seconds in (("segment", "--segment", options.segment),
                                ("warm_start", "--warm-start", options.warm_start)):
        if seconds and seconds < 2 * data.dt * (1 - 1e-9):
            raise DataError(f"{name} ({flag}) {seconds:g} s is shorter than two sampling periods ({data.dt:g} s each)")
    if fit_window is None and validation_window is None:
        split = t0 + (t1 - t0) * 2.0 / 3.0
        return (t0, split), (split, t1)
    if fit_window is None:  # fit what comes before the held-out part
        if validation_window[0] <= t0 + 2 * data.dt:
            raise DataError(f"{data.source}: nothing left to fit before the validation window "
                            f"(validation_window (--validate) starts at {validation_window[0]:g} s)")
        return (t0, float(validation_window[0])), tuple(validation_window)
    if validation_window is None and fit_window[1] < t1 - data.dt:  # hold out what follows the fit
        return tuple(fit_window), (float(fit_window[1]), t1)
    return tuple(fit_window), (tuple(validation_window) if validation_window is not None else None)


def stack_jacobian(jg: dict, jl: dict, order: list[int], p: int, m: int, sparse: bool = False):
    """The whole problem's Jacobian from each segment's blocks: the ``p`` shared parameters' columns
    (``jg[s]``) beside each segment's own ``m`` initial-state columns (``jl[s]``), segments in ``order``;
    a CSR matrix if ``sparse`` (each row has p + m entries: the fit's solver works on it as it is)."""
    ns = len(order)
    if sparse:
        data, indices = [], []
        for s in order:
            h = jg[s].shape[0]
            cols = np.concatenate([np.arange(p), p + s * m + np.arange(m)])
            data.append(np.hstack([jg[s], jl[s]]) if m else jg[s])
            indices.append(np.broadcast_to(cols, (h, p + m)))
        data = np.concatenate(data).ravel()
        rows = data.size // (p + m)
        return csr_matrix((data, np.concatenate(indices).ravel(), np.arange(rows + 1) * (p + m)),
                          shape=(rows, p + ns * m))
    J = np.zeros((sum(jg[s].shape[0] for s in order), p + ns * m))
    row = 0
    for s in order:
        h = jg[s].shape[0]
        J[row:row + h, :p] = jg[s]
        if m:
            J[row:row + h, p + s * m:p + (s + 1) * m] = jl[s]
        row += h
    return J


def _solve(fit_data: IdentificationData, pset: ParameterSet, options: FitOptions, segment: float, max_nfev: int,
           x_start: np.ndarray, progress):
    """One least-squares pass over segments of ``segment`` seconds from ``x_start``: (solution, Jacobian, model)."""
    segments = cut_segments(len(fit_data), int(round(segment / fit_data.dt)))
    model = SegmentModel(fit_data, pset, options, segments)
    p, m, ns = len(pset), model.n_local, len(segments)
    local0 = model.local_start()
    order = list(range(ns))
    calls = [0]

    def split_z(z):
        return z[:p], z[p:].reshape(ns, m)

    with Evaluator(model, options.workers) as ev:
        last = {}  # the latest residual and where: least_squares asks for the Jacobian where it just evaluated

        def fun(z):
            x, loc = split_z(z)
            r, _, _ = ev.evaluate(x, loc, False)
            last.update(z=z.copy(), r=r)
            calls[0] += 1
            if progress is not None:
                progress(min(calls[0], max_nfev), max_nfev)
            return np.concatenate([r[s] for s in order])

        def jac(z, sparse):
            x, loc = split_z(z)
            known = last["r"] if "z" in last and np.array_equal(last["z"], z) else None
            _, jg, jl = ev.evaluate(x, loc, True, known)
            return stack_jacobian(jg, jl, order, p, m, sparse=sparse)

        z0 = np.concatenate([x_start, local0.ravel()])
        lo = np.concatenate([pset.lower, np.full(ns * m, -np.inf)])
        hi = np.concatenate([pset.upper, np.full(ns * m, np.inf)])
        # many unknowns (short segments with free initial states): lsmr on the sparse Jacobian, as in scipy's
        # bundle-adjustment example; the exact solver's SVD of a dense 180 000 x 487 Jacobian took 8 s a step,
        # as long as the replays that formed it. Few: the exact solver, which needed fewer Jacobians
        # (12 against 18 in the outcome's second pass, 136 unknowns, where its SVD takes 2-3 s)
        sparse = p + ns * m > EXACT_SOLVER_MAX_UNKNOWNS
        sol = least_squares(fun, z0, jac=lambda z: jac(z, sparse), bounds=(lo, hi), method="trf", x_scale="jac",
                            tr_solver="lsmr" if sparse else "exact", max_nfev=max_nfev, ftol=FTOL, xtol=1e-10,
                            gtol=1e-10)
        J = jac(sol.x, sparse) if sol.jac is None else sol.jac
    return sol, J, model


def first_pass_options(data: IdentificationData, options: FitOptions) -> FitOptions:
    """The first pass's options: ``options`` with each segment's initial state held at the log's.

    The first pass only brings the parameters near the truth for the second. Held, a segment starts
    from the logged angles (half a count off at most), a 50 ms derivative of them and the 50 ms fit of
    the pressures, with the second pass's burn-in: its Jacobian needs a replay per parameter and none per
    initial state (7 instead of 13 in the outcome's fit, where the 0.25 s segments' 480 initial states
    also made each step's linear algebra as long as the replays). The second pass fits them.
    """
    if not initial_states_free(data, options):
        return options
    return replace(options, free_initial=False, free_pressures=False, burn_in=burn_in_for(data, options))


def first_pass_set(pset: ParameterSet, options: FitOptions) -> ParameterSet | None:
    """The parameters of :attr:`FitOptions.first_pass` (None if none); ValueError (one line) unless they
    are among ``pset``'s. The one rule for both doors (``identify.py`` calls it before it fits)."""
    if not options.first_pass.strip():
        return None
    try:
        sub = parse_parameters(options.first_pass, pset.base)
    except ValueError as exc:
        raise ValueError(f"first_pass (--first-pass): {exc}") from None
    missing = [n for n in sub.names if n not in pset.names]
    if missing:
        raise ValueError(f"first_pass (--first-pass) names {missing[0]}, which is not among the fitted parameters "
                         f"({', '.join(pset.keys)})")
    return sub


def identify(data: IdentificationData, params: str | list[str] | ParameterSet, base: PlantConfig | None = None,
             options: FitOptions | None = None, fit_window: tuple[float, float] | None = None,
             validation_window: tuple[float, float] | None = None,
             progress: Callable[[int, int], None] | None = None) -> IdentificationResult:
    """Estimate ``params`` (config keys) from ``data`` by an output-error fit through the plant.

    Parameters
    ----------
    data:
        The log (:func:`~hydromj.analysis.identify.data.load_data`).
    params:
        Config keys (``"hydraulics.bulk_modulus,friction.coulomb"``) or a :class:`ParameterSet`.
    base:
        The config the other parameters come from and the fit starts at (Table 1 by default).
    options:
        :class:`FitOptions`: segment length, which initial states are free, noise weights, workers.
    fit_window, validation_window:
        (start, stop) seconds of the data to fit and to validate on (:func:`check_request`: by default the
        first two thirds and the last third; a fit window alone is validated on what follows it).
    progress:
        Called as ``progress(evaluations, max_evaluations)`` after each evaluation of the fit.
    """
    base = plant_config(base, "base")
    options = options or FitOptions()
    pset = params if isinstance(params, ParameterSet) else parse_parameters(params, base)
    fit_window, validation_window = check_request(data, base, options, fit_window, validation_window)
    fit_data = data.window(*fit_window)
    x_start = pset.start()
    first_set = first_pass_set(pset, options)
    if options.warm_start > 0 or first_set is not None:
        # short segments first: nearly linear in the parameters far from the truth; and/or the parameters
        # that dominate the motion (flow gains) alone first, so that the others do not bend to make up for them
        first = max(1, options.max_iterations // 2)
        passes = [(first_set or pset, options.warm_start or options.segment, first, first_pass_options(fit_data, options)),
                  (pset, options.segment, max(1, options.max_iterations - first), options)]
    else:
        passes = [(pset, options.segment, options.max_iterations, options)]
    total, done = sum(n for _, _, n, _ in passes), 0
    for subset, segment, max_nfev, pass_options in passes:
        start = x_start if subset is pset else subset.start()
        sol, J, model = _solve(fit_data, subset, pass_options, segment, max_nfev, start,
                               (lambda k, _n, d=done: progress(d + k, total)) if progress is not None else None)
        done += max_nfev
        if subset is pset:
            x_start = sol.x[:len(pset)]
        else:  # the full set starts from the base with the first pass's estimates in it
            x_start = ParameterSet(pset.parameters, subset.config(sol.x[:len(subset)])).start()
    p, ns = len(pset), len(model.segments)
    x = sol.x[:p]
    n_res = sol.fun.size
    dof = max(n_res - sol.x.size, 1)
    s2 = 2.0 * sol.cost / dof
    cov_full = s2 * np.linalg.pinv((J.T @ J).toarray() if hasattr(J, "toarray") else J.T @ J)
    cov = cov_full[:p, :p] * np.outer(pset.scale, pset.scale)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr = np.nan_to_num(corr)
    values = x * pset.scale
    at_bound = [pset.names[i] for i in range(p)
                if np.isclose(x[i], pset.lower[i], rtol=1e-6, atol=1e-9) or np.isclose(x[i], pset.upper[i], rtol=1e-6)]
    cfg = pset.config(x)
    result = IdentificationResult(
        names=pset.names, descriptions=[describe(q) for q in pset.parameters], start=pset.start() * pset.scale,
        value=values, std=std, correlation=corr, config=cfg, overrides=pset.overrides(values), cost=float(sol.cost),
        rms_residual=float(np.sqrt(np.mean(sol.fun ** 2))), n_residuals=n_res, n_segments=ns,
        iterations=int(sol.njev or 0), evaluations=int(sol.nfev), status=str(sol.message), at_bound=at_bound)
    if validation_window is not None:
        result.validation = validate(data.window(*validation_window), cfg, options)
    return result
