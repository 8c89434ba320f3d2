#!/usr/bin/env python3
"""Run a study (grid / Monte Carlo over config keys and controllers): ``python scripts/sweep.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

if __name__ == "__main__":
    try:  # Ctrl-C anywhere, the imports included, is one line (main says more where it can)
        from hydromj.cli.sweep import main

        status = main()
    except KeyboardInterrupt:
        print("sweep.py: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
