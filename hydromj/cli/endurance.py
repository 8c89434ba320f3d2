"""Command line of ``scripts/endurance.py``: long runs that check tracking and adaptive states stay bounded."""

from __future__ import annotations

import math
import sys

import numpy as np

from ..controllers import (PAPER_CONTROLLERS, REGISTRY, ControllerLoadError, canonical_name, check_controller,
                           controller_class)
from ..controllers.nominal import NominalModel
from ..params import ConfigError, load_config, read_toml_section
from ..physics.plant import ModelError
from ..sim.simulator import ControllerError, RunTooLarge, check_run_size
from ..studies.endurance import boundedness_problems, period_statistics, reference_period, run
from .common import MAX_DURATION_S, EXIT_INTERRUPTED, OneLineParser, UsageError, payload_newtons, positive_float, progress_bar


def main(argv=None) -> int:
    period = reference_period()
    minimum = math.ceil(4 * period * 100) / 100  # shown as it is compared: 40.03 s, not a rounded 40.0
    parser = OneLineParser(prog="endurance.py", description=(
        f"Run controllers for a long time on the Section 4.2 trajectory (period {period:.3f} s) and report, "
        "comparing the last quarter of the periods with the second, whether tracking error, chamber pressures, the linkage gap "
        "and adaptive states stay bounded. Use at least 600 s: in shorter runs the adaptive states are still "
        "learning and read as growth."))
    parser.add_argument("--ctrl", default="all",
                        help="all (the three), one of pid, bsmc, absmc (or abmsc), a user controller as "
                             "path/file.py:ClassName, or several separated by commas (default: all)")
    parser.add_argument("--duration", type=positive_float, default=600.0,
                        help=f"simulated seconds, at least 4 periods ({minimum:.2f} s) (default: 600)")
    parser.add_argument("--payload", type=payload_newtons, default=20.0, help="constant payload in N (default: 20)")
    parser.add_argument("--config", metavar="FILE.toml",
                        help="plant parameters over Table 1, e.g. examples/no_leakage.toml for the leakage-off check")
    parser.add_argument("--ctrl-dt", type=positive_float, default=0.01, metavar="S",
                        help="control period in s (default: 0.01; 1e-4 is the paper's rate, at most 0.05)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    try:
        args = parser.parse_args(argv)
        try:
            args.plant_config = load_config(args.config)
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        if args.ctrl_dt > 0.05:
            raise UsageError(f"--ctrl-dt: {args.ctrl_dt:g} s is above the 0.05 s a control period may be")
        names = [n.strip() for n in args.ctrl.split(",")] if args.ctrl != "all" else list(PAPER_CONTROLLERS)
        if not all(names):
            raise UsageError(f"--ctrl: empty controller name in '{args.ctrl}'")
        try:
            tables = read_toml_section(args.config, "controller")
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        nominal = NominalModel.from_config(args.plant_config.replace(**{"sim.ctrl_dt": 0.01}))
        for table_name, table in tables.items():  # run.py's check: every table, used or not
            if canonical_name(table_name) not in REGISTRY and ":" not in table_name:
                raise UsageError(f"{args.config}: [controller.{table_name}]: unknown controller "
                                 f"(choose from: {', '.join(PAPER_CONTROLLERS)})")
            check_controller(table_name, nominal, 0.01, gains=table, where=f"{args.config}: [controller.{table_name}]: ")
        args.gains = {}
        for name in names:
            cls = controller_class(name)
            table = tables.get(cls.name, tables.get(canonical_name(name), {}))
            check_controller(name, nominal, 0.01, gains=table, where=f"{args.config}: " if table else "")
            args.gains[canonical_name(name)] = table
        names = [canonical_name(n) for n in names]
        if args.duration > MAX_DURATION_S:
            raise UsageError(f"--duration must be at most {MAX_DURATION_S:g} s, got {args.duration:g}")
        if args.duration < 4 * period:
            raise UsageError(f"--duration must cover at least 4 periods of {period:.3f} s ({minimum:.2f} s), "
                             f"got {args.duration:g}")
        check_run_size(args.duration, 0.01, signal_width=64)
    except (UsageError, ControllerLoadError, RunTooLarge) as exc:
        print(f"endurance.py: error: {exc}", file=sys.stderr)
        return 2
    try:
        return _run_all(names, args, period, progress_bar)
    except (ControllerError, ModelError) as exc:
        print(f"endurance.py: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("endurance.py: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _run_all(names, args, period, progress_bar) -> int:
    status = 0
    print(f"{'controller':<10} {'periods':>7} {'RMS err 2nd q. [deg]':>28} {'RMS err last q. [deg]':>28} "
          f"{'P drift [bar]':>13} {'gap max [um]':>12}  verdict")
    for name in names:
        update, close = progress_bar(name, args.quiet)
        try:
            result = run(name, args.duration, args.payload, ctrl_dt=args.ctrl_dt, progress=update,
                         config=args.plant_config, gains=args.gains.get(name))
        finally:
            close()
        if result.status != "ok":
            print(f"{name:<10} diverged: {result.message}")
            status = 1
            continue
        stats = period_statistics(result, period)
        n = len(stats["rms_error_deg"])
        early, late = stats["rms_error_deg"][n // 4:n // 2].mean(0), stats["rms_error_deg"][-(n // 4):].mean(0)
        drift = max(np.abs(stats[k][-(n // 4):].mean(0) - stats[k][n // 4:n // 2].mean(0)).max()
                    for k in ("head_pressure_mean_bar", "rod_pressure_mean_bar"))
        problems = boundedness_problems(stats)
        fmt = lambda v: "/".join(f"{x:.4f}" for x in v)  # noqa: E731
        print(f"{name:<10} {n:>7} {fmt(early):>28} {fmt(late):>28} {drift:>13.3f} "
              f"{stats['linkage_gap_max_um'].max():>12.3f}  {'bounded' if not problems else '; '.join(problems)}")
        status = status or (1 if problems else 0)
    return status
