#!/usr/bin/env python3
"""The plant's coupled hydraulic modes along a scenario's trajectory: ``python scripts/modes.py --help``.

Prints the table of docs/paper-notes.md (hydromj.analysis.modes, from hydromj.analysis.linearize); ``--plot`` adds a
figure of the modes along the trajectory and a Bode plot of valve voltage to joint angle.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from hydromj.cli.modes import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
