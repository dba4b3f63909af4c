"""``forceobs identify``: joint friction (and base inertial parameters) from a contact-free log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import InvalidParameter
from forceobs.io.files import record_output_file

#: What a robot description written by `--with-inertia` says of its source (whether a later run
#: may replace the file is decided by its digest in the folder's marker, not by this text).
WRITTEN_BY = "forceobs identify --with-inertia"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify", help="identify joint friction from a contact-free joint log",
        description="Least squares on tau - (M qdd + C qd + g) (or window-integrated momentum) "
                    "for Coulomb, viscous and offset friction per joint, with 95% intervals. "
                    "OUT loads straight into `forceobs observe --friction OUT`.")
    p.add_argument("log", type=Path, help="contact-free " + LOG_HELP)
    add_robot_options(p)
    p.add_argument("--model", choices=("coulomb-viscous", "tanh", "stribeck", "gaz"),
                   default="coulomb-viscous",
                   help="friction shape (the nonlinear ones are fitted with CasADi/IPOPT)")
    p.add_argument("--method", choices=("acceleration", "momentum"), default="acceleration",
                   help="regress on smoothed accelerations, or on momentum over windows "
                        "(acceleration-free, coulomb-viscous only)")
    p.add_argument("--with-inertia", action="store_true",
                   help="identify the rigid-body base parameters too (URDF inertias not "
                        "trusted) and write a robot description with them and this friction "
                        "(physical values: rotor inertias >= 0, every link a body that can "
                        "exist)")
    p.add_argument("--payload", action="store_true",
                   help="identify a load at the tool frame instead (mass, centre of mass, and "
                        "the inertia where the log excites it, with intervals) given the "
                        "robot's model and friction, from a moving run or from held poses (at "
                        "least two, tool axes some tens of degrees apart; three or more for "
                        "intervals); OUT is a .toml description extending the robot with "
                        "that [payload]")
    p.add_argument("--payload-frame", default=None, metavar="FRAME",
                   help="with --payload: the frame the load is fixed to (the tool frame)")
    p.add_argument("--inertia-fit", choices=("log-cholesky", "projection"),
                   default=None,
                   help="with --with-inertia: 'log-cholesky' (the default) fits every link "
                        "as a real body (CasADi/IPOPT, pulled toward the URDF where the log "
                        "does not excite it; coulomb-viscous only), 'projection' fits base "
                        "parameters and then projects the links onto physical bodies")
    p.add_argument("--description", type=Path, default=None, metavar="ROBOT.toml",
                   help="with --with-inertia: the robot description to write (default: OUT "
                        "with .toml); load it with --robot ROBOT.toml in observe, sweep, "
                        "simulate")
    p.add_argument("--no-offset", action="store_true", help="no constant torque offset F0")
    p.add_argument("--v-min", type=float, default=None,
                   help="leave out samples slower than this, rad/s (default: where a joint may "
                        "be stuck, 3x the log's velocity noise per joint, at least twice a sign "
                        "smoothing; 0 for tanh/gaz and with --with-inertia, where the slow "
                        "samples carry the gravity torques; 0.05 with --method momentum; "
                        "reversals are left out anyway)")
    p.add_argument("--window", type=float, default=None,
                   help="Savitzky-Golay window in s (0.05), or the momentum window (0.1)")
    p.add_argument("--order", type=int, default=3,
                   help="Savitzky-Golay polynomial order (3; 2-5 suit a derivative)")
    p.add_argument("--velocity-scale", default="robot", metavar="robot|fit|RAD_S",
                   help="sign smoothing tanh(qd / vs) of the coulomb-viscous shape: 'robot' keeps "
                        "the robot's preset (the shape the observer compensates), 'fit' fits it, "
                        "or a number (0 = exact sign)")
    add_torque_hold_option(p)
    p.add_argument("--confidence", type=float, default=0.95, help="interval level (0.95)")
    p.add_argument("--intervals", choices=("blocks", "hac"), default="blocks",
                   help="coulomb-viscous intervals: 'blocks' carry the model error (where "
                        "another run's identification falls; docs/friction.md), 'hac' the "
                        "noise alone")
    p.add_argument("--validate", type=Path, default=None, metavar="LOG_B",
                   help="a second contact-free log (same columns): print the ghost force on it "
                        "(as `check`: RMS |f| at the tool frame while moving) for the nominal "
                        "model, the identified friction and, with --with-inertia, the "
                        "identified model")
    p.add_argument("--validate-gain", default="auto", metavar="K|K1,..,Kn|auto",
                   help="observer gain of --validate, 1/s ('auto': the one `check` suggests "
                        "for LOG_B with the nominal model); the same for every model")
    p.add_argument("--out", type=Path, required=True,
                   help="friction JSON to write (with --payload: the robot description .toml)")
    add_overwrite_option(p)
    add_log_options(p)
    p.set_defaults(func=run)


def check_args(args: argparse.Namespace) -> None:
    """The options' ranges, before any work (one-line InvalidParameter naming the option)."""
    import numpy as np

    if args.window is not None and not (np.isfinite(args.window) and args.window > 0):
        raise InvalidParameter("--window", args.window, "must be a positive duration in s "
                               "(leave it out for the default, 0.05 s or 0.1 s for momentum)")
    if args.order < 1:
        raise InvalidParameter("--order", args.order, "must be >= 1 (2-5 suit derivatives)")
    if args.v_min is not None and not (np.isfinite(args.v_min) and args.v_min >= 0):
        raise InvalidParameter("--v-min", args.v_min, "must be >= 0 rad/s")
    if not 0 < args.confidence < 1:
        raise InvalidParameter("--confidence", args.confidence, "must be in (0, 1), e.g. 0.95")


#: Largest RMS difference between the smoothed and the logged velocity, relative to the
#: velocity's RMS, that a differentiator may leave (a good one leaves about 1 %).
MAX_SMOOTHING_ERROR = 0.5


def check_smoothing(diff, log) -> None:
    """Refuse a Savitzky-Golay order/window that does not reproduce the logged velocity.

    A polynomial order close to the window length makes the least-squares fit of the filter
    ill-conditioned: the "smoothed" velocity comes out near zero and every sample then looks
    still. Compared away from the ends, where the filter is symmetric.
    """
    import numpy as np

    from forceobs.identification.differentiate import clock_summary

    clock = clock_summary(log.t)
    dt = clock["median_dt"]
    w = diff.samples(dt)
    if len(log.t) < 3 * w:
        return                                   # the identifier reports a too short log
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # scipy's RankWarning: reported below
        vs = diff.smooth(log.v, dt if clock["even"] else log.t)  # uneven: fitted in time
    h = w // 2 + 1
    raw = log.v[h:-h]
    scale = np.sqrt(np.mean(raw**2, axis=0))
    moving = scale > 1e-9
    if not moving.any():
        return
    err = np.sqrt(np.mean((vs[h:-h] - raw) ** 2, axis=0))[moving] / scale[moving]
    worst = float(np.max(err))
    if not worst <= MAX_SMOOTHING_ERROR:
        raise InvalidParameter(
            "--order", diff.order,
            f"with a {w}-sample window ({diff.window:g} s) the Savitzky-Golay filter does not "
            f"reproduce the velocity (RMS difference {worst:.0%} of it): a fit of this order is "
            "ill-conditioned and smooths the velocity away; use a lower --order (2..5)")


def run(args: argparse.Namespace) -> int:
    from forceobs.identification.differentiate import Differentiator
    from forceobs.identification.friction_id import identify_friction
    from forceobs.identification.momentum_id import identify_friction_momentum

    check_args(args)
    if args.payload:
        return run_payload(args)
    if args.payload_frame is not None:
        raise InvalidParameter("--payload-frame", args.payload_frame, "needs --payload")
    if args.out.suffix.lower() != ".json":
        raise InvalidParameter("--out", str(args.out), "use a .json file name")
    description = None
    if args.with_inertia:
        description = args.description or args.out.with_suffix(".toml")
        if description.suffix.lower() != ".toml":
            raise InvalidParameter("--description", str(description), "use a .toml file name")
    elif args.description is not None:
        raise InvalidParameter("--description", str(args.description),
                               "needs --with-inertia (only then are inertias identified)")
    if args.inertia_fit is not None and not args.with_inertia:
        raise InvalidParameter("--inertia-fit", args.inertia_fit,
                               "needs --with-inertia (only then are inertias identified)")
    if args.inertia_fit == "log-cholesky" and args.model != "coulomb-viscous":
        raise InvalidParameter("--inertia-fit", "log-cholesky",
                               f"fits --model coulomb-viscous only (not {args.model}); use "
                               "--inertia-fit projection with this model")
    robot = robot_from_args(args)
    out = claim_file(args, args.out, robot=robot)
    if description is not None:
        description = claim_file(args, description, what="--description", robot=robot)
    log = read_log(args, args.log, robot)
    check_log = None
    if args.validate is not None:
        from forceobs.cli.observer_options import gain_option

        gain_b = "auto" if args.validate_gain == "auto" else \
            gain_option(args.validate_gain, robot.nv)
        check_log = read_log(args, args.validate, robot)
    if args.method == "momentum":
        if args.model != "coulomb-viscous" or args.with_inertia:
            raise InvalidParameter("--method", "momentum",
                                   "supports --model coulomb-viscous without --with-inertia")
        fit = identify_friction_momentum(
            robot, log, window=0.1 if args.window is None else args.window,
            offset=not args.no_offset,
            v_min=0.05 if args.v_min is None else args.v_min, confidence=args.confidence,
            torque_hold=args.torque_hold, velocity_scale=args.velocity_scale)
    else:
        diff = Differentiator("savgol", 0.05 if args.window is None else args.window,
                              args.order)
        check_smoothing(diff, log)
        if args.with_inertia:
            print(f"identify: friction and base parameters on {len(log.t)} samples...",
                  file=sys.stderr, flush=True)
        fit = identify_friction(robot, log, model=args.model, offset=not args.no_offset,
                                with_inertia=args.with_inertia,
                                v_min=0.0 if args.v_min is None and args.with_inertia
                                else args.v_min,
                                differentiator=diff, confidence=args.confidence,
                                torque_hold=args.torque_hold, velocity_scale=args.velocity_scale,
                                intervals=args.intervals)
    fit.settings["log"] = str(args.log)
    fit.settings["log_source"] = log.source
    desc = None
    if description is not None and fit.inertia is not None:
        from forceobs.model.robot import description_from_parameters

        desc = description_from_parameters(
            robot, fit.inertia.full_parameters(robot), friction=out.resolve(),
            name=description.stem,
            source=f"{WRITTEN_BY} on {args.log} (robot {args.robot}): "
                   f"{fit.inertia.rank} base parameters and the friction of {args.out.name}")
        if args.inertia_fit != "projection" and args.model == "coulomb-viscous":
            desc, note = physical_fit_description(args, robot, log, fit, diff, out, description)
        else:
            desc, note = make_physical(desc, robot, log)
    lines = [] if check_log is None else validation_lines(args, robot, fit, desc, check_log,
                                                          gain_b)
    fit.save(out)
    record_output_file(out, "identify")
    if desc is not None and description is not None:
        desc.save(description)
        record_output_file(description, "identify")
    print(fit.table())
    if lines:
        print("\n".join(lines))
    if desc is not None:
        print(f"wrote {args.out} and {description} (identified inertia with this friction; "
              f"use: forceobs observe LOG --robot {description}){note}", file=sys.stderr)
    else:
        print(f"wrote {args.out} (use: forceobs observe LOG --robot {args.robot} "
              f"--friction {args.out})", file=sys.stderr)
    return 0


def physical_fit_description(args, robot, log, fit, diff, out, description):
    """The log-Cholesky fit (:mod:`forceobs.identification.physical_fit`) as a description,
    its friction written into ``fit`` (intervals moved with the values); the note names what
    changed against the unconstrained fit."""
    import numpy as np

    from forceobs.friction.law import CoulombViscous
    from forceobs.identification.friction_id import prepare
    from forceobs.identification.physical_fit import fit_physical
    from forceobs.model.robot import description_from_parameters

    print("identify: physically consistent fit of every link (CasADi/IPOPT)...",
          file=sys.stderr, flush=True)
    prep = prepare(robot, log, v_min=fit.settings["v_min"], differentiator=diff,
                   torque_hold=args.torque_hold)
    before = fit.residual_rms.copy()
    pf = fit_physical(robot, prep, fit)
    for k, name in enumerate(("Fc", "Fv", "F0")):
        if name in fit.params:
            shift = pf.friction[:, k] - fit.params[name]
            fit.params[name] = pf.friction[:, k].copy()
            fit.ci_low[name] = fit.ci_low[name] + shift
            fit.ci_high[name] = fit.ci_high[name] + shift
    fit.model = CoulombViscous(robot.dof_names, pf.friction[:, 0], pf.friction[:, 1],
                               pf.friction[:, 2], velocity_scale=fit.model.velocity_scale)
    fit.residual_rms = pf.residual_rms
    fit.settings["inertia_fit"] = {"method": "log-cholesky", "ipopt_status": pf.status,
                                   "iterations": pf.iterations}
    desc = description_from_parameters(
        robot, pf.parameters, friction=out.resolve(), name=description.stem,
        source=f"{WRITTEN_BY} on {args.log} (robot {args.robot}): every link fitted as a "
               f"physical body (log-Cholesky), pulled toward the URDF where the log does not "
               f"excite it, with the friction of {args.out.name}")
    desc, extra = make_physical(desc, robot, log)    # links sharing a body: checked apart
    j = int(np.argmax(pf.residual_rms - before))
    return desc, (f"; every link a physical body by construction (IPOPT {pf.status}, "
                  f"{pf.iterations} iterations), fit residual at most "
                  f"{pf.residual_rms[j] - before[j]:+.3g} N m RMS from the unconstrained "
                  f"fit's ({robot.dof_names[j]}){extra}")


def run_payload(args: argparse.Namespace) -> int:
    """``identify --payload``: the load at the tool frame, written as a description that
    extends the robot with it."""
    from forceobs.identification.differentiate import Differentiator
    from forceobs.identification.payload import identify_payload

    if args.out.suffix.lower() != ".toml":
        raise InvalidParameter("--out", str(args.out), "with --payload use a .toml file name "
                               "(the description with the payload)")
    for opt, bad in (("--with-inertia", args.with_inertia),
                     ("--description", args.description is not None),
                     ("--validate", args.validate is not None),
                     ("--method", args.method != "acceleration"),
                     ("--model", args.model != "coulomb-viscous")):
        if bad:
            raise InvalidParameter(opt, getattr(args, opt[2:].replace("-", "_")),
                                   "does not go with --payload (the robot's model and friction "
                                   "are given)")
    robot = robot_from_args(args)
    frame = args.payload_frame or robot.tool_frame
    robot.frame_id(frame)
    out = claim_file(args, args.out, robot=robot)
    log = read_log(args, args.log, robot)
    diff = Differentiator("savgol", 0.05 if args.window is None else args.window, args.order)
    check_smoothing(diff, log)
    fit = identify_payload(robot, log, frame, differentiator=diff, confidence=args.confidence)
    text = payload_description(args, robot, fit, out)
    from forceobs.io.files import write_text_atomic

    write_text_atomic(out, text)
    record_output_file(out, "identify")
    print(fit.table())
    print(f"wrote {args.out} (use: forceobs observe LOG --robot {args.out})", file=sys.stderr)
    return 0


def payload_description(args, robot, fit, out: Path) -> str:
    """TOML of a description extending ``args.robot`` (a name or a .toml file; a URDF is
    named by ``urdf``) with the payload of ``fit``; checked by loading it back."""
    import os

    from forceobs.model.description import RobotDescription, shipped_description

    spec = str(args.robot)
    pct = int(round(100 * fit.confidence))
    lo, hi = fit.mass_ci
    source = (f"forceobs identify --payload on {args.log} (robot {spec}): mass {fit.mass:.4g} kg "
              f"[{pct}% CI {lo:.4g}, {hi:.4g}], com " + ", ".join(
                  f"{c:+.4f} [{a:+.4f}, {b:+.4f}]" for c, (a, b) in zip(fit.com, fit.com_ci,
                                                                       strict=True))
              + " m" + ("" if fit.inertia_excited else "; inertia not excited (point mass)"))
    lines = [f"# {source}", f"source = {toml_text(source)}"]
    if shipped_description(spec) is not None:
        lines.append(f"extends = {toml_text(spec)}")
    elif Path(spec).suffix.lower() == ".toml":
        rel = os.path.relpath(Path(spec).resolve(), out.resolve().parent)
        lines.append(f"extends = {toml_text(Path(rel).as_posix())}")
    else:
        lines += [f"urdf = {toml_text(str(robot.urdf_path))}",
                  f"tool_frame = {toml_text(robot.tool_frame)}"]
        if robot.locked_values:
            lines += ["", "[locked]"] + [f"{toml_text(k)} = {0.0 if v is None else float(v)!r}"
                                         for k, v in robot.locked_values.items()]
    if lines[-1].startswith("extends") and (args.lock or args.armature):
        # the command line's locks and rotor inertias: the model the payload was fitted on
        if robot.locked_values:
            lines += ["", "[locked]"] + [f"{toml_text(k)} = {0.0 if v is None else float(v)!r}"
                                         for k, v in robot.locked_values.items()]
        model = robot.model
        lines += ["", "[armature]"] + [
            f"{toml_text(model.names[j])} = {float(model.armature[model.joints[j].idx_v])!r}"
            for j in range(1, model.njoints) if model.joints[j].nv == 1]
    lines += ["", "[payload]", f"frame = {toml_text(fit.frame)}", f"mass = {float(fit.mass)!r}",
              "com = [" + ", ".join(repr(float(c)) for c in fit.com) + "]   # m, frame axes",
              "inertia = [" + ", ".join(repr(float(c)) for c in fit.inertia)
              + "]   # about the COM: xx xy xz yy yz zz, kg m^2"]
    text = "\n".join(lines) + "\n"
    import tomllib

    RobotDescription.from_dict(tomllib.loads(text), out.resolve())
    return text


def toml_text(s: str) -> str:
    """A TOML basic string."""
    import json

    return json.dumps(s)


def validation_lines(args, robot, fit, desc, log_b, gain) -> list[str]:
    """The ghost force on ``log_b`` (:mod:`forceobs.identification.validate`) for the nominal
    model, the identified friction and the identified model (when ``desc`` is given)."""
    from dataclasses import replace

    import numpy as np

    from forceobs.identification.validate import validation_gain, validation_ghost
    from forceobs.model.robot import load_robot

    K = validation_gain(robot, log_b, "robot", args.torque_hold) if isinstance(gain, str) \
        else gain
    rows = [(f"nominal model ({args.robot}, "
             f"{'its friction' if robot.friction is not None else 'no friction'})",
             robot, "robot"),
            (f"nominal inertias + identified friction ({args.out.name})", robot, fit.model)]
    if desc is not None:
        written = args.description or args.out.with_suffix(".toml")
        rows.append((f"identified model (--robot {written})",
                     load_robot(replace(desc, friction=None)), fit.model))
    print(f"identify: ghost force on {args.validate} ({len(rows)} models)...", file=sys.stderr,
          flush=True)
    k_text = ", ".join(f"{k:.3g}" for k in np.unique(K))
    head = None
    out = []
    for label, r, fr in rows:
        g = validation_ghost(r, log_b, fr, K, torque_hold=args.torque_hold)
        if g.samples == 0:
            raise InvalidParameter(
                "--validate", str(args.validate),
                f"none of its {g.total} samples counts for the ghost force ({g.mask_text}, "
                "after the observer settles); give a contact-free run in which the arm moves")
        if head is None:
            head = (f"validation on {args.validate}: ghost force at {g.frame}, RMS |f| over "
                    f"{g.samples} of {g.total} samples ({g.mask_text}), K = {k_text} 1/s")
        out.append(f"  {label:<64}{g.value:>8.2f} N")
    return [head or "", *out]


#: Samples of the log whose torques the written parameters keep when made physical.
CHECK_SAMPLES = 400


def make_physical(desc, robot, log):
    """The description with rotor inertias >= 0 and every link a physical body
    (:func:`forceobs.identification.physical.physical_description` on samples of the log), and
    the note saying which links changed and what that does to the torques on the log."""
    import numpy as np

    from forceobs.identification.physical import physical_description

    n = len(log.t)
    idx = np.unique(np.linspace(1, n - 2, min(CHECK_SAMPLES, n - 2)).astype(int))
    a = np.gradient(log.v, log.t, axis=0)[idx]
    res = physical_description(robot, desc, log.q[idx], log.v[idx], a)
    if not res.unphysical:
        return res.description, ""
    j = int(np.argmax(res.torque_rms))
    how = ("made physical along what this log cannot tell apart (its torques stay the fitted "
           "ones)" if res.kept_torques else
           "projected onto the nearest physical bodies (no physical set explaining this log "
           "exactly was found)")
    return res.description, (
        f"; {len(res.unphysical)} of {len(desc.links)} links ({', '.join(res.unphysical)}) "
        f"came out of the fit not physically consistent and were {how}, {len(res.changed)} "
        f"links changed: the rigid-body torque on the log changes by at most "
        f"{res.torque_rms[j]:.3g} N m RMS ({robot.dof_names[j]})")
