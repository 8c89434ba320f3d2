"""hydromj.cli.common: the command lines' shared pieces (the compile ticker and the progress bar here; the
argument types are exercised through every command line's bad-input tests)."""

from __future__ import annotations

import io
import threading

from hydromj.cli.common import CompileTicker


class _Stream(io.StringIO):
    """A stream that says when it was first written to."""

    def __init__(self):
        super().__init__()
        self.written = threading.Event()

    def write(self, text):
        self.written.set()
        return super().write(text)


class _Terminal(_Stream):
    def isatty(self):
        return True


def test_on_a_log_file_the_compile_ticker_writes_one_line():
    """A new user's try: piped to a log, the ticker's carriage returns ran into the progress bar's line."""
    stream = _Stream()
    ticker = CompileTicker(stream, interval=0.01)
    for _ in range(3000):  # until it has ticked (an event, not a timing: a loaded machine only makes it later)
        if ticker.ticks:
            break
        threading.Event().wait(0.01)
    ticker.stop()
    assert ticker.ticks > 0
    text = stream.getvalue()
    assert "\r" not in text and text.startswith("compiled in ") and text.endswith(" s\n") and text.count("\n") == 1


def test_the_compile_ticker_says_it_is_alive_until_stopped():
    stream = _Terminal()
    ticker = CompileTicker(stream, interval=0.01)
    assert stream.written.wait(30.0)  # an event, not a timing: it ticks at all
    ticker.stop()
    text = stream.getvalue()
    assert text.startswith("\rcompiling... ") and text.rstrip().endswith("\r\033[K")
    after = len(text)
    ticker.stop()  # a second stop is harmless
    threading.Event().wait(0.05)
    assert len(stream.getvalue()) == after  # and nothing ticks after it


def test_a_stop_signal_inside_a_c_callback_is_deferred_to_the_next_report():
    """Ctrl-C landing in llvmlite's callback while numba compiles (a fresh cache) printed "Exception ignored
    on calling ctypes callback" and a traceback: there the signal is remembered and raised at the next
    progress report instead; elsewhere it raises at once."""
    import os
    import signal
    import sys

    import pytest

    from hydromj.cli import common

    namespace = {"sys": sys}
    exec(compile("def frame():\n    return sys._getframe()\n", f"{os.sep}venv{os.sep}llvmlite{os.sep}ee.py", "exec"),
         namespace)
    in_llvmlite = namespace["frame"]()
    common.STOP["signal"] = None
    try:
        common._on_stop_signal(signal.SIGINT, in_llvmlite)  # no raise inside the callback
        with pytest.raises(KeyboardInterrupt):
            common.check_stop()  # but at the next report
        with pytest.raises(KeyboardInterrupt):
            common._on_stop_signal(signal.SIGINT, sys._getframe())
    finally:
        common.STOP["signal"] = None


def test_the_progress_bars_pace_starts_at_the_first_update(monkeypatch, capsys):
    """A new user's try: the first run's bar read 20/301 [00:31<07:21] while numba compiled before the first
    step; the run ended seconds later. The pace (and the time to go) counts from the first update."""
    import tqdm.std

    from hydromj.cli.common import progress_bar

    clock = [1000.0]
    monkeypatch.setattr(tqdm.std, "time", lambda: clock[0])
    update, close = progress_bar("run", quiet=False)
    clock[0] += 60.0  # compiling, before the run's first progress
    update(20, 300)
    clock[0] += 2.0
    update(40, 300)  # 20 steps in 2 s: 10 a second, 26 s to go
    close()
    shown = capsys.readouterr().err.replace("\r", "\n").splitlines()
    assert any("40/300 [00:02<00:26, 10.00step/s]" in line for line in shown), shown
