"""Run folders written whole or not at all, and never over a user's files (the one home of that rule).

A run is written into a fresh hidden folder next to its target (``.NAME.partial-XXXX``) and
moved into place when it is done. Every folder a run (or a study) writes carries a manifest
(:data:`MANIFEST`) listing each file it wrote with its size; a target is replaced only when
every file in it is one the manifest lists, at the size it was written (checked file by file),
so a ``thesis.tex`` beside a run, or a run folder a user edited, is refused rather than deleted.
A symbolic link as the target is refused (the link is not replaced, its target not touched).

A staging folder holds a marker naming its process; a later run removes the staging folders
next to its target whose marker names a process of this machine that no longer runs (a run
killed with SIGKILL), and only those. A lock file ``.NAME.lock`` next to the target (an
``flock``, released by the kernel when its holder dies) keeps two writers off one target.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import fnmatch
import json
import os
import shutil
import signal
import socket
import tempfile
import threading
from pathlib import Path

#: The manifest a run or study folder carries: {"writer": ..., "files": {relative path: size}}.
MANIFEST = ".hydromj-manifest.json"
#: The marker a staging folder carries: {"pid": ..., "host": ...}.
STAGING_MARKER = ".hydromj-staging.json"
#: Files a writer adds while it runs, before it can list them (a study's cases, written by its workers).
#: (and the temporaries of atomic writes a kill can leave behind).
GROWING = {writer: ("cases/*.json", "cases/.*.tmp", ".*.tmp", ".*.tmp.png") for writer in ("sweep.py", "benchmark.py")}
#: The longest file or folder name most file systems take, in bytes.
NAME_MAX = 255


class FolderBusy(Exception):
    """Another process writes the same folder (one line, exit status 2)."""


def _listing(folder: Path) -> dict[str, int]:
    """Every file under ``folder`` (relative posix path -> size), the manifest itself left out."""
    files = {}
    for root, dirs, names in os.walk(folder):
        for name in names:
            path = Path(root) / name
            rel = path.relative_to(folder).as_posix()
            if rel != MANIFEST:
                files[rel] = path.lstat().st_size
    return files


def _manifest(folder: Path) -> dict | None:
    try:
        doc = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not (isinstance(doc, dict) and isinstance(doc.get("files"), dict)):
        return None
    return doc


def write_manifest(folder: Path, writer: str) -> None:
    """Record every file now under ``folder`` as written by ``writer`` (call when the writer is done)."""
    folder = Path(folder)
    doc = {"writer": writer, "files": _listing(folder)}
    tmp = folder / f"{MANIFEST}.tmp"
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, folder / MANIFEST)


def adopt(folder: Path, writer: str, before: dict[str, int] | None) -> None:
    """Add to ``folder``'s manifest the files that appeared since ``before`` (a :func:`snapshot`)."""
    folder = Path(folder)
    doc = _manifest(folder)
    if doc is None or before is None:
        return
    now = _listing(folder)
    doc["files"].update({k: v for k, v in now.items() if k not in before or k in doc["files"]})
    tmp = folder / f"{MANIFEST}.tmp"
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, folder / MANIFEST)


def snapshot(folder: Path) -> dict[str, int] | None:
    """The files under ``folder`` now, when it carries a manifest (else None: nothing to adopt into)."""
    folder = Path(folder)
    return _listing(folder) if _manifest(folder) is not None else None


def foreign_files(folder: Path, writer: str | None = None) -> list[str]:
    """The files under ``folder`` that its manifest does not list at their size (all of them without one)."""
    folder = Path(folder)
    doc = _manifest(folder)
    files = _listing(folder)
    if doc is None or (writer is not None and doc.get("writer") != writer):
        return sorted(files) or [MANIFEST]
    known, growing = doc["files"], GROWING.get(doc.get("writer"), ())
    return sorted(rel for rel, size in files.items()
                  if known.get(rel) != size and not any(fnmatch.fnmatchcase(rel, g) for g in growing))


def name_problem(name: str, what: str = "name") -> str:
    """Why ``name`` is not a plain file or folder name ("" when it is): empty, a path, '.' or '..', too long."""
    if not isinstance(name, str) or not name.strip():
        return f"{what}: expected a non-empty name, got {name!r}"
    if "/" in name or "\\" in name or os.sep in name or (os.altsep and os.altsep in name) or "\0" in name:
        return f"{what}: a name, not a path (no '/' or '\\'), got {name[:80]!r}"
    if name in (".", "..") or name.startswith("."):
        return f"{what}: a name may not start with '.', got {name[:80]!r}"
    if len(os.fsencode(name)) > NAME_MAX:
        return f"{what}: longer than {NAME_MAX} bytes"
    return ""


def path_problem(out: Path, what: str = "--out") -> str:
    """Why ``out`` is no usable path at all ("" when it is): too long a component, '..' after a new folder."""
    out = Path(out)
    for part in out.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            return f"{what}: a path component is longer than {NAME_MAX} bytes ({part[:40]}...)"
    # X/new/.. names X only once new exists; writing would create new and then replace X
    probe = Path(out.anchor) if out.is_absolute() else Path(".")
    for part in out.parts[len(Path(out.anchor).parts) if out.is_absolute() else 0:]:
        if part == ".." and not probe.is_dir():
            return f"{what} {out}: '..' after a folder that does not exist; give the folder itself"
        probe = probe / part
    return ""


def out_folder_problem(out: Path, writer: str = "run.py", what: str = "--out") -> str:
    """Why ``writer`` may not write to ``out`` ("" when it is new, empty, or a folder it wrote itself)."""
    out = Path(out)
    problem = path_problem(out, what)
    if problem:
        return problem
    if out.is_symlink():
        return f"{what} {out} is a symbolic link; give the folder it points to (links are not followed)"
    if out.exists() and not out.is_dir():
        return f"{what} {out} exists and is not a folder"
    if out.is_dir():
        try:
            empty = not any(out.iterdir())
        except OSError as exc:
            return f"{what} {out}: cannot read the folder: {exc.strerror}"
        if not empty:
            foreign = foreign_files(out, writer)
            if foreign:
                kind = {"run.py": "a run", "benchmark.py": "a benchmark"}.get(writer, "a study")
                return (f"{what} {out} holds files that are not {kind} written by {writer} "
                        f"({foreign[0]}{', ...' if len(foreign) > 1 else ''}); choose a new or empty folder")
    return ""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stale_staging(parent: Path) -> list[Path]:
    """Staging folders in ``parent`` left by a process of this machine that no longer runs."""
    stale = []
    try:
        entries = list(Path(parent).iterdir())
    except OSError:
        return stale
    for entry in entries:
        if not (entry.name.startswith(".") and (".partial-" in entry.name or ".old-" in entry.name)):
            continue
        if entry.is_symlink() or not entry.is_dir():
            continue
        try:
            marker = json.loads((entry / STAGING_MARKER).read_text())
            pid, host = int(marker["pid"]), str(marker["host"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # not provably ours: left alone
        if host == socket.gethostname() and pid != os.getpid() and not _pid_alive(pid):
            stale.append(entry)
    return stale


def _mark(folder: Path) -> None:
    (folder / STAGING_MARKER).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


class FolderLock:
    """An exclusive, non-blocking lock on ``.NAME.lock`` next to ``out``; FolderBusy if another holds it."""

    def __init__(self, out: Path, writer: str = "run.py"):
        self.path = Path(out).absolute().parent / f".{Path(out).name}.lock"
        self.fd = None
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip()
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES):
                    raise FolderBusy(f"another {writer} (pid {holder or '?'}) is writing {out}; "
                                     "wait for it or choose another --out") from None
                raise
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # not a file its last holder unlinked while we waited
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self.fd = fd

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


@contextlib.contextmanager
def stops_held():
    """Within: SIGINT and SIGTERM are recorded, not acted on; after, the first one received is raised again
    (its handler runs then). Python handlers, not the thread's signal mask: the kernel may hand a process's
    signal to any thread that does not block it, and Python then runs the handler in the main thread at once.
    A no-op outside the main thread, where no handler can be set."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []
    stops = (signal.SIGINT, signal.SIGTERM)
    earlier = {s: signal.signal(s, lambda signum, frame: received.append(signum)) for s in stops}
    try:
        yield
    finally:
        for s, handler in earlier.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if received:
            signal.raise_signal(received[0])


class Staging:
    """A fresh hidden folder next to ``out``; :meth:`commit` moves it into place, :meth:`discard` removes it.

    Folders created above it are removed again by :meth:`discard` when they are left empty. Creating one
    takes the target's :class:`FolderLock` (held until :meth:`release` or :meth:`discard`), checks the
    target again under it (FolderBusy with the reason if it may not be written), then removes this machine's stale staging folders next to ``out`` (see :func:`stale_staging`).
    """

    def __init__(self, out: Path, writer: str = "run.py"):
        self.out = Path(out)
        self.writer = writer
        self.created = []
        parent = self.out.absolute().parent
        while not parent.exists():
            self.created.append(parent)
            parent = parent.parent
        self.out.absolute().parent.mkdir(parents=True, exist_ok=True)
        try:
            self.lock = FolderLock(self.out, writer)
        except BaseException:
            self._remove_created()
            raise
        problem = out_folder_problem(self.out, writer)  # again, now that no other writer can change it
        if problem:
            self.lock.release()
            self._remove_created()
            raise FolderBusy(problem)
        self.removed_stale = stale_staging(self.out.absolute().parent)
        for folder in self.removed_stale:
            shutil.rmtree(folder, ignore_errors=True)
        self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.partial-", dir=self.out.absolute().parent))
        os.chmod(self.path, _umask_mode())  # mkdtemp's 0700 would outlive the move into place
        _mark(self.path)

    def commit(self) -> None:
        """Write the manifest, then replace ``out`` (a run of ours or an empty folder, if any) with the staged folder."""
        (self.path / STAGING_MARKER).unlink(missing_ok=True)
        write_manifest(self.path, self.writer)
        # Ctrl-C or SIGTERM between the two moves would leave neither run in place, and one before the earlier
        # run's removal would leave it behind: held until all is done
        with stops_held():
            old = None
            if self.out.is_dir() and not self.out.is_symlink():
                old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.old-", dir=self.path.parent))
                _mark(old)
                os.replace(self.out, old / "run")
            try:
                os.replace(self.path, self.out)
            except BaseException:
                if old is not None:  # the earlier run goes back where it was: a failed move loses nothing
                    os.replace(old / "run", self.out)
                    shutil.rmtree(old, ignore_errors=True)
                raise
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)

    def release(self) -> None:
        """Let other writers at ``out`` (after :meth:`commit` and whatever is written into ``out`` after it)."""
        self.lock.release()

    def discard(self) -> None:
        """Remove the staged folder and the empty folders created for it; release the lock."""
        shutil.rmtree(self.path, ignore_errors=True)
        self.lock.release()
        self._remove_created()

    def _remove_created(self) -> None:
        for folder in self.created:  # innermost first
            try:
                folder.rmdir()
            except OSError:
                break


__all__ = ["name_problem", "Staging", "stops_held", "FolderLock", "FolderBusy", "out_folder_problem", "path_problem",
           "foreign_files", "write_manifest", "adopt", "snapshot", "stale_staging", "MANIFEST", "STAGING_MARKER"]
