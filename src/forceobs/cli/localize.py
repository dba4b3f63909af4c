"""``forceobs localize``: where on the arm is the contact and how hard, per sample of a log."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.cli.uncertainty_options import add_uncertainty_options, uncertainty_from_args
from forceobs.errors import InvalidParameter


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give a number or comma-separated numbers"
                                         ) from None
    if not vals:
        raise argparse.ArgumentTypeError(f"{text!r}: give a number or comma-separated numbers")
    return vals


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "localize", help="find the contact point on the arm's surface and its force",
        description="Contact particle filter on the momentum residual of LOG: per sample, "
                    "whether a contact is detected, on which link, where (link and world "
                    "frames), the push force (world axes), its uncertainty and whether it "
                    "cannot be told apart from other surface points. Writes OUT (.npz or .csv).")
    p.add_argument("log", type=Path, help=LOG_HELP)
    add_robot_options(p)
    add_log_options(p)
    p.add_argument("--links", default=None,
                   help="comma-separated candidate links (default: all with collision geometry)")
    p.add_argument("--gain", type=float, default=200.0, help="observer gain K in 1/s (200)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    add_torque_hold_option(p)
    p.add_argument("--detection", choices=("model", "constant"), default="model",
                   help="model: uncertainty-aware thresholds and isolation of forceobs detect "
                        "(default); constant: |r_j| > --threshold on some joint")
    p.add_argument("--threshold", type=_floats, default=[2.0],
                   help="with --detection constant: N m, one value or one per joint (2)")
    p.add_argument("--noise-std", type=_floats, default=None,
                   help="residual noise per joint in N m (default: measured while no contact "
                        "is detected)")
    p.add_argument("--mu", type=float, default=0.5, help="friction cone coefficient (0.5)")
    p.add_argument("--particles", type=int, default=100, help="particles (100)")
    p.add_argument("--spacing", type=float, default=0.005,
                   help="surface sampling in m (0.005)")
    p.add_argument("--seed", type=int, default=0, help="seed of the filter (0)")
    p.add_argument("--record-particles", action="store_true",
                   help="also store the particles per sample (.npz only; for forceobs view)")
    p.add_argument("--contacts", type=int, choices=(1, 2), default=1,
                   help="1: one contact (default); 2: up to two simultaneous contacts "
                        "(docs/two-contacts.md): also writes the second contact's columns "
                        "(link2, point_link2, point_world2, force2, uncertainty2, ambiguous2) "
                        "and n_contacts, single_misfit")
    p.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    add_uncertainty_options(p, payload=False)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from forceobs.friction import load_friction
    from forceobs.io.files import atomic_path
    from forceobs.observers import momentum_residual
    from forceobs.observers.contact.localize import localize

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    if args.record_particles and suffix != ".npz":
        raise InvalidParameter("--record-particles", str(out), "particles go into .npz only")
    if args.record_particles and args.contacts == 2:
        raise InvalidParameter("--record-particles", "--contacts 2", "the two-contact search "
                               "keeps no particles; drop one of the two options")
    if not args.gain > 0:
        raise InvalidParameter("--gain", args.gain, "the observer gain must be > 0 1/s")
    robot = robot_from_args(args)
    unc = uncertainty_from_args(args, robot)
    links = [s.strip() for s in args.links.split(",") if s.strip()] if args.links else None
    if links is not None and not links:
        raise InvalidParameter("--links", args.links, "give link names separated by commas")
    log = read_log(args, args.log, robot)
    friction = load_friction(args.friction, robot)

    def per_joint(name: str, vals: list[float] | None):
        if vals is None:
            return None
        if len(vals) not in (1, robot.nv):
            raise InvalidParameter(name, vals, f"give one value or {robot.nv} (one per joint)")
        return vals[0] if len(vals) == 1 else np.array(vals)

    residual = momentum_residual(robot, log, gain=args.gain, friction=friction,
                                 torque_hold=args.torque_hold)
    if args.contacts == 2:
        return _run_two(args, robot, log, links, residual, friction, per_joint, out, unc)
    res = localize(robot, log, links, residual=residual, gain=args.gain, friction=friction,
                   torque_hold=args.torque_hold, threshold=per_joint("--threshold",
                                                                     args.threshold),
                   noise_std=per_joint("--noise-std", args.noise_std), mu=args.mu,
                   n_particles=args.particles, spacing=args.spacing, seed=args.seed,
                   record_particles=args.record_particles, detection=args.detection,
                   uncertainty=unc, progress=sys.stderr.isatty())
    settings = {"log": str(args.log), "robot": args.robot, "gain": args.gain,
                "friction": None if friction is None else friction.to_dict(),
                "torque_hold": args.torque_hold, **res.settings}
    extra = {}
    if res.body is not None:
        # the rigid body per sample (index into settings["bodies"], -1 none): the links fixed
        # to one joint, which the residual cannot tell apart
        extra["body"] = np.asarray(res.body)
        settings["bodies"] = [list(b) for b in res.bodies]
    write_localization(out, res, settings, robot.dof_names, atomic_path, extra=extra)
    n_det = int(res.detected.sum())
    names = res.link_names()
    found = sorted({n for n, d in zip(names, res.detected, strict=True) if d and n})
    print(f"wrote {out}: {len(res.t)} samples, contact detected in {n_det}"
          + (f", on {', '.join(found)}" if found else "")
          + f", ambiguous in {int(res.ambiguous.sum())}", file=sys.stderr)
    return 0


def _run_two(args: argparse.Namespace, robot, log, links, residual, friction, per_joint,  # noqa: PLR0913
             out: Path, unc) -> int:
    """``--contacts 2``: :func:`~forceobs.observers.contact.multi.localize_two`."""
    from forceobs.io.files import atomic_path
    from forceobs.observers.contact.multi import localize_two

    res = localize_two(robot, log, links, residual=residual, gain=args.gain, friction=friction,
                       torque_hold=args.torque_hold,
                       threshold=per_joint("--threshold", args.threshold),
                       noise_std=per_joint("--noise-std", args.noise_std), mu=args.mu,
                       spacing=args.spacing, seed=args.seed, detection=args.detection,
                       uncertainty=unc, progress=sys.stderr.isatty())
    first = res.contact(0)
    first.detected = res.detected
    second = res.contact(1)
    extra = {"n_contacts": res.n_contacts, "link2": second.link,
             "ambiguous2": second.ambiguous, "point_link2": second.point_link,
             "point_world2": second.point_world, "force2": second.force,
             "uncertainty2": second.uncertainty, "single_misfit": res.single_misfit}
    settings = {"log": str(args.log), "robot": args.robot, "gain": args.gain,
                "friction": None if friction is None else friction.to_dict(),
                "torque_hold": args.torque_hold, **res.settings}
    write_localization(out, first, settings, robot.dof_names, atomic_path, extra=extra)
    found = sorted({n for s in (0, 1) for n in res.link_names(s) if n})
    print(f"wrote {out}: {len(res.t)} samples, contact detected in {int(res.detected.sum())}, "
          f"two contacts in {int((res.n_contacts == 2).sum())}"
          + (f", on {', '.join(found)}" if found else "")
          + f", ambiguous in {int(res.ambiguous.any(axis=1).sum())}", file=sys.stderr)
    return 0


def write_localization(out: Path, res, settings: dict, dof_names: list[str],
                       atomic_path, extra: dict[str, np.ndarray] | None = None) -> None:
    """Write a :class:`~forceobs.observers.contact.localize.Localization` as .npz or .csv
    (``extra``: more per-sample columns, (N,) or (N, 3), after the others)."""
    extra = extra or {}
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            arrays = {"t": res.t, "detected": res.detected, "link": res.link,
                      "links": np.array(res.links, dtype=str), "point_link": res.point_link,
                      "point_world": res.point_world, "force": res.force,
                      "uncertainty": res.uncertainty, "ambiguous": res.ambiguous,
                      "cost": res.cost, "residual": res.residual,
                      "settings": np.array(json.dumps(settings))}
            if res.particles is not None:
                arrays["particles"] = res.particles
            arrays.update(extra)
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        else:
            cols = (["t", "detected", "link", "ambiguous"]
                    + [f"point_link_{a}" for a in "xyz"] + [f"point_world_{a}" for a in "xyz"]
                    + [f"force_{a}" for a in "xyz"] + ["uncertainty", "cost"]
                    + [f"residual_{n}" for n in dof_names])
            data = np.column_stack([res.t, res.detected, res.link, res.ambiguous,
                                    res.point_link, res.point_world, res.force,
                                    res.uncertainty, res.cost, res.residual,
                                    *extra.values()])
            for key, val in extra.items():
                cols += [f"{key}_{a}" for a in "xyz"] if np.ndim(val) == 2 else [key]
            with open(tmp, "w") as fh:
                fh.write("# settings: " + json.dumps({**settings, "links": res.links}) + "\n")
                fh.write(",".join(cols) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.10g")
