#!/usr/bin/env python
"""What the error at a velocity reversal is on joints 1-2, and ABSMC's direction offset (issue 18, item 5).

    python examples/reversal_offset.py          # five 20 s runs: seconds

`exp` at 20 N, 10 ms, ideal sensors, the plant's Coulomb friction at three times Table 1's (12 N m; the
nominal model has none). Printed per run: the RMS error after 1 s and its share in the reversal windows
(``rms_error_reversals_deg``), joints 1-2, in degrees.

1. BSMC, then BSMC on the same plant with its internal leakage off. At a reversal the friction torque
   flips, so the chambers' pressure difference flips with it, and so does the leak flow it drives
   (eq 48): the valve must step its offset by that flow, and until the integral has moved it the joint
   lags. Without the leak the windows hold almost no error.
2. ABSMC without its direction offset (``gamma_direction = 0``: the valve-offset network alone, whose
   inputs (q_d - q0, qd_d) are smooth across the reversal), then ABSMC as tuned (``tuned-10ms``: the
   direction offset b tanh(qd_d / 0.01 rad/s) learnt at each reversal, docs/results.md), then the network
   alone plus a fixed ``OFFSET`` V times tanh(qd_d / 0.01 rad/s) (:class:`FixedReversalOffset`, an oracle read
   off BSMC's integral, not learnt): what the direction offset could reach had it the right b from the start.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hydromj.controllers import ABSMC, make_controller  # noqa: E402
from hydromj.controllers.nominal import NominalModel  # noqa: E402
from hydromj.params import config_from_dict  # noqa: E402
from hydromj.scenarios import get_scenario  # noqa: E402
from hydromj.sim.simulator import simulate  # noqa: E402

#: V: half the step BSMC's integral makes at each reversal on this plant (about 0.065 V on joint 1)
OFFSET = 0.035
#: rad/s: the direction's band (ABSMC's direction_band)
BAND = 0.01


class FixedReversalOffset(ABSMC):
    """ABSMC's network alone plus ``OFFSET`` * tanh(qd_d / ``BAND``) V on joints 1-2 (fixed, not adapted)."""

    name = "absmc+fixed-reversal-offset"

    def __init__(self, nominal, dt, **gains):
        super().__init__(nominal, dt, gamma_direction=0.0, **gains)

    def step(self, t, reference, measurements):
        command = super().step(t, reference, measurements)
        command[:2] += OFFSET * np.tanh(np.asarray(reference.velocity)[:2] / BAND)
        return command


def measure(duration: float = 20.0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{run: (RMS after 1 s, its reversal windows' share)} in degrees per joint, for the five runs above."""
    plant = config_from_dict({"payload": {"newtons": 20.0}, "friction": {"coulomb": [12.0, 12.0, 12.0]}})
    leak_free = plant.replace(**{"leakage.enabled": False})
    nominal = NominalModel.from_config(plant)
    runs = (("BSMC", lambda: make_controller("bsmc", nominal, 0.01), plant),
            ("BSMC, plant leak off", lambda: make_controller("bsmc", nominal, 0.01), leak_free),
            ("ABSMC, network alone", lambda: make_controller("absmc", nominal, 0.01, gamma_direction=0.0), plant),
            ("ABSMC", lambda: make_controller("absmc", nominal, 0.01), plant),
            ("network + fixed offset", lambda: FixedReversalOffset(nominal, 0.01), plant))
    out = {}
    for label, build, config in runs:
        m = simulate(build(), get_scenario("exp"), config, duration=duration, seed=0).metrics()
        out[label] = (np.asarray(m["rms_error_after_1s_deg"]), np.asarray(m["rms_error_reversals_deg"]))
    return out


def main() -> None:
    print(f"{'':26s} {'RMS after 1 s (deg), j1 / j2':>32s} {'in the reversal windows':>28s}")
    for label, (whole, windows) in measure().items():
        print(f"{label:26s} {whole[0]:15.3g} / {whole[1]:<14.3g} {windows[0]:13.3g} / {windows[1]:<12.3g}")


if __name__ == "__main__":
    main()
