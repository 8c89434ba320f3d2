"""hydromj.controllers.loader: names, aliases and a user's own controller file."""

from __future__ import annotations

import sys

import pytest

from hydromj.controllers import ABSMC, ControllerLoadError, controller_class

USER = '''
from pathlib import Path
from hydromj.controllers import Controller

with open(Path(__file__).with_name("executions.log"), "a") as log:  # a side effect a user's file may have
    log.write("ran\\n")


class Mine(Controller):
    name = "mine"
    GAIN = {gain}
    PRESETS = {{"default": {{}}}}

    def step(self, t, reference, measurements):
        return self.GAIN * (reference.position - measurements.joint_positions)
'''


def _write(folder, gain=1.0, name="ctrl.py"):
    folder.mkdir(exist_ok=True)
    path = folder / name
    path.write_text(USER.format(gain=gain))
    return path


def test_the_paper_controllers_by_name_and_the_users_spelling():
    assert controller_class("absmc") is controller_class("abmsc") is ABSMC
    with pytest.raises(ControllerLoadError, match="unknown controller 'lqr'"):
        controller_class("lqr")


def test_a_users_file_runs_once_while_unchanged_and_again_when_edited(tmp_path):
    """Every door asked for the class anew and each call executed the file again: its module-level code ran once
    per case of a study, and the classes it returned were different objects every time."""
    path = _write(tmp_path / "a")
    spec = f"{path}:Mine"
    first = controller_class(spec)
    assert controller_class(spec) is first and controller_class(spec) is first
    assert (tmp_path / "a" / "executions.log").read_text() == "ran\n"
    _write(tmp_path / "a", gain=2.0)  # the same length: an edit a modification time could miss
    edited = controller_class(spec)
    assert edited is not first and edited.GAIN == 2.0
    assert (tmp_path / "a" / "executions.log").read_text() == "ran\nran\n"


def test_two_folders_files_of_one_name_keep_their_own_modules(tmp_path):
    """Both had been loaded as the module hydromj_user_ctrl, the second replacing the first in sys.modules."""
    one = controller_class(f"{_write(tmp_path / 'one', gain=1.0)}:Mine")
    two = controller_class(f"{_write(tmp_path / 'two', gain=3.0)}:Mine")
    assert (one.GAIN, two.GAIN) == (1.0, 3.0)
    assert one.__module__ != two.__module__
    assert sys.modules[one.__module__].Mine is one and sys.modules[two.__module__].Mine is two


def test_a_failing_file_leaves_no_half_module_behind(tmp_path):
    path = tmp_path / "broken.py"
    path.write_text("raise RuntimeError('not yet')\n")
    with pytest.raises(ControllerLoadError, match="broken.py: RuntimeError: not yet"):
        controller_class(f"{path}:Mine")
    assert not [name for name, m in list(sys.modules.items())
                if name.startswith("hydromj_user_") and getattr(m, "__file__", None) == str(path)]


def test_a_file_restored_after_a_failed_edit_gives_its_class_with_its_module(tmp_path):
    """A failed reload dropped the module from sys.modules while the last good version stayed cached: restored, the
    file gave its class back without a module, and the class no longer pickled (a review's try)."""
    import pickle

    path = _write(tmp_path / "c")
    good = path.read_text()
    first = controller_class(f"{path}:Mine")
    path.write_text("raise RuntimeError('half an edit')\n")
    with pytest.raises(ControllerLoadError, match="half an edit"):
        controller_class(f"{path}:Mine")
    path.write_text(good)
    again = controller_class(f"{path}:Mine")
    assert again is first and sys.modules[first.__module__].Mine is first
    assert pickle.loads(pickle.dumps(first)) is first
