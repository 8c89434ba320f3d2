"""Command line of ``scripts/sweep.py``: run a study file (grid / Monte Carlo over config keys and controllers).

Bad input (a broken study file, an unknown key or controller, a value out of
range, an unreachable scheduler) is one line on stderr and exit status 2, with
nothing written. Diverged runs are results, not failures: exit status 0 when
every case ran, 1 when some case raised (its row says why).
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import signal
import sys
import time
from pathlib import Path

from .. import studies as S
from .common import OneLineParser, UsageError, check_duration, positive_float, positive_int
from ..params import ConfigError
from ..sim.run_folder import out_folder_problem, write_manifest

logger = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="sweep.py",
        description="Run a study file: controllers x grid points x Monte Carlo samples, on all local cores, "
                    "in-process (--serial) or on an existing Dask cluster (--scheduler).",
        epilog="Examples:\n"
               "  python scripts/sweep.py examples/robustness.toml\n"
               "  python scripts/sweep.py examples/robustness.toml --duration 5 --out renders/robust5\n"
               "  python scripts/sweep.py study.toml --scheduler tcp://10.0.0.5:8786\n"
               "Outputs in --out (default renders/studies/<study name>/): cases/<case_id>.json (one per finished\n"
               "run; a rerun skips them), results.parquet and results.csv (one row per case), summary.png,\n"
               "summary.md. An existing --out must be a study folder sweep.py wrote (its manifest\n"
               ".hydromj-manifest.json lists its files, cases/ aside); any other folder, or a symbolic link\n"
               "(not followed), is refused. See docs/studies.md for the study file format.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument("--out", metavar="DIR", help="study folder (default: renders/studies/<name>/)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="run in this process, one case after another")
    where.add_argument("--scheduler", metavar="ADDR", help="address of a running Dask scheduler, "
                                                           "e.g. tcp://host:8786 (workers need hydromj importable)")
    where.add_argument("--workers", type=positive_int, metavar="N",
                       help="local worker processes (default: all cores)")
    p.add_argument("--duration", type=positive_float, metavar="S", help="override the study's duration per run")
    p.add_argument("--retry-errors", action="store_true", help="rerun cases recorded as 'error'")
    p.add_argument("--keep-stale", action="store_true",
                   help="keep finished cases computed by other code (default: rerun them)")
    p.add_argument("--list", action="store_true", help="print the cases and exit (writes nothing)")
    p.add_argument("--no-plot", action="store_true", help="skip summary.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _connect(address: str):
    try:
        from dask.distributed import Client

        client = Client(address, timeout="10s")
    except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address...
        raise UsageError(f"--scheduler {address}: cannot connect: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None
    threads = {w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values()}
    if threads - {1}:
        logger.warning("sweep.py: note: workers with several threads run their cases one at a time "
                       "(MuJoCo's control callback is process-global); start them with --nthreads 1")
    return client


def _progress(total: int, initial: int, quiet: bool):
    counts = {"diverged": 0, "error": 0}
    if quiet:
        def update(row):
            counts[row["status"]] = counts.get(row["status"], 0) + 1
        return update, (lambda: None), counts
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, desc="cases", unit="run", file=sys.stderr, mininterval=0.5,
               dynamic_ncols=True)

    def update(row):
        counts[row["status"]] = counts.get(row["status"], 0) + 1
        bar.set_postfix(diverged=counts["diverged"], error=counts["error"], refresh=False)
        bar.update(1)

    return update, bar.close, counts


def _terminate(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        try:
            study = S.load_study(args.study, duration=args.duration, duration_name="--duration")
            cases = S.plan(study)
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        check_duration(study.duration, study.base.sim.ctrl_dt)  # run.py's limits, before any case runs
        out = Path(args.out) if args.out else ROOT / "renders" / "studies" / study.name
        problem = out_folder_problem(out, writer="sweep.py")  # run.py's rule: only a folder it wrote itself
        if problem:
            raise UsageError(problem)
        if args.list:
            for c in cases:
                print(c.case_id, c.controller, " ".join(f"{k}={v}" for k, v in c.point.items()),
                      f"sample={c.sample}" if c.sample is not None else "")
            print(f"{len(cases)} cases")
            return 0
        client = _connect(args.scheduler) if args.scheduler else None
    except UsageError as exc:
        print(f"sweep.py: error: {exc}", file=sys.stderr)
        return 2

    # from here on, things are written
    signal.signal(signal.SIGTERM, _terminate)  # SIGTERM stops like Ctrl-C: the local cluster is shut down
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.study, out / "study.toml")
        write_manifest(out, "sweep.py")
    except OSError as exc:  # an unwritable or impossible --out (e.g. under /proc): one line
        if created and out.is_dir():
            shutil.rmtree(out, ignore_errors=True)
        if client is not None:
            client.close()
        print(f"sweep.py: error: cannot write the study folder {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    todo, done, stale = S.pending(cases, out, retry_errors=args.retry_errors, keep_stale=args.keep_stale)
    if stale:
        print(f"sweep.py: {stale} finished cases were computed by other code (hydromj or models changed) "
              "and run again (--keep-stale keeps them)", file=sys.stderr)
    where = ("in-process" if args.serial else f"on {args.scheduler}" if args.scheduler
             else f"on {min(args.workers or os.cpu_count() or 1, max(1, len(todo)))} local worker processes")
    print(f"{study.name}: {len(cases)} cases, {done} already done, {len(todo)} to run {where}; out {out}",
          file=sys.stderr)
    update, close, counts = _progress(len(cases), done, args.quiet)
    start = time.perf_counter()
    try:
        S.run_cases(todo, out, serial=args.serial, workers=args.workers, client=client, on_row=update)
    except KeyboardInterrupt:
        write_manifest(out, "sweep.py")
        close()
        print(f"sweep.py: interrupted; finished cases are kept in {out / S.CASES_DIR}, "
              f"run the same command to resume", file=sys.stderr)
        return 130
    finally:
        close()
        if client is not None:
            client.close()
    try:  # the results and summary are the study's files too: an interrupt here must leave it resumable
        rows = S.merge_results(out, cases)
        foreign = len(S.read_case_rows(out)) - len(rows)
        summary = S.summary_markdown(study, rows)
        (out / S.SUMMARY_MD).write_text(summary)
        if not args.no_plot and rows:
            S.plot_summary(study, rows, out / S.SUMMARY_PNG)
    except KeyboardInterrupt:
        write_manifest(out, "sweep.py")
        print(f"sweep.py: interrupted while writing the results; every finished case is kept in "
              f"{out / S.CASES_DIR}, run the same command to write them", file=sys.stderr)
        return 130
    write_manifest(out, "sweep.py")
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "error")}
    codes = {r.get("code") for r in rows if r.get("code")}
    if len(codes) > 1:
        print(f"sweep.py: warning: the rows come from {len(codes)} versions of the code "
              f"(this checkout: {S.code_fingerprint()}); see the 'code' column", file=sys.stderr)
    print(summary)
    print(f"{len(rows)} rows ({status['ok']} ok, {status['diverged']} diverged, {status['error']} error) in "
          f"{time.perf_counter() - start:.1f} s -> {out / S.RESULTS_PARQUET}"
          + (f"; {foreign} case files of other studies ignored" if foreign else ""))
    return 1 if status["error"] else 0
