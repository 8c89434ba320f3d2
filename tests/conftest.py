import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def inputs(tmp_path):
    """A working folder holding the inputs the scripts' bad-input cases use; returns (folder, names before)."""
    from script_helpers import make_inputs

    return make_inputs(tmp_path)
