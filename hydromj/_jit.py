"""numba where it works, plain Python where it does not: the decorator the numeric kernels use.

``kernel(f)`` is ``numba.njit(cache=True, error_model="numpy")(f)`` (no fastmath, so
no reassociation and no FMA contraction: a kernel computes the same float
operations whether it is called from Python or inlined into another kernel), or
``f`` itself when numba is missing or ``HYDROMJ_JIT=0`` is set. Kernels are
written over plain floats and flat float64 arrays so that both forms run.

numba's disk cache checks only the file that defines a function, not the
kernels it calls from other files. A stamp (hash of every file that defines a
kernel) next to each cache folder invalidates every kernel's cache when any of
those files changes, before the first kernel is loaded in a process.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

try:
    if os.environ.get("HYDROMJ_JIT", "1").strip() in ("0", "false", "no", "off"):
        raise ImportError("disabled by HYDROMJ_JIT=0")
    import numba

    IMPORT_ERROR = ""
except Exception as exc:  # pragma: no cover - exercised in a subprocess by the tests
    numba = None
    IMPORT_ERROR = f"{type(exc).__name__}: {exc}"

#: Whether kernels are compiled (else they are the plain-Python functions).
ENABLED = numba is not None

_PACKAGE = Path(__file__).resolve().parent
#: Every file that defines a kernel; a change to any invalidates all their caches.
KERNEL_SOURCES = ("_jit.py", "physics/linkage.py", "controllers/nominal.py", "controllers/base.py",
                  "controllers/pid.py", "controllers/bsmc.py", "controllers/absmc.py", "controllers/load_estimator.py",
                  "sim/simulator.py",
                  "sim/compiled_loop.py",  # the loop compiles the controllers' kernels into itself
                  "physics/hydraulics.py",  # and hydraulics.held_command (the command ramp)
                  "physics/callback.py")  # physics/callback.py: the UD_* layout the loop reads
STAMP_NAME = "hydromj-kernels.stamp"

_stamp: str | None = None
_checked: dict[str, bool] = {}  # cache folder -> whether it was stale when this process first looked


def sources_stamp() -> str:
    global _stamp
    if _stamp is None:
        h = hashlib.sha1()
        for name in KERNEL_SOURCES:
            try:
                h.update((_PACKAGE / name).read_bytes())
            except OSError:
                h.update(b"missing:" + name.encode())
        _stamp = h.hexdigest()
    return _stamp


def _invalidate_if_stale(dispatcher) -> None:
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(cache, "cache_path", None)
    if path is None:
        return
    if path not in _checked:
        stamp_file = Path(path) / STAMP_NAME
        try:
            stale = not stamp_file.is_file() or stamp_file.read_text() != sources_stamp()
            if stale:
                # every kernel file's cache entries in this folder, imported in this process or not
                folder = Path(dispatcher.py_func.__code__.co_filename).resolve().parent
                for name in KERNEL_SOURCES:
                    source = _PACKAGE / name
                    if source.parent == folder:
                        for entry in Path(path).glob(f"{source.stem}.*.nb[ic]"):
                            entry.unlink()
                Path(path).mkdir(parents=True, exist_ok=True)
                stamp_file.write_text(sources_stamp())
        except OSError:
            stale = True
        _checked[path] = stale
    if _checked[path]:
        try:
            cache.flush()
        except OSError:
            pass


def kernel(fn):
    """Compile ``fn`` with numba (cached on disk), or return it unchanged without numba."""
    if numba is None:
        return fn
    dispatcher = numba.njit(cache=True, error_model="numpy", fastmath=False)(fn)
    _invalidate_if_stale(dispatcher)
    return dispatcher


def python_function(fn):
    """The plain-Python function behind a kernel (``fn`` itself without numba)."""
    return getattr(fn, "py_func", fn)
