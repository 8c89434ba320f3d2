#!/usr/bin/env python3
"""Hydraulic natural frequencies over a scenario's reference: ``python scripts/modes.py [--scenario sim]``.

Prints, per actuator, the range of sqrt(k/m) (valves closed; oil stiffness over the
actuator-space mass, ``hydromj.nominal.hydraulic_natural_frequencies``) along the
reference, and the largest omega*dt at the physics step: the table in docs/paper-notes.md.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hydromj.nominal import NominalModel, natural_frequency_range  # noqa: E402
from hydromj.params import PlantConfig  # noqa: E402
from hydromj.scenarios import SCENARIOS, get_scenario  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="sim", choices=sorted(SCENARIOS))
    args = parser.parse_args()
    cfg = PlantConfig()
    dt = cfg.sim.physics_dt
    ref = get_scenario(args.scenario).reference
    poses = [ref(t).position for t in np.linspace(0.0, 2 * np.pi / ref.omega, 2001)]  # one period
    print("| actuator | min (Hz) | max (Hz) | max omega*dt |")
    print("|---|---|---|---|")
    for j, (lo, hi) in enumerate(natural_frequency_range(NominalModel.from_config(cfg), poses)):
        print(f"| joint {j + 1} | {lo:.0f} | {hi:.0f} | {2 * np.pi * hi * dt:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
