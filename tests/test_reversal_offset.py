"""examples/reversal_offset.py: the error at a velocity reversal on joints 1-2 is the leak flow of the
friction's pressure step (docs/results.md, issue 18 item 5), measured through the plant."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np


def _example():
    path = Path(__file__).resolve().parent.parent / "examples" / "reversal_offset.py"
    spec = importlib.util.spec_from_file_location("reversal_offset", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_reversal_error_is_the_leak_and_a_direction_offset_holds_it():
    runs = _example().measure(duration=10.0)  # two reversals after 1 s
    bsmc, leak_off = runs["BSMC"], runs["BSMC, plant leak off"]
    absmc, offset = runs["ABSMC"], runs["ABSMC + reversal offset"]
    # BSMC's error at the reversals is most of its error, and it goes with the plant's leak
    assert np.all(bsmc[1][:2] > 0.5 * bsmc[0][:2])
    assert np.all(leak_off[1][:2] < 0.15 * bsmc[1][:2])
    # the tuned ABSMC does not hold it; the same ABSMC with a valve offset of the direction of travel does
    assert np.all(absmc[1][:2] > 0.9 * bsmc[1][:2])
    assert np.all(offset[1][:2] < 0.4 * bsmc[1][:2]) and np.all(offset[0][:2] < 0.4 * bsmc[0][:2])
