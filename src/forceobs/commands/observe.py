"""``forceobs observe``: run the momentum observer over a joint log and write the estimate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "observe", help="estimate the contact force/wrench from a joint log",
        description="Momentum residual observer over LOG (.npz or .csv); writes t, residual, "
                    "force or wrench, condition and the settings to OUT (.npz or .csv).")
    p.add_argument("log", type=Path, help="joint log (.npz or .csv, DESIGN.md format)")
    p.add_argument("--robot", required=True, help="robot name or URDF path")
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
    from ..log import load_log
    from ..observers.momentum import iter_residual, resolve_friction
    from ..observers.wrench import WrenchEstimator
    from ..robot import load_robot

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    robot = load_robot(args.robot)
    frame = args.frame or robot.tool_frame
    robot.frame_id(frame)
    log = load_log(args.log, robot)
    friction = resolve_friction(robot, args.friction)
    estimator = WrenchEstimator(robot, frame, components=args.components,
                                reference=args.reference, damping=args.damping)
    settings = {
        "log": str(args.log), "robot": args.robot, "frame": estimator.frame, "gain": args.gain,
        "friction": None if friction is None else friction.to_dict(),
        "components": args.components, "reference": estimator.reference,
        "torque_hold": args.torque_hold, "method": args.method, "damping": args.damping,
    }
    key = "force" if args.components == "force" else "wrench"
    chunks = iter_residual(robot, log, gain=args.gain, friction=friction, method=args.method,
                           torque_hold=args.torque_hold)
    worst = _write_chunked(out, log, robot, estimator, chunks, key, settings)
    print(f"wrote {out}: {len(log)} samples, {key} at {estimator.frame} ({estimator.reference}), "
          f"worst Jacobian condition {worst:.3g}", file=sys.stderr)
    return 0


def _refuse_non_finite(t: np.ndarray, r: np.ndarray, values: np.ndarray, key: str) -> None:
    """A chunk with NaN/inf (e.g. a diverging forward Euler) stops the output: nothing written."""
    from ..errors import ForceobsError

    for name, a in (("residual", r), (key, values)):
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise ForceobsError(f"the {name} is not finite from t = {t[k]:.6g} s on: nothing "
                                "written; check the log there, the gain (--method euler needs "
                                "K h < 2) and the friction model")


def _write_chunked(out: Path, log, robot, estimator, chunks, key: str,  # noqa: ANN001
                   settings: dict) -> float:
    """Residual and estimate chunk by chunk straight into ``out`` (memory O(chunk) beyond the
    log); returns the worst Jacobian condition number."""
    from ..chunked import ChunkedCsv, ChunkedNpz
    from ..files import atomic_path

    n = len(log)
    axes = ("fx", "fy", "fz", "mx", "my", "mz")[: estimator.width]
    worst = -np.inf
    bar = None
    if sys.stderr.isatty() and n > 1_000_000:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="observe", unit="sample", unit_scale=True, file=sys.stderr,
                   leave=False)
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            writer = ChunkedNpz(tmp, n, {"residual": robot.nv, key: estimator.width,
                                         "condition": None},
                                {"t": log.t, "settings": np.array(json.dumps(settings))})
        else:
            cols = (["t"] + [f"residual_{d}" for d in robot.dof_names]
                    + [f"{key}_{a}" for a in axes] + ["condition"])
            writer = ChunkedCsv(tmp, cols, settings)
        try:
            for start, r in chunks:
                stop = start + len(r)
                est = estimator.batch(log.q[start:stop], r)
                _refuse_non_finite(log.t[start:stop], r, est.values, key)
                if len(est.condition):
                    worst = max(worst, float(np.nanmax(est.condition)))
                if isinstance(writer, ChunkedNpz):
                    writer.write(residual=r, **{key: est.values}, condition=est.condition)
                else:
                    writer.write(log.t[start:stop], r, est.values, est.condition)
                if bar is not None:
                    bar.update(len(r))
            writer.close()
        except BaseException:
            writer.abort()
            raise
        finally:
            if bar is not None:
                bar.close()
    return worst if np.isfinite(worst) or worst == np.inf else float("nan")
