"""``forceobs simulate``: run the wiping-task simulator, write the joint log with ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.io.files import read_json_object


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="simulate the wiping task and write a joint log with ground truth",
        description="Forward simulation of the 5-phase wiping task (thesis 001, sec. 4.1): "
                    "computed-torque control at --control-dt, ABA plant at --dt, Hunt-Crossley "
                    "table. Writes t, q, v, tau and the true tau_ext, wrench, contact, phase.")
    add_robot_options(p)
    p.add_argument("--trajectory", default="wipe1",
                   help="wipe1, wipe2, or a JSON file {\"waypoints\": [[x, y], ...], "
                        "\"height\": m, \"durations\": [5 x s]} in the table frame")
    p.add_argument("--table", default=None,
                   help="JSON file with the table you place: origin [x, y, z] m (world), "
                        "rotation (3x3), size [lx, ly], stiffness, exponent, damping, mu_s, mu_k "
                        "(default: built-in for ulna7/panda, placed automatically otherwise)")
    p.add_argument("--posture", default=None, metavar="Q",
                   help="IK start and null-space posture: one value per joint (rad or m, "
                        "comma-separated) or joint=value pairs (the rest mid-range)")
    p.add_argument("--dt", type=float, default=1e-4, help="plant step in s (1e-4)")
    p.add_argument("--control-dt", type=float, default=1e-3, help="control/log period in s (1e-3)")
    p.add_argument("--force", type=float, default=10.0, help="requested normal force in N (10)")
    p.add_argument("--friction", default="robot",
                   help="joint friction JSON or preset; 'robot' = the robot's preset, 'none'")
    p.add_argument("--integrator", choices=("euler", "rk4"), default="euler")
    p.add_argument("--noise", default=None,
                   help="measurement noise: preset (encoder) or q_std=..,v_std=..,tau_std=..,"
                        "q_step=..,v_step=..,tau_step=..")
    p.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    p.add_argument("--frame", default=None, help="contact frame (default: the tool frame)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", type=Path, required=True, help="output log (.npz or .csv)")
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
            q = robot.configuration(vals)
    except InvalidParameter as exc:
        raise InvalidParameter("--posture", text, str(exc)) from None
    lo, hi = robot.lower_limits, robot.upper_limits
    for jid in range(1, robot.model.njoints):
        j = robot.model.joints[jid]
        k = j.idx_q
        if j.nq == 1 and not lo[k] - 1e-9 <= q[k] <= hi[k] + 1e-9:
            raise InvalidParameter("--posture", f"{robot.model.names[jid]}={q[k]:g}",
                                   f"outside the joint limits [{lo[k]:g}, {hi[k]:g}]")
    return q


def run(args: argparse.Namespace) -> int:
    from forceobs.sim import BUILTIN_TASKS, Table, simulate

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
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
    assert log.wrench is not None and log.contact is not None, \
        "simulate records the true wrench and contact"
    fz = log.wrench[log.phase == 3, 2] if log.phase is not None else log.wrench[:, 2]
    print(f"wrote {out}: {len(log)} samples, {log.t[-1]:.2f} s, contact {log.contact.mean():.0%}"
          f" of the time, wipe normal force {fz.mean():.3f} N (asked {args.force:g})",
          file=sys.stderr)
    return 0
