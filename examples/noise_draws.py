#!/usr/bin/env python
"""ABSMC against BSMC over sensor-noise draws: the numbers docs/results.md and the README give for the 1.05x bound
behind the README's encoder (issue 18, item 5).

    python scripts/sweep.py examples/robustness-fidelity-seeds.toml     # 192 runs, about 5 minutes
    python examples/noise_draws.py                                      # reads that study's folder
    python examples/noise_draws.py path/to/study/folder

Per cell (grid point), over its Monte Carlo draws (each draw its own case seed, shared by the two controllers):
the ratio of ABSMC's mean RMS error after 1 s to BSMC's per joint, a bootstrap 95 % interval of that ratio on
joint 2 (resampling the draws, a fixed generator: the same folder prints the same numbers), the range of the
draw-by-draw ratio on joint 2, and BSMC's own joint-2 RMS over the draws.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from hydromj.studies import RESULTS_PARQUET, load_study

DEFAULT = Path(__file__).resolve().parent.parent / "renders" / "studies" / "robustness-fidelity-seeds"
COLUMNS = [f"rms_error_after_1s_deg_j{j}" for j in (1, 2, 3)]
RESAMPLES = 2000


def draw_ratios(rows: pd.DataFrame, grid: list[str]) -> list[dict]:
    """Per grid point: {'cell', 'ratio' (3 joints), 'interval' (joint 2, 2.5 and 97.5 %), 'draws' (joint 2's
    min and max), 'bsmc' (BSMC's own joint-2 RMS, min and max over the draws)}, from a study's rows of controllers 'bsmc' and 'absmc' with a 'sample' index per draw."""
    out = []
    for cell, group in rows.groupby(grid, sort=True):
        b = group[group.controller == "bsmc"].sort_values("sample")[COLUMNS].to_numpy()
        a = group[group.controller == "absmc"].sort_values("sample")[COLUMNS].to_numpy()
        if len(a) != len(b) or len(a) == 0:
            raise ValueError(f"cell {cell}: {len(b)} BSMC and {len(a)} ABSMC draws; both need every draw")
        rng = np.random.default_rng(0)
        picks = rng.integers(0, len(a), (RESAMPLES, len(a)))
        boots = a[picks, 1].mean(axis=1) / b[picks, 1].mean(axis=1)
        per_draw = a[:, 1] / b[:, 1]
        out.append({"cell": cell if isinstance(cell, tuple) else (cell,), "ratio": a.mean(0) / b.mean(0),
                    "interval": tuple(np.percentile(boots, [2.5, 97.5])), "draws": (per_draw.min(), per_draw.max()),
                    "bsmc": (b[:, 1].min(), b[:, 1].max())})
    return out


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else DEFAULT
    path = folder / RESULTS_PARQUET
    if not path.is_file():
        print(f"noise_draws.py: no {path}; run python scripts/sweep.py examples/robustness-fidelity-seeds.toml first",
              file=sys.stderr)
        return 2
    rows = pd.read_parquet(path)
    rows = rows[rows.status == "ok"]
    # the cells are the study's own grid points (the copy sweep.py keeps), by the keys that take several values
    study = load_study(folder / "study.toml")
    grid = [key for key, values in study.grid.items() if len(values) > 1]
    print(f"{' / '.join(grid):30s} {'ABSMC/BSMC of the means j1/j2/j3':34s} "
          f"{'j2 95 % interval':18s} {'j2 draw by draw':16s} BSMC's j2 over the draws (deg)")
    for r in draw_ratios(rows, grid):
        print(f"{' / '.join(f'{v:g}' for v in r['cell']):30s} {'/'.join(f'{x:.3f}' for x in r['ratio']):34s} "
              f"{r['interval'][0]:.3f}-{r['interval'][1]:.3f}       {r['draws'][0]:.3f}-{r['draws'][1]:.3f}      "
              f"{r['bsmc'][0]:.2g}-{r['bsmc'][1]:.2g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
