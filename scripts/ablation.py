#!/usr/bin/env python3
"""Run an ablation study of controller variants: ``python scripts/ablation.py examples/ablation.toml``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from hydromj.cli.ablation import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
