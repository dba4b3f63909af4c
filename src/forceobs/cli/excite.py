"""``forceobs excite``: an optimised periodic excitation trajectory for friction identification."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    import numpy as np

    from forceobs.model.robot import Robot


class ExcitationArrays(TypedDict):
    """The members of the ``.npz`` that ``excite`` writes: a log plus the planned accelerations
    ``a`` (N, nv) in rad/s^2."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    a: np.ndarray
    joint_names: np.ndarray
    frame: np.ndarray
    settings: np.ndarray


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "excite", help="design a Fourier excitation trajectory for friction identification",
        description="Fourier-series joint trajectory within the position/velocity/acceleration "
                    "limits that minimises the condition number of the friction + base-parameter "
                    "regressor, kept --clearance away from a floor plane and between the links "
                    "(the robot's collision geometry). Writes a joint log (t, q, v, tau "
                    "feedforward, and the acceleration a) whose settings hold the Fourier "
                    "coefficients, the clearance and the limits used.")
    add_robot_options(p)
    p.add_argument("--period", type=float, default=10.0, help="period in s (10)")
    p.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (5)")
    p.add_argument("--duration", type=float, default=None,
                   help="log length in s, > 0 (default: one period)")
    p.add_argument("--dt", type=float, default=0.001, help="sample interval in s (0.001)")
    p.add_argument("--margin", type=float, default=0.9,
                   help="fraction of the position range and velocity limits to use (0.9)")
    p.add_argument("--a-max", type=float, default=8.0, help="acceleration limit, rad/s^2 (8)")
    p.add_argument("--samples", type=int, default=100,
                   help="time samples per period in the condition number (100)")
    p.add_argument("--maxiter", type=int, default=60, help="optimiser iterations (60)")
    p.add_argument("--floor", type=float, default=0.0,
                   help="height in m (world z) of the floor to keep clear of (0: the base plane)")
    p.add_argument("--no-floor", action="store_true", help="do not check a floor")
    p.add_argument("--clearance", type=float, default=0.03,
                   help="smallest distance in m to the floor and between links (0.03)")
    p.add_argument("--no-self-collision", action="store_true",
                   help="do not keep the links apart (e.g. a URDF without collision geometry)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--seed", type=int, default=0, help="seed of the random start (0)")
    p.add_argument("--friction", default=None,
                   help="add this friction's feedforward to tau (preset, JSON or 'robot'; "
                        "default none)")
    p.add_argument("--out", type=Path, required=True, help="trajectory log to write (.npz/.csv)")
    p.add_argument("--simulate", type=Path, default=None, metavar="LOG",
                   help="also run the trajectory through the simulator (forceobs.sim, free "
                        "motion) and write the measured log here, ready for forceobs identify")
    p.add_argument("--sim-friction", default="robot",
                   help="true friction of the simulated robot (preset or JSON; 'robot')")
    p.add_argument("--integrator", choices=("euler", "rk4"), default="rk4",
                   help="simulator integrator (rk4 avoids the O(h) pseudo-viscous term of "
                        "semi-implicit Euler)")
    p.add_argument("--sim-dt", type=float, default=1e-4, help="simulator plant step in s")
    p.add_argument("--noise", default=None, help="simulator measurement noise (see simulate)")
    add_overwrite_option(p)
    p.set_defaults(func=run)


#: Largest regressor condition number accepted: beyond it the trajectory leaves parameters
#: unidentifiable (well-designed excitations are at 10-1000).
MAX_CONDITION = 1e8


def check_args(args: argparse.Namespace) -> None:
    """The options' ranges, before any work (one-line InvalidParameter naming the option)."""
    import numpy as np

    def positive(name: str, value: float, unit: str) -> None:
        if not (np.isfinite(value) and value > 0):
            raise InvalidParameter(name, value, f"must be a positive number of {unit}")

    positive("--period", args.period, "s")
    positive("--dt", args.dt, "s")
    positive("--sim-dt", args.sim_dt, "s")
    positive("--a-max", args.a_max, "rad/s^2 (an acceleration limit of 0 allows no motion)")
    if args.duration is not None:
        positive("--duration", args.duration, "s (leave it out for one period)")
        if args.duration < 2 * args.dt:
            raise InvalidParameter("--duration", args.duration,
                                   f"is shorter than two samples of --dt {args.dt:g} s")
    if args.dt >= args.period:
        raise InvalidParameter("--dt", args.dt, f"must be below the period {args.period:g} s")
    if not 0 < args.margin <= 1:
        raise InvalidParameter("--margin", args.margin, "must be in (0, 1]")
    if args.harmonics < 1:
        raise InvalidParameter("--harmonics", args.harmonics, "must be >= 1")
    if args.samples < 10:
        raise InvalidParameter("--samples", args.samples, "use at least 10 per period")
    if args.maxiter < 0:
        raise InvalidParameter("--maxiter", args.maxiter, "must be >= 0 (0: no optimisation)")
    if not 0 <= args.seed < 2**32:
        raise InvalidParameter("--seed", args.seed, "must be an integer in 0..2^32-1")
    positive("--clearance", args.clearance, "m (the distance kept to the floor and between links)")
    if not np.isfinite(args.floor):
        raise InvalidParameter("--floor", args.floor, "give the floor height in m (0: base plane)")


def check_simulation_options(args: argparse.Namespace, robot: Robot) -> None:
    """The friction, noise and steps the trajectory and ``--simulate`` use, before any work."""
    from forceobs.friction import load_friction

    if args.friction is not None:
        load_friction(args.friction, robot)
    if args.simulate is None:
        return
    from forceobs.sim.noise import parse_noise
    from forceobs.sim.simulate import check_steps

    try:
        check_steps(args.sim_dt, args.dt)
    except InvalidParameter:
        raise InvalidParameter("--sim-dt", args.sim_dt, f"the log step --dt {args.dt:g} s must "
                               "be a whole multiple of the simulator step") from None
    load_friction(args.sim_friction, robot)
    parse_noise(args.noise)
def check_sizes(args: argparse.Namespace, nv: int) -> None:
    """Refuse, before any work, options whose arrays would not fit in memory (the figure named).

    The log has ``duration / dt`` samples of t, q, v, a, tau; the design evaluates a Fourier
    basis of ``2 harmonics + 1`` terms for q, v and a at ``max(8 samples, 256 harmonics)``
    points; the simulator steps ``duration / sim_dt`` times.
    """
    from forceobs.limits import FLOAT, check_bytes, check_count, samples

    duration = args.period if args.duration is None else args.duration
    samples("--dt", args.dt, duration, args.dt, 5 * nv,
            "raise --dt or shorten --duration")
    terms = 2 * float(args.harmonics) + 1
    points = max(8.0 * args.samples, 256.0 * args.harmonics)   # where the limits are checked
    name, value = (("--samples", args.samples) if 8.0 * args.samples > 256.0 * args.harmonics
                   else ("--harmonics", args.harmonics))
    check_bytes(name, value, 3.0 * points * (terms + nv) * FLOAT,
                f"{points:.3g} check points x ({terms:g} terms + {nv} joints) x 3 (q, v, a) "
                "x 8 B", "lower --samples or --harmonics")
    if args.simulate is not None:
        check_count("--sim-dt", args.sim_dt, duration / args.sim_dt, 1e9, "simulator steps",
                    "raise --sim-dt or shorten --duration")


def check_excites(robot: Robot, condition: float, q, v) -> None:
    """Refuse a trajectory that cannot identify friction: still joints or a singular regressor."""
    import numpy as np

    from forceobs.errors import ForceobsError

    still = [n for j, n in enumerate(robot.dof_names) if np.ptp(q[:, j]) < 1e-6
             or np.abs(v[:, j]).max() < 1e-6]
    if still or not (np.isfinite(condition) and condition <= MAX_CONDITION):
        lo, hi = robot.lower_limits, robot.upper_limits
        closed = [n for j, n in enumerate(robot.dof_names) if not hi[j] > lo[j]]
        why = (f"joints {', '.join(closed)} have no position range in the model (limits "
               "lower = upper); give a URDF with their limits" if closed else
               f"joints {', '.join(still)} do not move; raise --a-max or --margin"
               if still else "raise --a-max, --margin or --harmonics")
        raise ForceobsError(f"the excitation does not excite {robot.name!r}: regressor condition "
                            f"number {condition:.3g} (limit {MAX_CONDITION:g}); {why}")


def run(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from forceobs.identification.excitation import design_excitation, excitation_log
    from forceobs.io.files import atomic_path, record_output_file

    if args.out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(args.out), "use a .npz or .csv file name")
    if args.simulate is not None and args.simulate.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--simulate", str(args.simulate), "use a .npz or .csv name")
    check_args(args)
    robot = robot_from_args(args)
    out = claim_file(args, args.out, robot=robot)
    sim_out = None
    if args.simulate is not None:
        sim_out = claim_file(args, args.simulate, what="--simulate", robot=robot)
        if sim_out == out:
            raise InvalidParameter("--simulate", str(args.simulate), "is the --out file; give "
                                   "another name for the simulated log")
    check_simulation_options(args, robot)
    check_sizes(args, robot.nv)
    if not (robot.upper_limits > robot.lower_limits).all():      # no motion possible: say so
        still = np.zeros((2, robot.nv))                          # before any clearance check
        check_excites(robot, float("inf"), still, still)
    ex = design_excitation(robot, period=args.period, harmonics=args.harmonics,
                           samples=args.samples, margin=args.margin, a_max=args.a_max,
                           maxiter=args.maxiter, seed=args.seed,
                           floor=None if args.no_floor else args.floor,
                           self_collision=not args.no_self_collision, clearance=args.clearance,
                           progress=sys.stderr.isatty() and not args.no_progress)
    log = excitation_log(robot, ex.trajectory,
                         args.period if args.duration is None else args.duration, args.dt,
                         friction=args.friction)
    check_excites(robot, ex.condition, log.q, log.v)
    log.settings.update({"condition": ex.condition, "initial_condition": ex.initial_condition,
                         "base_rank": ex.base_rank, "margin": args.margin, "a_max": args.a_max,
                         "floor": None if args.no_floor else args.floor,
                         "clearance_required": args.clearance, "design": ex.summary()})
    meas = None
    if sim_out is not None:           # before writing --out: a failure leaves no file
        from forceobs.sim import simulate_reference

        _, _, acc = ex.trajectory.sample(log.t)
        meas = simulate_reference(robot, log.t, log.q, log.v, acc, dt=args.sim_dt,
                                  friction=args.sim_friction, integrator=args.integrator,
                                  noise=args.noise, seed=args.seed)
        meas.settings["trajectory"] = ex.trajectory.to_dict()
    if out.suffix.lower() == ".npz":
        _, _, acc = ex.trajectory.sample(log.t)
        arrays = ExcitationArrays(t=log.t, q=log.q, v=log.v, tau=log.tau, a=acc,
                                  joint_names=np.array(log.joint_names, dtype=str),
                                  frame=np.array(""),
                                  settings=np.array(json.dumps(log.settings)))
        with atomic_path(out) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    else:
        log.save(out)
    record_output_file(out, "excite")
    if meas is not None and sim_out is not None:
        meas.save(sim_out)
        record_output_file(sim_out, "excite")
        print(f"wrote {args.simulate} (simulated, {args.integrator}, friction "
              f"{args.sim_friction})", file=sys.stderr)
    q, v = log.q, log.v
    print(f"excitation for {robot.name}: period {args.period} s, {args.harmonics} harmonics, "
          f"condition number {ex.initial_condition:.3g} -> {ex.condition:.3g} "
          f"({ex.base_rank} base parameters + friction, {ex.iterations} iterations, "
          f"{ex.seconds:.1f} s)")
    c = ex.clearance
    if c is None:
        print("  clearance not checked (--no-floor --no-self-collision)")
    elif not (np.isfinite(c.floor_min) or np.isfinite(c.self_min)):
        print(f"  clearance not checked: {robot.name}'s URDF has no collision geometry")
    else:
        if not args.no_floor:
            print(f"  floor z = {args.floor:g} m: closest {c.floor_min:.3f} m ({c.floor_geometry})")
        if not args.no_self_collision:
            print(f"  self-collision: closest {c.self_min:.3f} m "
                  f"({' / '.join(c.self_pair) if c.self_pair[0] else 'no pairs checked'})")
        if ex.shrink < 1.0:
            print(f"  amplitude shrunk to {ex.shrink:.3f} towards the middle posture to keep "
                  f"{args.clearance:g} m clearance")
    u = ex.limits_used
    print(f"  limits used (checked on the dense grid): position {u['position']:.3f}, "
          f"velocity {u['velocity']:.3f}, acceleration {u['acceleration']:.3f}")
    for j, n in enumerate(robot.dof_names):
        print(f"  {n:<22} q {q[:, j].min():+.2f}..{q[:, j].max():+.2f} rad   "
              f"|v| <= {np.abs(v[:, j]).max():.2f} rad/s")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
