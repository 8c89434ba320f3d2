"""Command line of ``scripts/identify_outcome.py``: issue 22's full-size identification check, as a table.

Draws a plant within +-30 % of Table 1, runs 30 s of the excitation experiment, fits 16 parameters
on the first 20 s and validates on the last 10 s, with ideal sensors and with the README's sensor
set (hydromj.analysis.identify.outcome). Prints each parameter's error and the validation fits.
"""

from __future__ import annotations

import sys
from typing import Sequence

import numpy as np

from ..analysis.identify.fit import first_pass_set
from ..analysis.identify.outcome import (EXPERIMENT_PERIOD, OUTCOME_FIT, OUTCOME_KEYS, experiment_config,
                                         information_limit, outcome)
from ..analysis.identify.parameters import parse_parameters
from ..analysis.identify.segments import FitOptions
from ..params import ConfigError, PlantConfig
from .common import OneLineParser, UsageError, nonneg_int, positive_int, progress_bar


def main(argv: Sequence[str] | None = None) -> int:
    p = OneLineParser(prog="identify_outcome.py", description="Issue 22's identification outcome on a plant "
                      "drawn within +-30 % of Table 1 (ideal sensors, then the README's sensor set).")
    p.add_argument("--seed", type=nonneg_int, default=0, help="draws the true plant (default 0)")
    p.add_argument("--sensors", choices=("ideal", "readme", "both"), default="both")
    p.add_argument("--workers", type=positive_int, default=2, help="processes the fit's segments run in (default 2)")
    p.add_argument("--max-iterations", type=positive_int, default=40, help="evaluations of the fit, both passes "
                   "(default 40)")
    p.add_argument("--burn-in", type=nonneg_int, default=None,
                   help="instants left out at each segment's start (default: 50 ms' worth with free initial states)")
    p.add_argument("--free-pressures", action="store_true", help="each segment's initial pressures are unknowns")
    p.add_argument("--speed-sweeps", action="store_true", help="the friction-weighted experiment: constant-speed "
                   "sweeps on joints 1-2 (hydromj.scenarios.excitation.FRICTION_SWEEPS)")
    p.add_argument("--period", type=float, default=EXPERIMENT_PERIOD,
                   help="the experiment's control and log period, s (default 0.001: a 1 kHz logger; the rig's "
                        "control loop runs at 0.01)")
    p.add_argument("--encoder-aware", action="store_true", help="README sensors: compare the simulated angles as "
                   "the encoder reads them")
    p.add_argument("--segment", type=float, default=FitOptions.segment, help="seconds per segment (default 1)")
    p.add_argument("--warm-start", type=float, default=OUTCOME_FIT["warm_start"],
                   help="seconds per segment of a first pass (default 0.25; 0: none)")
    p.add_argument("--first-pass", default=OUTCOME_FIT["first_pass"], metavar="KEYS",
                   help="the keys the first pass fits alone (default: bulk modulus and flow gains; '': all)")
    p.add_argument("--position-noise", type=float, default=None, help="the angles' weight, rad (default: the fit's, a count's "
                   "rounding error once per 10 ms of the log, 0.00137 at 1 kHz)")
    p.add_argument("--limit", action="store_true", help="print the Cramer-Rao bound of each parameter at the truth "
                   "(README sensors; one Jacobian, no fit) and exit")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    try:
        args = p.parse_args(argv)
        noise = {} if args.position_noise is None else {"position_noise": args.position_noise}
        # the fit's options checked here, by FitOptions' own rule (identify.py's and the API's), before any run
        FitOptions(workers=args.workers, max_iterations=args.max_iterations, burn_in=args.burn_in,
                   free_pressures=args.free_pressures, segment=args.segment, warm_start=args.warm_start, **noise)
        first_pass_set(parse_parameters(OUTCOME_KEYS), FitOptions(first_pass=args.first_pass))
        experiment_config(PlantConfig(), True, args.period)  # the period by the config's rule (sim.ctrl_dt)
    except (UsageError, ValueError, ConfigError) as exc:
        print(f"identify_outcome.py: error: {exc}", file=sys.stderr)
        return 2
    if args.limit:
        if not args.quiet:  # one Jacobian over the 20 s experiment: about a minute on 2 cores, with nothing to show
            print("identify_outcome.py: simulating the experiment and its Jacobian at the truth (about a minute)...",
                  file=sys.stderr, flush=True)
        lim = information_limit(args.seed, workers=args.workers, speed_sweeps=args.speed_sweeps, segment=args.segment,
                                period=args.period, burn_in=args.burn_in, **noise)
        print(f"## seed {args.seed}, README sensors{', speed sweeps' if args.speed_sweeps else ''}, sampled every "
              f"{args.period:g} s: Cramer-Rao 1-sigma at the truth, % (20 s fitted)")
        for n, v in zip(lim["names"], lim["sigma_percent"]):
            print(f"{n:30s} {v:8.2f}")
        return 0
    cases = {"ideal": [False], "readme": [True], "both": [False, True]}[args.sensors]
    worst = {}
    for sensors in cases:
        label = "README sensors" if sensors else "ideal sensors"
        update, close = progress_bar(f"fit, {label}", args.quiet, unit="evaluation")
        out = outcome(args.seed, sensors, workers=args.workers, max_iterations=args.max_iterations, progress=update,
                      burn_in=args.burn_in, free_pressures=args.free_pressures, speed_sweeps=args.speed_sweeps,
                      encoder_aware=args.encoder_aware, period=args.period, segment=args.segment, warm_start=args.warm_start,
                      first_pass=args.first_pass, **noise)
        close()
        print(f"\n## seed {args.seed}, {label}{', speed sweeps' if args.speed_sweeps else ''}, sampled every "
              f"{args.period:g} s: experiment {out['experiment_s']:.0f} s, fit {out['fit_s']:.0f} s "
              f"({out['result'].evaluations} evaluations)")
        print(f"{'parameter':30s} {'truth':>11s} {'estimate':>11s} {'error %':>8s} {'95% CI +-%':>10s}")
        for n, t, e, err, (lo, hi) in zip(out["names"], out["truth"], out["estimate"], out["error_percent"], out["ci95"]):
            print(f"{n:30s} {t:11.4g} {e:11.4g} {err:8.2f} {50 * (hi - lo) / abs(e):10.2f}")
        print("held-out 10 s, NRMSE fit %: " + "  ".join(f"{k} {v:.2f}" for k, v in out["validation_fit"].items()))
        pairs = out["result"].correlated_pairs()
        if pairs:
            print("not separable (|corr| > 0.9): " + "; ".join(f"{a}~{b} {c:+.2f}" for a, b, c in pairs))
        worst[label] = float(np.max(np.abs(out["error_percent"])))
    print("\nworst |error| %: " + ", ".join(f"{k} {v:.2f}" for k, v in worst.items()))
    return 0
