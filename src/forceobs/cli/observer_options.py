"""The observer options that ``forceobs observe``, ``detect`` and ``localize`` share: one gain
default, ``--gain auto`` with its ``--bandwidth``, and the contact-free stretch ``--free``.
``auto`` is not the default: it needs a contact-free stretch (docs/observer.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

#: The observer gain of observe, detect and localize, 1/s.
DEFAULT_GAIN = "1000"

GAIN_HELP = (f"observer gain K in 1/s, one or one per joint ({DEFAULT_GAIN}); 'auto' picks it "
             "per joint from the noise on a contact-free stretch (see --free)")


def add_gain_options(p: argparse.ArgumentParser, *, free_log: bool) -> None:
    """``--gain``, ``--bandwidth`` and ``--free`` (with ``free_log`` also a contact-free log
    file, on which the noise of the thresholds is measured)."""
    p.add_argument("--gain", default=DEFAULT_GAIN, metavar="K|K1,..,Kn|auto", help=GAIN_HELP)
    p.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                   help="force bandwidth asked of --gain auto, Hz (10)")
    extra = (" or a contact-free LOG of the same robot; the thresholds' noise is measured "
             "there (default: on LOG itself, robust to contact)") if free_log else ""
    p.add_argument("--free", default=None, metavar="START:END" + ("|LOG" if free_log else ""),
                   help="contact-free stretch for --gain auto, in s from the log's first "
                        "sample (the first 3 s)" + extra)


def free_option(args: argparse.Namespace, robot: Robot, log: JointLog, read_log
                ) -> tuple[tuple[float, float] | None, JointLog | None]:
    """``--free`` as a stretch ``(t0, t1)`` of LOG or a separate log, and the contact-free log
    the thresholds' noise is measured on (the stretch's samples, the file, or ``None``)."""
    from forceobs.observers.gain import stretch_indices

    text = args.free
    if text is None:
        return None, None
    path = Path(str(text))
    if path.exists() or ":" not in str(text):
        return None, read_log(args, path, robot)
    span = parse_span(text, "--free")
    sl = stretch_indices(log, span)
    return span, log.slice(sl.start, sl.stop)


def gain_from_args(args: argparse.Namespace, robot: Robot, log: JointLog, *, friction: Any,
                   free: tuple[float, float] | None, free_log: JointLog | None = None,
                   frame: str | None = None, torque_hold: str = "zoh"
                   ) -> tuple[float | np.ndarray, Any]:
    """The gain of ``--gain`` (``auto``: chosen on the stretch, or on ``free_log``), and the
    :class:`~forceobs.observers.gain.GainChoice` (``None`` for a given gain)."""
    import sys

    from forceobs.observers.gain import DEFAULT_BANDWIDTH, choose_gain

    if args.bandwidth is not None and args.gain != "auto":
        raise InvalidParameter("--bandwidth", args.bandwidth, "is used with --gain auto only")
    if args.gain != "auto":
        return gain_option(args.gain, robot.nv), None
    bandwidth = DEFAULT_BANDWIDTH if args.bandwidth is None else args.bandwidth
    on, span = (log, free) if free_log is None or free is not None else (free_log, None)
    choice = choose_gain(robot, on, bandwidth=bandwidth, free=span, friction=friction,
                         frame=frame, torque_hold=torque_hold)
    print(choice.summary(), file=sys.stderr)
    return choice.gain, choice


def parse_span(text: str | None, option: str) -> tuple[float, float] | None:
    """``START:END`` in s as two floats (``None`` stays ``None``)."""
    if text is None:
        return None
    parts = str(text).split(":")
    try:
        t0, t1 = (float(x) for x in parts)
    except ValueError:
        raise InvalidParameter(option, text, "give START:END in seconds, e.g. 0:3") from None
    if not t0 < t1:
        raise InvalidParameter(option, text, "START must be before END")
    return t0, t1


def gain_option(text: str, nv: int) -> float | np.ndarray:
    """``--gain``: one number or one per joint (comma separated), in 1/s."""
    from forceobs.observers.momentum import gains_vector

    try:
        values = [float(x) for x in str(text).split(",")]
    except ValueError:
        raise InvalidParameter("--gain", text, f"give K in 1/s, {nv} comma-separated values, "
                                               "or auto") from None
    if len(values) == 1:
        gains_vector(values[0], nv)  # validates
        return values[0]
    return gains_vector(np.array(values), nv)
