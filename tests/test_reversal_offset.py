"""examples/reversal_offset.py: the error at a velocity reversal on joints 1-2 is the leak flow of the
friction's pressure step, and ABSMC's direction offset takes it up (docs/results.md, issue 18 item 5),
measured through the plant."""

from __future__ import annotations

import numpy as np
from script_helpers import load_example


def test_the_reversal_error_is_the_leak_and_the_direction_offset_holds_it():
    runs = load_example("reversal_offset").measure()
    bsmc, leak_off = runs["BSMC"], runs["BSMC, plant leak off"]
    alone, absmc, fixed = runs["ABSMC, network alone"], runs["ABSMC"], runs["network + fixed offset"]
    # BSMC's error at the reversals is most of its error, and it goes with the plant's leak
    assert np.all(bsmc[1][:2] > 0.5 * bsmc[0][:2])
    assert np.all(leak_off[1][:2] < 0.15 * bsmc[1][:2])
    # the network alone does not hold it; the learnt direction offset does (0.7x BSMC over the run, the first
    # reversal learnt from), and a fixed offset of the right size shows where it is heading
    assert np.all(alone[1][:2] > 0.9 * bsmc[1][:2])
    assert np.all(absmc[0][:2] < 0.7 * bsmc[0][:2]) and np.all(absmc[1][:2] < 0.8 * alone[1][:2])
    assert np.all(fixed[1][:2] < 0.4 * bsmc[1][:2])
