"""Ctrl-C that is never lost: a SIGINT handler that remembers the interrupt.

Python turns SIGINT into a ``KeyboardInterrupt`` raised wherever the main thread happens to be.
When that is inside a destructor, a weakref or ctypes callback, or C code that clears pending
errors, the exception is swallowed ("Exception ignored in ...") or replaced, and the command
runs on to exit 0 as if nothing had happened. :func:`interrupt_guard` installs a handler that
records the interrupt before raising it; :func:`check_interrupt` (called before artifacts are
committed) and the guard's exit raise it again if it was swallowed, so an interrupted command
never writes its artifacts and never exits 0 (typer maps ``KeyboardInterrupt`` to exit 130).

A process that inherited SIGINT as ignored (a background job of a non-interactive shell) keeps
ignoring it, as every Unix tool does.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_STATE = {"interrupted": False}


def _on_sigint(signum, frame) -> None:
    _STATE["interrupted"] = True
    raise KeyboardInterrupt


def check_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` if a SIGINT arrived since the guard was entered (even one
    whose exception was swallowed on the way)."""
    if _STATE["interrupted"]:
        raise KeyboardInterrupt


@contextmanager
def interrupt_guard() -> Iterator[None]:
    """Record every SIGINT while the body runs; re-raise a swallowed one at the end."""
    _STATE["interrupted"] = False  # an earlier command's interrupt is not this one's
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous == signal.SIG_IGN:
        yield
        return
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    check_interrupt()
