"""What the script tests share: the scripts run as a user runs them, the bad inputs they are given, and
the check that nothing was written."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

USER_CONTROLLERS = '''
import numpy as np
from hydromj.controllers import Controller

class Boom(Controller):
    name = "boom"
    def step(self, t, reference, measurements):
        return 1.0 / 0.0

class Shape(Controller):
    name = "shape"
    def step(self, t, reference, measurements):
        return np.zeros(2)

class Scalar(Controller):
    name = "scalar"
    def step(self, t, reference, measurements):
        return 1.0

class Text(Controller):
    name = "text"
    def step(self, t, reference, measurements):
        return "open"

class InitBoom(Controller):
    name = "init_boom"
    def __init__(self, *args, **kwargs):
        raise RuntimeError("no hardware")

class ResetBoom(Controller):
    name = "reset_boom"
    def reset(self):
        if getattr(self, "built", False):
            raise KeyError("lost")
        self.built = True
    def step(self, t, reference, measurements):
        return np.zeros(3)

class SignalsBoom(Controller):
    name = "signals_boom"
    def step(self, t, reference, measurements):
        return np.zeros(3)
    def signals(self):
        raise RuntimeError("no signals")

class SignalsText(Controller):
    name = "signals_text"
    def step(self, t, reference, measurements):
        return np.zeros(3)
    def signals(self):
        return {"mode": "tracking"}

class Exits(Controller):
    name = "exits"
    def step(self, t, reference, measurements):
        import sys
        sys.exit(0)

class NoName(Controller):
    name = None
    def step(self, t, reference, measurements):
        return np.zeros(3)

class BadPresets(Controller):
    name = "bad_presets"
    PRESETS = 5
    def step(self, t, reference, measurements):
        return np.zeros(3)

class Away(Controller):
    name = "away"
    def step(self, t, reference, measurements):
        return np.array([3.0, 0.0, 0.0])

class Huge(Controller):
    name = "huge"
    def step(self, t, reference, measurements):
        return np.array([1e300, 0.0, 0.0])

class Interrupt(Controller):
    name = "interrupt"
    def step(self, t, reference, measurements):
        if t >= 0.05:
            raise KeyboardInterrupt  # as Ctrl-C during the simulation
        return np.zeros(3)
'''

BAD_XML = "<mujoco>\n  <worldbody>\n    <body name=\"a\">\n  </worldbody>\n</mujoco>\n"


def load_example(name: str):
    """The module ``examples/<name>.py``, loaded as a user's script is (the examples are not a package)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def script(name: str, *args: str, cwd: Path, env: dict | None = None, timeout: float = 60.0):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)


def stderr_lines(proc) -> list[str]:
    return [line for line in proc.stderr.splitlines() if line.strip()]


def make_inputs(tmp_path):
    """The ``inputs`` fixture (conftest.py): a working folder holding the inputs the bad-input cases use; returns (folder, names before)."""
    (tmp_path / "ctrls.py").write_text(USER_CONTROLLERS)
    (tmp_path / "bad.xml").write_text(BAD_XML)
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "nan_gain.toml").write_text("[controller.bsmc]\nk2 = [nan, 1000.0, 800.0]\n")
    (tmp_path / "inf_gain.toml").write_text("[controller.pid]\nkp = inf\n")
    (tmp_path / "heavy.toml").write_text("[payload]\nnewtons = 1e308\n")
    (tmp_path / "slow.toml").write_text("[sim]\nctrl_dt = 1.0\n")
    (tmp_path / "cm2.toml").write_text("[hydraulics]\nhead_area = [15.0, 15.0, 15.0]\n")  # cm^2 for m^2
    (tmp_path / "gpa.toml").write_text("[hydraulics]\nbulk_modulus = 1.25\n")  # GPa for Pa
    # plausible in m^2 but a column far too stiff for the 1e-4 s step: the plant's probe refuses it
    (tmp_path / "stiff.toml").write_text("[hydraulics]\nhead_area = [0.5, 0.5, 0.5]\n")
    (tmp_path / "not_a_run").mkdir()
    (tmp_path / "not_a_run" / "notes.txt").write_text("mine")
    return tmp_path, sorted(os.listdir(tmp_path))


def assert_nothing_written(folder: Path, before: list[str]) -> None:
    assert sorted(os.listdir(folder)) == before  # no run folder, no MUJOCO_LOG.TXT, no hidden staging folder
    assert os.listdir(folder / "not_a_run") == ["notes.txt"]
