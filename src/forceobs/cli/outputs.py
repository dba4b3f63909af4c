"""The output options every command that writes files shares: ``--overwrite`` and the inputs an
output must not be (one place for all; the rules are in :mod:`forceobs.io.files`).

The option is ``--overwrite``, not ``--force``: ``--force`` is a force in N in simulate, sweep
and the demos."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

#: Help of every ``--overwrite`` option.
OVERWRITE_HELP = ("replace an existing output file that forceobs did not write or that was changed "
              "since (an input is never replaced)")

#: Options (argparse destinations) that name input files, with how messages call them.
INPUT_OPTIONS = {"log": "LOG", "columns": "--columns", "friction": "--friction",
                 "robot": "--robot", "estimate": "--estimate", "localize": "--localize",
                 "free": "--free", "intervals": "--intervals", "spec": "SPEC",
                 "trajectory": "--trajectory", "table": "--table", "pushes": "--pushes"}


def add_overwrite_option(p: argparse.ArgumentParser) -> None:
    """``--overwrite``: replace an existing output file that is not ours."""
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)


def inputs_of(args: argparse.Namespace, robot: Robot | None = None) -> list[tuple[str, Path]]:
    """The input files a command was given: ``(option, path)`` of each that exists, with the
    robot's description and URDF once it is loaded."""
    found: list[tuple[str, Path]] = []
    for dest, option in INPUT_OPTIONS.items():
        value = getattr(args, dest, None)
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, (str, Path)) and str(v):
                p = Path(v).expanduser()
                if p.is_file():
                    found.append((option, p))
    if robot is not None:
        desc = getattr(robot, "description", None)
        if desc is not None and getattr(desc, "path", None) is not None:
            found.append(("--robot (description)", Path(desc.path)))
        urdf = getattr(robot, "urdf_path", None)
        if urdf is not None:
            found.append(("--robot (URDF)", Path(urdf)))
    return found


def claim_file(args: argparse.Namespace, path: str | Path, *, what: str = "--out",
               robot: Robot | None = None, extra: tuple = ()) -> Path:
    """:func:`forceobs.io.files.check_output_file` with the command's inputs and ``--overwrite``;
    returns the resolved path to write."""
    from forceobs.io.files import check_output_file

    return check_output_file(path, what=what, inputs=[*inputs_of(args, robot), *extra],
                             force=bool(getattr(args, "overwrite", False)))
