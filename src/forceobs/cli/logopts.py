"""The log-reading options every command that reads a joint log shares (one place for all).

``--columns MAP`` (header-less vendor CSVs), ``--topic`` and ``--stamp`` (ROS 2 bags); the log is
read by :func:`forceobs.load_log`, and repeated time stamps it dropped are reported on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

#: Help text of a LOG argument.
LOG_HELP = ("joint log: .npz, .csv (with a header, or header-less with --columns), or a ROS 2 "
            "bag (folder, .db3, .mcap) with sensor_msgs/msg/JointState")


#: Help of every ``--torque-hold`` option (observe, identify, sweep, check).
TORQUE_HOLD_HELP = ("how torque sample k acts: held over [t_k, t_k+1) as controllers apply it "
                    "(zoh, the default) or a measured sample, linear between samples (linear)")

def add_torque_hold_option(p: argparse.ArgumentParser) -> None:
    """``--torque-hold zoh|linear``, the same in every command that reads torques."""
    p.add_argument("--torque-hold", choices=("zoh", "linear"), default="zoh",
                   help=TORQUE_HOLD_HELP)


def add_log_options(p: argparse.ArgumentParser) -> None:
    """Add ``--columns``, ``--topic`` and ``--stamp`` to a sub-command's parser."""
    g = p.add_argument_group("reading the log (docs/logs.md)")
    g.add_argument("--columns", type=Path, default=None, metavar="MAP",
                   help="column map (.toml or .json) for a header-less vendor CSV: which columns "
                        "are t, q, v, tau or current, units, torque gains, joint names")
    g.add_argument("--topic", default=None,
                   help="JointState topic of a ROS 2 bag (needed when it has several)")
    g.add_argument("--stamp", choices=("header", "receive"), default="header",
                   help="time base of a bag: the messages' header.stamp (default) or the "
                        "recorder's receive time")


def read_log(args: argparse.Namespace, path: str | Path, robot: Robot | None = None) -> JointLog:
    """Load ``path`` with the shared options (joints matched to ``robot`` when given)."""
    from forceobs.io.log import load_log

    log = load_log(path, robot, columns=getattr(args, "columns", None),
                   topic=getattr(args, "topic", None), stamp=getattr(args, "stamp", "header"))
    report(log, path)
    if robot is not None:
        check_recorded_robot(log, robot, path)
    return log


def check_recorded_robot(log: JointLog, robot: Robot, path: str | Path) -> None:
    """Warn when the log's settings say it was made with another of the known robots.

    A log without joint names is matched by joint count alone. A warning, not an error: a
    deliberately different model (``panda`` vs ``panda-nohand``) is a study.
    """
    import warnings

    from forceobs.errors import ForceobsWarning
    from forceobs.model.robot import ROBOTS

    made = log.settings.get("robot") if isinstance(log.settings, dict) else None
    if isinstance(made, str) and made in ROBOTS and made != robot.name:
        warnings.warn(f"{path}: recorded with robot {made!r} (its settings), read with "
                      f"{robot.name!r}; pass --robot {made} unless the model is meant to differ",
                      ForceobsWarning, stacklevel=2)


def report(log: JointLog, path: str | Path) -> None:
    """One line on stderr when loading dropped repeated time stamps, a last row cut short or
    ignored joints."""
    n = log.repeats_dropped
    if n:
        m = int(log.source.get("repeats_differing", 0))
        differ = f"; {m} of them with other q, v or tau than the kept sample" if m else ""
        print(f"{path}: dropped {n} of {n + len(log)} samples repeating the time stamp before "
              f"them (first kept{differ})", file=sys.stderr)
    if log.source.get("truncated_rows"):
        print(f"{path}: dropped the last row, cut short (a log stopped mid-write)",
              file=sys.stderr)
    ignored = log.source.get("ignored_joints")
    if ignored:
        print(f"{path}: left out the joints the robot locks: {', '.join(ignored)}",
              file=sys.stderr)
