"""Short stretches of the logged data replayed through the plant itself: the fit's model of the data.

A segment starts from the logged state at its first instant (joint angles and velocities, chamber
pressures; the unknown parts as per-segment unknowns of the fit) and is driven by the logged valve
commands, held over each period as the rig held them, through :class:`~hydromj.physics.plant.Plant`:
the same MuJoCo model and hydraulics callback every other command runs. Its outputs are what the rig
logged: joint angles and, where logged, chamber pressures at every instant after the first.

Re-initialising every segment from the log keeps the fit well posed for a plant that integrates (a
valve sets a speed, so a small error in a flow gain grows into a drift over a long replay): each
segment's error stays small and close to linear in the parameters (multiple shooting without the
continuity constraints; the segments are independent, so they run in parallel).
"""

from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ...params import PlantConfig
from ...physics.callback import UD_HEAD, UD_ROD, UD_SPOOL, UD_VALVE
from ...physics.plant import ModelError, Plant
from .data import IdentificationData
from .parameters import ParameterSet

__all__ = ["FitOptions", "check_options", "OPTION_FLAGS", "SegmentModel", "Evaluator", "initial_velocity_guess",
           "encoder_reading", "quantised_angle_noise", "initial_states_free", "burn_in_for"]

#: Residual given to every output of a segment whose simulation failed (non-finite or unstable plant):
#: large, so the trust region steps back, but finite.
FAILED_RESIDUAL = 1e3


@dataclass(frozen=True)
class FitOptions:
    """How the data is cut and weighed (see docs/identification.md).

    segment: seconds per segment; free_initial: estimate each segment's initial joint angles,
    velocities (True for rig data: the encoder rounds the angles and no velocity is logged; default:
    when the data has no velocities); position_noise, pressure_noise: the sensors' standard
    deviations (rad, Pa), the residuals' weights (position_noise None, the default: an encoder count's
    rounding, :func:`quantised_angle_noise` at the data's sampling period); use_pressures: fit the logged pressures too;
    free_pressures: with free initial states, the initial chamber pressures are unknowns too (else they
    come from a local fit of the log); burn_in: instants left out of each segment's residual at its
    start, where an error in its initial pressures rings out (default: 50 ms with free initial states,
    where the pressures are noisy, i.e. 5 instants at 10 ms; else 0); encoder_resolution: the angle
    sensor's count (rad; 0: the angles are not quantised), compared through :func:`encoder_reading`
    with its steps rounded over encoder_blur counts; workers: processes; max_iterations: evaluations of
    the fit; warm_start: seconds per segment of a first pass (0: none), which takes half the evaluations and hands its estimates to
    the pass over ``segment``-long segments; first_pass: config keys (a subset of the fitted ones, e.g.
    the flow gains and bulk modulus) that the first pass fits alone, the others held at the start, over
    ``warm_start``-long segments if given (else ``segment``); "" (default): the first pass, if any,
    fits them all. The first pass holds each segment's initial state at the log's
    (:func:`~.fit.first_pass_options`). Checked at
    construction (:func:`check_options`: one line, naming the option and its command-line flag).
    """

    segment: float = 1.0
    free_initial: bool | None = None
    position_noise: float | None = None
    pressure_noise: float = 1e4
    use_pressures: bool = True
    workers: int = 1
    free_pressures: bool = False
    burn_in: int | None = None
    max_iterations: int = 20
    encoder_resolution: float = 0.0
    encoder_blur: float = 0.3
    warm_start: float = 0.0
    first_pass: str = ""

    def __post_init__(self):
        check_options(self)


#: The command line's flag for each option (the one message names both, so both doors say the same).
OPTION_FLAGS = {"segment": "--segment", "position_noise": "--position-noise", "pressure_noise": "--pressure-noise",
                "workers": "--workers", "max_iterations": "--max-iterations", "burn_in": "--burn-in",
                "encoder_resolution": "--encoder-resolution", "encoder_blur": "--encoder-blur",
                "free_initial": "--free-initial", "use_pressures": "--no-pressures",
                "free_pressures": "--free-pressures", "warm_start": "--warm-start",
                "first_pass": "--first-pass"}


#: The most blur (counts) :func:`encoder_reading` models exactly enough (it sums the steps within 1.5 counts).
MAX_ENCODER_BLUR = 0.5


def check_options(o: "FitOptions") -> None:
    """ValueError (one line, naming the option and its flag) unless every option of ``o`` is usable.

    The one rule for both doors: :class:`FitOptions` checks itself with it, and ``identify.py`` builds
    its options through it, so the API refuses what the command line refuses, in the same words.
    """
    def bad(name, rule, value):
        raise ValueError(f"{name} ({OPTION_FLAGS[name]}) must be {rule}, got {value!r}")

    def number(v):
        return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)) \
            and math.isfinite(v)

    def integer(v):
        return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))

    # encoder_reading sums the rounded steps within 1.5 counts of the angle: beyond half a count of blur
    # the steps further out would count (1e-4 of a count left out at 0.5, 2 % at 1)
    if not (number(o.encoder_blur) and 0 < o.encoder_blur <= MAX_ENCODER_BLUR):
        bad("encoder_blur", f"a number of counts in (0, {MAX_ENCODER_BLUR:g}]", o.encoder_blur)
    for name in ("segment", "position_noise", "pressure_noise"):
        v = getattr(o, name)
        if v is None and name == "position_noise":
            continue
        if not (number(v) and v > 0):
            bad(name, "a positive number" + (" of seconds" if name == "segment" else ""), v)
    if not (number(o.warm_start) and o.warm_start >= 0):
        bad("warm_start", "a number >= 0 of seconds per segment (0: no first pass)", o.warm_start)
    if not (number(o.encoder_resolution) and o.encoder_resolution >= 0):
        bad("encoder_resolution", "a number >= 0 rad per count (0: angles not quantised)", o.encoder_resolution)
    for name in ("workers", "max_iterations"):
        v = getattr(o, name)
        if not (integer(v) and v >= 1):
            bad(name, "a whole number >= 1", v)
    if o.burn_in is not None and not (integer(o.burn_in) and o.burn_in >= 0):
        bad("burn_in", "a whole number of instants >= 0 (or None: the default)", o.burn_in)
    if o.free_initial is not None and not isinstance(o.free_initial, (bool, np.bool_)):
        bad("free_initial", "True, False or None (auto)", o.free_initial)
    if not isinstance(o.first_pass, str):
        bad("first_pass", "config keys separated by commas (a string; '': none)", o.first_pass)
    for name in ("use_pressures", "free_pressures"):
        if not isinstance(getattr(o, name), (bool, np.bool_)):
            bad(name, "True or False", getattr(o, name))


#: The angle sensor's count the default weights assume (rad): the README's encoder.
ENCODER_COUNT = 0.0015


def quantised_angle_noise(dt: float, resolution: float = ENCODER_COUNT) -> float:
    """The angles' standard deviation (rad) the fit weighs an encoder's log sampled every ``dt`` s by.

    A count's rounding error, resolution / sqrt(12), counted as independent once per 10 ms: sampled
    faster it is not (a joint stays on one count for many samples), and weighted as white noise at 1 kHz
    the angles' staircase pulled joint 1's leakage 10-16 % off the truth against a +-3 % interval
    (docs/identification.md). 10 ms and slower: resolution / sqrt(12) itself.
    """
    return resolution / math.sqrt(12.0) * math.sqrt(max(0.01 / dt, 1.0))


#: Seconds left out at a segment's start by default (free initial states): an error of 7e3 Pa in a
#: smoothed initial pressure rings out to 50 Pa of load pressure in 30 ms (docs/identification.md).
BURN_IN_SECONDS = 0.05


def burn_in_default(dt: float) -> int:
    """The default burn-in in instants for data sampled every ``dt`` s: :data:`BURN_IN_SECONDS`, 5 at 10 ms."""
    return max(1, int(round(BURN_IN_SECONDS / dt)))


def initial_states_free(data: IdentificationData, options: FitOptions) -> bool:
    """Whether each segment's initial angles and velocities are unknowns of the fit: ``options.free_initial``,
    by default (None) where the log has no velocities."""
    return data.velocity is None if options.free_initial is None else bool(options.free_initial)


def burn_in_for(data: IdentificationData, options: FitOptions) -> int:
    """Instants left out at each segment's start: ``options.burn_in``, by default (None)
    :func:`burn_in_default` with free initial states and 0 with logged ones."""
    if options.burn_in is not None:
        return int(options.burn_in)
    return burn_in_default(data.dt) if initial_states_free(data, options) else 0


#: Seconds of log the derivative of the angles spans at least (and 9 samples): at 1 kHz, 51 samples of
#: 0.0015 rad counts give the velocities to 0.011-0.029 rad/s rms, 9 samples to 0.052-0.066.
VELOCITY_SMOOTHING_SECONDS = 0.05


def initial_velocity_guess(data: IdentificationData) -> np.ndarray:
    """Joint velocities at every instant: the logged ones, else a smoothed derivative of the angles."""
    if data.velocity is not None:
        return data.velocity
    from scipy.signal import savgol_filter

    window = max(9, int(round(VELOCITY_SMOOTHING_SECONDS / data.dt)) // 2 * 2 + 1)
    window = min(window, len(data) - (1 - len(data) % 2))
    return savgol_filter(data.position, window, 2, deriv=1, delta=data.dt, axis=0)


def encoder_reading(angle: np.ndarray, resolution: float, blur: float) -> np.ndarray:
    """What an encoder of ``resolution`` (rad/count) is expected to read at ``angle``: its counts, smoothed.

    E[round(angle / r + e)] r for e ~ N(0, blur^2) counts: the staircase of a quantiser with its steps
    rounded over ``blur`` counts, so that the fit compares the simulated angle as the encoder would
    have read it with the logged counts (the rounding error is no noise: it is a function of the
    angle, and at a slow joint it stays put for many samples). Differentiable; exact as blur -> 0.
    """
    from scipy.special import ndtr

    u = np.asarray(angle, float) / resolution
    m = np.round(u)
    f = u - m
    count = m - 2.0
    for edge in (-1.5, -0.5, 0.5, 1.5):
        count = count + ndtr((f - edge) / blur)
    return count * resolution


#: Seconds of log the local quadratic fit of the initial pressures spans (5 samples at 10 ms): a duration,
#: so that a faster log gives a less noisy start rather than a shorter window with the same noise per sample.
PRESSURE_SMOOTHING_SECONDS = 0.05


def _smoothed(values: np.ndarray, dt: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    window = max(3, int(round(PRESSURE_SMOOTHING_SECONDS / dt)) // 2 * 2 + 1)  # odd, 5 at 10 ms, 51 at 1 ms
    return savgol_filter(values, min(window, len(values) - (1 - len(values) % 2)), 2, axis=0)


class SegmentModel:
    """Replays segments of ``data`` through plants built from the configs of ``params``."""

    def __init__(self, data: IdentificationData, params: ParameterSet, options: FitOptions,
                 segments: list[tuple[int, int]]):
        self.data, self.params, self.options, self.segments = data, params, options, segments
        self.free_initial = initial_states_free(data, options)
        self.free_pressures = self.free_initial and options.free_pressures and data.has_pressures
        self.burn_in = burn_in_for(data, options)
        self.use_pressures = options.use_pressures and data.has_pressures
        self.n_channels = 9 if self.use_pressures else 3
        angle_noise = quantised_angle_noise(data.dt) if options.position_noise is None else options.position_noise
        w = [1.0 / angle_noise] * 3 + ([1.0 / options.pressure_noise] * 6 if self.use_pressures else [])
        self.weights = np.array(w)
        self.velocity0 = initial_velocity_guess(data)
        if data.has_pressures:
            # noisy rig pressures (a log without velocities, or states to be fitted): start from a local fit
            smooth = self.free_initial or data.velocity is None
            self.head0 = _smoothed(data.head_pressure, data.dt) if smooth else data.head_pressure
            self.rod0 = _smoothed(data.rod_pressure, data.dt) if smooth else data.rod_pressure
        self.estimates_payload = "payload.newtons" in params.keys
        self._plant: Plant | None = None
        self._plant_key: tuple | None = None

    def __getstate__(self):  # sent to worker processes without its plant (each builds its own)
        state = dict(self.__dict__)
        state["_plant"], state["_plant_key"] = None, None
        return state

    # -------------------------------------------------------------------- unknowns per segment

    @property
    def n_local(self) -> int:
        """Unknowns of each segment when its initial state is free: angles, velocities and (if logged) pressures."""
        if not self.free_initial:
            return 0
        return 12 if self.free_pressures else 6

    def local_start(self) -> np.ndarray:
        """Starting values of every segment's unknowns, (n_segments, n_local)."""
        if not self.free_initial:
            return np.zeros((len(self.segments), 0))
        k0 = np.array([k for k, _ in self.segments])
        cols = [self.data.position[k0], self.velocity0[k0]]
        if self.free_pressures:
            cols += [self.head0[k0], self.rod0[k0]]
        return np.hstack(cols)

    def measured(self, s: int) -> np.ndarray:
        """The logged outputs of segment ``s`` after its first instant, (length, n_channels)."""
        k0, k1 = self.segments[s]
        d = self.data
        cols = [d.position[k0 + 1:k1 + 1]]
        if self.use_pressures:
            cols += [d.head_pressure[k0 + 1:k1 + 1], d.rod_pressure[k0 + 1:k1 + 1]]
        return np.hstack(cols)

    # -------------------------------------------------------------------- simulation

    def plant(self, cfg: PlantConfig) -> Plant:
        key = tuple(self.params.to_values_of(cfg))
        if self._plant is None or key != self._plant_key:
            self._plant = Plant(cfg)
            self._plant_key = key
        return self._plant

    def simulate(self, x: np.ndarray, s: int, local: np.ndarray) -> np.ndarray | None:
        """Segment ``s``'s outputs with scaled parameters ``x`` and its unknowns ``local``; None if it failed."""
        cfg = self.params.config(x)
        try:
            plant = self.plant(cfg)
        except ModelError:  # parameters the physics step cannot integrate (the fit's bounds reach some): a failure
            return None
        d = self.data
        k0, k1 = self.segments[s]
        substeps = int(round(d.dt / cfg.sim.physics_dt))
        if self.free_initial:
            q0, qd0 = local[:3], local[3:6]
        else:
            q0, qd0 = d.position[k0], self.velocity0[k0]
        payload = self._payload(cfg, k0)
        try:
            plant.reset(q0, qd0, time=float(d.time[k0]), payload=payload)
        except ValueError:  # an initial angle beyond the joint's range
            return None
        ud = plant.data.userdata
        if self.free_pressures:
            ud[UD_HEAD] = local[6:9]
            ud[UD_ROD] = local[9:12]
        elif d.has_pressures:
            ud[UD_HEAD] = self.head0[k0]
            ud[UD_ROD] = self.rod0[k0]
        before = d.previous_command(k0)
        ud[UD_SPOOL] = before
        if any(d.command_ramp):  # the valve input ramps to each command as it did in the logged run
            ud[UD_VALVE] = before
            plant.set_command_ramp(d.command_ramp)
        commands = d.command[k0:k1]
        if d.payload is not None and not self.estimates_payload:  # the logged payload, in runs where it holds
            payload = d.payload[k0:k1]
            cuts = [0, *(np.flatnonzero(payload[1:] != payload[:-1]) + 1), len(payload)]
            pieces = []
            for a, b in zip(cuts[:-1], cuts[1:]):
                if payload[a] != plant.payload:
                    plant.set_payload(float(payload[a]))
                pieces.append(plant.replay(commands[a:b], substeps, self.use_pressures))
            out = np.vstack(pieces)
        else:
            out = plant.replay(commands, substeps, self.use_pressures)
        if not np.all(np.isfinite(out)) or plant.unstable_dof() is not None:
            return None
        return out

    def _payload(self, cfg: PlantConfig, k: int) -> float:
        if self.estimates_payload or self.data.payload is None:
            return cfg.payload.at(float(self.data.time[k]))
        return float(self.data.payload[k])

    def residual(self, x: np.ndarray, s: int, local: np.ndarray) -> np.ndarray:
        """Weighted residual (simulated - measured) of segment ``s``, flattened."""
        sim = self.simulate(x, s, local)
        meas = self.measured(s)
        b = min(self.burn_in, len(meas) - 1)  # the first instants of a segment left out
        if sim is None:
            return np.full(meas[b:].size, FAILED_RESIDUAL)
        if self.options.encoder_resolution > 0:
            sim[:, :3] = encoder_reading(sim[:, :3], self.options.encoder_resolution, self.options.encoder_blur)
        return ((sim[b:] - meas[b:]) * self.weights).ravel()

    def block(self, x: np.ndarray, segs: list[int], local: np.ndarray, want_jacobian: bool, known: dict | None = None):
        """Residuals of segments ``segs`` and, if asked, their Jacobian columns by forward differences
        (from ``known`` residuals at ``x``, ``local`` where given: the fit has just evaluated them).

        Returns (r, J_global, J_local): r[s] the residual, J_global[s] (len, n_params) and J_local[s]
        (len, n_local) for each s in ``segs``.
        """
        r = {s: (known[s] if known is not None else self.residual(x, s, local[s])) for s in segs}
        if not want_jacobian:
            return r, None, None
        jg = {s: np.empty((r[s].size, len(x))) for s in segs}
        for i in range(len(x)):
            h = 1e-4 * max(abs(x[i]), 0.1)
            xp = x.copy()
            xp[i] = x[i] + h if x[i] + h <= self.params.upper[i] else x[i] - h
            step = xp[i] - x[i]
            for s in segs:
                jg[s][:, i] = (self.residual(xp, s, local[s]) - r[s]) / step
        jl = {}
        for s in segs:
            jl[s] = np.empty((r[s].size, self.n_local))
            for i in range(self.n_local):
                h = 1e-6 if i < 3 else (1e-4 if i < 6 else 10.0)  # rad, rad/s, Pa
                lp = local[s].copy()
                lp[i] += h
                jl[s][:, i] = (self.residual(x, s, lp) - r[s]) / h
        return r, jg, jl


# ------------------------------------------------------------------------ parallel evaluation

_WORKER: SegmentModel | None = None


def _init_worker(model: SegmentModel) -> None:
    global _WORKER
    _WORKER = model


def _work(x, segs, local, want_jacobian, known):
    return _WORKER.block(x, segs, local, want_jacobian, known)


class Evaluator:
    """Evaluates all segments' residuals and Jacobian, in ``workers`` processes (1: in this process)."""

    def __init__(self, model: SegmentModel, workers: int = 1):
        self.model = model
        n = len(model.segments)
        self.workers = max(1, min(int(workers), n))
        # contiguous groups of segments, one per worker
        self.groups = [list(g) for g in np.array_split(np.arange(n), self.workers)]
        self.pool = None
        if self.workers > 1:
            ctx = multiprocessing.get_context("spawn")  # MuJoCo's callback is process-global: fresh processes
            self.pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_init_worker,
                                            initargs=(model,))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)
            self.pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def evaluate(self, x: np.ndarray, local: np.ndarray, want_jacobian: bool, known: dict | None = None):
        """(r, J_global, J_local) merged over the segments (dicts keyed by segment); ``known``: the residuals at
        (x, local), if the caller has them (a Jacobian then costs a replay less)."""
        if self.pool is None:
            return self.model.block(x, list(range(len(self.model.segments))), local, want_jacobian, known)
        futures = [self.pool.submit(_work, x, [int(s) for s in g], local, want_jacobian,
                                    None if known is None else {int(s): known[int(s)] for s in g})
                   for g in self.groups]
        r, jg, jl = {}, {}, {}
        for f in futures:
            a, b, c = f.result()
            r.update(a)
            if want_jacobian:
                jg.update(b)
                jl.update(c)
        return r, (jg if want_jacobian else None), (jl if want_jacobian else None)
