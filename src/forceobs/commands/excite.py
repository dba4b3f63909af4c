"""``forceobs excite``: an optimised periodic excitation trajectory for friction identification."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InvalidParameter
from .robot_options import add_robot_options, robot_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "excite", help="design a Fourier excitation trajectory for friction identification",
        description="Fourier-series joint trajectory within the position/velocity/acceleration "
                    "limits that minimises the condition number of the friction + base-parameter "
                    "regressor. Writes a joint log (t, q, v, tau feedforward, and the "
                    "acceleration a) whose settings hold the Fourier coefficients.")
    add_robot_options(p)
    p.add_argument("--period", type=float, default=10.0, help="period in s (10)")
    p.add_argument("--harmonics", type=int, default=5, help="harmonics per joint (5)")
    p.add_argument("--duration", type=float, default=None, help="log length in s (one period)")
    p.add_argument("--dt", type=float, default=0.001, help="sample interval in s (0.001)")
    p.add_argument("--margin", type=float, default=0.9,
                   help="fraction of the position range and velocity limits to use (0.9)")
    p.add_argument("--a-max", type=float, default=8.0, help="acceleration limit, rad/s^2 (8)")
    p.add_argument("--samples", type=int, default=100,
                   help="time samples per period in the condition number (100)")
    p.add_argument("--maxiter", type=int, default=30, help="optimiser iterations (30)")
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from ..files import atomic_path
    from ..identification.excitation import design_excitation, excitation_log

    if args.out.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--out", str(args.out), "use a .npz or .csv file name")
    if args.simulate is not None and args.simulate.suffix.lower() not in (".npz", ".csv"):
        raise InvalidParameter("--simulate", str(args.simulate), "use a .npz or .csv name")
    robot = robot_from_args(args)
    ex = design_excitation(robot, period=args.period, harmonics=args.harmonics,
                           samples=args.samples, margin=args.margin, a_max=args.a_max,
                           maxiter=args.maxiter, seed=args.seed)
    log = excitation_log(robot, ex.trajectory, args.duration or args.period, args.dt,
                         friction=args.friction)
    log.settings.update({"condition": ex.condition, "initial_condition": ex.initial_condition,
                         "base_rank": ex.base_rank, "margin": args.margin, "a_max": args.a_max})
    if args.out.suffix.lower() == ".npz":
        _, _, acc = ex.trajectory.sample(log.t)
        arrays = {"t": log.t, "q": log.q, "v": log.v, "tau": log.tau, "a": acc,
                  "joint_names": np.array(log.joint_names, dtype=str),
                  "frame": np.array(""), "settings": np.array(json.dumps(log.settings))}
        with atomic_path(args.out) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    else:
        log.save(args.out)
    if args.simulate is not None:
        from ..sim import simulate_reference

        _, _, acc = ex.trajectory.sample(log.t)
        meas = simulate_reference(robot, log.t, log.q, log.v, acc, dt=args.sim_dt,
                                  friction=args.sim_friction, integrator=args.integrator,
                                  noise=args.noise, seed=args.seed)
        meas.settings["trajectory"] = ex.trajectory.to_dict()
        meas.save(args.simulate)
        print(f"wrote {args.simulate} (simulated, {args.integrator}, friction "
              f"{args.sim_friction})", file=sys.stderr)
    q, v = log.q, log.v
    print(f"excitation for {robot.name}: period {args.period} s, {args.harmonics} harmonics, "
          f"condition number {ex.initial_condition:.3g} -> {ex.condition:.3g} "
          f"({ex.base_rank} base parameters + friction)")
    for j, n in enumerate(robot.dof_names):
        print(f"  {n:<22} q {q[:, j].min():+.2f}..{q[:, j].max():+.2f} rad   "
              f"|v| <= {np.abs(v[:, j]).max():.2f} rad/s")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
