"""``forceobs simulate``: run the wiping-task simulator, write the joint log with ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.checks import per_joint
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.io.files import read_json_object, record_output_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="simulate the wiping task, or pushes anywhere on the arm, and write a "
                         "joint log with ground truth",
        description="Forward simulation of the 5-phase wiping task (thesis 001, sec. 4.1): "
                    "computed-torque control at --control-dt, ABA plant at --dt, Hunt-Crossley "
                    "table. Writes t, q, v, tau and the true tau_ext, wrench, contact, phase. "
                    "With --pushes: point forces on any links (no table) while the arm holds "
                    "its posture (--hold) or moves q0 + a sin(2 pi f t); the log carries the "
                    "pushes (link, point, force, window) in its settings, tau_ext and contact.")
    add_robot_options(p)
    p.add_argument("--trajectory", default=None,
                   help="wipe1 (default), wipe2, or a JSON file {\"waypoints\": [[x, y], ...], "
                        "\"height\": m, \"durations\": [5 x s]} in the table frame")
    p.add_argument("--pushes", default=None, metavar="FILE|random:N",
                   help="simulate pushes instead of the wiping task: a .json or .toml file (a "
                        "list of pushes: link, point [m, link frame], force [N] or magnitude + "
                        "direction, start, duration [s], rise [s, 0.05], frame link|world), or "
                        "random:N (N pushes of 10-50 N into random collision-surface points of "
                        "the links from the third joint outward, one after the other; --seed)")
    p.add_argument("--hold", action="store_true",
                   help="with --pushes: hold the start posture (default: move)")
    p.add_argument("--amplitude", default=None, metavar="RAD",
                   help="with --pushes: joint amplitude of the motion about the start posture, "
                        "one value or one per joint (rad or m; 0.15)")
    p.add_argument("--frequency", default=None, metavar="HZ",
                   help="with --pushes: joint frequency, one value or one per joint (0.3 Hz)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="with --pushes: length of the log in s (default: the last push's end "
                        "+ 0.5 s; random:N: 0.5 + N s)")
    p.add_argument("--table", default=None,
                   help="JSON file with the table you place: origin [x, y, z] m (world), "
                        "rotation (3x3), size [lx, ly], stiffness, exponent, damping, mu_s, mu_k "
                        "(default: built-in for ulna7/panda, placed automatically otherwise)")
    p.add_argument("--posture", default=None, metavar="Q",
                   help="IK start and null-space posture: one value per joint (rad or m, "
                        "comma-separated) or joint=value pairs (the rest mid-range)")
    p.add_argument("--dt", type=float, default=1e-4, help="plant step in s (1e-4)")
    p.add_argument("--control-dt", type=float, default=1e-3, help="control/log period in s (1e-3)")
    p.add_argument("--force", type=float, default=None,
                   help="requested normal force of the wiping task in N (10)")
    p.add_argument("--friction", default="robot",
                   help="joint friction JSON or preset; 'robot' = the robot's preset, 'none'")
    p.add_argument("--integrator", choices=("euler", "rk4"), default="euler",
                   help="plant integrator at --dt: semi-implicit euler (stick/slip friction "
                        "exact at each step; default) or rk4")
    p.add_argument("--noise", default=None,
                   help="measurement noise: preset (encoder) or q_std=..,v_std=..,tau_std=..,"
                        "q_step=..,v_step=..,tau_step=..")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise and of random:N (0)")
    p.add_argument("--frame", default=None, help="contact frame (default: the tool frame)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", type=Path, required=True, help="output log (.npz or .csv)")
    add_overwrite_option(p)
    p.set_defaults(func=run)


def _json_file(path: str, what: str) -> dict[str, Any]:
    if not Path(path).expanduser().is_file() and what == "trajectory":
        raise InvalidParameter("--trajectory", path, "no such file; give wipe1, wipe2 or a JSON "
                                                     "file of waypoints")
    return read_json_object(path, f"--{what}")


def task_from_dict(data: dict[str, Any]):
    """A :class:`~forceobs.sim.WipingTask` from a JSON-like dictionary."""
    from forceobs.sim import WipingTask

    if "waypoints" not in data:
        raise ForceobsError("trajectory file needs 'waypoints': [[x, y], ...] in the table "
                            "frame (m)")
    kw = {k: data[k] for k in ("height", "durations", "orientation", "name") if k in data}
    return WipingTask(np.asarray(data["waypoints"], float), **kw)


def parse_posture(text: str | None, robot) -> np.ndarray | None:
    """``--posture``: one value per joint or ``joint=value,...`` (others as the default start)."""
    if text is None:
        return None
    from forceobs.cli.robot_options import parse_joint_values
    from forceobs.sim.pushes import outside_limits
    from forceobs.sim.setup import start_guess

    items = [x.strip() for x in text.split(",") if x.strip()]
    try:
        if items and all("=" in x for x in items):
            q = robot.configuration(parse_joint_values(text, "--posture") or {},
                                    start_guess(robot))
        else:
            try:
                vals = [float(x) for x in items]
            except ValueError:
                raise InvalidParameter("--posture", text, "numbers in rad (or m), "
                                       "comma-separated, or joint=value pairs") from None
            if not np.isfinite(vals).all():
                raise InvalidParameter("--posture", text, "finite numbers in rad (or m)")
            q = robot.configuration(vals)
    except InvalidParameter as exc:
        raise InvalidParameter("--posture", text, str(exc)) from None
    if not np.isfinite(q).all():
        raise InvalidParameter("--posture", text, "finite numbers in rad (or m)")
    out = outside_limits(robot, q)
    if out is not None:
        name, k = out
        lo, hi = robot.lower_limits, robot.upper_limits
        raise InvalidParameter("--posture", f"{name}={q[k]:g}",
                               f"outside the joint limits [{lo[k]:g}, {hi[k]:g}]")
    return q


PUSH_ONLY = ("hold", "duration", "amplitude", "frequency")


def run(args: argparse.Namespace) -> int:
    from forceobs.sim import BUILTIN_TASKS, Table, simulate

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    out = claim_file(args, out)
    if args.pushes is not None:
        return run_pushes(args, out)
    for name in PUSH_ONLY:
        value = getattr(args, name)
        if (value is True) if name == "hold" else (value is not None):   # 0 is given too
            raise InvalidParameter(f"--{name}", getattr(args, name),
                                   "only applies with --pushes (the wiping task sets its own "
                                   "motion and length)")
    args.trajectory = "wipe1" if args.trajectory is None else args.trajectory
    args.force = 10.0 if args.force is None else args.force
    robot = robot_from_args(args)
    posture = parse_posture(args.posture, robot)
    if args.trajectory.lower() in BUILTIN_TASKS:
        trajectory: Any = args.trajectory.lower()
    else:
        data = _json_file(args.trajectory, "trajectory")
        data.setdefault("name", Path(args.trajectory).stem)
        try:
            trajectory = task_from_dict(data)
        except (TypeError, ValueError) as exc:     # e.g. "waypoints": "abc", "height": "x"
            raise ForceobsError(f"{args.trajectory}: bad value ({exc}); waypoints [[x, y], "
                                "...] and height in m, durations 5 numbers in s") from None
    table = None
    if args.table is not None:
        try:
            table = Table.from_dict(_json_file(args.table, "table"))
        except (TypeError, ValueError) as exc:
            raise ForceobsError(f"{args.table}: bad value ({exc}); origin [x, y, z] m, "
                                "rotation 3x3, size [lx, ly] m, numbers elsewhere") from None
    friction = None if str(args.friction).lower() == "none" else args.friction
    log = simulate(robot, trajectory, dt=args.dt, control_dt=args.control_dt, force=args.force,
                   friction=friction, table=table, integrator=args.integrator, noise=args.noise,
                   seed=args.seed, progress=not args.no_progress and sys.stderr.isatty(),
                   frame=args.frame,
                   posture=posture)
    log.save(out)
    record_output_file(out, "simulate")
    assert log.wrench is not None and log.contact is not None, \
        "simulate records the true wrench and contact"
    fz = log.wrench[log.phase == 3, 2] if log.phase is not None else log.wrench[:, 2]
    print(f"wrote {out}: {len(log)} samples, {log.t[-1]:.2f} s, contact {log.contact.mean():.0%}"
          f" of the time, wipe normal force {fz.mean():.3f} N (asked {args.force:g})",
          file=sys.stderr)
    return 0


def _per_joint(text: str, name: str, n: int, unit: str) -> np.ndarray:
    """``--amplitude`` / ``--frequency``: one finite number >= 0 or ``n`` of them."""
    try:
        vals = np.array([float(x) for x in str(text).split(",") if x.strip()])
    except ValueError:
        vals = np.array([np.nan])
    return per_joint(f"--{name}", vals[0] if vals.size == 1 else vals, n, bound=">= 0",
                     hint=f"give one number >= 0 or {n} of them, comma-separated ({unit})")


def parse_push_spec(spec: str) -> int | None:
    """``random:N`` -> N; a file name -> ``None``."""
    if not spec.lower().startswith("random"):
        return None
    _, _, count = spec.partition(":")
    try:
        n = int(count)
    except ValueError:
        n = 0
    if n < 1:
        raise InvalidParameter("--pushes", spec, "random pushes are random:N with a whole "
                                                 "number N >= 1, e.g. random:5")
    return n


def run_pushes(args: argparse.Namespace, out: Path) -> int:
    """``forceobs simulate --pushes``: everything checked before the simulation starts."""
    from forceobs.observers.contact.surface import surface_from_robot
    from forceobs.sim.pushes import (
        check_pushes,
        load_pushes,
        push_truth,
        random_pushes,
        simulate_pushes,
    )
    from forceobs.sim.setup import start_guess

    for name, given in (("--trajectory", args.trajectory), ("--table", args.table),
                        ("--force", args.force)):
        if given is not None:
            raise InvalidParameter(name, given, "belongs to the wiping task; with --pushes the "
                                   "arm holds (--hold) or moves (--amplitude, --frequency), "
                                   "without a table")
    if args.hold and args.amplitude is not None:
        raise InvalidParameter("--amplitude", args.amplitude, "contradicts --hold (the arm "
                                                              "holds its posture); give one")
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise InvalidParameter("--duration", args.duration, "must be a time > 0 s")
    n_random = parse_push_spec(args.pushes)
    pushes = load_pushes(args.pushes) if n_random is None else None
    robot = robot_from_args(args)
    q0 = parse_posture(args.posture, robot)
    q0 = start_guess(robot) if q0 is None else q0
    amplitude = np.zeros(robot.nv) if args.hold else \
        _per_joint(args.amplitude or "0.15", "amplitude", robot.nv, "rad or m")
    frequency = _per_joint(args.frequency or "0.3", "frequency", robot.nv, "Hz")
    if robot.nq != robot.nv:
        raise InvalidParameter("--robot", robot.name, "pushes need a robot whose joints are "
                               "all 1-DoF (nq = nv) for the sinusoid about the posture")
    if n_random is not None:
        duration = 0.5 + n_random if args.duration is None else float(args.duration)
        surface = surface_from_robot(robot, seed=99)
        pushes = random_pushes(robot, surface, n_random, np.random.default_rng(args.seed),
                               t_end=duration)
        warnings: list[str] = []
    else:
        assert pushes is not None
        duration = max(p.end for p in pushes) + 0.5 if args.duration is None \
            else float(args.duration)
        check_pushes(robot, pushes, duration)              # names, windows: before the surface
        with_geometry = _links_with_geometry(robot, [p.link for p in pushes])
        if with_geometry:
            warnings = check_pushes(robot, pushes, duration, surface=surface_from_robot(
                robot, links=with_geometry, seed=99))
        else:
            warnings = [f"push {i}: link {p.link!r} has no collision surface; its point "
                        f"{p.point.tolist()} is not checked" for i, p in enumerate(pushes, 1)]
    from forceobs.limits import check_count, samples

    # the log: t, q, v, tau, tau_ext and the wrench per control sample; the plant's steps
    samples("--duration", duration, duration, args.control_dt, 4 * robot.nv + 8,
            "shorten --duration or raise --control-dt")
    check_count("--dt", args.dt, duration / args.dt, 1e9, "plant steps",
                "raise --dt or shorten --duration")
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    friction = None if str(args.friction).lower() == "none" else args.friction
    log = simulate_pushes(robot, pushes, q0=q0, duration=duration, amplitude=amplitude,
                          frequency=frequency, control_dt=args.control_dt, dt=args.dt,
                          friction=friction, integrator=args.integrator, noise=args.noise,
                          seed=args.seed, frame=args.frame,
                          progress=not args.no_progress and sys.stderr.isatty())
    for name in ("q", "v", "tau", "tau_ext"):
        if not np.isfinite(getattr(log, name)).all():
            raise ForceobsError(f"the simulation gave non-finite {name}; use a smaller --dt "
                                "or the rk4 integrator")
    log.settings["motion"] = {"q0": q0.tolist(), "amplitude": amplitude.tolist(),
                              "frequency": frequency.tolist(), "hold": bool(args.hold)}
    log.save(out)
    record_output_file(out, "simulate")
    truth = push_truth(robot, log)
    assert truth is not None and log.contact is not None, "the log records its pushes"
    lines = [f"  {i}. {p.link} at {np.round(p.point, 4).tolist()} m (link frame): "
             f"{np.linalg.norm(p.force):.1f} N, {p.start:.3f}-{p.end:.3f} s"
             for i, p in enumerate(truth.pushes, 1)]
    motion = "holding its posture" if args.hold else "moving"
    print(f"wrote {out}: {len(log)} samples, {log.t[-1]:.2f} s, the arm {motion}, "
          f"{len(truth.pushes)} push(es), contact {log.contact.mean():.0%} of the time",
          *lines, sep="\n", file=sys.stderr)
    return 0


def _links_with_geometry(robot, links: list[str]) -> list[str]:
    """Those of ``links`` that carry collision geometry (on a moving joint)."""
    model = robot.model
    geom = robot.collision_model()
    have = {model.frames[o.parentFrame].name for o in geom.geometryObjects
            if o.parentJoint != 0 and o.parentFrame < model.nframes}
    return sorted(set(links) & have)
