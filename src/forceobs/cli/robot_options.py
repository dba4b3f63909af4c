"""The robot options every command shares: ``--robot``, ``--package-dir``, ``--armature``.

One place loads the robot for the CLI (:func:`robot_from_args`), so every command accepts the
same names, description files (``my_arm.toml``) and URDF paths.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

ROBOT_HELP = ("robot name (ulna7, ur10e, panda-nohand, panda, kinova, ...: docs/robots.md), robot "
              "description file (.toml, see docs/robots.md) or URDF path")


def add_robot_options(p: argparse.ArgumentParser, *, required: bool = True,
                      default: str | None = None, help_suffix: str = "") -> None:
    """Add ``--robot``, ``--package-dir`` and ``--armature`` to a sub-command's parser."""
    p.add_argument("--robot", required=required and default is None, default=default,
                   help=ROBOT_HELP + help_suffix)
    p.add_argument("--package-dir", action="append", default=None, type=Path, metavar="DIR",
                   help="folder holding the URDF's package:// meshes (repeatable); without it "
                        "a URDF whose meshes are missing still loads for dynamics")
    p.add_argument("--lock", action="append", default=None, metavar="JOINT=VALUE",
                   help="hold a joint at a value (rad or m) and remove it from the model, e.g. "
                        "a gripper (repeatable or comma-separated)")
    p.add_argument("--armature", default=None, metavar="VALUES",
                   help="rotor inertias in kg m^2 added to the model: one per joint "
                        "(0,3.74,0,...) or joint=value pairs (shoulder_lift_joint=3.74)")


def parse_armature(text: str | None) -> dict[str, float] | list[float] | None:
    """``"a,b,c"`` (one per DoF) or ``"joint=value,..."`` -> list or mapping."""
    if text is None:
        return None
    items = [x.strip() for x in str(text).split(",") if x.strip()]
    if not items:
        raise InvalidParameter("--armature", text, "give one value per joint or joint=value")
    try:
        if all("=" in x for x in items):
            pairs = [x.split("=", 1) for x in items]
            return {k.strip(): float(v) for k, v in pairs}
        if any("=" in x for x in items):
            raise ValueError("mixed")
        return [float(x) for x in items]
    except ValueError:
        raise InvalidParameter("--armature", text, "use numbers in kg m^2: 0,3.74,0 or "
                               "shoulder_lift_joint=3.74 (not both forms)") from None


def parse_joint_values(text: str | list[str] | None, option: str) -> dict[str, float] | None:
    """``"a=1,b=2"`` (or a list of such strings) -> ``{"a": 1.0, "b": 2.0}``."""
    if text is None:
        return None
    items = [x.strip() for t in ([text] if isinstance(text, str) else text)
             for x in str(t).split(",") if x.strip()]
    out: dict[str, float] = {}
    for item in items:
        name, sep, val = item.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            out[name.strip()] = float(val)
        except ValueError:
            raise InvalidParameter(option, item, "use JOINT=VALUE (rad or m), e.g. "
                                   "finger_joint=0") from None
    return out


def robot_from_args(args: argparse.Namespace, name: str | None = None) -> Robot:
    """Load the robot named by ``--robot`` (or ``name``) with ``--package-dir``, ``--lock`` and
    ``--armature``."""
    from forceobs.model.robot import load_robot

    target = name if name is not None else args.robot
    robot = load_robot(str(target), package_dirs=getattr(args, "package_dir", None),
                       armature=parse_armature(getattr(args, "armature", None)),
                       extra_locked=parse_joint_values(getattr(args, "lock", None), "--lock"))
    note = description_note(str(target), robot)
    if note:
        print(f"forceobs: {note}", file=sys.stderr)
    return robot


def description_note(target: str, robot: Robot) -> str | None:
    """For a URDF path, one line saying which description the robot was loaded with (a shipped
    one, or none: the URDF alone); ``None`` for a name or a named description file."""
    if Path(target).suffix.lower() not in (".urdf", ".xml"):
        return None
    desc = robot.description
    if desc is None or desc.path is None:
        return (f"robot {target}: the URDF alone, no description (name a description with "
                "--robot FILE.toml to add rotor inertias, friction, identified inertias)")
    return f"robot {target}: with the shipped description {robot.name!r} ({desc.path})"


def robot_reference(args: argparse.Namespace, robot: Robot) -> str:
    """What to write into output settings so that a later command loads the same robot."""
    desc = robot.description
    if desc is not None and desc.path is not None:
        from forceobs.model.robot import ROBOTS

        return robot.name if ROBOTS.get(robot.name) is desc else str(desc.path)
    return str(args.robot)
