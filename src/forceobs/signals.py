"""SIGTERM and SIGHUP handled like Ctrl-C: a :class:`Stopped` exception that unwinds the stack.

``kill`` or a closed terminal then runs every ``finally`` (temporary files removed, child
processes stopped) and the CLI exits with status 128 + the signal number. Standard library only.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived (``kill``, the terminal closed): stop like Ctrl-C.

    Attributes:
        signum: The signal number.
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


#: Signals that end a command the way Ctrl-C does.
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))

#: Signals that arrived since the handlers were installed (a library may swallow the exception
#: raised for one, e.g. an ``except BaseException`` around an optional import).
_received: list[int] = []


def _raise_stopped(signum: int, frame: object) -> None:
    _received.append(signum)
    raise Stopped(signum)


def check_stopped() -> None:
    """Raise :class:`Stopped` if a stop signal arrived in the block and was swallowed."""
    if _received:
        raise Stopped(_received[0])


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, every SIGTERM and SIGHUP raises :class:`Stopped` (a KeyboardInterrupt).

    Each signal raises, the second as the first (nothing is latched). The previous handlers come
    back at the end. Outside the main thread (where Python cannot install handlers) it does
    nothing. Nested blocks keep the outer block's record of signals received.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = signal.getsignal(STOP_SIGNALS[0]) is _raise_stopped if STOP_SIGNALS else False
    old = {s: signal.signal(s, _raise_stopped) for s in STOP_SIGNALS}
    if not outer:
        _received.clear()
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if not outer:
            _received.clear()


#: Set while a pool worker runs a task: a stop signal then unwinds it (its ``finally`` blocks
#: remove its temporary files); between tasks the worker exits at once.
_in_task: list[bool] = []


def _worker_stop(signum: int, frame: object) -> None:
    import os

    if _in_task:
        raise Stopped(signum)
    os._exit(128 + signum)


def worker_signals() -> None:
    """In a forked pool worker: die with the parent, stop on SIGTERM/SIGHUP, ignore Ctrl-C.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGTERM)``, so a worker never outlives the process that
    forked it (even after a SIGKILL of that one). Ctrl-C reaches the whole process group; the
    parent, not the worker, decides to stop. Call it first in the pool's initializer.
    """
    import os
    import sys

    parent = os.getppid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in STOP_SIGNALS:
        signal.signal(s, _worker_stop)
    _received.clear()
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)     # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent:                               # the parent died before prctl
        os._exit(128 + int(signal.SIGTERM))


def run_as_task(func, *args):
    """Call ``func(*args)`` in a pool worker; a stop signal unwinds it, then the worker exits
    (status 128 + signal) instead of reporting the interruption as the task's result."""
    import os

    _in_task.append(True)
    try:
        return func(*args)
    except Stopped as stop:
        os._exit(128 + stop.signum)
    finally:
        _in_task.clear()
