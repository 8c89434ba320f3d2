#!/usr/bin/env python3
"""Figures like the paper's (Figs. 4-8 for sim, 10-14 for exp) and report.md for saved runs:
``python scripts/report.py RUN_DIR...``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

if __name__ == "__main__":
    try:  # Ctrl-C anywhere, the imports included, is one line (main says more where it can)
        from hydromj.cli.report import main

        status = main()
    except KeyboardInterrupt:
        print("report.py: interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
