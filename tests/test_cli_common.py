"""hydromj.cli.common: the command lines' shared pieces (the compile ticker here; the argument types are
exercised through every command line's bad-input tests)."""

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


def test_the_compile_ticker_says_it_is_alive_until_stopped():
    stream = _Stream()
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
