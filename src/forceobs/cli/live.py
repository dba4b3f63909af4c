"""``forceobs live``: joint states in, estimates out, sample by sample (docs/live.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.cli.logopts import add_log_options, add_torque_hold_option, read_log
from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args, robot_reference
from forceobs.cli.uncertainty_options import add_uncertainty_options, uncertainty_from_args
from forceobs.errors import InvalidParameter

SOURCE_HELP = ("ros2:TOPIC (sensor_msgs/msg/JointState over DDS, e.g. ros2:/joint_states) or "
               "replay:LOG (any log forceobs reads, played at its own clock; see --speed)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "live", help="the observer beside a running robot: joint states in, estimates out",
        description="Momentum observer, wrench at --frame and (with --detect) contact events per "
                    "sample of a live JointState stream or a replayed log. Publishes over DDS "
                    "with ROS 2's topic and type names (--publish), writes the stream to --out "
                    "in chunks, prints events and a status line once a second.")
    p.add_argument("source", metavar="SOURCE", help=SOURCE_HELP)
    add_robot_options(p)
    p.add_argument("--frame", default=None, help="wrench frame (default: the robot's tool frame)")
    p.add_argument("--gain", default="1000", metavar="K|K1,..,Kn",
                   help="observer gain K in 1/s, one or one per joint (1000)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    p.add_argument("--reference", choices=("world", "local", "local_world_aligned"),
                   default="local_world_aligned", help="axes and point of the wrench "
                   "(local_world_aligned: world axes at the frame's origin)")
    p.add_argument("--components", choices=("wrench", "force"), default="wrench",
                   help="wrench (force and moment) or force only (moments sent as NaN)")
    p.add_argument("--model-error", default="none", metavar="S|S1,..,Sn|none",
                   help="per-joint RMS model error in N m put into the wrench's 95 %% band "
                        "(none)")
    add_torque_hold_option(p)
    p.add_argument("--method", choices=("exact", "euler"), default="exact",
                   help="discretisation: exact first-order filter or forward Euler")
    s = p.add_argument_group("stream")
    s.add_argument("--speed", type=float, default=1.0,
                   help="replay: clock factor (1 = the log's clock, 4 = four times faster, "
                        "0 = as fast as it computes)")
    s.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="nominal input rate for the missing-sample estimate (default: the "
                        "mean step of the first 100 intervals); give it for a real robot")
    s.add_argument("--gap", type=float, default=0.1, metavar="S",
                   help="a stamp interval longer than this resets the observer (0.1 s)")
    s.add_argument("--on-gap", choices=("reset", "warn"), default="reset",
                   help="reset: reseed the observer after a gap (default); warn: carry on")
    s.add_argument("--queue", type=int, default=1000,
                   help="ros2: samples the reader holds (1000: 1 s at 1 kHz); more are "
                        "dropped by DDS and counted")
    s.add_argument("--priority", type=int, default=None, metavar="1..99",
                   help="run under SCHED_FIFO at this real-time priority (Linux; root, "
                        "CAP_SYS_NICE or ulimit -r): no sample waits for other processes")
    s.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after this many s (default: at the end of a replay, Ctrl-C)")
    s.add_argument("--idle", type=float, default=None, metavar="S",
                   help="stop when no sample came for this many s (after the first)")
    o = p.add_argument_group("outputs")
    o.add_argument("--out", type=Path, default=None, help="stream to a .npz or .csv file")
    add_overwrite_option(o)
    o.add_argument("--publish", default=None, metavar="PREFIX",
                   help="publish over DDS under PREFIX (e.g. /forceobs): PREFIX/wrench and "
                        "PREFIX/wrench_uncertainty (geometry_msgs/msg/WrenchStamped), "
                        "PREFIX/residual (sensor_msgs/msg/JointState, effort = residual), "
                        "PREFIX/contact (diagnostic_msgs/msg/DiagnosticStatus per event), "
                        "/diagnostics (diagnostic_msgs/msg/DiagnosticArray, once a second); "
                        "default with a ros2: source: /forceobs")
    o.add_argument("--domain", type=int, default=None,
                   help="DDS domain id (default: ROS_DOMAIN_ID or 0)")
    o.add_argument("--node", default="forceobs", metavar="[/NS/]NAME",
                   help="the ROS 2 node name announced on ros_discovery_info (ros2 node list "
                        "shows it; default forceobs)")
    o.add_argument("--ros-distro", default=None, metavar="DISTRO",
                   help="ROS 2 distribution of the announcement's layout (default: "
                        "ROS_DISTRO, else humble; the node id has 24 bytes up to humble, 16 "
                        "from iron)")
    o.add_argument("--view", action="store_true",
                   help="draw the arm and the force live in a Meshcat view served on 127.0.0.1 "
                        "(its address printed on stderr)")
    o.add_argument("--view-rate", type=float, default=30.0, metavar="HZ",
                   help="redraws of the view per second at most (30; drawn by a thread: the "
                        "estimate never waits for it)")
    o.add_argument("--quiet", action="store_true", help="no status line on stderr")
    d = p.add_argument_group("detection (docs/detection.md)")
    d.add_argument("--detect", action="store_true",
                   help="contact detection and the touched link at the input rate")
    d.add_argument("--free", type=Path, default=None,
                   help="contact-free log of the same robot to measure the residual's noise on "
                        "(needed with --detect unless --noise is given)")
    d.add_argument("--noise", default=None, metavar="S|S1,..,Sn",
                   help="the residual's noise standard deviation per joint, N m")
    d.add_argument("--n-sigma", type=float, default=4.0, help="noise margin in sigmas (4)")
    d.add_argument("--min-samples", type=int, default=2,
                   help="consecutive samples outside the bounds for an alarm (2)")
    d.add_argument("--localize", action="store_true",
                   help="with --detect: the contact point by the localizer (docs/contact.md) "
                        "in a worker process, at the rate it sustains (PREFIX/contact "
                        "'localized' events, the file's point and point_t)")
    add_uncertainty_options(p)
    add_log_options(p)
    p.set_defaults(func=run)


def _values(text: str, option: str, nv: int) -> np.ndarray:
    try:
        values = np.array([float(x) for x in str(text).split(",")])
    except ValueError:
        values = np.array([np.nan])
    if len(values) == 1:
        values = np.full(nv, values[0])
    if values.shape != (nv,) or not np.isfinite(values).all() or (values < 0).any():
        raise InvalidParameter(option, text, f"give one or {nv} comma-separated values >= 0")
    return values


def _source_kind(text: str) -> tuple[str, str]:
    kind, sep, rest = str(text).partition(":")
    if not sep or kind not in ("ros2", "replay") or not rest:
        raise InvalidParameter("SOURCE", text, "give ros2:TOPIC (e.g. ros2:/joint_states) or "
                               "replay:LOG")
    return kind, rest


def run(args: argparse.Namespace) -> int:
    from forceobs.cli.observer_options import gain_option
    from forceobs.io.files import atomic_path, record_output_file
    from forceobs.live.replay import ReplaySource
    from forceobs.live.run import Stop, run_live
    from forceobs.live.stream import LiveEstimator

    kind, where = _source_kind(args.source)
    if args.out is not None and Path(args.out).suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(args.out), "use a .npz or .csv file name")
    for name in ("duration", "idle"):
        x = getattr(args, name)
        if x is not None and not (np.isfinite(x) and x > 0):
            raise InvalidParameter(f"--{name}", x, "give a time > 0 s")
    if not (np.isfinite(args.speed) and args.speed >= 0):
        raise InvalidParameter("--speed", args.speed, "give a factor >= 0 (0 = no pacing)")
    if not (np.isfinite(args.gap) and args.gap > 0):
        raise InvalidParameter("--gap", args.gap, "give a time > 0 s")
    if not (np.isfinite(args.view_rate) and args.view_rate > 0):
        raise InvalidParameter("--view-rate", args.view_rate, "give a rate > 0 Hz")
    if not args.queue >= 1:
        raise InvalidParameter("--queue", args.queue, "give a number of samples >= 1")
    if args.priority is not None and not 1 <= args.priority <= 99:
        raise InvalidParameter("--priority", args.priority, "give a real-time priority 1..99")
    publish = args.publish if args.publish is not None else ("/forceobs" if kind == "ros2"
                                                             else None)
    if kind == "ros2" or publish is not None:
        from forceobs.live.dds import node_name, ros_distro

        node, distro = node_name(args.node), ros_distro(args.ros_distro)
    if args.localize and not args.detect:
        raise InvalidParameter("--localize", "on", "needs --detect (it localizes the contacts "
                               "the detector raises)")
    if args.detect and args.free is None and args.noise is None:
        raise InvalidParameter("--detect", "on", "needs the residual's noise: --free "
                               "CONTACT_FREE_LOG or --noise S (N m per joint)")
    robot = robot_from_args(args)
    if kind == "replay":
        args.log = where                 # an input: never an output
    out = None if args.out is None else claim_file(args, args.out, robot=robot)
    gain = gain_option(args.gain, robot.nv)
    model_error = None if args.model_error == "none" else _values(
        args.model_error, "--model-error", robot.nv)
    detector = None
    if args.detect:
        from forceobs.observers.contact import ContactDetector

        noise = (read_log(args, args.free, robot) if args.free is not None
                 else _values(args.noise, "--noise", robot.nv))
        if args.min_samples < 1:
            raise InvalidParameter("--min-samples", args.min_samples, "give an integer >= 1")
        detector = ContactDetector(robot, noise, uncertainty=uncertainty_from_args(args, robot),
                                   gain=gain, friction=args.friction, method=args.method,
                                   torque_hold=args.torque_hold, n_sigma=args.n_sigma,
                                   min_samples=args.min_samples,
                                   payload_mass=args.payload_mass)
    est = LiveEstimator(robot, args.frame, gain=gain, friction=args.friction,
                        method=args.method, torque_hold=args.torque_hold,
                        reference=args.reference, components=args.components,
                        model_error=model_error, detector=detector, rate=args.rate,
                        gap=args.gap, on_gap=args.on_gap)
    est.warm()
    localizer = None
    if args.localize and detector is not None:
        from forceobs.live.localize import LocalizerWorker

        print("live: starting the localizer's worker", file=sys.stderr)
        below = args.priority - 1 if args.priority is not None and args.priority > 1 else None
        localizer = LocalizerWorker(robot.copy(), detector.sigma, gain=gain,
                                    friction=args.friction, priority=below)
    participant = None
    if args.priority is not None:
        from forceobs.live.run import realtime

        realtime(args.priority)        # before the participant: DDS' threads inherit it
    announce = None
    if kind == "ros2" or publish is not None:
        from forceobs.live.dds import participant as make_participant

        participant = make_participant(args.domain)
    source: Any = None
    if kind == "replay":
        source = ReplaySource(read_log(args, where, robot), args.speed)
    else:
        from forceobs.live.dds import ros_topic

        ros_topic(where)                                # a bad name: before any set-up
    sinks: list = [ConsoleSink(robot, quiet=args.quiet)]
    if publish is not None:
        from forceobs.live.dds import DdsSink

        sinks.append(DdsSink(participant, publish, robot, est.frame))
    settings = {"source": str(args.source), "robot": robot_reference(args, robot),
                "frame": est.frame, "reference": est.estimator.reference,
                "gain": gain.tolist() if isinstance(gain, np.ndarray) else float(gain),
                "friction": str(args.friction), "method": args.method,
                "torque_hold": args.torque_hold, "detect": bool(args.detect),
                "link_names": est.link_names, "gap": args.gap, "on_gap": args.on_gap,
                "localize": bool(args.localize)}
    stop = Stop()
    stop.install()
    try:
        if args.view:
            from forceobs.live.view import ViewSink
            from forceobs.viz import View

            view = View(robot, serve=True)
            if view.server is not None and args.priority is not None:
                from forceobs.live.run import ordinary

                ordinary(view.server.proc.pid)      # the server: below the loop's priority
            print(f"live view: {view.url}", file=sys.stderr)
            sinks.append(ViewSink(view, est.frame, est.estimator.reference, args.view_rate))
        if source is None:
            # the reader last, after the start-up garbage is collected: samples queue from here
            import gc

            from forceobs.live.dds import JointStateSource

            gc.collect()
            source = JointStateSource(participant, where, robot, depth=args.queue,
                                      counters=est.counters)
        if participant is not None:
            from forceobs.live.dds import DdsSink, NodeAnnouncement

            dds = [k for k in sinks if isinstance(k, DdsSink)]
            announce = NodeAnnouncement(
                participant, *node, readers=[source.reader] if kind == "ros2" else [],
                writers=dds[0].writers if dds else [], distro=distro)
        if out is None:
            st = run_live(est, source, sinks, model=robot.name, gain=settings["gain"],
                          duration=args.duration, idle=args.idle, stop=stop,
                          localizer=localizer)
        else:
            from forceobs.live.writer import StreamWriter

            with atomic_path(out) as tmp:
                writer = StreamWriter(tmp, out.suffix, list(robot.dof_names), settings)
                sinks.append(FileSink(writer))
                try:
                    st = run_live(est, source, sinks, model=robot.name, gain=settings["gain"],
                                  duration=args.duration, idle=args.idle, stop=stop,
                                  localizer=localizer)
                    writer.close({"counters": est.counters.as_dict()})
                except BaseException:
                    writer.abort()
                    raise
            record_output_file(out, "live")
    finally:
        stop.restore()
        if announce is not None:
            announce.close()
        if localizer is not None:
            localizer.close()
        if source is not None:
            source.close()
        for k in sinks:
            close = getattr(k, "close", None)
            if close is not None:
                close()
    c = est.counters
    print(f"live: {c.accepted} samples ({c.received} received, {c.dropped} dropped, "
          f"{c.missing} missing, {c.late} late, {c.repeated} repeated, {c.rejected} rejected, "
          f"{c.gaps} gaps, {c.resets} resets)" + (f"; wrote {out}" if out is not None else ""),
          file=sys.stderr)
    if localizer is not None:
        v = st.values
        print(f"localizer: {v['localizer_done']} of {v['localizer_offered']} detected samples "
              f"localized, {v['localizer_compute_ms']} ms each on average (the others came "
              "while it was busy)", file=sys.stderr)
    del st
    return 0


class ConsoleSink:
    """Events and (unless ``quiet``) the status once a second, on stderr."""

    def __init__(self, robot, quiet: bool = False) -> None:
        self.quiet = quiet
        self._told = False

    def write(self, out) -> None:
        pass

    def event(self, ev) -> None:
        if ev.kind == "localized":
            if not self._told:            # the first answer of a contact; the rest in the file
                self._told = True
                p = ", ".join(f"{x:.3f}" for x in ev.point)
                print(f"contact at t = {ev.t:.3f} s localized: link {ev.link or '?'}, point "
                      f"[{p}] m{' (ambiguous)' if ev.ambiguous else ''}", file=sys.stderr)
            return
        self._told = False
        if ev.kind == "detected":
            f = np.linalg.norm(ev.force)
            print(f"contact at t = {ev.t:.3f} s: link {ev.link or '?'} (confidence "
                  f"{ev.confidence:.2f}{', ambiguous' if ev.ambiguous else ''}), |f| = {f:.3g} N",
                  file=sys.stderr)
        else:
            print(f"contact released at t = {ev.t:.3f} s", file=sys.stderr)

    def status(self, st) -> None:
        if not self.quiet:
            v = st.values
            print(f"live: {v['rate_hz']} Hz, {v['accepted']} samples, {v['dropped']} dropped, "
                  f"{v['missing']} missing, {v['late']} late, delay median "
                  f"{v['delay_median_ms']} ms max {v['delay_max_ms']} ms", file=sys.stderr)


class FileSink:
    """Every estimate to a :class:`~forceobs.live.writer.StreamWriter`."""

    def __init__(self, writer) -> None:
        self.writer = writer

    def write(self, out) -> None:
        self.writer.write(out)

    def event(self, ev) -> None:
        pass

    def status(self, st) -> None:
        pass
