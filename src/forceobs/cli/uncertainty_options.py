"""The model-uncertainty options that ``forceobs detect`` and ``forceobs localize`` share: the
half-widths of the bands the thresholds (and the localizer's flag) allow for."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    from forceobs.model.robot import Robot
    from forceobs.observers.contact.detect import Uncertainty


def percent(name: str, value: float) -> float:
    """A band given in % as a fraction, checked."""
    if not (np.isfinite(value) and 0 <= value <= 1000):
        raise InvalidParameter(name, value, "give a band in % between 0 and 1000")
    return value / 100.0


def add_uncertainty_options(p: argparse.ArgumentParser, *, payload: bool = True) -> None:
    """The group ``model uncertainty``: friction, inertia, rotor, offset bands, identified
    intervals, stiction (and the payload's, with ``payload``)."""
    g = p.add_argument_group("model uncertainty (half-widths of the bands)")
    g.add_argument("--coulomb", type=float, default=10.0, help="Coulomb friction band in %% (10)")
    g.add_argument("--viscous", type=float, default=10.0, help="viscous friction band in %% (10)")
    g.add_argument("--mass", type=float, default=5.0,
                   help="each link's inertia (mass, first moment, rotational) band in %% (5)")
    g.add_argument("--rotor", type=float, default=10.0,
                   help="rotor inertia (model armature) band in %% (10)")
    if payload:
        g.add_argument("--payload", type=float, default=0.0,
                       help="payload band in %% of the payload frame's inertia, or of a "
                            "--payload-mass point mass at the tool frame the model may miss (0)")
        g.add_argument("--payload-mass", type=float, default=1.0,
                       help="point payload in kg for robots without a payload frame (1)")
    g.add_argument("--offset", type=float, default=0.0,
                   help="friction offset F0 band in N m (0)")
    g.add_argument("--intervals", type=Path, default=None,
                   help="friction JSON from `forceobs identify`: its 95 %% intervals replace "
                        "--coulomb/--viscous/--offset")
    g.add_argument("--no-stiction", action="store_true",
                   help="do not let a joint at rest hold any friction up to Fc")
    g.add_argument("--still-velocity", type=float, default=0.01,
                   help="speed in rad/s under which a joint counts as at rest (0.01)")


def uncertainty_from_args(args: argparse.Namespace, robot: Robot) -> Uncertainty:
    """The :class:`~forceobs.observers.contact.detect.Uncertainty` of the options, checked."""
    from forceobs.observers.contact import Uncertainty

    if not (np.isfinite(args.still_velocity) and args.still_velocity >= 0):
        raise InvalidParameter("--still-velocity", args.still_velocity, "give a speed >= 0 rad/s")
    if not (np.isfinite(args.offset) and args.offset >= 0):
        raise InvalidParameter("--offset", args.offset, "give a band >= 0 N m")
    mass, armature = percent("--mass", args.mass), percent("--rotor", args.rotor)
    common = {"stiction": not args.no_stiction, "still_velocity": args.still_velocity,
              "payload": percent("--payload", getattr(args, "payload", 0.0))}
    if args.intervals is not None:
        return Uncertainty.from_intervals(args.intervals, robot, mass=mass, armature=armature,
                                          **common)
    return Uncertainty(coulomb=percent("--coulomb", args.coulomb),
                       viscous=percent("--viscous", args.viscous), mass=mass,
                       armature=armature, offset=args.offset, **common)
