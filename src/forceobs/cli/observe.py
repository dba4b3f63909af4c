"""``forceobs observe``: run the momentum observer over a joint log and write the estimate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.robot_options import add_robot_options, robot_from_args, robot_reference
from forceobs.errors import InvalidParameter, first_nonfinite_row


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "observe", help="estimate the contact force/wrench from a joint log",
        description="Momentum residual observer over LOG (.npz or .csv); writes t, residual, "
                    "force or wrench, condition and the settings to OUT (.npz or .csv).")
    p.add_argument("log", type=Path, help=LOG_HELP)
    add_robot_options(p)
    p.add_argument("--frame", default=None, help="contact frame (default: the robot's tool frame)")
    p.add_argument("--gain", default="1000", metavar="K|K1,..,Kn|auto",
                   help="observer gain K in 1/s, one or one per joint (1000); 'auto' picks it "
                        "per joint from the noise on a contact-free stretch (see --free)")
    p.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                   help="force bandwidth asked of --gain auto, Hz (10)")
    p.add_argument("--free", default=None, metavar="START:END",
                   help="contact-free stretch for --gain auto and --deadband auto, in s from "
                        "the log's first sample (the first 3 s)")
    p.add_argument("--deadband", default="0", metavar="RAD_S|auto",
                   help="no friction compensation for joints slower than this (Coulomb friction "
                        "is undefined at standstill; +-Fc reported per sample); 'auto' = 5x the "
                        "velocity noise of the stretch; 0 = off (default)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    p.add_argument("--components", choices=("force", "wrench"), default="force")
    p.add_argument("--reference", choices=("world", "local", "local_world_aligned"),
                   default="local_world_aligned")
    add_torque_hold_option(p)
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
    from forceobs.errors import ForceobsError

    for name, a in arrays.items():
        k = first_nonfinite_row(a)
        if k is not None:
            raise ForceobsError(
                f"the {name} is not finite from row {row0 + k + 1} (t = {t[k]:.6g} s) on: nothing "
                "written; check the log's torques and velocities there, the gain and the "
                "friction model")


def run(args: argparse.Namespace) -> int:
    from forceobs.friction import load_friction
    from forceobs.friction.law import Deadband, with_deadband
    from forceobs.observers.gain import DEFAULT_BANDWIDTH, choose_gain
    from forceobs.observers.momentum import iter_residual
    from forceobs.observers.wrench import WrenchEstimator

    out = Path(args.out)
    if out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(out), "use a .npz or .csv file name")
    robot = robot_from_args(args)
    frame = args.frame or robot.tool_frame
    robot.frame_id(frame)
    log = read_log(args, args.log, robot)
    free = parse_span(args.free, "--free")
    if args.bandwidth is not None and args.gain != "auto":
        raise InvalidParameter("--bandwidth", args.bandwidth, "is used with --gain auto only")
    friction = load_friction(args.friction, robot)
    if friction is None or str(args.friction).lower() == "none":
        why = (f"robot {robot.name!r} has no friction preset" if args.friction == "robot"
               else "--friction none")
        print(f"note: friction compensation is off ({why}); the estimate then includes the "
              "joint friction: identify it with `forceobs identify` and pass --friction FILE",
              file=sys.stderr)
    friction = with_deadband(friction, deadband_option(args.deadband, log, free, robot.nv))
    choice = None
    gain: float | np.ndarray
    if args.gain == "auto":
        bandwidth = DEFAULT_BANDWIDTH if args.bandwidth is None else args.bandwidth
        choice = choose_gain(robot, log, bandwidth=bandwidth, free=free,
                             friction=friction, frame=frame, torque_hold=args.torque_hold)
        print(choice.summary(), file=sys.stderr)
        gain = choice.gain
    else:
        gain = gain_option(args.gain, robot.nv)
    check_euler_gain(float(np.max(gain)), float(np.max(log.dt)), args.method)
    estimator = WrenchEstimator(robot, frame, components=args.components,
                                reference=args.reference, damping=args.damping)
    settings = {
        "log": str(args.log), "robot": robot_reference(args, robot), "frame": estimator.frame,
        "gain": gain.tolist() if isinstance(gain, np.ndarray) and gain.ndim else float(gain),
        "gain_auto": None if choice is None else choice.to_dict(),
        "friction": None if friction is None else friction.to_dict(),
        "components": args.components, "reference": estimator.reference,
        "torque_hold": args.torque_hold, "method": args.method, "damping": args.damping,
        "log_source": log.source,
    }
    key = "force" if args.components == "force" else "wrench"
    chunks = iter_residual(robot, log, gain=gain, friction=friction, method=args.method,
                           torque_hold=args.torque_hold)
    band = friction if isinstance(friction, Deadband) else None
    worst = _write_chunked(out, log, robot, estimator, chunks, key, settings, band)
    print(f"wrote {out}: {len(log)} samples, {key} at {estimator.frame} ({estimator.reference}), "
          f"worst Jacobian condition {worst:.3g}", file=sys.stderr)
    if isinstance(friction, Deadband):
        still = friction.inside(log.v).any(axis=1)
        print(f"standstill: {still.mean():.1%} of the samples have a joint inside the deadband "
              f"({', '.join(f'{b:.3g}' for b in friction.deadband)} rad/s); their friction is "
              f"reported as +-Fc in residual_uncertainty and {key}_uncertainty", file=sys.stderr)
    return 0


def parse_span(text: str | None, option: str) -> tuple[float, float] | None:
    """``START:END`` in s as two floats (``None`` stays ``None``)."""
    if text is None:
        return None
    parts = str(text).split(":")
    try:
        t0, t1 = (float(x) for x in parts)
    except ValueError:
        raise InvalidParameter(option, text, "give START:END in seconds, e.g. 0:3") from None
    if not t0 < t1:
        raise InvalidParameter(option, text, "START must be before END")
    return t0, t1


def gain_option(text: str, nv: int) -> float | np.ndarray:
    """``--gain``: one number or one per joint (comma separated), in 1/s."""
    from forceobs.observers.momentum import gains_vector

    try:
        values = [float(x) for x in str(text).split(",")]
    except ValueError:
        raise InvalidParameter("--gain", text, f"give K in 1/s, {nv} comma-separated values, "
                                               "or auto") from None
    if len(values) == 1:
        gains_vector(values[0], nv)  # validates
        return values[0]
    return gains_vector(np.array(values), nv)


def deadband_option(text: str, log, free: tuple[float, float] | None, nv: int
                    ) -> np.ndarray:
    """``--deadband``: a velocity in rad/s, or ``auto`` (5x the velocity noise per joint)."""
    from forceobs.observers.gain import estimate_noise

    if str(text) == "auto":
        return 5.0 * estimate_noise(log, free).sigma_v
    try:
        band = float(text)
    except ValueError:
        band = float("nan")
    if not (np.isfinite(band) and band >= 0):
        raise InvalidParameter("--deadband", text, "give a velocity >= 0 in rad/s or auto")
    return np.full(nv, band)


def _write_chunked(out: Path, log, robot, estimator, chunks, key: str,
                   settings: dict, deadband=None) -> float:
    """Residual and estimate chunk by chunk straight into ``out`` (memory O(chunk) beyond the
    log); with a :class:`~forceobs.friction.law.Deadband` also the ``+-Fc`` bands of the residual
    and of the estimate. Returns the worst Jacobian condition number."""
    from forceobs.io.chunked import ChunkedCsv, ChunkedNpz
    from forceobs.io.files import atomic_path
    from forceobs.observers.uncertainty import force_bound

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
            widths = {"residual": robot.nv, key: estimator.width, "condition": None}
            if deadband is not None:
                widths.update({"residual_uncertainty": robot.nv,
                               f"{key}_uncertainty": estimator.width})
            writer: ChunkedNpz | ChunkedCsv = ChunkedNpz(tmp, n, widths,
                                {"t": log.t, "settings": np.array(json.dumps(settings))})
        else:
            cols = (["t"] + [f"residual_{d}" for d in robot.dof_names]
                    + [f"{key}_{a}" for a in axes] + ["condition"])
            if deadband is not None:
                cols += [f"residual_uncertainty_{d}" for d in robot.dof_names]
                cols += [f"{key}_uncertainty_{a}" for a in axes]
            writer = ChunkedCsv(tmp, cols, settings)
        try:
            for start, r in chunks:
                stop = start + len(r)
                est = estimator.batch(log.q[start:stop], r)
                finite_output(log.t[start:stop], row0=start, residual=r, **{key: est.values})
                if len(est.condition):
                    worst = max(worst, float(np.nanmax(est.condition)))
                extra: dict[str, np.ndarray] = {}
                if deadband is not None:
                    b = deadband.uncertainty(log.v[start:stop])
                    extra = {"residual_uncertainty": b,
                             f"{key}_uncertainty": force_bound(estimator, log.q[start:stop], b)}
                if isinstance(writer, ChunkedNpz):
                    writer.write(residual=r, **{key: est.values}, condition=est.condition,
                                 **extra)
                else:
                    writer.write(log.t[start:stop], r, est.values, est.condition,
                                 *extra.values())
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
