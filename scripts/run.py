#!/usr/bin/env python3
"""Run PID, BSMC or ABSMC on the simulated hydraulic arm: ``python scripts/run.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from hydromj.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
