"""A pool of forked worker processes that never outlive the command that forked them.

Workers die with their parent (``PR_SET_PDEATHSIG`` on Linux), stop on SIGTERM/SIGHUP after their
``finally`` blocks ran, and leave Ctrl-C to the parent. When the block ends with an exception
(an error, Ctrl-C, ``kill``) the pending tasks are cancelled and the workers terminated, instead of
waiting for the running tasks to finish.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from forceobs.signals import run_as_task, worker_signals


def fork_available() -> bool:
    """Whether this platform can fork workers (they inherit everything imported)."""
    return "fork" in mp.get_all_start_methods()


def _start(initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    worker_signals()
    if initializer is not None:
        initializer(*initargs)


class ForkedPool:
    """What :func:`forked_pool` yields: ``submit(func, *args)`` returns a Future."""

    def __init__(self, executor: ProcessPoolExecutor) -> None:
        self.executor = executor

    def submit(self, func: Callable[..., Any], *args: Any) -> Future:
        return self.executor.submit(run_as_task, func, *args)


@contextlib.contextmanager
def forked_pool(workers: int, initializer: Callable[..., Any] | None = None,
                initargs: tuple = ()) -> Iterator[ForkedPool]:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` forked processes.

    Args:
        workers: Number of processes.
        initializer: Called in each worker after its signals are set up.
        initargs: Its arguments.
    """
    ctx = mp.get_context("fork") if fork_available() else None
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                   initializer=_start, initargs=(initializer, initargs))
    try:
        yield ForkedPool(executor)
    except BaseException:
        terminate(executor)
        raise
    executor.shutdown(wait=True)


def terminate(executor: ProcessPoolExecutor, timeout: float = 5.0) -> None:
    """Cancel the pending tasks and stop the workers (SIGTERM, then SIGKILL after ``timeout``)."""
    procs = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout)
            if p.is_alive():
                p.kill()
                p.join()
