"""Run data as pandas frames and Parquet: every logged number lands in its row, and comes back from the file."""

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from hydromj.controllers import make_controller
from hydromj.sim.frames import read_parquet_meta
from hydromj.controllers.nominal import NominalModel
from hydromj.params import PlantConfig
from hydromj.scenarios import get_scenario
from hydromj.sim.simulator import RunResult, simulate


@pytest.fixture(scope="module")
def run():
    cfg = PlantConfig()
    return simulate(make_controller("absmc", NominalModel.from_config(cfg), cfg.sim.ctrl_dt), get_scenario("sim"),
                    cfg, duration=0.3)


def test_long_frame_holds_every_series_per_joint(run):
    df = run.to_pandas()
    assert list(df.columns) == ["time", "joint", "signal", "value"]
    n = len(run.time)
    for name in RunResult.SERIES[1:]:
        values = getattr(run, name)
        if values.ndim == 1:
            rows = df[df.signal == name]
            assert rows.joint.isna().all() and np.array_equal(rows.value.to_numpy(), values, equal_nan=True)
        else:
            for j in range(3):
                rows = df[(df.signal == name) & (df.joint == j + 1)]
                assert np.array_equal(rows.time.to_numpy(), run.time)
                assert np.array_equal(rows.value.to_numpy(), values[:, j], equal_nan=True), (name, j)
    err = df[(df.signal == "error") & (df.joint == 2)].value.to_numpy()
    assert np.array_equal(err, run.position[:, 1] - run.reference[:, 1])
    w = run.signals["w1_norm"]
    got = df[df.signal.astype(str).str.startswith("signal/w1_norm")].value.to_numpy()
    assert got.size == w.size and np.array_equal(np.sort(got), np.sort(w.ravel()))
    assert len(df) % n == 0
    assert df.attrs["controller"] == "absmc" and df.attrs["meta"]["ctrl_dt"] == 0.01


def test_wide_frame_is_the_long_frame_pivoted(run):
    long, wide = run.to_pandas(), run.to_pandas(wide=True)
    assert len(wide) == len(run.time) and wide.columns[0] == "time"
    assert np.array_equal(wide["head_pressure_3"].to_numpy(), run.head_pressure[:, 2])
    assert np.array_equal(wide["payload"].to_numpy(), run.payload)
    label = long.signal.astype(str) + long.joint.map(lambda j: "" if pd.isna(j) else f"_{j}").astype(str)
    pivot = long.assign(column=label).pivot(index="time", columns="column", values="value")
    assert sorted(pivot.columns) == sorted(wide.columns[1:])
    assert np.array_equal(pivot[wide.columns[1:]].to_numpy(), wide.iloc[:, 1:].to_numpy(), equal_nan=True)


@pytest.mark.parametrize("wide", [False, True])
def test_parquet_reads_back_with_pandas_or_pyarrow_alone(run, tmp_path, wide):
    path = run.to_parquet(tmp_path / "sub" / "run.parquet", wide=wide)
    assert not list(path.parent.glob("*.part"))
    expected = run.to_pandas(wide=wide)
    back = pd.read_parquet(path)
    pd.testing.assert_frame_equal(back, expected)
    assert back.attrs["status"] == run.status and back.attrs["meta"]["seed"] == 0
    table = pq.read_table(path)
    assert np.array_equal(table.column("time").to_numpy(), expected["time"].to_numpy())
    assert read_parquet_meta(path)["controller"] == "absmc"


def test_to_parquet_of_a_folder_says_so_and_leaves_nothing(run, tmp_path):
    """Issue 20 item 9: to_parquet(dir) failed and left dir.part behind."""
    with pytest.raises(IsADirectoryError, match="is a folder"):
        run.to_parquet(tmp_path)
    assert list(tmp_path.parent.glob(tmp_path.name + ".part")) == [] and list(tmp_path.iterdir()) == []
