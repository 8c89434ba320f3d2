"""The command lines' shared pieces: one-line argument errors, number types, run limits and the progress bar.

Every command line (run, report, sweep, endurance, ablation, modes, bench) parses with
:class:`OneLineParser` and these types, so one input gets one rule and one message
wherever it is typed.
"""

from __future__ import annotations

import argparse
import os
import contextlib
import math
import signal
import sys
import threading
from pathlib import Path

from ..params import MAX_PAYLOAD_N
from ..sim.run_folder import out_folder_problem
from ..sim.simulator import RunTooLarge, check_run_size

#: The longest run (simulated s) and the fewest control periods: the simulator's rule (every door's).
from ..sim.simulator import MAX_DURATION_S, MIN_CONTROL_PERIODS  # noqa: E402


#: Exit status after Ctrl-C (128 + SIGINT), as a shell reports it.
EXIT_INTERRUPTED = 130


#: Exit status after SIGTERM (128 + SIGTERM), as a shell reports it.
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would be, so that it is handled the same way (exit 143)."""


#: The stop signal received (None until one comes): checked at every progress report, so that a
#: KeyboardInterrupt swallowed by a C callback (MuJoCo's, numba's) still stops the run at the next one.
STOP = {"signal": None}


def _inside_a_c_callback(frame) -> bool:
    """Whether the interrupted Python code runs inside a callback from C that would swallow an exception
    and print it as "Exception ignored ...": llvmlite's (numba compiling) or the plant's Python hydraulics
    callback called by MuJoCo."""
    if frame is not None and frame.f_code.co_name == "control_callback":
        return True
    while frame is not None:
        if f"{os.sep}llvmlite{os.sep}" in frame.f_code.co_filename:
            return True
        frame = frame.f_back
    return False


def _on_stop_signal(signum, frame):
    STOP["signal"] = signum
    if _inside_a_c_callback(frame):
        return  # remembered: the next progress report (check_stop) raises it, outside the callback
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def stop_on_signals():
    """Within: SIGINT and SIGTERM raise KeyboardInterrupt (Terminated for SIGTERM) and are remembered in
    STOP; the earlier handlers come back after (a no-op outside the main thread, where none can be set)."""
    STOP["signal"] = None
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _on_stop_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        STOP["signal"] = None


def check_stop() -> None:
    """Raise again a stop signal received earlier (one a callback may have swallowed)."""
    if STOP["signal"] is not None:
        raise Terminated() if STOP["signal"] == signal.SIGTERM else KeyboardInterrupt()


def stop_words(exc: BaseException) -> tuple[str, int]:
    """('interrupted', 130) for Ctrl-C, ('terminated', 143) for SIGTERM."""
    return ("terminated", EXIT_TERMINATED) if isinstance(exc, Terminated) else ("interrupted", EXIT_INTERRUPTED)


def _no_mujoco_log_file() -> None:
    """MuJoCo writes its warnings to MUJOCO_LOG.TXT in the current folder by default: a file the user did
    not ask for. The command lines turn that off (a run's warnings are read as divergence and named)."""
    from ..physics.plant import set_mujoco_log

    set_mujoco_log(False, False)


_no_mujoco_log_file()


class UsageError(Exception):
    """Bad command-line input: printed as one line (and short: a huge value is not echoed whole), exit 2."""

    def __init__(self, message: str = ""):
        from ..params import one_line

        super().__init__(one_line(message))


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors raise UsageError (printed as one line) instead of exiting."""

    def error(self, message: str):  # one line, not argparse's usage block
        raise UsageError(message)


def _number(text: str, cast, minimum, strict: bool, what: str, rule: str):
    """Parse ``text`` with ``cast`` and check it is finite and above (``strict``) or at ``minimum``."""
    try:
        value = cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not {what}") from None
    if not (math.isfinite(value) and (value > minimum if strict else value >= minimum)):
        raise argparse.ArgumentTypeError(f"must be {rule}, got {text}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a positive finite number."""
    return _number(text, float, 0.0, True, "a number", "a positive finite number")


def positive_int(text: str) -> int:
    """argparse type: a whole number of at least 1."""
    return _number(text, int, 0, True, "a whole number", "positive")


def nonneg_int(text: str) -> int:
    """argparse type: a whole number of at least 0."""
    return _number(text, int, 0, False, "a whole number", "non-negative")


def payload_newtons(text: str) -> float:
    """argparse type: a payload in newtons, finite, non-negative and at most MAX_PAYLOAD_N."""
    value = _number(text, float, 0.0, False, "a number of newtons", "a finite, non-negative weight in newtons")
    if value > MAX_PAYLOAD_N:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_PAYLOAD_N:g} N, got {text}")
    return value


def check_duration(duration: float, ctrl_dt: float) -> None:
    """UsageError for a run too short to mean anything, too long to wait for, or too large for memory."""
    if duration > MAX_DURATION_S:
        raise UsageError(f"--duration must be at most {MAX_DURATION_S:g} s, got {duration:g}")
    if duration < MIN_CONTROL_PERIODS * ctrl_dt * (1 - 1e-9):
        raise UsageError(f"--duration must cover at least {MIN_CONTROL_PERIODS} control periods "
                         f"({MIN_CONTROL_PERIODS * ctrl_dt:g} s at {ctrl_dt:g} s), got {duration:g}")
    try:
        check_run_size(duration, ctrl_dt, signal_width=64)  # room for a controller's signals
    except RunTooLarge as exc:
        raise UsageError(str(exc)) from None


def check_out_folder(out: Path) -> None:
    """UsageError unless ``out`` is new, an empty folder, or an earlier run's folder (which a run replaces)."""
    problem = out_folder_problem(out)
    if problem:
        raise UsageError(problem)


def progress_bar(label: str, quiet: bool, unit: str = "step"):
    """A tqdm bar on stderr fed as ``update(done, total)``, and its closer (both no-ops when quiet)."""
    if quiet:
        return (lambda done, total: check_stop()), lambda: None
    from tqdm import tqdm

    bar = tqdm(total=None, desc=label, unit=unit, file=sys.stderr, mininterval=0.5, leave=False)

    def update(done: int, total: int) -> None:
        check_stop()
        if bar.total is None:  # the pace from the first update on: compiling before it had read as minutes to go
            bar.reset(total=total)
            bar.initial = done
        if done == total or done % 10 == 0:
            bar.n = done
            bar.refresh()

    return update, bar.close


class CompileTicker:
    """While the first run compiles the numba kernels: the seconds spent so far, on stderr once a second.

    Compilation shows no progress of its own (it can take a minute on a busy machine), so a ticker says
    that the program is alive; :meth:`stop` (at the run's first progress update, or when it ends) ends it.
    On a stream that is not a terminal (a log file, a pipe) carriage returns would run the ticks and the
    progress bar together on one line: there it writes one line when it stops, how long compiling took.
    """

    def __init__(self, stream=None, interval: float = 1.0):
        import threading
        import time

        self._stream = stream if stream is not None else sys.stderr
        isatty = getattr(self._stream, "isatty", None)
        self._terminal = bool(isatty()) if callable(isatty) else False
        self._done = threading.Event()
        self.ticks = 0  # seconds ticked (set before the thread starts: stop() may come first)
        self._start = time.monotonic()
        self._interval = interval
        self._thread = threading.Thread(target=self._run, name="compile-ticker", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import time

        while not self._done.wait(self._interval):
            self.ticks += 1
            if self._terminal:
                self._stream.write(f"\rcompiling... {time.monotonic() - self._start:.0f} s")
                self._stream.flush()

    def stop(self) -> None:
        import time

        if not self._done.is_set():
            self._done.set()
            self._thread.join()
            if self._terminal:
                self._stream.write("\r\033[K")  # clear the ticker's line for the progress bar
            elif self.ticks:
                self._stream.write(f"compiled in {time.monotonic() - self._start:.0f} s\n")
            self._stream.flush()
