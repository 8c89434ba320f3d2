"""A recorded trajectory from a CSV file: time and joint angles, degrees or radians as the header says.

The header names the columns: ``time`` (s), ``q1_deg,q2_deg,q3_deg`` (or ``_rad``), and optionally
``qd1_deg,qd2_deg,qd3_deg`` (per second) and ``qdd1_deg,...`` (per second squared), in one unit for all
angles. Lines starting with ``#`` are comments.

Where velocities are absent they are derived: the positions pass through a zero-phase (forward-backward)
second-order Butterworth low-pass at ``filter_hz`` (default 5 Hz; 0 = unfiltered; needs at least 10
samples and a cutoff below the samples' Nyquist rate), and a C2 cubic spline through the filtered samples
(zero velocity at the first sample, where a run starts at rest; the last interval follows the samples,
not-a-knot, so a log that ends in motion is not braked to rest inside it) gives position, velocity and
acceleration, consistent with one another.
Given velocities (and accelerations), a piecewise polynomial through the samples matches them all
(``BPoly.from_derivatives``: cubic Hermite, or quintic with accelerations). Before the first sample and
after the last the position is held.

A bad file (missing, not CSV, a wrong header, a non-number, times not increasing, too few rows) is a
one-line :class:`~hydromj.params.ConfigError` naming the file and the line.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..params import ConfigError
from .references import Trajectory, _held_piecewise

__all__ = ["RecordedReference", "load_csv_reference", "DEFAULT_FILTER_HZ"]

DEFAULT_FILTER_HZ = 5.0
UNITS = {"deg": math.pi / 180.0, "rad": 1.0}
MIN_FILTER_SAMPLES = 10
#: How to turn the filter off for a CSV, which has no place for it: a scenario TOML that names the file.
NO_FILTER_HINT = 'set filter_hz = 0 under [reference] (type = "csv", file = "...") in a scenario TOML naming the file'


@dataclass(frozen=True)
class RecordedReference(Trajectory):
    """Samples ``times`` (s) and ``positions`` (rad, (m, 3)), optionally velocities and accelerations (SI)."""

    times: tuple
    positions: tuple
    velocities: tuple | None = None
    accelerations: tuple | None = None
    filter_hz: float = DEFAULT_FILTER_HZ
    source: str = ""
    _poly: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        from scipy.interpolate import BPoly, CubicSpline

        t = np.asarray(self.times, dtype=float)
        q = np.asarray(self.positions, dtype=float)
        if self.velocities is None:
            if self.accelerations is not None:
                raise ValueError("accelerations need velocities")
            q = _zero_phase_lowpass(t, q, self.filter_hz)
            poly = CubicSpline(t, q, axis=0, bc_type=((1, np.zeros(q.shape[1])), "not-a-knot"))
        else:
            cols = [q, np.asarray(self.velocities, dtype=float)]
            if self.accelerations is not None:
                cols.append(np.asarray(self.accelerations, dtype=float))
            derivs = np.stack(cols, axis=1)  # (m, orders, 3)
            poly = BPoly.from_derivatives(t, derivs)
        object.__setattr__(self, "_poly", poly)
        for name in ("times", "positions", "velocities", "accelerations"):  # plain tuples: equality, hashing
            v = getattr(self, name)
            if v is not None:
                a = np.asarray(v, dtype=float)
                object.__setattr__(self, name, tuple(a.tolist()) if a.ndim == 1 else tuple(map(tuple, a.tolist())))

    def _evaluate(self, t):
        return _held_piecewise(self._poly, self.times[0], self.times[-1], t)

    @property
    def duration(self) -> float:
        return float(self.times[-1])


def _zero_phase_lowpass(t: np.ndarray, q: np.ndarray, filter_hz: float) -> np.ndarray:
    if filter_hz == 0:
        return q
    from scipy.signal import butter, filtfilt

    steps = np.diff(t)
    dt = float(np.median(steps))
    nyquist = 0.5 / dt
    if len(t) < MIN_FILTER_SAMPLES:
        raise ValueError(f"filtering needs at least {MIN_FILTER_SAMPLES} samples (got {len(t)}); {NO_FILTER_HINT}")
    uneven = np.flatnonzero(np.abs(steps - dt) > 1e-6 * dt + 1e-9)
    if len(uneven):  # the filter has one rate: a gap or a rate change would be read at that rate
        k = int(uneven[0])
        raise ValueError(f"the {filter_hz:g} Hz filter needs evenly spaced samples, but the step from t = {t[k]:g} s "
                         f"is {steps[k]:g} s against {dt:g} s; resample the log, give its velocities, or "
                         f"{NO_FILTER_HINT}")
    if not 0 < filter_hz < nyquist:
        raise ValueError(f"filter_hz {filter_hz:g} must be below the samples' Nyquist rate {nyquist:g} Hz")
    b, a = butter(2, filter_hz / nyquist)
    return filtfilt(b, a, q, axis=0, padlen=min(3 * max(len(a), len(b)), len(t) - 1))


def _header(names: list[str], path: Path) -> tuple[str, dict[str, int]]:
    names = [n.strip() for n in names]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:  # the last copy had silently won
        raise ConfigError(f"{path}: line 1: column '{repeated[0]}' appears more than once")
    if not names or names[0] != "time":
        raise ConfigError(f"{path}: line 1: the first column must be 'time', e.g. time,q1_deg,q2_deg,q3_deg")
    units = {n.rsplit("_", 1)[-1] for n in names[1:]}
    if not units <= set(UNITS) or len(units) != 1:
        raise ConfigError(f"{path}: line 1: angle columns end in _deg or _rad, one unit for all "
                          f"(got {', '.join(names[1:]) or 'none'})")
    unit = units.pop()
    index = {n.rsplit("_", 1)[0]: i for i, n in enumerate(names)}
    allowed = {f"{p}{j}" for p in ("q", "qd", "qdd") for j in (1, 2, 3)} | {"time"}
    unknown = [n for n in index if n not in allowed]
    if unknown:
        raise ConfigError(f"{path}: line 1: unknown column '{unknown[0]}_{unit}' (q1..q3, qd1..qd3, qdd1..qdd3)")
    for prefix in ("q", "qd", "qdd"):
        have = [f"{prefix}{j}" in index for j in (1, 2, 3)]
        if any(have) and not all(have):
            raise ConfigError(f"{path}: line 1: give all three of {prefix}1..{prefix}3 or none")
    if "q1" not in index:
        raise ConfigError(f"{path}: line 1: no joint angles (q1_{unit}, q2_{unit}, q3_{unit})")
    if "qdd1" in index and "qd1" not in index:
        raise ConfigError(f"{path}: line 1: accelerations need velocity columns too")
    return unit, index


def load_csv_reference(path, filter_hz: float = DEFAULT_FILTER_HZ) -> RecordedReference:
    """Read a CSV trajectory (the module docstring); ConfigError with one line on a bad file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file not found: {path}" if not path.exists() else f"{path} is not a file")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (Excel writes one) is no part of 'time'
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ConfigError(f"{path}: empty (expected a header such as time,q1_deg,q2_deg,q3_deg)")
    rows = list(csv.reader([ln for _, ln in lines]))
    unit, index = _header(rows[0], path)
    width = len(rows[0])
    data = []
    for (lineno, _), row in zip(lines[1:], rows[1:]):
        if len(row) != width:
            raise ConfigError(f"{path}: line {lineno}: {len(row)} values, the header has {width}")
        try:
            values = [float(v) for v in row]
        except ValueError:
            raise ConfigError(f"{path}: line {lineno}: not a number in {','.join(row)!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"{path}: line {lineno}: values must be finite")
        data.append(values)
    if len(data) < 2:
        raise ConfigError(f"{path}: needs at least two rows of samples, got {len(data)}")
    a = np.asarray(data)
    t = a[:, index["time"]]
    for k in range(1, len(t)):
        if not t[k] > t[k - 1]:
            raise ConfigError(f"{path}: line {lines[k + 1][0]}: time {t[k]:g} s is not after {t[k - 1]:g} s")
    if t[0] != 0.0:
        raise ConfigError(f"{path}: line {lines[1][0]}: time must start at 0, got {t[0]:g}")
    scale = UNITS[unit]

    def cols(prefix):
        return a[:, [index[f"{prefix}{j}"] for j in (1, 2, 3)]] * scale if f"{prefix}1" in index else None

    try:
        return RecordedReference(tuple(t), cols("q"), cols("qd"), cols("qdd"), filter_hz=filter_hz, source=str(path))
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None
