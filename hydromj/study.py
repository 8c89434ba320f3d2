"""Studies: grids and seeded Monte Carlo over config keys and controllers (``scripts/sweep.py``).

One import for the whole of it; the parts live by topic:

- :mod:`hydromj.study_spec`: the study file (format, checks, Monte Carlo draws, what each key does);
- :mod:`hydromj.study_plan`: its cases, each with an id and a seed of its own;
- :mod:`hydromj.study_run`: running one case, storing rows, merging them, resuming;
- :mod:`hydromj.study_dask`: running many cases, in-process or on Dask;
- :mod:`hydromj.study_summary`: the markdown table and ``summary.png``.
"""

from __future__ import annotations

from .study_dask import run_cases
from .study_plan import CASE_FORMAT, Case, case_seed, make_case, plan
from .study_run import (CASES_DIR, NONDETERMINISTIC_COLUMNS, RESULTS_CSV, RESULTS_PARQUET, code_fingerprint,
                        deterministic_part, merge_results, pending, read_case_rows, read_results, run_case,
                        write_case_row)
from .study_spec import (DERIVED_KEYS, DISTRIBUTIONS, STUDY_KEYS, Study, load_study, resolve_point,
                         sample_montecarlo, study_from_dict)
from .study_summary import SUMMARY_MD, SUMMARY_PNG, plot_summary, summary_markdown, worst_joint_rms

__all__ = ["Study", "Case", "load_study", "study_from_dict", "plan", "make_case", "run_case", "run_cases", "pending",
           "merge_results", "read_results", "read_case_rows", "write_case_row", "deterministic_part",
           "summary_markdown", "plot_summary", "sample_montecarlo", "resolve_point", "case_seed",
           "NONDETERMINISTIC_COLUMNS", "code_fingerprint", "worst_joint_rms", "CASE_FORMAT", "CASES_DIR",
           "RESULTS_PARQUET", "RESULTS_CSV", "SUMMARY_PNG", "SUMMARY_MD", "STUDY_KEYS", "DISTRIBUTIONS",
           "DERIVED_KEYS"]
