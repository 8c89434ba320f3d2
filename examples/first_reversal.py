#!/usr/bin/env python
"""Joint 3's error at the first velocity reversal, where neither BSMC nor ABSMC has seen one (issue 18, item 5).

    python examples/first_reversal.py           # three plants, five runs each: about half a minute

`exp`, 10 ms, ideal sensors, 20 s: the plant with three times Table 1's Coulomb friction at 20 N (12 N m; the
nominal model has none) and the robustness matrix's two 40 N cells at Table 1's leak (friction on, off).
Printed per plant, joint 3, in degrees: the RMS error after 1 s (the headline), after the first reversal's
transient (from ``SETTLED_AFTER`` past the reference's first velocity reversal after 1 s), ABSMC's ratio to BSMC
for each, and the load estimator's tool mass and Coulomb torque just before that reversal.

Joint 3's leak feed-forward takes the force the nominal model lacks from a slow estimator of two parameters, the
tool mass and the Coulomb torque (hydromj.controllers.load_estimator), evaluated at the reference, so that its
friction force flips with the reference's reversal. Along the first swing the Coulomb regressor keeps its sign
and the gravity regressor changes slowly, so the estimator's gradient fits their sum fast and their split very
slowly; it reaches the first reversal with the wrong split (Coulomb x3: about 9 N m and 4.2 kg against 12 N m
and 2.04 kg), the friction force it flips is wrong, and both controllers' joint 3 takes the error that sets
most of the run's RMS. Started at the plant's own payload and friction (``oracle``, not a controller anyone
could run: it is told the plant), the estimator flips the right force and both controllers' joint 3 halves;
after the first reversal ABSMC is under 0.6x BSMC in all three plants.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hydromj.controllers import make_controller  # noqa: E402
from hydromj.controllers.bsmc import STATE  # noqa: E402
from hydromj.controllers.nominal import NominalModel  # noqa: E402
from hydromj.params import config_from_dict  # noqa: E402
from hydromj.scenarios import get_scenario  # noqa: E402
from hydromj.sim.simulator import simulate  # noqa: E402

#: s past the first reversal after which its transient is over (the error settles within 0.4 s)
SETTLED_AFTER = 0.5
JOINT = 2
PLANTS = {
    "Coulomb x3, 20 N": {"payload": {"newtons": 20.0}, "friction": {"coulomb": [12.0, 12.0, 12.0]}},
    "40 N, friction on": {"payload": {"newtons": 40.0}},
    "40 N, friction off": {"payload": {"newtons": 40.0}, "friction": {"enabled": False}},
}


def _rms_deg(result, after: float) -> float:
    late = result.time >= after
    return float(np.sqrt(np.mean(np.degrees(result.error[late, JOINT]) ** 2)))


def _first_reversal(result) -> float:
    """The time of the reference's first velocity sign change on joint 3 after 1 s."""
    t, v = result.time, result.reference_velocity[:, JOINT]
    change = np.nonzero((np.sign(v[1:]) != np.sign(v[:-1])) & (t[1:] > 1.0))[0]
    return float(t[change[0] + 1])


def _told_the_plant(controller, config):
    """``controller`` whose load estimator starts at the plant's payload mass and Coulomb torque on joint 3."""
    reset = controller.reset
    mass = config.payload.newtons / 9.81
    coulomb = config.friction.coulomb[JOINT] if config.friction.enabled else 0.0

    def started_at_the_plant():
        reset()
        state = controller.kernel_arrays()[1]
        STATE.view(state, "load_mass")[JOINT] = mass
        STATE.view(state, "load_coulomb")[JOINT] = coulomb

    controller.reset = started_at_the_plant
    return controller


def measure(plants=tuple(PLANTS), duration: float = 20.0) -> dict[str, dict]:
    """{plant: {run: (RMS after 1 s, RMS after the first reversal)}, plus 'estimate': (kg, N m) just before the
    first reversal and 'reversal': its time} for BSMC and ABSMC as tuned and told the plant."""
    out = {}
    for name in plants:
        config = config_from_dict(PLANTS[name])
        nominal = NominalModel.from_config(config)
        row = {}
        for ctrl in ("bsmc", "absmc"):
            for told in (False, True):
                controller = make_controller(ctrl, nominal, 0.01)
                if told:
                    controller = _told_the_plant(controller, config)
                result = simulate(controller, get_scenario("exp"), config, duration=duration, seed=0)
                if "reversal" not in row:
                    row["reversal"] = _first_reversal(result)
                row[ctrl + (", oracle" if told else "")] = (_rms_deg(result, 1.0),
                                                             _rms_deg(result, row["reversal"] + SETTLED_AFTER))
        controller = make_controller("bsmc", nominal, 0.01)
        simulate(controller, get_scenario("exp"), config, duration=row["reversal"] - 0.05, seed=0)
        state = controller.kernel_arrays()[1]
        row["estimate"] = (float(STATE.view(state, "load_mass")[JOINT]), float(STATE.view(state, "load_coulomb")[JOINT]))
        out[name] = row
    return out


def main() -> None:
    for name, row in measure().items():
        config = config_from_dict(PLANTS[name])
        mass, coulomb = row["estimate"]
        plant_coulomb = config.friction.coulomb[JOINT] if config.friction.enabled else 0.0
        print(f"{name}: first reversal at {row['reversal']:.2f} s; the estimate there {mass:.2f} kg, "
              f"{coulomb:.1f} N m (the plant: {config.payload.newtons / 9.81:.2f} kg, {plant_coulomb:.1f} N m)")
        print(f"  {'joint 3, deg':22s} {'after 1 s':>10s} {'after the 1st reversal':>23s}")
        for run in ("bsmc", "absmc", "bsmc, oracle", "absmc, oracle"):
            print(f"  {run:22s} {row[run][0]:10.3g} {row[run][1]:23.3g}")
        for told in ("", ", oracle"):
            a, b = row["absmc" + told], row["bsmc" + told]
            print(f"  {'ABSMC / BSMC' + told:22s} {a[0] / b[0]:10.3f} {a[1] / b[1]:23.3f}")


if __name__ == "__main__":
    main()
