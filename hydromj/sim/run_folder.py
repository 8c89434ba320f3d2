"""Run folders written whole or not at all.

A run is written into a fresh hidden folder next to its target (``.NAME.partial-XXXX``) and
moved into place when it is done, replacing an earlier run's folder (one holding
``metrics.json`` or ``summary.json``) whole, so no file of an earlier run is left beside the
new ones; a run that fails removes its folder. A target holding anything else is refused, so
a mistyped ``--out`` never deletes a user's files.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

#: Files at the top of a folder that make it a run's (run.py writes one of them).
RUN_MARKERS = ("metrics.json", "summary.json")


def is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a run written by run.py (one controller or ``--ctrl all``)."""
    return any((Path(folder) / name).is_file() for name in RUN_MARKERS)


def out_folder_problem(out: Path) -> str:
    """Why a run may not be written to ``out`` ("" when it is new, empty, or an earlier run's folder)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        return f"--out {out} exists and is not a folder"
    if out.is_dir() and any(out.iterdir()) and not is_run_folder(out):
        return (f"--out {out} holds files that are not a run (no {' or '.join(RUN_MARKERS)}); "
                "choose a new or empty folder")
    return ""


class Staging:
    """A fresh hidden folder next to ``out``; :meth:`commit` moves it into place, :meth:`discard` removes it.

    Folders created above it are removed again by :meth:`discard` when they are left empty.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.created = []
        parent = self.out.absolute().parent
        while not parent.exists():
            self.created.append(parent)
            parent = parent.parent
        self.out.absolute().parent.mkdir(parents=True, exist_ok=True)
        self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.partial-", dir=self.out.absolute().parent))

    def commit(self) -> None:
        """Replace ``out`` (an earlier run or an empty folder, if any) with the staged folder."""
        old = None
        if self.out.is_dir():
            old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.old-", dir=self.path.parent))
            os.replace(self.out, old / "run")
        try:
            os.replace(self.path, self.out)
        except BaseException:
            if old is not None:  # the earlier run goes back where it was: a failed move loses nothing
                os.replace(old / "run", self.out)
                old.rmdir()
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def discard(self) -> None:
        """Remove the staged folder and the empty folders created for it."""
        shutil.rmtree(self.path, ignore_errors=True)
        for folder in self.created:  # innermost first
            try:
                folder.rmdir()
            except OSError:
                break


__all__ = ["Staging", "out_folder_problem", "is_run_folder", "RUN_MARKERS"]
