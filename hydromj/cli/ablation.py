"""``scripts/ablation.py``: run an ablation file and print (and optionally write) its table."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Sequence

from ..studies.ablation import ablation_markdown, load_ablation, run_ablation, table_written_here
from ..params import ConfigError


def main(argv: Sequence[str] | None = None) -> int:
    from .common import EXIT_INTERRUPTED, OneLineParser, UsageError, positive_float

    parser = OneLineParser(prog="ablation.py", description="Run the controller variants of an ablation file "
                                                           "(TOML) and print the table of RMS errors after the "
                                                           "first second.")
    parser.add_argument("file", help="ablation TOML, e.g. examples/ablation.toml")
    parser.add_argument("--out", help="also write the markdown table to this file (new, or a table "
                                          "ablation.py wrote: nothing else is replaced)")
    parser.add_argument("--duration", type=positive_float, help="override the file's duration (s, above 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    try:
        args = parser.parse_args(argv)
        study = load_ablation(args.file)
        if args.duration is not None:
            if not args.duration > 1.0:
                raise ConfigError("--duration must be above 1 s")
            study = dataclasses.replace(study, duration=args.duration)
        out = Path(args.out) if args.out else None
        if out is not None and not out.parent.is_dir():
            raise ConfigError(f"--out: folder not found: {out.parent}")
        if out is not None and out.is_dir():
            raise ConfigError(f"--out: {out} is a folder; give a file name such as {out / 'ablation.md'}")
        if out is not None and out.exists() and not table_written_here(out):
            raise ConfigError(f"--out: {out} exists and was not written by ablation.py; choose another name "
                              "(nothing is replaced that the program did not write)")
    except (UsageError, ConfigError) as exc:
        print(f"ablation.py: error: {exc}", file=sys.stderr)
        return 2

    def progress(done, total):
        if not args.quiet:
            print(f"\r{done}/{total} runs", end="", file=sys.stderr, flush=True)

    try:
        rows = run_ablation(study, progress)
    except KeyboardInterrupt:
        print("\nablation.py: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not args.quiet:
        print(file=sys.stderr)
    text = ablation_markdown(study, rows)
    print(text)
    if out is not None:
        partial = out.with_name(f".{out.name}.partial")  # never a half-written table under the final name
        partial.write_text(text + "\n")
        partial.replace(out)
    return 0
