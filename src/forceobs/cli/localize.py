"""``forceobs localize``: where on the arm is the contact and how hard, per sample of a log."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.observer_options import add_gain_options, free_option, gain_from_args
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.cli.uncertainty_options import add_uncertainty_options, uncertainty_from_args
from forceobs.errors import InvalidParameter
from forceobs.io.files import record_output_file
from forceobs.io.log import log_clock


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
    add_gain_options(p, free_log=True)
    p.add_argument("--n-sigma", type=float, default=4.0,
                   help="noise margin of the model detection in sigmas (4)")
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
    add_overwrite_option(p)
    add_uncertainty_options(p, payload=False)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from forceobs.friction import load_friction
    from forceobs.io.files import atomic_path
    from forceobs.observers import estimate_residual
    from forceobs.observers.contact.localize import localize_contact

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    if args.record_particles and suffix != ".npz":
        raise InvalidParameter("--record-particles", str(out), "particles go into .npz only")
    if args.record_particles and args.contacts == 2:
        raise InvalidParameter("--record-particles", "--contacts 2", "the two-contact search "
                               "keeps no particles; drop one of the two options")
    if not (np.isfinite(args.n_sigma) and args.n_sigma >= 0):
        raise InvalidParameter("--n-sigma", args.n_sigma, "give a number >= 0")
    robot = robot_from_args(args)
    out = claim_file(args, out, robot=robot)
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

    span, free = free_option(args, robot, log, read_log)
    gain, choice = gain_from_args(args, robot, log, friction=friction, free=span,
                                  free_log=free, torque_hold=args.torque_hold)
    args.gain_value = gain
    args.free_log = free
    residual = estimate_residual(robot, log, gain=gain, friction=friction,
                                 torque_hold=args.torque_hold)
    common = {"residual": residual, "gain": gain, "friction": friction, "noise": free,
              "n_sigma": args.n_sigma, "torque_hold": args.torque_hold,
              "threshold": per_joint("--threshold", args.threshold),
              "noise_std": per_joint("--noise-std", args.noise_std), "mu": args.mu,
              "spacing": args.spacing, "seed": args.seed, "detection": args.detection,
              "uncertainty": unc, "progress": sys.stderr.isatty()}
    if args.contacts == 2:
        from forceobs.observers.contact.multi import localize_two_contacts

        res = localize_two_contacts(robot, log, links, **common)
    else:
        res = localize_contact(robot, log, links, n_particles=args.particles,
                               record_particles=args.record_particles, **common)
    settings = {"log": str(args.log), "robot": args.robot, "gain": _jsonable_gain(gain),
                "gain_auto": None if choice is None else choice.to_dict(),
                "free": None if args.free is None else str(args.free),
                "n_sigma": args.n_sigma,
                "friction": None if friction is None else friction.to_dict(),
                "torque_hold": args.torque_hold, **res.settings}
    if res.body is not None:
        settings["bodies"] = [list(b) for b in res.bodies]
    write_localization(out, res, settings, robot.dof_names, atomic_path,
                       extra=dict(log_clock(log, res.t)))
    record_output_file(out, "localize")
    if res.n_slots > 1:
        found = sorted({n for s in range(res.n_slots) for n in res.link_names(s) if n})
        assert res.n_contacts is not None
        print(f"wrote {out}: {len(res.t)} samples, contact detected in "
              f"{int(res.detected.sum())}, two contacts in {int((res.n_contacts == 2).sum())}"
              + (f", on {', '.join(found)}" if found else "")
              + f", ambiguous in {int(res.ambiguous.any(axis=1).sum())}", file=sys.stderr)
        return 0
    bare = res.settings.get("links_without_geometry") or []
    if bare:
        print(f"warning: {len(bare)} moving link(s) have no collision geometry and are never "
              f"candidates: {', '.join(bare)} (give their meshes with --package-dir); an event "
              "the isolation allows on one of them nearer the base is flagged ambiguous",
              file=sys.stderr)
    n_det = int(res.detected.sum())
    names = res.link_names()
    found = sorted({n for n, d in zip(names, res.detected, strict=True) if d and n})
    print_events(robot, log, res)
    print(f"wrote {out}: {len(res.t)} samples, contact detected in {n_det}"
          + (f", on {', '.join(found)}" if found else "")
          + f", ambiguous in {int(res.ambiguous.sum())}", file=sys.stderr)
    return 0


def print_events(robot, log, res) -> None:
    """The event table on stdout, against the log's simulated pushes when it has them."""
    from forceobs.cli.contact_table import event_table
    from forceobs.sim.pushes import push_truth

    bodies = {name: tuple(b) for b in res.bodies for name in b}
    for line in event_table(res, push_truth(robot, log), bodies):
        print(line)


def _jsonable_gain(gain) -> float | list[float]:
    return gain.tolist() if isinstance(gain, np.ndarray) and gain.ndim else float(gain)


def write_localization(out: Path, res, settings: dict, dof_names: list[str],
                       atomic_path, extra: dict[str, np.ndarray] | None = None) -> None:
    """Write a :class:`~forceobs.observers.contact.localize.Localization` as .npz or .csv:
    the first contact's columns, then ``extra`` (more per-sample columns, (N,) or (N, 3)), then
    the rigid body, or with a contacts axis each further slot's columns (suffixed ``2``) with
    ``n_contacts`` and ``single_misfit``."""
    extra = dict(extra or {})
    if res.n_slots > 1:
        second = res.contact(1)
        extra.update({"n_contacts": res.n_contacts, "link2": second.link,
                      "ambiguous2": second.ambiguous, "point_link2": second.point_link,
                      "point_world2": second.point_world, "force2": second.force,
                      "uncertainty2": second.uncertainty, "single_misfit": res.single_misfit})
        detected = res.detected
        res = res.contact(0)
        res.detected = detected
    elif res.body is not None:
        # the rigid body per sample (index into settings["bodies"], -1 none): the links fixed
        # to one joint, which the residual cannot tell apart
        extra["body"] = np.asarray(res.body)
    fu = getattr(res, "force_uncertainty", None)
    fu = None if fu is None or np.ndim(fu) != 1 else fu
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            arrays = {"t": res.t, "detected": res.detected, "link": res.link,
                      "links": np.array(res.links, dtype=str), "point_link": res.point_link,
                      "point_world": res.point_world, "force": res.force,
                      "uncertainty": res.uncertainty, "ambiguous": res.ambiguous,
                      "cost": res.cost, "residual": res.residual,
                      "settings": np.array(json.dumps(settings))}
            if fu is not None:
                arrays["force_uncertainty"] = fu
            if res.particles is not None:
                arrays["particles"] = res.particles
            arrays.update(extra)
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        else:
            cols = (["t", "detected", "link", "ambiguous"]
                    + [f"point_link_{a}" for a in "xyz"] + [f"point_world_{a}" for a in "xyz"]
                    + [f"force_{a}" for a in "xyz"] + ["uncertainty", "cost"]
                    + ([] if fu is None else ["force_uncertainty"])
                    + [f"residual_{n}" for n in dof_names])
            data = np.column_stack([res.t, res.detected, res.link, res.ambiguous,
                                    res.point_link, res.point_world, res.force,
                                    res.uncertainty, res.cost,
                                    *([] if fu is None else [fu]), res.residual,
                                    *extra.values()])
            for key, val in extra.items():
                cols += [f"{key}_{a}" for a in "xyz"] if np.ndim(val) == 2 else [key]
            with open(tmp, "w") as fh:
                fh.write("# settings: " + json.dumps({**settings, "links": res.links}) + "\n")
                fh.write(",".join(cols) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.10g")
