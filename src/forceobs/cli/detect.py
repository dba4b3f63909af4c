"""``forceobs detect``: is something touching the arm, when, and which link (docs/detection.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.observe import check_euler_gain
from forceobs.cli.observer_options import add_gain_options, free_option, gain_from_args
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args, robot_reference
from forceobs.cli.uncertainty_options import add_uncertainty_options, uncertainty_from_args
from forceobs.errors import InvalidParameter
from forceobs.io.files import record_output_file
from forceobs.io.log import log_clock


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "detect", help="detect and isolate contacts with model-uncertainty thresholds",
        description="Momentum residual over LOG, per-joint bounds along the motion from the "
                    "model's uncertainty (friction, stiction, link and rotor inertias) plus the "
                    "noise, alarms where the residual leaves them, and the touched link. Writes "
                    "t, detected, onset, link, confidence (and residual, bound) per sample.")
    p.add_argument("log", type=Path, help=LOG_HELP)
    add_robot_options(p)
    add_log_options(p)
    p.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    add_overwrite_option(p)
    add_gain_options(p, free_log=True)
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset the observer compensates ('robot', 'none')")
    add_torque_hold_option(p)
    p.add_argument("--method", choices=("exact", "euler"), default="exact",
                   help="discretisation: exact first-order filter (stable for any gain) or the "
                        "thesis' forward Euler (diverges for gain x step > 2)")
    add_uncertainty_options(p)
    n = p.add_argument_group("noise and alarms")
    n.add_argument("--n-sigma", type=float, default=4.0, help="noise margin in sigmas (4)")
    n.add_argument("--min-samples", type=int, default=2,
                   help="consecutive samples outside the bounds for an alarm (2)")
    n.add_argument("--merge", type=float, default=0.2,
                   help="alarms closer than this many s are one event (0.2)")
    p.add_argument("--plot", type=Path, default=None,
                   help="PNG of the residual and its bounds against time")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from forceobs.io.files import atomic_path
    from forceobs.observers.contact import detect_contact, score
    from forceobs.plotting import plots_available

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    if args.plot is not None:
        if args.plot.suffix.lower() != ".png":
            raise InvalidParameter("--plot", str(args.plot), "use a .png file name")
        if not plots_available():
            raise InvalidParameter("--plot", str(args.plot),
                                   "needs matplotlib: pip install 'forceobs[plots]'")
    if not (np.isfinite(args.n_sigma) and args.n_sigma >= 0):
        raise InvalidParameter("--n-sigma", args.n_sigma, "give a number >= 0")
    if args.min_samples < 1:
        raise InvalidParameter("--min-samples", args.min_samples, "give an integer >= 1")
    if not (np.isfinite(args.merge) and args.merge >= 0):
        raise InvalidParameter("--merge", args.merge, "give a time >= 0 s")
    robot = robot_from_args(args)
    out = claim_file(args, out, robot=robot)
    plot = None if args.plot is None else claim_file(args, args.plot, what="--plot", robot=robot)
    if plot is not None and plot == out:
        raise InvalidParameter("--plot", str(args.plot), "is the --out file; give another name")
    if not (np.isfinite(args.payload_mass) and args.payload_mass > 0):
        raise InvalidParameter("--payload-mass", args.payload_mass, "give a mass > 0 kg")
    unc = uncertainty_from_args(args, robot)
    log = read_log(args, args.log, robot)
    span, free = free_option(args, robot, log, read_log)
    gain, choice = gain_from_args(args, robot, log, friction=args.friction, free=span,
                                  free_log=free, torque_hold=args.torque_hold)
    check_euler_gain(float(np.max(gain)), float(np.max(log.dt)), args.method)
    run = detect_contact(robot, log, gain=gain, friction=args.friction, method=args.method,
                         torque_hold=args.torque_hold, uncertainty=unc, noise=free,
                         n_sigma=args.n_sigma, payload_mass=args.payload_mass,
                         min_samples=args.min_samples, merge=args.merge)
    residual, th, det, iso = run.residual, run.thresholds, run.detection, run.isolation
    onset = np.zeros(len(log), bool)
    onset[det.onset] = True
    settings = {"log": str(args.log), "robot": robot_reference(args, robot),
                "free": None if free is None else str(args.free),
                "gain_auto": None if choice is None else choice.to_dict(),
                "min_samples": args.min_samples, "merge": args.merge, "link_names": iso.names,
                **th.settings}
    truth = score(det, log.contact) if log.contact is not None else None
    if truth is not None:
        settings["score"] = truth.to_dict()

    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            with open(tmp, "wb") as fh:
                arrays: dict[str, Any] = {
                    "t": log.t, **log_clock(log, log.t), "detected": det.detected,
                    "onset": onset, "link": iso.link, "confidence": iso.confidence,
                    "residual": residual, "bound": th.bound,
                    "settings": np.array(json.dumps(settings))}
                np.savez(fh, **arrays)
        else:
            clock = log_clock(log, log.t)
            cols = (["t", *clock, "detected", "onset", "link", "confidence"]
                    + [f"residual_{n}" for n in robot.dof_names]
                    + [f"bound_{n}" for n in robot.dof_names])
            data = np.column_stack([log.t, *clock.values(), det.detected, onset, iso.link,
                                    iso.confidence, residual, th.bound])
            with open(tmp, "w") as fh:
                fh.write("# settings: " + json.dumps(settings) + "\n")
                fh.write(",".join(cols) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.10g")
        if plot is not None:          # inside: a failed figure leaves no --out file either
            from forceobs.viz.detection import plot_detection

            plot_detection(plot, residual, th, det, joint_names=robot.dof_names,
                           contact=log.contact, title=f"{args.log.name} on {args.robot}")

    record_output_file(out, "detect")
    if plot is not None:
        record_output_file(plot, "detect")
    print(f"{len(det.onset)} alarm event(s) in {log.t[-1] - log.t[0]:.2f} s, "
          f"{100 * det.detected.mean():.2f} % of the samples flagged")
    for a, b in zip(det.onset, det.end, strict=True):
        links, counts = np.unique(iso.link[a:b], return_counts=True)
        k = int(links[np.argmax(counts)])
        j = int(det.joint[a])
        print(f"  {log.t[a]:.3f} - {log.t[b - 1]:.3f} s: first out of bounds "
              f"{robot.dof_names[j]} ({det.ratio[a, j]:.2f} x bound), peak "
              f"{det.ratio[a:b].max():.2f} x, link {iso.names[k]} "
              f"(confidence up to {iso.confidence[a:b].max():.2f})")
    if truth is not None:
        hit = truth.delays[np.isfinite(truth.delays)]
        rel = truth.releases[np.isfinite(truth.releases)]
        delay = (f"detection delay median {1e3 * np.median(hit):.1f} ms, max "
                 f"{1e3 * hit.max():.1f} ms, alarm held {1e3 * rel.max():.0f} ms at most after "
                 "a contact ends" if hit.size else "no contact detected")
        print(f"against the log's contact flag: {len(truth.delays)} contact window(s), "
              f"{truth.missed} missed, {delay}; {truth.false_events} false alarm event(s), "
              f"false-alarm rate {100 * truth.false_alarm_rate:.3f} % of contact-free samples")
    print(f"wrote {out}" + (f" and {args.plot}" if args.plot else ""), file=sys.stderr)
    return 0
