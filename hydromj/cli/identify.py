"""Command line of ``scripts/identify.py``: plant parameters estimated from logged data, written as a config.

``identify.py DATA --params KEYS [--out FILE.toml]`` fits the config keys ``KEYS`` to the log in
DATA (CSV, Parquet or a run folder; hydromj.analysis.identify.data lists the columns), prints each
estimate with its 95 % interval, the pairs of estimates the data cannot separate and the held-out
validation's NRMSE fits, and writes the estimates over ``--config`` as a TOML file that every other
command's ``--config`` takes. Bad input is one line and exit status 2, with nothing written.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import Sequence

from ..analysis.identify import (DataError, FitOptions, identify, load_data, parse_parameters, plot_validation,
                                 write_config)
from ..analysis.identify.config_file import config_text, config_written_here
from ..analysis.identify.fit import check_request, first_pass_set
from ..analysis.identify.validation import figure_written_here
from ..params import ConfigError, load_config
from ..physics.plant import ModelError
from .common import EXIT_INTERRUPTED, OneLineParser, UsageError, progress_bar


def _window(text: str) -> tuple[float, float]:
    import argparse

    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not START:STOP in seconds") from None
    return a, b  # the rule (inside the data, START < STOP) is check_request's, the API's too


def _ramp(text: str) -> tuple[float, float, float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, one or three separated by commas, got '{text}'") from None
    if len(values) not in (1, 3) or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected one or three durations >= 0 s, got '{text}'")
    return tuple(values * 3) if len(values) == 1 else tuple(values)


def build_parser() -> OneLineParser:
    p = OneLineParser(prog="identify.py", description="Estimate plant parameters from logged data by an "
                      "output-error fit through the plant (docs/identification.md).")
    p.add_argument("data", metavar="DATA", help="a .csv or .parquet file (columns time s, command_1..3 V, position_1..3 rad; "
                   "optional velocity_* rad/s, head_pressure_*, rod_pressure_* absolute Pa, payload N: without it the "
                   "config's payload is taken for the whole log), or a saved run folder")
    p.add_argument("--command-ramp", type=_ramp, metavar="S[,S,S]",
                   help="seconds over which the rig's valve input ramped to each new command, one or one per valve "
                        "(default: what a run folder or a run's Parquet file recorded, else 0: held over the period; "
                        "the tuned presets ramp joints 1-2 over the 10 ms period)")
    p.add_argument("--params", required=True, metavar="KEYS",
                   help="comma-separated config keys to estimate, e.g. hydraulics.bulk_modulus,friction.coulomb "
                        "(a per-joint key for all joints, key[0..2] for one)")
    p.add_argument("--config", metavar="FILE.toml", help="the plant's other parameters and the fit's start "
                   "(default: Table 1)")
    p.add_argument("--out", metavar="FILE.toml", help="write the calibrated config here (default: print it)")
    p.add_argument("--fit", type=_window, metavar="START:STOP", help="seconds of the data to fit "
                   "(default: the first two thirds)")
    p.add_argument("--validate", type=_window, metavar="START:STOP", help="held-out seconds to validate on "
                   "(default: the last third)")
    # the numbers are parsed as numbers only: FitOptions checks them (the API's rule and words)
    p.add_argument("--segment", type=float, default=FitOptions.segment, help="seconds per segment (default 1)")
    p.add_argument("--free-initial", choices=("auto", "yes", "no"), default="auto",
                   help="estimate each segment's initial angles and velocities (auto: when DATA has no velocities)")
    p.add_argument("--free-pressures", action="store_true",
                   help="with free initial states, each segment's initial chamber pressures are unknowns too")
    p.add_argument("--burn-in", type=int, default=None,
                   help="instants left out of each segment's residual at its start (default: 50 ms' worth "
                        "with free initial states, 5 at 10 ms; else 0)")
    p.add_argument("--position-noise", type=float, default=FitOptions.position_noise,
                   help="angle sensor's standard deviation, rad (the residuals' weight; default: an encoder "
                        "count's rounding, 0.0015/sqrt(12), counted once per 10 ms of the log: 0.00137 at 1 kHz)")
    p.add_argument("--pressure-noise", type=float, default=FitOptions.pressure_noise,
                   help="pressure sensors' standard deviation, Pa (the residuals' weight)")
    p.add_argument("--encoder-resolution", type=float, default=FitOptions.encoder_resolution,
                   help="the angle encoder's count, rad: the simulated angles are compared as it reads them "
                        "(default 0: not quantised)")
    p.add_argument("--encoder-blur", type=float, default=FitOptions.encoder_blur,
                   help="counts over which the compared encoder's steps are rounded (default 0.3, at most 0.5)")
    p.add_argument("--warm-start", type=float, default=FitOptions.warm_start, metavar="SECONDS",
                   help="a first pass over segments this long (half the evaluations; each segment's initial "
                        "state held at the log's), from which the --segment pass starts (default 0: none); "
                        "helps from a start far from the truth")
    p.add_argument("--first-pass", default=FitOptions.first_pass, metavar="KEYS",
                   help="config keys among --params fitted alone first (half the evaluations, over --warm-start "
                        "segments if given), the others held at the start: e.g. hydraulics.bulk_modulus,"
                        "hydraulics.flow_gain_head,hydraulics.flow_gain_rod, which set the motion (default: none)")
    p.add_argument("--no-pressures", action="store_true", help="fit the angles only, even where pressures are logged")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes over the segments (default: 2 or the cores there are)")
    p.add_argument("--max-iterations", type=int, default=20, help="evaluations of the fit (default 20)")
    p.add_argument("--figure", metavar="FILE.png", help="plot measured against predicted on the held-out data")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def options_from(args) -> FitOptions:
    """The fit's options from the parsed command line, through FitOptions' own check (ValueError, one line)."""
    return FitOptions(segment=args.segment, free_initial={"auto": None, "yes": True, "no": False}[args.free_initial],
                      position_noise=args.position_noise, pressure_noise=args.pressure_noise,
                      use_pressures=not args.no_pressures, workers=args.workers,
                      max_iterations=args.max_iterations, free_pressures=args.free_pressures,
                      burn_in=args.burn_in, encoder_resolution=args.encoder_resolution,
                      encoder_blur=args.encoder_blur, warm_start=args.warm_start,
                      first_pass=args.first_pass)


def _check_out(path: Path | None, what: str, written_here) -> None:
    """UsageError unless ``path`` is new or a file identify wrote (``written_here(path)``)."""
    if path is None:
        return
    if path.is_dir():
        raise UsageError(f"{what} {path} is a folder")
    if path.exists() and not written_here(path):
        raise UsageError(f"{what} {path} exists and was not written by identify; choose another name")
    if written_here is figure_written_here and path.suffix.lower() != ".png":
        raise UsageError(f"{what} {path}: the figure is a .png file")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        base = load_config(args.config)
        pset = parse_parameters(args.params, base)
        data = load_data(args.data)
        if args.command_ramp is not None:
            data = dataclasses.replace(data, command_ramp=args.command_ramp)
        out = Path(args.out) if args.out else None
        figure = Path(args.figure) if args.figure else None
        _check_out(out, "--out", config_written_here)
        _check_out(figure, "--figure", figure_written_here)
        options = options_from(args)
        first_pass_set(pset, options)
        fit_w, val_w = check_request(data, base, options, args.fit, args.validate)
        if figure is not None and val_w is None:
            raise UsageError("--figure plots the held-out validation: give --validate (or a --fit that leaves "
                             "data after it)")
    except (UsageError, ConfigError, DataError, ValueError, ModelError) as exc:
        print(f"identify.py: error: {exc}", file=sys.stderr)
        return 2
    update, close = progress_bar("fitting", args.quiet, unit="evaluation")
    try:
        result = identify(data, pset, base, options, fit_window=fit_w, validation_window=val_w, progress=update)
    except KeyboardInterrupt:
        close()
        print("identify.py: interrupted; nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except DataError as exc:
        close()
        print(f"identify.py: error: {exc}", file=sys.stderr)
        return 2
    close()
    print(result.table())
    print(f"{result.n_segments} segments, {result.n_residuals} residuals, {result.evaluations} evaluations, "
          f"RMS weighted residual {result.rms_residual:.3g}: {result.status}")
    warning = ""
    if result.validation is not None:
        v = result.validation
        print(f"validation on {v.time[0] - data.dt:g}..{v.time[-1]:g} s (NRMSE fit): {v.table()}")
        poor = [s for s, f in zip(v.signals, v.fit) if not f > 0]
        if poor:  # the intervals assume the model explains the data; here it does no better than a constant
            warning = (f"WARNING: the held-out fit of {', '.join(poor)} is at or below 0 %: the model does not "
                       "explain this data and the intervals above do not hold (check the columns' units, a payload "
                       "column, --command-ramp)")
            print(warning)
        if figure is not None:
            plot_validation(v, figure)
            print(f"wrote {figure}")
    header = (f"from {args.data}; estimated: {', '.join(result.names)}\n"
              + (f"over {args.config}" if args.config else "over Table 1") + (f"\n{warning}" if warning else ""))
    comments = {n.split("[")[0]: "estimated" for n in result.names}
    try:
        if out is not None:
            write_config(out, result.overrides, args.config, comments, header)
            print(f"wrote {out} (use it as --config)")
        else:
            print("\n" + config_text(result.overrides, args.config, comments, header), end="")
    except (ValueError, OSError) as exc:
        print(f"identify.py: error: {exc}", file=sys.stderr)
        return 2
    return 0
