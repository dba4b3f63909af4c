"""The ``forceobs`` command line: the parser and ``main``.

Each sub-command lives in a module of :mod:`forceobs.cli` that defines
``register(subparsers)``; the parser calls the function stored as ``func`` with the parsed
arguments. User mistakes (:class:`~forceobs.errors.ForceobsError`, bad options) print one line on
stderr and exit with status 2; no traceback and no half-written output.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

from forceobs.errors import ForceobsError, ForceobsWarning
from forceobs.signals import Stopped, check_stopped, stop_on_signals

#: Modules of forceobs.cli, one per sub-command (or group), in help order.
COMMAND_MODULES: tuple[str, ...] = (
    "sweep",
    "campaign",
    "observe",
    "check",
    "detect",
    "localize",
    "simulate",
    "identify",
    "excite",
    "view",
    "pair",
    "flange",
    "stewart",
    "robot",
    "live",
)


class UsageError(ForceobsError):
    """A command-line option that cannot be used (exit status 2)."""


class _Formatter(argparse.HelpFormatter):
    """Wraps descriptions as usual; an ``examples:`` block keeps its lines."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("examples:\n"):
            return "\n".join(indent + line for line in text.splitlines())
        return super()._fill_text(text, width, indent)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The full ``forceobs`` parser with every registered sub-command."""
    from forceobs.version import __version__

    parser = _Parser(prog="forceobs", description="Model-based force observers on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"forceobs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"forceobs.cli.{name}").register(sub)
    from forceobs.cli.examples import epilog

    for name, command in sub.choices.items():
        if command.epilog is None and epilog(name) is not None:
            command.epilog = epilog(name)
            command.formatter_class = _Formatter
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """forceobs' own warnings as one line on stderr; others as Python prints them."""
    if issubclass(category, ForceobsWarning):
        print(f"forceobs: warning: {message}", file=sys.stderr)
    else:
        _python_showwarning(message, category, filename, lineno, file, line)


_python_showwarning = warnings.showwarning


#: Environment variables by which a user sets the BLAS threads; the CLI leaves them alone.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


def blas_threads_limited() -> contextlib.AbstractContextManager:
    """One BLAS thread for the command (small matrices: docs/observer.md) unless the environment
    sets the threads; only the command's process (``import forceobs`` changes nothing)."""
    import os

    if any(v in os.environ for v in BLAS_THREAD_VARS):
        return contextlib.nullcontext()
    import numpy  # noqa: F401  (loaded first: the limit applies to the libraries in memory)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 user error, 130 Ctrl-C, 128 + the signal
    number for SIGTERM/SIGHUP)."""
    # first, before the commands' heavy imports: a kill or a closed terminal stops like Ctrl-C
    with warnings.catch_warnings(), stop_on_signals(), blas_threads_limited():
        warnings.showwarning = _show_warning
        hook = sys.unraisablehook
        sys.unraisablehook = functools.partial(_quiet_disk_full, hook)
        try:
            return _main(argv)
        finally:
            sys.unraisablehook = hook


def _quiet_disk_full(previous, unraisable) -> None:
    """A writer left open by a failed write (numpy.savez's ZipFile) that fails to close on a
    full disk again: the error was reported in one line already; anything else as Python does."""
    from forceobs.io.files import DISK_FULL

    exc = unraisable.exc_value
    if isinstance(exc, OSError) and exc.errno in DISK_FULL:
        return
    previous(unraisable)


def _main(argv: Sequence[str] | None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            if args.command is None and argv is not None and len(argv) == 0:
                parser.print_help()
                return 0
            parser.print_help(sys.stderr)
            return 2
        status = int(args.func(args) or 0)
        check_stopped()                     # a stop signal some library swallowed
        return status
    except ForceobsError as exc:
        print(f"forceobs: error: {exc}", file=sys.stderr)
        return 2
    except RecursionError:                  # a file nested deeper than any reader recurses
        print("forceobs: error: an input file is nested too deeply to read (JSON/TOML "
              "thousands of levels deep); give a flat file", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `forceobs robot ur10e | head`: the reader left; no traceback
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:                  # a full disk met outside forceobs' own writers
        from forceobs.io.files import DISK_FULL

        if exc.errno not in DISK_FULL:
            raise
        where = f": {exc.filename}" if exc.filename else ""
        print(f"forceobs: error: {exc.strerror or exc}{where}; free space or write elsewhere "
              "(nothing was written)", file=sys.stderr)
        return 2
    except Stopped as stop:
        print(f"forceobs: stopped ({stop})", file=sys.stderr)
        return 128 + stop.signum
    except KeyboardInterrupt:
        print("forceobs: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        # a stop or Ctrl-C that Python wrapped on its way up (raised while a class body was
        # created during an import: "Error calling __set_name__"): still a stop
        cause = _interrupt_in(exc)
        if cause is None:
            raise
        if isinstance(cause, Stopped):
            print(f"forceobs: stopped ({cause})", file=sys.stderr)
            return 128 + cause.signum
        print("forceobs: interrupted", file=sys.stderr)
        return 130


def _interrupt_in(exc: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (or :class:`Stopped`) an exception was raised from, if any."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None
