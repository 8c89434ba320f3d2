#!/usr/bin/env python3
"""Cost of the testbed as ratios to bare ``mj_step``, measured in one process: ``python scripts/bench.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

if __name__ == "__main__":
    try:
        from hydromj.cli.bench import main

        status = main()
    except KeyboardInterrupt:
        print("bench.py: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
