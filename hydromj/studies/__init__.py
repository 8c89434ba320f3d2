"""Layer: studies. Grids and seeded Monte Carlo over config keys and controllers (``scripts/sweep.py``),
long endurance runs and ablations of controller variants.

One import for the whole of it; the parts live by topic:

- :mod:`hydromj.studies.spec`: the study file (format, checks, Monte Carlo draws);
- :mod:`hydromj.studies.keys`: what each key does to a case's run;
- :mod:`hydromj.studies.plan`: its cases, each with an id and a seed of its own;
- :mod:`hydromj.studies.run`: running one case, storing rows, merging them, resuming;
- :mod:`hydromj.studies.cluster`: running many cases, in-process or on Dask;
- :mod:`hydromj.studies.summary`: the markdown table and ``summary.png``;
- :mod:`hydromj.studies.endurance`, :mod:`hydromj.studies.ablation`: long runs and controller variants.

May import every layer below it (down to outputs, for the summary's style); never envs or command lines.
"""

from __future__ import annotations

from .cluster import run_cases
from .plan import CASE_FORMAT, Case, case_seed, make_case, plan, plant_key
from .run import (CASES_DIR, NONDETERMINISTIC_COLUMNS, RESULTS_CSV, RESULTS_PARQUET, code_fingerprint,
                  deterministic_part, merge_results, pending, read_case_rows, read_results, run_case, write_case_row)
from .keys import resolve_point, table_name
from .spec import DERIVED_KEYS, DISTRIBUTIONS, STUDY_KEYS, Study, load_study, sample_montecarlo, study_from_dict
from .summary import SUMMARY_MD, SUMMARY_PNG, plot_summary, summary_markdown, worst_joint_rms

__all__ = ["Study", "Case", "load_study", "study_from_dict", "plan", "make_case", "run_case", "run_cases", "pending",
           "merge_results", "read_results", "read_case_rows", "write_case_row", "deterministic_part",
           "summary_markdown", "plot_summary", "sample_montecarlo", "resolve_point", "table_name", "case_seed",
           "plant_key",
           "NONDETERMINISTIC_COLUMNS", "code_fingerprint", "worst_joint_rms", "CASE_FORMAT", "CASES_DIR",
           "RESULTS_PARQUET", "RESULTS_CSV", "SUMMARY_PNG", "SUMMARY_MD", "STUDY_KEYS", "DISTRIBUTIONS",
           "DERIVED_KEYS"]
