"""A run's time series as pandas frames and Parquet files (``RunResult.to_pandas`` / ``to_parquet``).

The tidy (long) frame has one row per instant, joint and signal::

    time [s] | joint (1, 2, 3; <NA> for a scalar) | signal | value [SI]

with the signals of :attr:`RunResult.SERIES` (per joint: ``reference``, ``reference_velocity``,
``position``, ``velocity``, ``head_pressure``, ``rod_pressure``, ``actuator_force``, ``torque``,
``command``, ``valve_opening``; scalar: ``payload``, ``linkage_gap``), the tracking ``error``
(position - reference) and the controller's internal signals as ``signal/<name>`` (per joint when
three wide, else ``signal/<name>[i]``). The wide frame has one row per instant: ``time`` and one
column per (signal, joint), named ``<signal>_<joint>`` (``position_1``) or ``<signal>`` for a scalar.

Units are SI as in :class:`~hydromj.sim.simulator.RunResult` (rad, rad/s, Pa, N m or N, V, m). The run's
controller, scenario, status, message and metadata travel in ``DataFrame.attrs`` and, in a Parquet
file, in pandas' metadata (``pandas.read_parquet`` restores ``attrs``) and as JSON under the schema
metadata key ``hydromj`` (:func:`read_parquet_meta`, for ``pyarrow.parquet.read_table`` users); the
file needs nothing but pandas or pyarrow to read.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["run_columns", "to_pandas", "to_parquet", "read_parquet_meta", "PARQUET_META_KEY"]

PARQUET_META_KEY = b"hydromj"


def run_columns(result) -> list[tuple[str, int | None, np.ndarray]]:
    """(signal, joint or None, values (n,)) for every logged column of ``result``, in a fixed order."""
    cols = []
    series = {name: getattr(result, name) for name in result.SERIES if name != "time"}
    series["error"] = result.error
    signals = {f"signal/{k}": np.asarray(v, dtype=float) for k, v in result.signals.items()}
    for name, values in list(series.items()) + list(signals.items()):
        values = np.asarray(values, dtype=float)
        values = values.reshape(len(result.time), -1)
        width = values.shape[1]
        if width == 1:
            cols.append((name, None, values[:, 0]))
        elif width == 3:
            cols.extend((name, j + 1, values[:, j]) for j in range(3))
        else:
            cols.extend((f"{name}[{i}]", None, values[:, i]) for i in range(width))
    return cols


def _attrs(result) -> dict:
    return {"controller": result.controller, "scenario": result.scenario, "status": result.status,
            "message": result.message, "meta": result.meta}


def to_pandas(result, wide: bool = False):
    """The run as a tidy frame (``time, joint, signal, value``) or, with ``wide``, one row per instant.

    Parameters
    ----------
    result : `RunResult`
        The run.
    wide : bool, optional
        False (default): the long frame, ``joint`` a nullable integer (``<NA>`` for scalar signals) and
        ``signal`` a categorical; True: ``time`` plus one float column per signal and joint.

    Returns
    -------
    pandas.DataFrame
        With ``attrs`` holding controller, scenario, status, message and meta.
    """
    import pandas as pd

    cols = run_columns(result)
    time = np.asarray(result.time, dtype=float)
    if wide:
        data = {"time": time}
        data.update({(name if joint is None else f"{name}_{joint}"): v for name, joint, v in cols})
        frame = pd.DataFrame(data)
    else:
        n = len(time)
        names = [name for name, _, _ in cols]
        joints = np.repeat(np.array([0 if j is None else j for _, j, _ in cols], dtype=np.int8), n)
        scalar = np.repeat(np.array([j is None for _, j, _ in cols], dtype=bool), n)
        frame = pd.DataFrame({
            "time": np.tile(time, len(cols)),
            "joint": pd.arrays.IntegerArray(joints, scalar),
            "signal": pd.Categorical(np.repeat(names, n), categories=list(dict.fromkeys(names))),
            "value": np.concatenate([v for _, _, v in cols]) if cols else np.zeros(0),
        })
    frame.attrs.update(_attrs(result))
    return frame


def to_parquet(result, path: str | Path, wide: bool = False) -> Path:
    """Write :func:`to_pandas` (long, or ``wide``) to ``path`` with the run's metadata; returns the path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    frame = to_pandas(result, wide=wide)
    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[PARQUET_META_KEY] = json.dumps(_attrs(result), default=_json_default).encode()
    path = Path(path)
    if path.is_dir():  # a folder is no file name: say so, and leave no "<folder>.part" beside it
        raise IsADirectoryError(f"to_parquet: {path} is a folder; give a file name such as {path / 'run.parquet'}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")  # nothing half-written under the final name
    try:
        pq.write_table(table.replace_schema_metadata(meta), tmp)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_parquet_meta(path: str | Path) -> dict:
    """The run's controller, scenario, status, message and meta from a file of :func:`to_parquet`."""
    import pyarrow.parquet as pq

    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[PARQUET_META_KEY]) if PARQUET_META_KEY in meta else {}


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
