"""Command line of ``scripts/modes.py``: the plant's coupled hydraulic modes along a scenario, as a table and plots."""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import Sequence

import numpy as np

from ..analysis.linearize import linearize
from ..analysis.modes import DEG, RENDERS, format_table, plot, survey
from ..analysis.operating_point import PoseOutOfRange, plant_for
from ..params import ConfigError, PlantConfig, load_config
from ..physics.plant import ModelError
from ..scenarios import SCENARIOS, get_scenario
from ..sim.run_folder import path_problem
from .common import nonneg_int, payload_newtons


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (main)
        raise _UsageError(message)


def _pose_deg(text: str) -> np.ndarray:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not three comma-separated angles in degrees") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"'{text}' is not three finite comma-separated angles in degrees")
    return np.array(values) * DEG


#: The most poses per period modes.py takes (each is a linearisation, about 0.1 s).
MAX_POSES = 1000


def _count(text: str) -> int:
    n = nonneg_int(text)
    if not 1 <= n <= MAX_POSES:
        raise argparse.ArgumentTypeError(f"must be from 1 to {MAX_POSES}, got {text}")
    return n


_newtons = payload_newtons  # run.py's rule (finite, 0..200 N): one validation for every command line


def _plot_problem(path: Path) -> str:
    """Why the figure cannot be written to ``path`` ("" when it can), found before the survey runs."""
    parent = path.absolute().parent
    existing = parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        return f"--plot: {existing} is not a folder"
    try:  # the one sure test: write a file there (root passes every access() check, /proc still refuses)
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        return f"--plot: cannot write in {existing}: {exc.strerror}"
    if path.is_dir():
        return f"--plot: {path} is a folder"
    return path_problem(path, "--plot")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="modes.py", description="The plant's coupled hydraulic modes along a scenario's trajectory "
                                              "(hydromj.analysis.linearize), as a markdown table.")
    p.add_argument("--scenario", default="all", choices=list(SCENARIOS) + ["all"],
                   help="scenario whose reference is sampled over one period (default: all)")
    p.add_argument("--poses", type=_count, default=36, help="poses per period (default 36)")
    p.add_argument("--payload", type=_newtons, action="append",
                   help="payload in N (repeatable; default: every payload of the scenario's schedule)")
    p.add_argument("--config", metavar="FILE.toml", help="TOML file over the Table 1 defaults")
    p.add_argument("--plot", nargs="?", const=str(RENDERS / "modes.png"), metavar="PATH.png",
                   help="also save the modes along the first scenario's trajectory at its first payload and a "
                        "Bode plot of valve voltage to joint angle (default: renders/modes.png in the checkout)")
    p.add_argument("--pose", type=_pose_deg, default=None, metavar="Q1,Q2,Q3",
                   help="pose for the Bode plot, degrees (default: the first scenario's start)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        cfg = load_config(args.config) if args.config else PlantConfig()
        if args.plot is not None and not args.plot.lower().endswith(".png"):
            raise _UsageError(f"--plot: '{args.plot}' is not a .png path")
        if args.pose is not None and args.plot is None:
            raise _UsageError("--pose chooses the Bode plot's pose: give --plot too")
        if args.plot is not None and _plot_problem(Path(args.plot)):
            raise _UsageError(_plot_problem(Path(args.plot)))
        plant_for(cfg)  # a plant its physics step cannot integrate is refused here, not as a traceback mid-survey
    except (_UsageError, ConfigError, ModelError) as exc:
        print(f"modes.py: error: {exc}", file=sys.stderr)
        return 2
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    if args.plot is not None:  # the Bode plot's model first: a pose it refuses stops the run before any output
        first = get_scenario(names[0])
        payload = args.payload[0] if args.payload else min(n for _, n in first.payload_schedule)
        pose = args.pose if args.pose is not None else first.reference(0.0).position
        try:
            bode_model = linearize(cfg, pose, payload=payload)
        except PoseOutOfRange as exc:  # said in the degrees it was given in
            print(f"modes.py: error: --pose: joint {exc.joint + 1} at {exc.angle / DEG:.4g} deg is outside its range "
                  f"[{exc.low / DEG:.4g}, {exc.high / DEG:.4g}] deg", file=sys.stderr)
            return 2
        except ValueError as exc:
            print(f"modes.py: error: --pose: {exc}", file=sys.stderr)
            return 2
    surveys = [s for name in names for s in survey(cfg, name, args.poses, args.payload)]
    print(format_table(surveys))
    if args.plot is not None:
        path = plot(surveys[0], bode_model, Path(args.plot), cfg.sim.ctrl_dt)
        print(f"saved {path}")
    return 0
