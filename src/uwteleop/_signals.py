"""SIGINT and SIGTERM as the command line handles them: an exception in the main thread
(KeyboardInterrupt, :class:`uwteleop.errors.Interrupted`), except inside :func:`deferred`, where the
signal waits until the block ends.

Why: a file and its manifest entry are written as one step (:mod:`uwteleop.io.files`); a signal that
lands between making the temporary file and the ``try`` that removes it, or between the rename and the
bookkeeping, left a ``.tmp`` or a file the manifest does not list.  Masking the signal
(``pthread_sigmask``) does not help: a process-directed signal goes to any other thread that does not
block it, and Python then runs the handler in the main thread at once.  So the handler itself defers.
"""

from __future__ import annotations

import contextlib
import signal

__all__ = ["handler", "deferred"]

_STATE = {"depth": 0, "pending": None}


def _exception(signum: int) -> BaseException:
    from .errors import Interrupted

    return KeyboardInterrupt() if signum == signal.SIGINT else Interrupted(signum)


def handler(signum, frame):
    """The command's handler of SIGINT and SIGTERM: raise now, or after the :func:`deferred` block."""
    if _STATE["depth"] > 0:
        if _STATE["pending"] is None:
            _STATE["pending"] = int(signum)
        return
    raise _exception(signum)


@contextlib.contextmanager
def deferred():
    """A block no SIGINT/SIGTERM (with :func:`handler` installed) interrupts: one that arrives is
    raised when the block ends.  Nested blocks end with the outermost."""
    _STATE["depth"] += 1
    try:
        yield
    finally:
        _STATE["depth"] -= 1
        if _STATE["depth"] == 0 and _STATE["pending"] is not None:
            signum, _STATE["pending"] = _STATE["pending"], None
            raise _exception(signum)
