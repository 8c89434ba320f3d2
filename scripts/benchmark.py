#!/usr/bin/env python3
"""Run controllers on the fixed benchmark suite and write a scorecard: ``python scripts/benchmark.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

if __name__ == "__main__":
    try:  # Ctrl-C anywhere, the imports included, is one line (main says more where it can)
        from hydromj.cli.benchmark import main

        status = main()
    except KeyboardInterrupt:
        print("benchmark.py: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
