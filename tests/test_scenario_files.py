"""TOML scenario files: every reference type, events and payload read; bad keys one line naming the key."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydromj.params import ConfigError
from hydromj.scenarios import (SCENARIOS, Chirp, MultiSine, PointToPoint, SplineReference, Step, ToolWrench,
                               get_scenario, load_scenario_file)

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "scenarios"
DEG = math.pi / 180


def _file(tmp_path, text, name="sc.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


REFERENCES = {
    "paper": ('type = "paper"\nname = "exp"', None),
    "sinusoid": ('type = "sinusoid"\noffset = [0, 20, 40]\namplitude = 10\nfrequency_hz = 0.5', None),
    "step": ('type = "step"\ninitial = [0, 20, 40]\nfinal = [5, 25, 45]\ntime = 1.0\nfilter_hz = 2.0', Step),
    "point_to_point": ('type = "point_to_point"\nwaypoints = [[0, 20, 40], [10, 30, 50]]\nmove_times = [2.0]', PointToPoint),
    "multisine": ('type = "multisine"\nfrequencies_hz = [0.5, 1.0]\namplitudes = [2, 1]\noffset = [0, 20, 40]', MultiSine),
    "chirp": ('type = "chirp"\nf0_hz = 0.2\nf1_hz = 5\nsweep_time = 10\namplitude = 1\noffset = [0, 20, 40]', Chirp),
    "spline": ('type = "spline"\ntimes = [0, 1, 2]\npositions = [[0, 20, 40], [5, 25, 45], [0, 20, 40]]', SplineReference),
}


@pytest.mark.parametrize("kind", sorted(REFERENCES))
def test_every_reference_type_reads(tmp_path, kind):
    body, cls = REFERENCES[kind]
    sc = load_scenario_file(_file(tmp_path, f'units = "deg"\nduration = 3\n[reference]\n{body}\n'))
    assert sc.duration == 3.0 and sc.name == "sc"
    if cls is not None:
        assert isinstance(sc.reference, cls)
    if kind == "paper":
        assert sc.reference is SCENARIOS["exp"].reference
    r = sc.reference(np.array([[0.0], [0.5]]))
    assert r.position.shape == (2, 3) and np.all(np.isfinite(r.acceleration))


def test_angles_are_in_the_stated_units(tmp_path):
    deg = load_scenario_file(_file(tmp_path, 'units = "deg"\n[reference]\n' + REFERENCES["step"][0], "a.toml"))
    rad = load_scenario_file(_file(tmp_path, 'units = "rad"\n[reference]\ntype = "step"\ninitial = '
                                   f'[0, {20 * DEG!r}, {40 * DEG!r}]\nfinal = [{5 * DEG!r}, {25 * DEG!r}, '
                                   f'{45 * DEG!r}]\ntime = 1.0\nfilter_hz = 2.0', "b.toml"))
    np.testing.assert_allclose(deg.reference(1.7).position, rad.reference(1.7).position, rtol=1e-14)


def test_the_example_pick_and_place(tmp_path):
    sc = get_scenario(str(EXAMPLES / "pick_and_place.toml"))
    assert isinstance(sc.reference, PointToPoint) and sc.duration == 11.0
    arrive1, arrive2 = sc.reference.phases()[1][0], sc.reference.phases()[2][0]
    np.testing.assert_allclose(sc.payload_schedule, [(0, 0), (arrive1 + 0.3, 20), (arrive2 + 0.3, 0)])
    assert sc.events == (ToolWrench(5.0, (0.0, 40.0, 0.0), duration=0.2),)


def test_a_csv_reference_inside_a_toml_file_is_relative_to_it():
    doc = 'units = "deg"\n[reference]\ntype = "csv"\nfile = "recorded.csv"\n'
    path = EXAMPLES / "_test_inline.toml"
    try:
        path.write_text(doc)
        sc = load_scenario_file(path)
    finally:
        path.unlink()
    assert sc.duration == pytest.approx(6.0)


@pytest.mark.parametrize("text, match", [
    ('[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n', "units: missing"),
    ('units = "grad"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n', "units: must be"),
    ('units = "deg"\n', "reference: missing"),
    ('units = "deg"\nlength = 3\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n', "length: unknown key"),
    ('units = "deg"\n[reference]\ntype = "wobble"\n', "reference.type: unknown 'wobble'"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\n', "reference.final: missing"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\nspeed = 2\n', "reference.speed: unknown key"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = "a"\nfinal = 1\n', "reference.initial"),
    ('units = "deg"\n[reference]\ntype = "point_to_point"\nwaypoints = [[0,0,0],[1,1,1]]\nmove_times = [0]\n',
     "move_times"),
    ('units = "deg"\nduration = -1\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n', "duration"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[[event]]\ntype = "kick"\n',
     "event\\[0\\].type: unknown 'kick'"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[[event]]\ntype = "tool_force"\n',
     "event\\[0\\].start: missing"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[[event]]\ntype = "tool_force"\nstart = 1\n'
     'force = [1, 2]\n', "event\\[0\\].force: must be three numbers \\(x, y, z\\), got \\[1, 2\\]"),
    # a number or a string for the force had said "'int' object is not iterable" (a user's try)
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[[event]]\ntype = "tool_force"\nstart = 1\n'
     'force = 50\n', "event\\[0\\].force: must be three numbers \\(x, y, z\\), got 50"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[[event]]\ntype = "tool_force"\nstart = 1\n'
     'torque = "abc"\n', "event\\[0\\].torque: must be three numbers"),
    # the values as the file gives them, not their radians
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = [10, 5]\nfinal = 1\n',
     "reference.initial must be a number or three numbers, got \\[10, 5\\]"),
    # a schedule that is not pairs had said "not enough values to unpack"
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[payload]\nschedule = "0:0,1:20"\n',
     "payload: expected \\[time_s, newtons\\] pairs"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[payload]\nschedule = [[0, 0], [1, 20, 3]]\n',
     "payload: expected \\[time_s, newtons\\] pairs"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[[event]]\ntype = "payload_pickup"\n'
     'waypoint = 1\nnewtons = 5\n', "point_to_point"),
    ('units = "deg"\n[reference]\ntype = "point_to_point"\nwaypoints = [[0,0,0],[1,1,1]]\nmove_times = [1]\n'
     '[[event]]\ntype = "payload_pickup"\nwaypoint = 1\nnewtons = 5\ndelay = 3\n', "delay 3 s is outside"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[payload]\nnewtons = -3\n', "payload"),
    ('units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\n[payload]\nmass = 3\n',
     "payload.mass: unknown key"),
    ('units = "deg"\n[reference]\ntype = "paper"\nname = "lab"\n', "reference.name: unknown 'lab'"),
    ('units = "deg"\n[reference]\ntype = "csv"\nfile = "missing.csv"\n', "not found"),
    ('units = "deg" [reference]', "not valid TOML"),
])
def test_bad_files_are_one_line_naming_the_key(tmp_path, text, match):
    path = _file(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_scenario_file(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_bad_toml_on_the_command_line_is_exit_2_naming_the_key(tmp_path):
    path = _file(tmp_path, 'units = "deg"\n[reference]\ntype = "step"\ninitial = 0\nfinal = 1\nspeed = 2\n')
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "run.py"), "--scenario", str(path), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "reference.speed: unknown key" in p.stderr
    assert not out.exists()


def test_a_scenario_file_runs_from_the_command_line(tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "run.py"), "--ctrl", "pid", "--scenario",
                        str(EXAMPLES / "pick_and_place.toml"), "--duration", "6", "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    import json

    meta = json.loads((out / "metrics.json").read_text())["meta"]
    assert meta["payload_schedule"][1][1] == 20.0 and meta["events"][0]["start"] == 5.0


def test_the_library_runs_by_name():
    from hydromj.scenarios import LIBRARY
    from hydromj.sim.simulator import simulate

    for name in LIBRARY:
        sc = get_scenario(name)
        assert sc.name == name and sc.duration > 0
        r = simulate("pid", sc, duration=0.2)
        assert r.status == "ok" and r.meta["loop"] == "compiled"


def test_a_library_scenario_from_the_command_line(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "run.py"), "--ctrl", "bsmc", "--scenario", "step",
                        "--duration", "0.5", "--out", str(tmp_path / "r"), "--quiet"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
