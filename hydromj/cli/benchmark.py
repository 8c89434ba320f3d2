"""Command line of ``scripts/benchmark.py``: every chosen controller on the fixed benchmark suite, a scorecard.

Bad input (an unknown controller or case, a broken config, an ``--out`` holding something else) is one
line on stderr and exit status 2, with nothing written. The cases run on local worker processes like a
study's (``--serial`` in this process), each stored as it finishes under ``<out>/cases``: the same command
resumes without rerunning them. Writes ``scorecard.md`` (printed too), ``results.parquet`` and
``results.csv`` (one row per controller and case) and ``scorecard.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from .. import studies as S
from ..controllers import PAPER_CONTROLLERS, ControllerLoadError, canonical_name, check_controller, controller_class
from ..controllers.nominal import NominalModel
from ..params import ConfigError, load_config, read_toml_section
from ..sim.run_folder import out_folder_problem, write_manifest
from ..studies import benchmark as B
from ..studies import scorecard as SC
from .common import OneLineParser, UsageError, positive_float, positive_int, stop_on_signals, stop_words

ROOT = Path(__file__).resolve().parents[2]
MARKER = "benchmark.json"


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="benchmark.py",
        description=f"Run controllers on the fixed benchmark suite (v{B.SUITE_VERSION}: {', '.join(B.SUITE)}) "
                    "and write a scorecard.",
        epilog="Examples:\n"
               "  python scripts/benchmark.py                                  # pid, bsmc, absmc at 10 ms\n"
               "  python scripts/benchmark.py --ctrl bsmc,examples/my_controller.py:MyController\n"
               "  python scripts/benchmark.py --ctrl pid --cases step,chirp --serial --out renders/bench_pid\n"
               "Outputs in --out (default renders/benchmark/): scorecard.md, scorecard.png, results.parquet,\n"
               "results.csv, cases/<case_id>.json (a rerun skips finished cases). The suite is described in\n"
               "hydromj/studies/benchmark.py.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ctrl", action="append", metavar="NAME[,NAME...]",
                   help="controllers: pid, bsmc, absmc, all, or path/file.py:Class (repeatable or comma-separated; "
                        "default: all)")
    p.add_argument("--cases", metavar="CASE[,CASE...]", help=f"a subset of the suite (default: all: {', '.join(B.SUITE)})")
    p.add_argument("--out", metavar="DIR", help="benchmark folder (default: renders/benchmark/)")
    p.add_argument("--config", metavar="FILE.toml", help="plant configuration over Table 1 (as run.py's)")
    p.add_argument("--ctrl-dt", type=positive_float, metavar="S", help="control period (default: 0.01)")
    p.add_argument("--valve-rating", type=positive_float, metavar="V",
                   help=f"the command judged against (default: hydraulics.valve_limit, else {B.DEFAULT_VALVE_RATING_V:g} V)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="run in this process, one case after another")
    where.add_argument("--workers", type=positive_int, metavar="N", help="local worker processes (default: all cores)")
    p.add_argument("--no-plot", action="store_true", help="skip scorecard.png")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def _controllers(specs) -> list[str]:
    names: list[str] = []
    for spec in specs or ["all"]:
        for item in (s.strip() for s in spec.split(",")):
            if not item:
                raise UsageError("--ctrl: an empty name")
            group = list(PAPER_CONTROLLERS) if item == "all" else [item]
            for name in group:
                try:
                    controller_class(name)
                except ControllerLoadError as exc:
                    raise UsageError(str(exc)) from None
                name = canonical_name(name) if ":" not in name else name
                if name not in names:
                    names.append(name)
    return names


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        names = _controllers(args.ctrl)
        try:
            config = load_config(args.config)
            if args.ctrl_dt is not None:
                config = config.replace(**{"sim.ctrl_dt": args.ctrl_dt})
            if args.config and read_toml_section(args.config, "controller"):
                raise UsageError(f"{args.config}: [controller.*] tables are not used here: the benchmark scores "
                                 "each controller's default preset (give a file.py:Class for other gains)")
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        for name in names:  # each builds for this configuration, or says why now: run.py's check
            try:
                check_controller(name, NominalModel.from_config(config), config.sim.controller_dt)
            except ControllerLoadError as exc:
                raise UsageError(str(exc)) from None
        cases = [c.strip() for c in args.cases.split(",")] if args.cases else list(B.SUITE)
        unknown = [c for c in cases if c not in B.SUITE]
        if unknown:
            raise UsageError(f"--cases: unknown case '{unknown[0]}' (choose from: {', '.join(B.SUITE)})")
        out = Path(args.out) if args.out else ROOT / "renders" / "benchmark"
        problem = out_folder_problem(out, writer="benchmark.py")  # run.py's rule: only a folder it wrote itself
        if problem:
            raise UsageError(problem)
    except UsageError as exc:
        print(f"benchmark.py: error: {exc}", file=sys.stderr)
        return 2

    rating = args.valve_rating or B.valve_rating(config)
    plan = B.benchmark_cases(names, config, cases)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / MARKER).write_text(json.dumps({"suite_version": B.SUITE_VERSION, "controllers": names,
                                              "cases": cases, "ctrl_dt": config.sim.ctrl_dt}, indent=1) + "\n")
        write_manifest(out, "benchmark.py")
    except OSError as exc:
        print(f"benchmark.py: error: cannot write {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    todo, done, stale = S.pending(plan, out)
    n_workers = 1 if args.serial else min(args.workers or os.cpu_count() or 1, max(1, len(todo)))
    if not args.quiet:
        print(f"benchmark v{B.SUITE_VERSION}: {len(plan)} runs ({len(names)} controllers x {len(cases)} cases), "
              f"{done} already done{f', {stale} rerun (code changed)' if stale else ''}; "
              f"{len(todo)} to run on {n_workers} process{'es' if n_workers > 1 else ''}", file=sys.stderr)

    def on_row(row):
        if not args.quiet:
            print(f"  {row['controller']:<8} {row['case']:<11} {row['status']:<8} {row['wall_s']:.1f} s",
                  file=sys.stderr, flush=True)

    start = time.perf_counter()
    try:
        with stop_on_signals():  # SIGTERM like Ctrl-C, as every command line (exit 143 / 130)
            S.run_cases(todo, out, serial=args.serial or n_workers == 1, workers=n_workers, on_row=on_row,
                        runner=B.run_benchmark_case)
    except KeyboardInterrupt as exc:
        write_manifest(out, "benchmark.py")
        words, status = stop_words(exc)
        print(f"benchmark.py: {words}; finished cases are kept in {out / S.CASES_DIR}, "
              "run the same command to resume", file=sys.stderr)
        return status
    rows = S.merge_results(out, plan)
    text = SC.scorecard_markdown(rows, config.sim.ctrl_dt, rating)
    (out / SC.SCORECARD_MD).write_text(text + "\n")
    if not args.no_plot and rows:
        SC.plot_scorecard(rows, out / SC.SCORECARD_PNG, rating)
    write_manifest(out, "benchmark.py")
    print(text)
    errors = sum(r.get("status") == "error" for r in rows)
    if not args.quiet:
        print(f"{len(rows)} runs in {time.perf_counter() - start:.1f} s -> {out}", file=sys.stderr)
    return 1 if errors else 0
