"""``forceobs observe``: run the momentum observer over a joint log and write the estimate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.observer_options import DEFAULT_GAIN, GAIN_HELP, gain_option, parse_span
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args, robot_reference
from forceobs.errors import InvalidParameter, first_nonfinite_row
from forceobs.io.files import record_output_file


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "observe", help="estimate the contact force/wrench from a joint log",
        description="Momentum residual observer over LOG (.npz or .csv); writes t, residual, "
                    "force or wrench, condition and the settings to OUT (.npz or .csv).")
    p.add_argument("log", type=Path, help=LOG_HELP)
    add_robot_options(p)
    p.add_argument("--frame", default=None, help="contact frame (default: the robot's tool frame)")
    p.add_argument("--gain", default=DEFAULT_GAIN, metavar="K|K1,..,Kn|auto", help=GAIN_HELP)
    p.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                   help="force bandwidth asked of --gain auto, Hz (10)")
    p.add_argument("--free", default=None, metavar="START:END",
                   help="contact-free stretch for --gain auto and --deadband auto, in s from "
                        "the log's first sample (the first 3 s)")
    p.add_argument("--deadband", default="0", metavar="RAD_S|auto",
                   help="no friction compensation while every joint is slower than this (Coulomb "
                        "friction is undefined at standstill; +-Fc reported per sample; a slow "
                        "joint of a moving arm keeps its compensation); 'auto' = 5x the "
                        "velocity noise of the stretch; 0 = off (default)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    p.add_argument("--model-error", default="auto", metavar="auto|none|S|S1,..,Sn",
                   help="per-joint RMS model error in N m put into the per-sample band "
                        "(residual_uncertainty, force_uncertainty: 95 %%, independent joints); "
                        "'auto' = the fit residual of an identified --friction file (none for "
                        "a preset)")
    p.add_argument("--components", choices=("force", "wrench"), default="force",
                   help="force: the 3 force components (N); wrench: force and moment (N, N m) "
                        "at the frame (force)")
    p.add_argument("--reference", choices=("world", "local", "local_world_aligned"),
                   default="local_world_aligned",
                   help="axes and point of the estimate: world (world axes, world origin), "
                        "local (the frame's axes and origin), local_world_aligned (world axes "
                        "at the frame's origin; the default)")
    add_torque_hold_option(p)
    p.add_argument("--method", choices=("exact", "euler"), default="exact",
                   help="discretisation: exact first-order filter or the thesis' forward Euler")
    p.add_argument("--damping", type=float, default=0.0, help="pseudo-inverse damping (0)")
    p.add_argument("--out", type=Path, required=True, help="output .npz or .csv")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help="also draw the run: residual per joint, the force with its band, the "
                        "standstill spans and the log's true contact when it has one")
    p.add_argument("--report", type=Path, default=None, metavar="HTML",
                   help="also write a one-page report: the figure and the run's figures (rate, "
                        "gain, friction, condition, force statistics)")
    add_overwrite_option(p)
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
    check_figure_options(args)
    robot = robot_from_args(args)
    out = claim_file(args, out, robot=robot)
    for option in ("plot", "report"):
        if getattr(args, option) is not None:
            setattr(args, option, claim_file(args, getattr(args, option), what=f"--{option}",
                                             robot=robot, extra=(("--out", out),)))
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
    model_error = model_error_option(args.model_error, args.friction, robot)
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
        "model_error": None if model_error is None else model_error.tolist(),
        "log_source": log.source,
    }
    key = "force" if args.components == "force" else "wrench"
    chunks = iter_residual(robot, log, gain=gain, friction=friction, method=args.method,
                           torque_hold=args.torque_hold)
    band = friction if isinstance(friction, Deadband) else None
    worst = _write_chunked(out, log, robot, estimator, chunks, key, settings, band, model_error)
    record_output_file(out, "observe")
    print(f"wrote {out}: {len(log)} samples, {key} at {estimator.frame} ({estimator.reference}), "
          f"worst Jacobian condition {worst:.3g}", file=sys.stderr)
    if model_error is not None:
        print(f"band: the model error {', '.join(f'{x:.3g}' for x in model_error)} N m RMS per "
              f"joint at 95 % (--model-error) in residual_uncertainty and {key}_uncertainty",
              file=sys.stderr)
    still: np.ndarray | None = None
    if isinstance(friction, Deadband):
        still = np.asarray(friction.inside(log.v).any(axis=1))
        slow = friction.slow(log.v).any(axis=1) & ~still
        print(f"standstill: on {still.mean():.1%} of the samples every joint is inside its "
              f"deadband ({', '.join(f'{b:.3g}' for b in friction.deadband)} rad/s) and only F0 "
              f"is compensated; on {slow.mean():.1%} more a joint is inside it while the arm "
              f"moves and keeps its compensation; the friction a slow joint may hold is "
              f"reported as +-Fc in residual_uncertainty and {key}_uncertainty", file=sys.stderr)
    if args.plot is not None or args.report is not None:
        try:
            write_figures(args, out, log, robot, estimator, key, settings, still, worst)
        except BaseException:
            out.unlink(missing_ok=True)        # ours, just written: no estimate without them
            raise
    return 0


def check_figure_options(args: argparse.Namespace) -> None:
    """``--plot`` and ``--report``: their suffixes and matplotlib, before any work."""
    from forceobs.plotting import require_plots

    for option, path, suffix in (("--plot", args.plot, ".png"),
                                 ("--report", args.report, ".html")):
        if path is not None and Path(path).suffix.lower() != suffix:
            raise InvalidParameter(option, str(path), f"give a {suffix} file name")
    if args.plot is not None or args.report is not None:
        require_plots()


def _read_estimate(out: Path, key: str) -> dict[str, np.ndarray]:
    """The arrays of the estimate just written (``.npz`` or ``.csv``)."""
    if out.suffix.lower() == ".npz":
        with np.load(out, allow_pickle=False) as d:
            return {k: d[k] for k in d.files if k != "settings"}
    with open(out) as fh:
        fh.readline()                          # the settings line
        cols = fh.readline().strip().split(",")
        data = np.loadtxt(fh, delimiter=",", ndmin=2)

    def pick(prefix: str) -> np.ndarray:
        idx = [i for i, c in enumerate(cols) if c.startswith(prefix)]
        return data[:, idx]

    arrays = {"t": data[:, 0], "residual": pick("residual_"), key: pick(f"{key}_f")}
    band = [i for i, c in enumerate(cols) if c.startswith(f"{key}_uncertainty_f")]
    residual = [i for i, c in enumerate(cols) if c.startswith("residual_") and
                not c.startswith("residual_uncertainty_")]
    arrays["residual"] = data[:, residual]
    arrays[key] = data[:, [i for i, c in enumerate(cols)
                           if c in (f"{key}_fx", f"{key}_fy", f"{key}_fz")]]
    if band:
        arrays[f"{key}_uncertainty"] = data[:, band]
    return arrays


def write_figures(args: argparse.Namespace, out: Path, log, robot, estimator, key: str,
                  settings: dict, still: np.ndarray | None, worst: float) -> None:
    """``--plot`` and ``--report`` of the estimate written to ``out``."""
    from forceobs.viz.run_report import estimate_figure, report_page, write_bytes

    est = _read_estimate(out, key)
    truth = None
    if (log.wrench is not None and log.frame == estimator.frame
            and estimator.reference == "local_world_aligned"):
        truth = log.wrench[:, :3]
    png = estimate_figure(est["t"], est["residual"], est[key], band=est.get(f"{key}_uncertainty"),
                          standstill=still, contact=log.contact, true_force=truth,
                          dof_names=robot.dof_names, frame=estimator.frame,
                          title=f"{Path(args.log).name} on {robot.name}: residual per joint "
                                f"and force at {estimator.frame}")
    from forceobs.io.files import record_output_file

    if args.plot is not None:
        write_bytes(args.plot, png)
        record_output_file(args.plot, "observe")
    if args.report is not None:
        mag = np.linalg.norm(est[key][:, :3], axis=1)
        free = ~log.contact if log.contact is not None else np.ones(len(mag), bool)
        dt = np.diff(log.t)
        gain = settings["gain"]
        rows = [("log", str(args.log)), ("robot", f"{robot.name} ({settings['robot']})"),
                ("samples", f"{len(log.t)} over {log.t[-1] - log.t[0]:.3f} s, median step "
                            f"{1e3 * np.median(dt):.3g} ms (max {1e3 * dt.max():.3g} ms)"),
                ("estimate", f"{key} at {estimator.frame} ({estimator.reference} axes)"),
                ("gain", f"{gain:g} 1/s" if isinstance(gain, float) else
                 ", ".join(f"{g:.4g}" for g in gain) + " 1/s"),
                ("friction", "none" if settings["friction"] is None
                 else str(settings["friction"].get("kind"))),
                ("worst Jacobian condition", f"{worst:.3g}")]
        if still is not None:
            rows.append(("standstill", f"{still.mean():.1%} of the samples have a joint in "
                                       "the deadband (band drawn around |f|)"))
        where = "without contact (the log's truth)" if log.contact is not None else "all samples"
        if free.any():
            rows.append((f"|f| {where}", f"median {np.median(mag[free]):.3g} N, 95th pct "
                                         f"{np.percentile(mag[free], 95):.3g} N, max "
                                         f"{mag[free].max():.3g} N"))
        if truth is not None and log.contact is not None and log.contact.any():
            err = np.linalg.norm(est[key][:, :3] - truth, axis=1)[log.contact]
            rows.append(("force error in contact", f"RMS {np.sqrt(np.mean(err ** 2)):.3g} N, "
                                                   f"max {err.max():.3g} N"))
        rows.append(("estimate file", str(out)))
        page = report_page(png, rows, f"forceobs observe: {Path(args.log).name}")
        write_bytes(args.report, page.encode("utf-8"))
        record_output_file(args.report, "observe")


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


def model_error_option(text: str, friction: str, robot) -> np.ndarray | None:
    """``--model-error``: RMS per joint in N m, or ``auto`` (the ``residual_rms`` an identified
    friction file records per joint), ``none``."""
    text = str(text)
    if text == "none":
        return None
    if text == "auto":
        path = Path(str(friction))
        if path.suffix.lower() != ".json" or not path.is_file():
            return None
        try:
            joints = json.loads(path.read_text())["identification"]["joints"]
            rms = np.array([float(joints[n]["residual_rms"]) for n in robot.dof_names])
        except (KeyError, TypeError, ValueError):
            return None                 # a friction file without a fit record
        return rms if np.isfinite(rms).all() and (rms >= 0).all() else None
    try:
        values = np.array([float(x) for x in text.split(",")])
    except ValueError:
        values = np.array([np.nan])
    if len(values) == 1:
        values = np.full(robot.nv, values[0])
    if values.shape != (robot.nv,) or not np.isfinite(values).all() or (values < 0).any():
        raise InvalidParameter("--model-error", text, f"give auto, none, or one or {robot.nv} "
                               "comma-separated RMS values >= 0 in N m")
    return values


def _write_chunked(out: Path, log, robot, estimator, chunks, key: str,
                   settings: dict, deadband=None, model_error=None) -> float:
    """Residual and estimate chunk by chunk straight into ``out`` (memory O(chunk) beyond the
    log); with a :class:`~forceobs.friction.law.Deadband` or a per-joint ``model_error`` (N m)
    also the bands of the residual and of the estimate (``+-Fc`` of slow joints plus the model
    error at 95 %). Returns the worst Jacobian condition number."""
    from scipy.stats import norm

    from forceobs.io.chunked import ChunkedCsv, ChunkedNpz
    from forceobs.io.files import atomic_path
    from forceobs.io.log import log_clock
    from forceobs.observers.uncertainty import force_band

    banded = deadband is not None or model_error is not None
    z = float(norm.ppf(0.975))

    n = len(log)
    axes = ("fx", "fy", "fz", "mx", "my", "mz")[: estimator.width]
    worst = -np.inf
    bar = None
    if sys.stderr.isatty() and n > 1_000_000:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="observe", unit="sample", unit_scale=True, file=sys.stderr,
                   leave=False)
    clock = log_clock(log, log.t)              # the log's own clock, when not from 0
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".npz":
            widths = {"residual": robot.nv, key: estimator.width, "condition": None}
            if banded:
                widths.update({"residual_uncertainty": robot.nv,
                               f"{key}_uncertainty": estimator.width})
            writer: ChunkedNpz | ChunkedCsv = ChunkedNpz(tmp, n, widths,
                                {"t": log.t, **clock, "settings": np.array(json.dumps(settings))})
        else:
            cols = (["t", *clock] + [f"residual_{d}" for d in robot.dof_names]
                    + [f"{key}_{a}" for a in axes] + ["condition"])
            if banded:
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
                if banded:
                    b = (deadband.uncertainty(log.v[start:stop]) if deadband is not None
                         else np.zeros_like(r))
                    rb = b if model_error is None else b + z * model_error
                    extra = {"residual_uncertainty": rb,
                             f"{key}_uncertainty": force_band(estimator, log.q[start:stop], b,
                                                              model_error)}
                if isinstance(writer, ChunkedNpz):
                    writer.write(residual=r, **{key: est.values}, condition=est.condition,
                                 **extra)
                else:
                    writer.write(log.t[start:stop],
                                 *(c[start:stop] for c in clock.values()), r, est.values,
                                 est.condition, *extra.values())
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
