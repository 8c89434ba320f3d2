"""Command line of ``scripts/report.py``: figures like the paper's and report.md for saved run folders.

Every unreadable run folder, bad option or unwritable output is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from ..outputs.figures import FORMATS, PLOTS
from ..outputs.report import DEFAULT_DPI, REPORT_FILE, REPORT_HEADING, build_report, find_runs
from ..sim.simulator import METRICS_FILE, RunResult
from ..sim.run_folder import adopt, foreign_files, snapshot
from ..studies import RESULTS_CSV, RESULTS_PARQUET, SUMMARY_MD, SUMMARY_PNG

from .common import OneLineParser, UsageError, positive_float


#: The highest figure resolution report.py takes: 1200 dpi is print quality; 5000 made 100-megapixel
#: figures and 1e6 a traceback.
MAX_DPI = 1200.0


def _positive_dpi(text: str) -> float:
    value = positive_float(text)
    if value > MAX_DPI:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_DPI:g}, got {text}")
    return value


def _check_loadable(folders: Sequence[Path]) -> None:
    """ValueError naming the file of the first run folder that cannot be read back."""
    import json
    import zipfile

    from ..sim.simulator import SERIES_FILE

    for folder in folders:
        metrics, series = Path(folder) / METRICS_FILE, Path(folder) / SERIES_FILE
        try:
            doc = json.loads(metrics.read_text())
            missing = [k for k in ("controller", "scenario", "status", "message", "meta") if k not in doc]
            if missing:
                raise ValueError(f"{metrics}: not a run's metrics file (no '{missing[0]}')")
        except json.JSONDecodeError as exc:
            raise ValueError(f"{metrics}: not valid JSON ({exc})") from None
        except UnicodeDecodeError:
            raise ValueError(f"{metrics}: not a text file") from None
        except TypeError:  # valid JSON but not an object
            raise ValueError(f"{metrics}: not a run's metrics file") from None
        if not series.is_file():
            raise ValueError(f"{series}: missing (a run folder holds {METRICS_FILE} and {SERIES_FILE})")
        try:
            RunResult.load(folder)
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile):  # np.load's many ways to fail
            raise ValueError(f"{series}: corrupt or not a saved series (run the simulation again)") from None


def overwrite_problem(target: Path, fmt: str) -> str:
    """Why writing the report into ``target`` would replace a file report.py did not write ("" if none would).

    A file of the report's names may be replaced when the folder's manifest lists it (a run folder whose
    earlier report joined it) or when the folder holds a report.md of report.py's own (an earlier report).
    """
    target = Path(target)
    names = [REPORT_FILE] + [f"{key}.{fmt}" for key in PLOTS]
    existing = [n for n in names if (target / n).exists()]
    if not existing:
        return ""
    try:
        with open(target / REPORT_FILE, encoding="utf-8", errors="replace") as f:
            ours = f.readline().rstrip("\n") == REPORT_HEADING
    except OSError:
        ours = False
    foreign = set(foreign_files(target))
    theirs = [n for n in existing if n in foreign and not ours]
    if theirs:
        return (f"{target / theirs[0]} exists and was not written by report.py; choose another --out "
                "(nothing is replaced that the program did not write)")
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    p = OneLineParser(prog="report.py", description="Figures like the paper's (Figs. 4-8 for sim, Figs. 10-14 "
                                                    "for exp) and report.md for saved runs (no simulation).")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="run folders, or folders above them (searched for metrics.json)")
    p.add_argument("--out", metavar="DIR", help="where the figures and report.md go (default: the first RUN_DIR)")
    p.add_argument("--format", choices=FORMATS, default="png", help="figure file format (default: png)")
    p.add_argument("--dpi", type=_positive_dpi, default=DEFAULT_DPI,
                   help=f"resolution of png figures (default: {DEFAULT_DPI})")
    try:
        args = p.parse_args(argv)
        out = Path(args.out) if args.out else None
        if out is not None and out.exists() and not out.is_dir():
            raise UsageError(f"--out {out} exists and is not a folder")
        for path in map(Path, args.run_dirs):
            if not path.exists():
                raise UsageError(f"no such folder: {path}")
        folders = find_runs([Path(d) for d in args.run_dirs])
        if not folders:
            study = [d for d in args.run_dirs if any((Path(d) / f).is_file() for f in (RESULTS_CSV, RESULTS_PARQUET))]
            hint = (f"; {study[0]} is a study's folder: sweep.py wrote its {SUMMARY_MD} and {SUMMARY_PNG} there"
                    if study else "")
            raise UsageError(f"no run folder (holding {METRICS_FILE}) under {', '.join(args.run_dirs)}{hint}")
        _check_loadable(folders)
        target = out if out is not None else Path(args.run_dirs[0])
        problem = overwrite_problem(target, args.format) if target.is_dir() else ""
        if problem:
            raise UsageError(problem)
        before = snapshot(target) if target.is_dir() else None
        report = build_report(args.run_dirs, args.out, fmt=args.format, dpi=args.dpi)
        adopt(target, "run.py", before)  # figures drawn into a run folder become its files (run.py may replace it)
    except (UsageError, FileNotFoundError, ValueError, KeyError) as exc:
        print(f"report.py: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"report.py: error: cannot write the report: {exc.strerror or exc}"
              + (f": {exc.filename}" if exc.filename else ""), file=sys.stderr)
        return 2
    print(f"wrote {report}")
    return 0
