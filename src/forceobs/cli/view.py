"""``forceobs view``: watch a run in the browser (Meshcat), or write it as a static HTML page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from forceobs.cli.logopts import LOG_HELP, add_log_options, read_log
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="show a run (robot, contact trail, true/estimated force) in the browser",
        description="Draw RUN (a joint log) with its table, tool trail (green free air, red "
                    "contact), true force and, with --estimate, the estimated force; animate it. "
                    "Serves it on 127.0.0.1 until Ctrl-C, or writes a self-contained page with "
                    "--html.")
    p.add_argument("log", type=Path, metavar="RUN", help=LOG_HELP)
    p.add_argument("--estimate", type=Path, default=None, metavar="EST",
                   help="output of `forceobs observe` (.npz or .csv) to draw beside the truth")
    p.add_argument("--localize", type=Path, default=None, metavar="LOC",
                   help="output of `forceobs localize` (.npz): particles, estimated contact "
                        "point and force (the log's true pushes are drawn with or "
                        "without it)")
    add_robot_options(p, required=False, help_suffix=" (default: the log's settings['robot'])")
    p.add_argument("--frame", default=None, help="contact frame (default: the log's frame)")
    p.add_argument("--html", type=Path, default=None, metavar="OUT.html",
                   help="write a self-contained animated page and exit (no server)")
    p.add_argument("--zmq-url", default=None,
                   help="send the scene to a running Meshcat server (tcp://127.0.0.1:6000)")
    p.add_argument("--port", type=int, default=None,
                   help="web port on 127.0.0.1 (default: first free from 7000; a taken port "
                        "given here is an error)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="playback speed: 1 real time, 0.25 four times slower (1)")
    p.add_argument("--fps", type=float, default=30.0, help="animation frames per second (30)")
    p.add_argument("--residual", action="store_true",
                   help="also draw the estimate's residual as arrows along the joint axes")
    p.add_argument("--no-play", action="store_true", help="load the animation paused")
    add_overwrite_option(p)
    add_log_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from forceobs.errors import InvalidParameter
    from forceobs.viz.server import Stopped, stop_on_signals

    if args.html is not None and (args.zmq_url or args.port is not None):
        raise InvalidParameter("--html", str(args.html),
                               "writes a page without a server; drop --zmq-url/--port")
    if args.html is not None and args.html.is_dir():
        raise InvalidParameter("--html", str(args.html), "is a folder; give a file name OUT.html")
    if args.html is not None and args.html.suffix.lower() not in (".html", ".htm"):
        raise InvalidParameter("--html", str(args.html), "use a .html file name")
    if args.html is not None:
        args.html = claim_file(args, args.html, what="--html")
    log = read_log(args, args.log)
    name = args.robot or log.settings.get("robot")
    if not name:
        raise InvalidParameter("--robot", None, f"{args.log} names no robot in its settings; "
                                                "pass --robot NAME or a URDF path")
    if args.robot is None and args.lock is None and log.settings.get("robot_locked"):
        # a simulated log of a robot with joints locked at the CLI (--lock): the same model
        locked = log.settings["robot_locked"]
        if not isinstance(locked, dict):
            raise InvalidParameter("settings robot_locked", locked, f"{args.log}: must map "
                                   "joint names to values ({\"joint3\": 0.0}); fix the log's "
                                   "settings or pass --robot/--lock")
        args.lock = [f"{k}={v}" for k, v in locked.items()]
    robot = robot_from_args(args, str(name))
    if args.html is not None:
        claim_file(args, args.html, what="--html", robot=robot)
    log = log.for_robot(robot)
    serve = args.html is None and args.zmq_url is None
    with stop_on_signals():                # kill / closed terminal stop the server like Ctrl-C
        try:
            return _show(args, log, robot, serve)
        except Stopped as stop:
            print(f"stopped ({stop})", file=sys.stderr)
            return 128 + stop.signum


def _show(args: argparse.Namespace, log: JointLog, robot: Robot, serve: bool) -> int:
    from forceobs.signals import check_stopped
    from forceobs.viz import View
    from forceobs.viz.server import Stopped

    check_stopped()                    # a signal an import swallowed (trimesh catches them all)
    view = View(robot, serve=serve, zmq_url=args.zmq_url, port=args.port)
    try:
        check_stopped()
        view.show_log(log, frame=args.frame)
        if args.estimate is not None:
            view.show_estimate(args.estimate, residual_arrows=args.residual)
        if args.localize is not None:
            from forceobs.viz.contact import show_localization

            show_localization(view, args.localize)
        else:                          # a simulated push log: its true pushes
            from forceobs.viz.contact import show_pushes

            show_pushes(view)
        view.animate(speed=args.speed, fps=args.fps, play=not args.no_play)
        if args.html is not None:
            view.save_html(args.html)
            from forceobs.io.files import record_output_file

            record_output_file(args.html, "view")
            print(f"wrote {args.html}")
            return 0
        print(f"open {view.url}", flush=True)
        if view.server is None:  # an external server keeps the scene
            return 0
        print("serving on 127.0.0.1 only; Ctrl-C to stop", file=sys.stderr, flush=True)
        try:
            check_stopped()
            view.server.wait()
        except Stopped:
            raise
        except KeyboardInterrupt:
            print("stopped", file=sys.stderr)
        return 0
    finally:
        view.close()
