#!/usr/bin/env python3
"""Plant parameters estimated from logged data, written as a config: ``python scripts/identify.py --help``.

An output-error fit through the plant (hydromj.analysis.identify; docs/identification.md).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from hydromj.cli.identify import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
