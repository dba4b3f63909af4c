"""``forceobs simulate``: run the wiping-task simulator, write the joint log with ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ForceobsError, InvalidParameter
from ..files import read_json_object


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="simulate the wiping task and write a joint log with ground truth",
        description="Forward simulation of the 5-phase wiping task (thesis 001, sec. 4.1): "
                    "computed-torque control at --control-dt, ABA plant at --dt, Hunt-Crossley "
                    "table. Writes t, q, v, tau and the true tau_ext, wrench, contact, phase.")
    p.add_argument("--robot", required=True, help="robot name (ulna7, panda, ...) or URDF path")
    p.add_argument("--trajectory", default="wipe1",
                   help="wipe1, wipe2, or a JSON file {\"waypoints\": [[x, y], ...], "
                        "\"height\": m, \"durations\": [5 x s]} in the table frame")
    p.add_argument("--table", default=None,
                   help="JSON file with the table: origin [m], rotation (3x3), size [lx, ly], "
                        "stiffness, exponent, damping, mu_s, mu_k (default: built-in)")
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


def task_from_dict(data: dict[str, Any]):  # noqa: ANN201
    """A :class:`~forceobs.sim.WipingTask` from a JSON-like dictionary."""
    from ..sim import WipingTask

    if "waypoints" not in data:
        raise ForceobsError("trajectory file needs 'waypoints': [[x, y], ...] in the table "
                            "frame (m)")
    kw = {k: data[k] for k in ("height", "durations", "orientation", "name") if k in data}
    return WipingTask(np.asarray(data["waypoints"], float), **kw)


def run(args: argparse.Namespace) -> int:
    from ..robot import load_robot
    from ..sim import BUILTIN_TASKS, Table, simulate

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    robot = load_robot(args.robot)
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
                   seed=args.seed, progress=not args.no_progress, frame=args.frame)
    log.save(out)
    fz = log.wrench[log.phase == 3, 2] if log.phase is not None else log.wrench[:, 2]
    print(f"wrote {out}: {len(log)} samples, {log.t[-1]:.2f} s, contact {log.contact.mean():.0%}"
          f" of the time, wipe normal force {fz.mean():.3f} N (asked {args.force:g})",
          file=sys.stderr)
    return 0
