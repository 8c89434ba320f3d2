#!/usr/bin/env python3
"""Run a study (grid / Monte Carlo over config keys and controllers): ``python scripts/sweep.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from hydromj.sweep import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
