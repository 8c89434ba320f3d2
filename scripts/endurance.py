#!/usr/bin/env python3
"""Run each paper controller for 600 s and check that it stays bounded: ``python scripts/endurance.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

if __name__ == "__main__":
    try:  # Ctrl-C anywhere, the imports included, is one line (main says more where it can)
        from hydromj.cli.endurance import main

        status = main()
    except KeyboardInterrupt:
        print("endurance.py: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
