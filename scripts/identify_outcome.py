#!/usr/bin/env python3
"""Issue 22's full-size identification check (a few minutes a case): ``python scripts/identify_outcome.py --help``.

Numbers in docs/identification.md; the test suite checks a smaller problem (tests/test_identify.py).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a checkout without installing

from hydromj.cli.identify_outcome import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
