"""``forceobs observe``: run the momentum observer over a joint log and write the estimate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from . import TORQUE_HOLD_HELP
from .logopts import LOG_HELP, add_log_options, read_log


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "observe", help="estimate the contact force/wrench from a joint log",
        description="Momentum residual observer over LOG (.npz or .csv); writes t, residual, "
                    "force or wrench, condition and the settings to OUT (.npz or .csv).")
    p.add_argument("log", type=Path, help=LOG_HELP)
    p.add_argument("--robot", required=True, help="robot name or URDF path")
    p.add_argument("--frame", default=None, help="contact frame (default: the robot's tool frame)")
    p.add_argument("--gain", type=float, default=1000.0, help="observer gain K in 1/s (1000)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    p.add_argument("--components", choices=("force", "wrench"), default="force")
    p.add_argument("--reference", choices=("world", "local", "local_world_aligned"),
                   default="local_world_aligned")
    p.add_argument("--torque-hold", choices=("zoh", "linear"), default="zoh",
                   help=TORQUE_HOLD_HELP)
    p.add_argument("--method", choices=("exact", "euler"), default="exact",
                   help="discretisation: exact first-order filter or the thesis' forward Euler")
    p.add_argument("--damping", type=float, default=0.0, help="pseudo-inverse damping (0)")
    p.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    add_log_options(p)
    p.set_defaults(func=run)


def check_euler_gain(gain: float, h: float, method: str) -> None:
    """Refuse a forward-Euler observer that diverges: ``r_k+1 = (1 - K h) r_k + ...`` needs
    ``|1 - K h| < 1``, i.e. ``K h < 2`` at the longest sample interval ``h`` (thesis App. A.1).

    Raises:
        InvalidParameter: ``--gain`` with ``K h >= 2`` under ``--method euler``.
    """
    if method != "euler" or not (np.isfinite(gain) and np.isfinite(h)):
        return
    if gain * h >= 2.0:
        raise InvalidParameter(
            "--gain", gain, f"with --method euler and a {h * 1e3:.4g} ms sample interval K h = "
            f"{gain * h:.3g}; forward Euler diverges for K h >= 2: use --gain below "
            f"{2.0 / h:.4g} or --method exact (stable for any gain)")


def finite_output(t: np.ndarray, *, row0: int = 0, **arrays: np.ndarray) -> None:
    """Raise instead of writing a result with NaN or infinite values (names the first one).

    ``row0``: the row of ``t[0]`` in the whole result (a chunk of it).
    """
    from ..errors import ForceobsError

    for name, a in arrays.items():
        bad = ~np.isfinite(np.asarray(a, float).reshape(len(t), -1)).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise ForceobsError(
                f"the {name} is not finite from row {row0 + k + 1} (t = {t[k]:.6g} s) on: nothing "
                "written; check the log's torques and velocities there, the gain and the "
                "friction model")


def run(args: argparse.Namespace) -> int:
    from ..observers.momentum import iter_residual, resolve_friction
    from ..observers.wrench import WrenchEstimator
    from ..robot import load_robot

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    robot = load_robot(args.robot)
    frame = args.frame or robot.tool_frame
    robot.frame_id(frame)
    log = read_log(args, args.log, robot)
    if not (np.isfinite(args.gain) and args.gain > 0):
        raise InvalidParameter("--gain", args.gain, "give a positive gain in 1/s (e.g. 1000)")
    check_euler_gain(args.gain, float(np.max(log.dt)), args.method)
    friction = resolve_friction(robot, args.friction)
    if friction is None or str(args.friction).lower() == "none":
        why = (f"robot {robot.name!r} has no friction preset" if args.friction == "robot"
               else "--friction none")
        print(f"note: friction compensation is off ({why}); the estimate then includes the "
              "joint friction: identify it with `forceobs identify` and pass --friction FILE",
              file=sys.stderr)
    estimator = WrenchEstimator(robot, frame, components=args.components,
                                reference=args.reference, damping=args.damping)
    settings = {
        "log": str(args.log), "robot": args.robot, "frame": estimator.frame, "gain": args.gain,
        "friction": None if friction is None else friction.to_dict(),
        "components": args.components, "reference": estimator.reference,
        "torque_hold": args.torque_hold, "method": args.method, "damping": args.damping,
        "log_source": log.source,
    }
    key = "force" if args.components == "force" else "wrench"
    chunks = iter_residual(robot, log, gain=args.gain, friction=friction, method=args.method,
                           torque_hold=args.torque_hold)
    worst = _write_chunked(out, log, robot, estimator, chunks, key, settings)
    print(f"wrote {out}: {len(log)} samples, {key} at {estimator.frame} ({estimator.reference}), "
          f"worst Jacobian condition {worst:.3g}", file=sys.stderr)
    return 0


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
                finite_output(log.t[start:stop], row0=start, residual=r, **{key: est.values})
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
