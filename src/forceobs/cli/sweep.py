"""``forceobs sweep``: the sensitivity study of thesis 001, ch. 4 (the project's main job).

With no arguments: ulna7, trajectories wipe1 and wipe2, Coulomb friction -10..+10 % in 1 % steps
on each joint and on all joints, report in ``results/sweep-ulna7-<time>/``.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

from forceobs.cli.logopts import add_log_options, add_torque_hold_option, read_log
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.io.files import check_output_folder

#: Files every sweep report holds (a user's file with one of these names is refused before the
#: study).
REPORT_FILES = ("metrics.csv", "summary.json", "index.html")


def _list(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep", help="sensitivity of the force estimate to model errors (the main job)",
        description="Simulate the true robot once per trajectory, run the momentum observer "
                    "with a perturbed model at each level (one joint at a time and all joints), "
                    "and report MAE/RMSE/MAPE, the sensitivity S per joint and axis and the "
                    "uncertainty at which MAPE reaches 10 % (thesis 001, ch. 4).")
    # let "--levels -20:20:2" through: values that start like a negative number are not options
    p._negative_number_matcher = re.compile(r"^-\d[\d.:,eE+-]*$")
    add_robot_options(p, default="ulna7", help_suffix=" (ulna7)")
    p.add_argument("--trajectory", action="append", default=None, metavar="NAME",
                   help="trajectory (repeat or comma-separate; default wipe1,wipe2)")
    p.add_argument("--parameter", action="append", default=None, metavar="NAME",
                   help="coulomb, viscous, mass, payload, offset or 'all' (repeat or "
                        "comma-separate; default coulomb)")
    p.add_argument("--levels", default="-10:10:1",
                   help="START:STOP:STEP or a,b,c in %% (mm for offset); default -10:10:1")
    p.add_argument("--gain", type=float, default=1000.0, help="observer gain K in 1/s (1000)")
    p.add_argument("--method", choices=("exact", "euler"), default="exact",
                   help="observer discretisation (exact)")
    add_torque_hold_option(p)
    p.add_argument("--friction", default="robot",
                   help="true friction of the simulation = nominal of the observer ('robot')")
    p.add_argument("--window", default="contact",
                   help="MAPE window: 'contact' (contact flag minus --window-margin) or T0:T1 s")
    p.add_argument("--window-margin", type=float, default=0.5,
                   help="trim of the contact window at both ends in s (0.5)")
    p.add_argument("--mape-limit", type=float, default=10.0,
                   help="MAPE in %% defining the usable-uncertainty threshold (10)")
    p.add_argument("--dt", type=float, default=1e-4, help="simulation step in s (1e-4)")
    p.add_argument("--control-dt", type=float, default=1e-3,
                   help="control and log period in s (1e-3)")
    p.add_argument("--force", type=float, default=10.0, help="normal force in N (10)")
    p.add_argument("--frame", default=None, help="contact frame (default: the tool frame)")
    p.add_argument("--payload-mass", type=float, default=1.0,
                   help="point payload in kg for robots without a payload frame (1)")
    p.add_argument("--joint", default=None,
                   help="target of the one-joint figures (default: joint 2, as the thesis)")
    p.add_argument("--log", action="append", default=None, type=Path, metavar="LOG",
                   help="use this simulated log (.npz with ground truth) instead of simulating; "
                        "repeatable, the trajectory name comes from its settings")
    p.add_argument("--exact-rerun", action="store_true",
                   help="re-run the observer at every level instead of superposing")
    p.add_argument("--resume", action="store_true",
                   help="reuse finished parts in --out (default: the newest matching folder)")
    p.add_argument("--out", type=Path, default=None,
                   help="report folder (default results/sweep-<robot>-<time>/)")
    p.add_argument("--jobs", type=int, default=2,
                   help="processes for simulations and figures (2)")
    p.add_argument("--no-view", action="store_true",
                   help="skip the browser view of the nominal run")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (there is none when stderr is not a terminal)")
    add_log_options(p)
    p.set_defaults(func=run)


def _out_dir(args: argparse.Namespace, robot_name: str, settings) -> Path:
    from forceobs.sensitivity.sweep import check_resume, newest_matching
    from forceobs.sensitivity.sweep.run import CACHE_MARKER

    if args.out is not None:
        out = check_output_folder(args.out, command="sweep", expect=REPORT_FILES,
                                  inputs=[("--log", p) for p in args.log or ()])
        cache = out / "cache"
        if cache.exists() and not (cache / CACHE_MARKER).is_file():
            raise InvalidParameter("--out", str(out), "holds a cache/ folder that forceobs did "
                                   "not write; move it or choose another folder")
        if args.resume:
            check_resume(out, settings)             # before any work
        return out
    base = Path("results")
    stem = f"sweep-{robot_name}-"
    if args.resume:
        return newest_matching(base, stem, settings)
    return base / (stem + time.strftime("%Y%m%d-%H%M%S"))


def _first_missing(out: Path) -> Path | None:
    """What a failing sweep would leave behind: ``out`` if it does not exist yet, else
    ``out/cache`` if that does not exist yet, else ``None``."""
    out = Path(out)
    if not out.exists():
        return out
    return None if (out / "cache").exists() else out / "cache"


def _remove_made(out: Path, made: Path | None) -> None:
    """Remove what a failed sweep created: its cache (marked ours) and ``out`` if it made it
    and nothing else is in it."""
    import shutil

    from forceobs.sensitivity.sweep.run import CACHE_MARKER

    if made is None:
        return
    cache = Path(out) / "cache"
    if (cache / CACHE_MARKER).is_file():
        shutil.rmtree(cache, ignore_errors=True)
    if made == Path(out) and made.is_dir() and not any(made.iterdir()):
        made.rmdir()


def settings_from_args(args: argparse.Namespace):
    """:class:`SweepSettings` from parsed options (raises InvalidParameter on bad values)."""
    from forceobs.sensitivity import perturb
    from forceobs.sensitivity.metrics import parse_window
    from forceobs.sensitivity.sweep import SweepSettings, parse_levels

    params: list[str] = []
    for item in args.parameter or ["coulomb"]:
        for name in _list(item):
            if name == "all":
                params += list(perturb.PARAMETERS)
            else:
                params.append(perturb.check_parameter(name))
    trajs = [t for item in (args.trajectory or []) for t in _list(item)]
    for name in ("dt", "control_dt", "force", "gain", "mape_limit", "payload_mass"):
        val = getattr(args, name)
        if not val > 0:
            raise InvalidParameter(f"--{name.replace('_', '-')}", val, "must be > 0")
    if not (np.isfinite(args.window_margin) and args.window_margin >= 0):
        raise InvalidParameter("--window-margin", args.window_margin, "must be >= 0 s")
    if args.jobs < 1:
        raise InvalidParameter("--jobs", args.jobs, "must be >= 1")
    from forceobs.cli.observe import check_euler_gain

    check_euler_gain(args.gain, args.control_dt, args.method)
    from forceobs.sim.simulate import check_steps

    try:
        check_steps(args.dt, args.control_dt)
    except InvalidParameter:
        raise InvalidParameter("--dt", args.dt, f"--control-dt {args.control_dt:g} s must be a "
                               "whole multiple of the simulation step --dt") from None
    kw = dict(robot=args.robot, parameters=tuple(dict.fromkeys(params)),
              levels=parse_levels(args.levels), gain=args.gain, method=args.method,
              torque_hold=args.torque_hold, friction=args.friction,
              window=parse_window(args.window), window_margin=args.window_margin,
              mape_limit=args.mape_limit, dt=args.dt, control_dt=args.control_dt,
              force=args.force, frame=args.frame, payload_mass=args.payload_mass,
              joint=args.joint, exact_rerun=args.exact_rerun)
    if trajs:
        kw["trajectories"] = tuple(dict.fromkeys(trajs))
    return SweepSettings(**kw)


def _import_plotting() -> None:
    from forceobs.plotting import plots_available, pyplot

    if plots_available():
        pyplot()


def run(args: argparse.Namespace) -> int:
    from forceobs.sensitivity.report import console_summary, write_report
    from forceobs.sensitivity.sweep import run_sweep

    t0 = time.perf_counter()
    settings = settings_from_args(args)
    robot = robot_from_args(args, settings.robot)
    from forceobs.sensitivity.sweep import content_keys

    content_keys(settings, robot)                  # --resume needs the same model and friction
    if settings.joint is not None:
        from forceobs.sensitivity import perturb

        names = {n for p in settings.parameters for n in perturb.targets(robot, p)}
        if settings.joint not in names:
            raise InvalidParameter("--joint", settings.joint,
                                   f"use one of {', '.join(sorted(names))}")
    logs = None
    if args.log:
        logs = {}
        from forceobs.sensitivity.sweep import trajectory_name

        for path in args.log:
            log = read_log(args, path, robot)
            name = trajectory_name(log.settings.get("trajectory"), Path(path).stem)
            if name in logs:
                raise InvalidParameter("--log", str(path), f"is a second log of trajectory "
                                       f"{name!r}; give one log per trajectory")
            for column in ("wrench", "tau_ext"):
                if getattr(log, column) is None:
                    raise InvalidParameter("--log", str(path), f"has no ground-truth {column!r}; "
                                           "a sweep needs a simulated log (forceobs simulate)")
            log.settings["trajectory"] = name
            logs[name] = log
        if args.trajectory is None:
            settings.trajectories = tuple(logs)
        from forceobs.sensitivity.sweep.settings import logs_digests

        settings.logs = logs_digests(logs)           # for --resume's match, before any folder
        from forceobs.cli.observe import check_euler_gain

        for log in logs.values():                     # the logs' own steps, not --control-dt
            check_euler_gain(settings.gain, float(np.max(np.diff(log.t))), settings.method)
    if logs is None:                                 # a bad name: an error before any folder
        from forceobs.sim import builtin_task

        for name in settings.trajectories:
            builtin_task(name)                       # unknown names: InvalidParameter
    out = _out_dir(args, robot.name, settings)
    made = _first_missing(out)
    try:
        result = run_sweep(settings, out, resume=args.resume, logs=logs, robot=robot,
                           progress=not args.quiet and sys.stderr.isatty(), jobs=args.jobs,
                           warmup=_import_plotting)
        # the report records (and we print) the same timings: study, report, command total
        run_page = None
        if not args.no_view:
            from forceobs.viz import save_run_html

            run_page = save_run_html
        summ = write_report(result, out, processes=args.jobs, run_page=run_page, started=t0,
                            progress=not args.quiet and sys.stderr.isatty())
    except ForceobsError:
        _remove_made(out, made)
        raise
    print(console_summary(summ, out))
    return 0
