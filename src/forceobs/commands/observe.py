"""``forceobs observe``: run the momentum observer over a joint log and write the estimate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from .robot_options import add_robot_options, robot_from_args, robot_reference


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "observe", help="estimate the contact force/wrench from a joint log",
        description="Momentum residual observer over LOG (.npz or .csv); writes t, residual, "
                    "force or wrench, condition and the settings to OUT (.npz or .csv).")
    p.add_argument("log", type=Path, help="joint log (.npz or .csv, DESIGN.md format)")
    add_robot_options(p)
    p.add_argument("--frame", default=None, help="contact frame (default: the robot's tool frame)")
    p.add_argument("--gain", type=float, default=1000.0, help="observer gain K in 1/s (1000)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    p.add_argument("--components", choices=("force", "wrench"), default="force")
    p.add_argument("--reference", choices=("world", "local", "local_world_aligned"),
                   default="local_world_aligned")
    p.add_argument("--torque-hold", choices=("zoh", "linear"), default="zoh")
    p.add_argument("--method", choices=("exact", "euler"), default="exact",
                   help="discretisation: exact first-order filter or the thesis' forward Euler")
    p.add_argument("--damping", type=float, default=0.0, help="pseudo-inverse damping (0)")
    p.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..files import atomic_path
    from ..log import load_log
    from ..observers import estimate_wrench, momentum_residual
    from ..observers.momentum import resolve_friction

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    robot = robot_from_args(args)
    frame = args.frame or robot.tool_frame
    robot.frame_id(frame)
    log = load_log(args.log, robot)
    friction = resolve_friction(robot, args.friction)
    residual = momentum_residual(robot, log, gain=args.gain, friction=friction,
                                 method=args.method, torque_hold=args.torque_hold)
    est = estimate_wrench(robot, log.q, residual, frame, components=args.components,
                          reference=args.reference, damping=args.damping)
    settings = {
        "log": str(args.log), "robot": robot_reference(args, robot), "frame": est.frame,
        "gain": args.gain,
        "friction": None if friction is None else friction.to_dict(),
        "components": args.components, "reference": est.reference,
        "torque_hold": args.torque_hold, "method": args.method, "damping": args.damping,
    }
    key = "force" if args.components == "force" else "wrench"
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            with open(tmp, "wb") as fh:
                np.savez(fh, t=log.t, residual=residual, **{key: est.values},
                         condition=est.condition, settings=np.array(json.dumps(settings)))
        else:
            axes = ("fx", "fy", "fz", "mx", "my", "mz")[: est.values.shape[1]]
            cols = (["t"] + [f"residual_{n}" for n in robot.dof_names]
                    + [f"{key}_{a}" for a in axes] + ["condition"])
            data = np.column_stack([log.t, residual, est.values, est.condition])
            with open(tmp, "w") as fh:
                fh.write("# settings: " + json.dumps(settings) + "\n")
                fh.write(",".join(cols) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
    worst = float(np.nanmax(est.condition)) if len(est.condition) else float("nan")
    print(f"wrote {out}: {len(log)} samples, {key} at {est.frame} ({est.reference}), "
          f"worst Jacobian condition {worst:.3g}", file=sys.stderr)
    return 0
