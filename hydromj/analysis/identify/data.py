"""Logged rig data for identification: what was commanded and measured, read from CSV, Parquet or a run folder.

An :class:`IdentificationData` holds, at evenly spaced instants (the control period), the three valve
commands held over each period and the measured joint angles, and where logged the joint velocities,
the chamber pressures and the payload. Units are SI (s, V, rad, rad/s, Pa absolute, N).

Columns of a CSV or (wide) Parquet file, as ``RunResult.to_parquet(path, wide=True)`` writes them::

    time                               s, evenly spaced (the control period)
    command_1, command_2, command_3    V, the valve command applied from this instant to the next
    position_1, position_2, position_3 rad, joint angles at this instant
    velocity_1..3                      rad/s (optional)
    head_pressure_1..3, rod_pressure_1..3   Pa absolute (optional, both or neither)
    payload                            N (optional; else the config's payload)

Other columns are ignored. A long (tidy) Parquet frame of ``RunResult.to_parquet(path)`` (``time,
joint, signal, value``) is read too. Anything else is a :class:`DataError` whose message is one line.
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...params import SensorParams

__all__ = ["DataError", "IdentificationData", "load_data", "from_run", "with_sensors"]

#: The fewest instants a data set must have to be fitted at all.
MIN_SAMPLES = 20


class DataError(ValueError):
    """Logged data that cannot be used (the message is one line, naming the file and the problem)."""


@dataclass(frozen=True)
class IdentificationData:
    """Evenly sampled logged data (see the module docstring for the meaning and units of each array)."""

    time: np.ndarray                     # (n,)
    command: np.ndarray                  # (n, 3)
    position: np.ndarray                 # (n, 3)
    velocity: np.ndarray | None = None   # (n, 3)
    head_pressure: np.ndarray | None = None
    rod_pressure: np.ndarray | None = None
    payload: np.ndarray | None = None    # (n,)
    source: str = "data"
    #: How the valve input reached each new command (s, per valve): 0 holds it (a zero-order hold, the
    #: default); the sampled-data presets ramp joints 1-2 over the period (a run folder says so in its meta).
    command_ramp: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: The valve command in effect before the first sample (V), where known: a run starts from closed
    #: valves, a window of a log from the sample before it; None (unknown) takes the first sample's.
    command_before: tuple[float, float, float] | None = None

    def __post_init__(self):
        ramp = np.broadcast_to(np.asarray(self.command_ramp, dtype=float), (3,))
        if not (np.all(np.isfinite(ramp)) and np.all(ramp >= 0.0)):
            raise DataError(f"{self.source}: the command ramp must be three durations >= 0 s, got {self.command_ramp}")
        object.__setattr__(self, "command_ramp", tuple(float(v) for v in ramp))
        _check(self, self.source)

    @property
    def dt(self) -> float:
        """The sampling period (s)."""
        return float(self.time[1] - self.time[0])

    @property
    def has_pressures(self) -> bool:
        return self.head_pressure is not None

    def __len__(self) -> int:
        return len(self.time)

    def window(self, start: float, stop: float) -> "IdentificationData":
        """The samples with ``start <= time <= stop`` (a view with the same columns)."""
        keep = (self.time >= start - 1e-9) & (self.time <= stop + 1e-9)
        idx = np.flatnonzero(keep)
        if len(idx) < 2:
            raise DataError(f"{self.source}: no samples between {start:g} s and {stop:g} s")
        sl = slice(idx[0], idx[-1] + 1)
        before = tuple(float(v) for v in self.command[idx[0] - 1]) if idx[0] > 0 else self.command_before
        return dataclasses.replace(self, command_before=before,
                                   **{f.name: getattr(self, f.name)[sl] for f in dataclasses.fields(self)
                                      if isinstance(getattr(self, f.name), np.ndarray)})

    def previous_command(self, k: int) -> np.ndarray:
        """The command in effect before sample ``k`` (see :attr:`command_before`)."""
        if k > 0:
            return self.command[k - 1]
        return np.asarray(self.command_before if self.command_before is not None else self.command[0], float)


def _check(d: IdentificationData, src: str) -> None:
    n = len(d.time)
    if d.time.ndim != 1 or n < MIN_SAMPLES:
        raise DataError(f"{src}: needs at least {MIN_SAMPLES} samples, got {n}")
    for name in ("command", "position", "velocity", "head_pressure", "rod_pressure"):
        a = getattr(d, name)
        if a is not None and a.shape != (n, 3):
            raise DataError(f"{src}: {name} has shape {a.shape}, expected ({n}, 3)")
    if (d.head_pressure is None) != (d.rod_pressure is None):
        raise DataError(f"{src}: give both head and rod pressures or neither")
    if d.payload is not None and d.payload.shape != (n,):
        raise DataError(f"{src}: payload has shape {d.payload.shape}, expected ({n},)")
    for name in ("time", "command", "position", "velocity", "head_pressure", "rod_pressure", "payload"):
        a = getattr(d, name)
        if a is not None and not np.all(np.isfinite(a)):
            row = int(np.flatnonzero((~np.isfinite(a.reshape(n, -1))).any(axis=1))[0])
            raise DataError(f"{src}: {name} is not a finite number at data row {row + 1} (t = {d.time[row]:g} s)")
    step = np.diff(d.time)
    dt = step[0]
    if not dt > 0 or np.max(np.abs(step - dt)) > 1e-6 * max(dt, 1e-12) + 1e-9:
        raise DataError(f"{src}: time must increase in equal steps (the control period), "
                        f"got steps from {step.min():g} to {step.max():g} s")
    if d.head_pressure is not None and (np.any(d.head_pressure < 0) or np.any(d.rod_pressure < 0)):
        raise DataError(f"{src}: pressures must be absolute pascals (a negative value was found)")
    if d.payload is not None and np.any(d.payload < 0):
        raise DataError(f"{src}: payload must be in newtons, not negative")


def _columns(get, names: set[str], src: str) -> IdentificationData:
    """Build the data from ``get(column) -> array`` over the available column ``names``."""
    def triple(base: str, required: bool):
        cols = [f"{base}_{j}" for j in (1, 2, 3)]
        have = [c in names for c in cols]
        if all(have):
            return np.column_stack([get(c) for c in cols])
        if required or any(have):
            missing = [c for c, h in zip(cols, have) if not h]
            raise DataError(f"{src}: missing column '{missing[0]}' (see hydromj.analysis.identify.data for the columns)")
        return None

    if "time" not in names:
        raise DataError(f"{src}: missing column 'time' (see hydromj.analysis.identify.data for the columns)")
    return IdentificationData(
        time=get("time"), command=triple("command", True), position=triple("position", True),
        velocity=triple("velocity", False), head_pressure=triple("head_pressure", False),
        rod_pressure=triple("rod_pressure", False), payload=get("payload") if "payload" in names else None,
        source=src)


def _read_csv(path: Path) -> IdentificationData:
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:  # a byte-order mark (Excel's) is no part of 'time'
            rows = list(csv.reader(f))
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a text (CSV) file") from None
    except csv.Error as exc:
        raise DataError(f"{path}: not a valid CSV file: {exc}") from None
    if not rows:
        raise DataError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in header if header.count(h) > 1})
    if repeated:  # the last copy would silently win, as a scenario CSV's had
        raise DataError(f"{path}: column '{repeated[0]}' appears more than once in the header")
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    width = len(header)
    values = np.empty((len(body), width))
    for i, r in enumerate(body):
        if len(r) != width:
            raise DataError(f"{path}: row {i + 2} has {len(r)} fields, the header {width}")
        try:
            values[i] = [float(c) for c in r]
        except ValueError:
            bad = next(c for c in r if not _is_number(c))
            raise DataError(f"{path}: row {i + 2}: '{bad.strip()}' is not a number") from None
    index = {h: k for k, h in enumerate(header)}
    return _columns(lambda c: values[:, index[c]].copy(), set(header), str(path))


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _read_parquet(path: Path) -> IdentificationData:
    import pandas as pd

    try:
        frame = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several kinds for a file that is not Parquet
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"{path}: not a readable Parquet file: {first}") from None
    if {"time", "joint", "signal", "value"} <= set(frame.columns):  # the long frame: pivot it wide
        joint = frame["joint"].astype("Int64")
        name = np.where(joint.isna(), frame["signal"].astype(str),
                        frame["signal"].astype(str) + "_" + joint.astype(str))
        frame = pd.DataFrame({"time": frame["time"], "name": name, "value": frame["value"]}).pivot_table(
            index="time", columns="name", values="value", sort=True).reset_index()
    try:
        get = {c: np.asarray(frame[c], dtype=float) for c in frame.columns if isinstance(c, str)}
    except (TypeError, ValueError) as exc:
        raise DataError(f"{path}: a column is not numeric: {exc}") from None
    data = _columns(lambda c: get[c], set(get), str(path))
    from ...sim.frames import read_parquet_meta

    try:
        run = read_parquet_meta(path)
    except (ValueError, KeyError, TypeError):
        run = {}
    meta = run.get("meta") if isinstance(run, dict) else None
    if isinstance(meta, dict):  # a run's own file (RunResult.to_parquet): replayed as the run was, as a run folder is
        ramp = meta.get("command_ramp_s", (0.0, 0.0, 0.0))
        data = dataclasses.replace(data, command_ramp=tuple(ramp),
                                   command_before=(0.0, 0.0, 0.0) if data.time[0] == 0.0 else None)
    return data


def from_run(result, source: str = "run") -> IdentificationData:
    """The logged series of a :class:`~hydromj.sim.result.RunResult` (its true states; see :func:`with_sensors`)."""
    return IdentificationData(np.asarray(result.time, float), np.asarray(result.command, float),
                              np.asarray(result.position, float), np.asarray(result.velocity, float),
                              np.asarray(result.head_pressure, float), np.asarray(result.rod_pressure, float),
                              np.asarray(result.payload, float), source=source,
                              command_ramp=tuple((result.meta or {}).get("command_ramp_s", (0.0, 0.0, 0.0))),
                              command_before=(0.0, 0.0, 0.0))  # a run starts from closed valves


def load_data(path: str | Path) -> IdentificationData:
    """Read logged data from a CSV file, a Parquet file or a saved run folder (``RunResult.load``)."""
    path = Path(path)
    if path.is_dir():
        from ...sim.result import METRICS_FILE, SERIES_FILE, RunResult

        if not (path / SERIES_FILE).is_file() or not (path / METRICS_FILE).is_file():
            raise DataError(f"{path}: a folder, but not a saved run (needs {SERIES_FILE} and {METRICS_FILE})")
        try:
            result = RunResult.load(path)
        except Exception as exc:  # a damaged npz or json
            raise DataError(f"{path}: cannot read the saved run: {type(exc).__name__}: {exc}") from None
        return from_run(result, str(path))
    if not path.is_file():
        raise DataError(f"data file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _read_csv(path)
    if suffix in (".parquet", ".pq"):
        return _read_parquet(path)
    raise DataError(f"{path}: unknown data format '{suffix}' (give a .csv or .parquet file, or a run folder)")


def with_sensors(data: IdentificationData, sensors: SensorParams, seed: int = 0,
                 keep_velocity: bool = False) -> IdentificationData:
    """What a rig with ``sensors`` would have logged: angles rounded to encoder counts, seeded pressure noise.

    Velocities are dropped (a rig with encoders does not log them) unless ``keep_velocity``, in which case
    the sensors' velocity noise is added. Used to test the fit on data as real sensors give it.
    """
    rng = np.random.default_rng(seed)
    q = data.position
    if sensors.encoder_resolution > 0:
        q = np.round(q / sensors.encoder_resolution) * sensors.encoder_resolution
    p1, p2 = data.head_pressure, data.rod_pressure
    if p1 is not None and sensors.pressure_noise > 0:
        p1 = p1 + rng.normal(0.0, sensors.pressure_noise, p1.shape)
        p2 = p2 + rng.normal(0.0, sensors.pressure_noise, p2.shape)
        p1, p2 = np.maximum(p1, 0.0), np.maximum(p2, 0.0)
    v = None
    if keep_velocity and data.velocity is not None:
        v = data.velocity + (rng.normal(0.0, sensors.velocity_noise, data.velocity.shape)
                             if sensors.velocity_noise > 0 else 0.0)
    return dataclasses.replace(data, position=q, velocity=v, head_pressure=p1, rod_pressure=p2,
                               source=f"{data.source} (sensors: {sensors.encoder_resolution:g} rad/count, "
                                      f"{sensors.pressure_noise:g} Pa)")
