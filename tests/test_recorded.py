"""The CSV trajectory loader: units from the header, derived derivatives consistent, bad files one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj.params import ConfigError
from hydromj.scenarios import get_scenario, load_csv_reference

ROOT = Path(__file__).resolve().parent.parent


def _write(tmp_path, text, name="traj.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _samples(unit="deg", dt=0.01, seconds=4.0):
    t = np.arange(0, seconds + 1e-9, dt)
    q = np.stack([10 * np.sin(2 * np.pi * 0.5 * t), 20 + 5 * np.cos(2 * np.pi * 0.3 * t), 40 + 0 * t], axis=1)
    if unit == "rad":
        q = np.radians(q)
    return t, q


def _csv(t, q, unit="deg", extra=None):
    head = f"time,q1_{unit},q2_{unit},q3_{unit}"
    cols = [t[:, None], q]
    if extra is not None:
        head += "," + ",".join(f"qd{j}_{unit}" for j in (1, 2, 3))
        cols.append(extra)
    return head + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in np.hstack(cols)) + "\n"


@pytest.mark.parametrize("unit", ["deg", "rad"])
def test_units_come_from_the_header(tmp_path, unit):
    t, q = _samples(unit)
    ref = load_csv_reference(_write(tmp_path, _csv(t, q, unit)), filter_hz=0)
    expect = np.radians(q) if unit == "deg" else q
    np.testing.assert_allclose(ref(t[:, None]).position, expect, atol=1e-12)


def test_derived_derivatives_are_consistent_and_near_the_true_ones(tmp_path):
    t, q = _samples()
    ref = load_csv_reference(_write(tmp_path, _csv(t, q)))  # default 5 Hz zero-phase filter
    tt = np.linspace(0.5, 3.5, 301)[:, None] + 0.0033  # between samples
    h = 1e-5
    plus, mid, minus = ref(tt + h), ref(tt), ref(tt - h)
    np.testing.assert_allclose((plus.position - minus.position) / (2 * h), mid.velocity, atol=1e-6)
    np.testing.assert_allclose((plus.velocity - minus.velocity) / (2 * h), mid.acceleration, atol=1e-4)
    w = 2 * np.pi * 0.5
    true_v = np.radians(10) * w * np.cos(w * tt[:, 0])
    assert np.abs(mid.velocity[:, 0] - true_v).max() < 0.01 * np.radians(10) * w  # 0.5 Hz passes the 5 Hz filter


def test_a_recording_that_ends_in_motion_is_followed_to_its_end(tmp_path):
    """A new user's try: the shipped recording ends with joint 2 at 9.5 deg/s, and the spline, clamped to rest at
    its last sample, braked it inside the last 0.05 s (a tracking error of 0.083 deg there). The end now follows the
    samples; the start stays at rest, where a run starts."""
    t, q = _samples(dt=0.05, seconds=3.9)  # 0.5 Hz sine: joint 1 ends at 10 sin(3.9 pi) deg, moving
    for filter_hz in (0, 5):
        ref = load_csv_reference(_write(tmp_path, _csv(t, q)), filter_hz=filter_hz)
        w = 2 * np.pi * 0.5
        end = ref(np.array([[t[-1] - 0.01]]))
        true_v = np.radians(10) * w * np.cos(w * (t[-1] - 0.01))
        assert end.velocity[0, 0] == pytest.approx(true_v, rel=0.05), filter_hz
        assert ref(np.array([[0.0]])).velocity[0] == pytest.approx(np.zeros(3), abs=1e-12)  # at rest at the start
    shipped = get_scenario(str(ROOT / "examples" / "scenarios" / "recorded.csv")).reference
    last = np.array([[6.0 - 0.02], [6.0 - 0.01]])
    speeds = np.degrees(shipped(last).velocity[:, 1])
    assert np.all(speeds > 9.0), speeds  # joint 2 still moving at its last samples' 9.5 deg/s


def test_given_velocities_are_matched(tmp_path):
    t, q = _samples(dt=0.1)
    w = 2 * np.pi * 0.5
    qd = np.stack([10 * w * np.cos(w * t), -5 * 2 * np.pi * 0.3 * np.sin(2 * np.pi * 0.3 * t), 0 * t], axis=1)
    ref = load_csv_reference(_write(tmp_path, _csv(t, q, extra=qd)))
    np.testing.assert_allclose(ref(t[:, None]).velocity, np.radians(qd), atol=1e-12)


def test_a_csv_file_is_a_scenario_of_its_length(tmp_path):
    t, q = _samples()
    sc = get_scenario(str(_write(tmp_path, _csv(t, q))))
    assert sc.duration == pytest.approx(4.0) and sc.payload_schedule == ((0.0, 0.0),)


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    ("t,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,0,0,0\n", "first column must be 'time'"),
    ("time,q1,q2,q3\n0,0,0,0\n1,0,0,0\n", "_deg or _rad"),
    ("time,q1_deg,q2_rad,q3_deg\n0,0,0,0\n1,0,0,0\n", "one unit"),
    ("time,q1_deg,q2_deg\n0,0,0\n1,0,0\n", "all three"),
    ("time,q1_deg,q2_deg,q3_deg,x_deg\n0,0,0,0,0\n1,0,0,0,0\n", "unknown column"),
    ("time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,0,zero,0\n", "line 3: not a number"),
    ("time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,0,0\n", "line 3: 3 values"),
    ("time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,0,0,0\n1,0,0,0\n", "line 4: time 1 s is not after 1 s"),
    ("time,q1_deg,q2_deg,q3_deg\n0.5,0,0,0\n1,0,0,0\n", "start at 0"),
    ("time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n", "at least two rows"),
    ("time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,nan,0,0\n", "finite"),
    ("time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,0,0,0\n2,0,0,0\n", "at least 10 samples"),
])
def test_bad_files_are_one_line_naming_the_file(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_csv_reference(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_bad_csv_on_the_command_line_is_exit_2_with_nothing_written(tmp_path):
    path = _write(tmp_path, "time,q1_deg,q2_deg,q3_deg\n0,0,0,0\n1,0,x,0\n")
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "run.py"), "--scenario", str(path), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "line 3: not a number" in p.stderr
    assert not out.exists()


def test_unevenly_spaced_samples_are_refused_where_the_filter_needs_one_rate(tmp_path):
    """A log at 0.01 s then 0.2 s ran on a shrunken reference (-1.9 deg where the file said -10 deg), for the
    filter took the median step as the rate of all (a user's try)."""
    t, q = _samples()
    keep = (t < 1.0) | (np.round(t / 0.2, 6) == np.round(t / 0.2))
    path = _write(tmp_path, _csv(t[keep], q[keep]))
    with pytest.raises(ConfigError, match=r"needs evenly spaced samples, but the step from t = 0.99 s is 0.01 s|"
                                          r"needs evenly spaced samples, but the step from t = 1 s is 0.2 s"):
        load_csv_reference(path)
    unfiltered = load_csv_reference(path, filter_hz=0.0)  # a spline through the samples needs no single rate
    assert unfiltered(2.6).position[0] == pytest.approx(np.radians(10 * np.sin(np.pi * 2.6)), abs=1e-9)


def test_a_repeated_column_is_refused_not_the_last_copy_taken(tmp_path):
    t, q = _samples()
    text = _csv(t, q).replace("time,q1_deg,", "time,q1_deg,q1_deg,", 1)
    lines = text.splitlines()
    rows = [lines[0]] + [",".join([r.split(",")[0], r.split(",")[1], "0.0", *r.split(",")[2:]]) for r in lines[1:]]
    with pytest.raises(ConfigError, match="line 1: column 'q1_deg' appears more than once"):
        load_csv_reference(_write(tmp_path, "\n".join(rows) + "\n"))


def test_a_file_with_a_byte_order_mark_reads_as_without(tmp_path):
    """Excel writes one; the header then read '\\ufefftime' and the error said the first column must be 'time'."""
    t, q = _samples()
    plain = load_csv_reference(_write(tmp_path, _csv(t, q)))
    path = tmp_path / "bom.csv"
    path.write_text(_csv(t, q), encoding="utf-8-sig")
    assert path.read_bytes()[:3] == b"\xef\xbb\xbf"
    with_bom = load_csv_reference(path)
    assert (with_bom.times, with_bom.positions) == (plain.times, plain.positions)


def test_too_few_samples_to_filter_say_where_the_filter_is_turned_off(tmp_path):
    """The advice was "give filter_hz = 0", which a bare CSV has no place for."""
    t, q = _samples(seconds=0.04)
    with pytest.raises(ConfigError, match=r'set filter_hz = 0 under \[reference\] \(type = "csv"'):
        load_csv_reference(_write(tmp_path, _csv(t, q)))
