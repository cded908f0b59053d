"""Termination signals held back while output files are being written.

SIGTERM (what ``timeout`` and batch schedulers send) and SIGINT (Ctrl-C) arriving while
:class:`fe2dem.io.Output` writes a step are recorded and re-delivered, with the handler
that was in place before, as soon as the files are closed again. A run stopped this way
therefore ends between two written steps, never inside one, and every step written
stays readable. SIGKILL cannot be held back: it can only hit the (millisecond) write
itself, see :mod:`fe2dem.io`.
"""

from __future__ import annotations

import contextlib
import signal
import threading

DEFERRED = (signal.SIGTERM, signal.SIGINT)


@contextlib.contextmanager
def deferred_signals(signums=DEFERRED):
    """Hold back ``signums`` for the duration of the block, then deliver them.

    Only the main thread can install Python signal handlers: elsewhere the block runs
    unprotected. Signals whose current handler was installed from C (not visible to
    Python) are left alone.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = {}
    for s in signums:
        if signal.getsignal(s) is not None:
            previous[s] = signal.signal(s, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for s in dict.fromkeys(received):
            signal.raise_signal(s)
