"""Running a study's cases: in this process, or on Dask (a local cluster, a scheduler's, or a given client).

The local cluster runs one single-threaded worker process per core: MuJoCo's
control callback is process-global, so one process runs one case at a time.
Every finished case is stored as it arrives (:func:`hydromj.studies.run.write_case_row`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable

from .plan import Case, _canonical
from .run import _base_row, _metric_columns, run_case, write_case_row

__all__ = ["run_cases"]


def run_cases(cases: list[Case], out: Path, *, scheduler: str | None = None, serial: bool = False,
              workers: int | None = None, on_row: Callable[[dict[str, Any]], None] | None = None,
              client=None, runner: Callable[[Case], dict[str, Any]] = run_case) -> int:
    """Run ``cases``, storing each row as it finishes; return how many ran.

    ``serial``: in this process. Otherwise on Dask: ``client`` if given, else the
    scheduler at ``scheduler``, else a LocalCluster of ``workers`` (default: all
    cores) single-threaded worker processes on the loopback interface. ``runner``
    runs one case (default :func:`~hydromj.studies.run.run_case`; the benchmark has its own).
    """
    def finished(row):
        write_case_row(out, row)
        if on_row is not None:
            on_row(row)

    if not cases:
        return 0
    if serial:
        for case in cases:
            finished(runner(case))
        return len(cases)

    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    own_client = client is None
    if client is None:
        if scheduler:
            client = Client(scheduler, timeout="20s")
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=min(n, len(cases)), threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
    try:
        futures = client.map(runner, cases, key=[f"hydromj-case-{c.case_id}" for c in cases], pure=False)
        by_key = {f.key: c for f, c in zip(futures, cases)}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # the worker died (e.g. a crash in native code): record it
                case = by_key[fut.key]
                row = _base_row(case)
                text = f"task failed on the cluster: {type(exc).__name__}: {exc}".splitlines()[0]
                row.update(status="error", message=text, **{c: math.nan for c in _metric_columns()})
                row.update(wall_s=math.nan, worker="", code="", inputs=_canonical(case.inputs()))
            finished(row)
            fut.release()
    finally:
        if own_client:
            client.close()
            if cluster is not None:
                cluster.close()
    return len(cases)
