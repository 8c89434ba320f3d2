"""``scripts/ablation.py``: run an ablation file and print (and optionally write) its table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from .ablation import ablation_markdown, load_ablation, run_ablation
from .params import ConfigError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        print(f"ablation.py: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def main(argv: Sequence[str] | None = None) -> int:
    parser = _Parser(description="Run the controller variants of an ablation file (TOML) and print the "
                                 "table of RMS errors after the first second.")
    parser.add_argument("file", help="ablation TOML, e.g. examples/ablation.toml")
    parser.add_argument("--out", help="also write the markdown table to this file")
    parser.add_argument("--duration", type=float, help="override the file's duration (s, above 1)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    args = parser.parse_args(argv)
    try:
        study = load_ablation(args.file)
        if args.duration is not None:
            if not args.duration > 1.0:
                raise ConfigError("--duration must be above 1 s")
            from dataclasses import replace
            study = replace(study, duration=args.duration)
        out = Path(args.out) if args.out else None
        if out is not None and not out.parent.is_dir():
            raise ConfigError(f"--out: folder not found: {out.parent}")
    except ConfigError as exc:
        print(f"ablation.py: error: {exc}", file=sys.stderr)
        return 2

    def progress(done, total):
        if not args.quiet:
            print(f"\r{done}/{total} runs", end="", file=sys.stderr, flush=True)

    try:
        rows = run_ablation(study, progress)
    except KeyboardInterrupt:
        print("\nablation.py: interrupted", file=sys.stderr)
        return 130
    if not args.quiet:
        print(file=sys.stderr)
    text = ablation_markdown(study, rows)
    print(text)
    if out is not None:
        tmp = out.with_name(out.name + ".part")
        tmp.write_text(text + "\n")
        tmp.replace(out)
    return 0
