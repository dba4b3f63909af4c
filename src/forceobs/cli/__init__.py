"""The ``forceobs`` command line.

Each sub-command lives in a module of :mod:`forceobs.cli` that defines
``register(subparsers)``; the parser calls the function stored as ``func`` with the parsed
arguments. User mistakes (:class:`~forceobs.errors.ForceobsError`, bad options) print one line on
stderr and exit with status 2; no traceback and no half-written output.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

from forceobs.errors import ForceobsError, ForceobsWarning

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
)


class UsageError(ForceobsError):
    """A command-line option that cannot be used (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The full ``forceobs`` parser with every registered sub-command."""
    from forceobs import __version__

    parser = _Parser(prog="forceobs", description="Model-based force observers on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"forceobs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"forceobs.cli.{name}").register(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """forceobs' own warnings as one line on stderr; others as Python prints them."""
    if issubclass(category, ForceobsWarning):
        print(f"forceobs: warning: {message}", file=sys.stderr)
    else:
        _python_showwarning(message, category, filename, lineno, file, line)


_python_showwarning = warnings.showwarning


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 user error)."""
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _main(argv)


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
        return int(args.func(args) or 0)
    except ForceobsError as exc:
        print(f"forceobs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("forceobs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
