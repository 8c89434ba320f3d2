#!/usr/bin/env python3
"""Run PID, BSMC or ABSMC on the simulated hydraulic arm: ``python scripts/run.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

if __name__ == "__main__":
    try:  # Ctrl-C anywhere, the imports included, is one line (main says more where it can)
        from hydromj.cli.run import main

        status = main()
    except KeyboardInterrupt:
        print("run.py: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
