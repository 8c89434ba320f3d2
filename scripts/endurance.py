#!/usr/bin/env python3
"""Run each paper controller for 600 s and check that it stays bounded: ``python scripts/endurance.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hydromj.endurance import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
