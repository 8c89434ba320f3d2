#!/usr/bin/env python3
"""Run a study (grid / Monte Carlo over config keys and controllers): ``python scripts/sweep.py --help``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

if __name__ == "__main__":
    try:  # Ctrl-C while the imports load (about a second) is one line too
        from hydromj.sweep import main
    except KeyboardInterrupt:
        print("sweep.py: interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(main())
