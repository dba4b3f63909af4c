"""Simulator speed: simulated seconds per wall second, against the Pinocchio floor.

Run: ``.venv/bin/python benchmarks/simulate.py [--robot ulna7] [--trajectory wipe1]``.
Target (issue 3): ulna7 wipe1 at a 1e-4 s step at least 5x faster than real time (5 s simulated
in <= 1 s). The floor is the bare cost of the Pinocchio calls one plant step needs (ABA with an
external force, forward kinematics, tool placement and velocity) in a Python loop of the same
length, measured in the same run; the ratio to it is what to compare across machines. The best
of a few repeats is reported (the machine is shared).
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin
from _timing import best_of

import forceobs
from forceobs.sim import builtin_task, default_table, plan_reference
from forceobs.sim.simulate import _run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ulna7")
    ap.add_argument("--trajectory", default="wipe1")
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--control-dt", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    robot = forceobs.load_robot(args.robot)
    task = builtin_task(args.trajectory, robot)
    table = default_table(robot)
    T = task.duration
    steps = int(round(T / args.dt))
    sub = int(round(args.control_dt / args.dt))
    fid = robot.frame_id()

    plan = best_of(lambda: plan_reference(robot, task, table, 10.0, args.control_dt), args.repeat)
    ref = plan_reference(robot, task, table, 10.0, args.control_dt)

    def loop(integrator: str) -> None:
        _run(robot, ref, table, fid, dt=args.dt, sub=sub, friction="robot",
             integrator=integrator, noise=None, seed=0, progress=False, bandwidth=50.0,
             gains=(), settings={})

    euler = best_of(lambda: loop("euler"), args.repeat)
    rk4 = best_of(lambda: loop("rk4"), 1)

    m, d = robot.model, robot.model.createData()
    q, v, tau = ref.q[len(ref.q) // 2].copy(), ref.v[len(ref.q) // 2].copy(), np.zeros(robot.nv)
    fext = pin.StdVec_Force()
    for _ in range(m.njoints):
        fext.append(pin.Force.Zero())
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def floor() -> None:
        for _ in range(steps):
            pin.forwardKinematics(m, d, q, v)
            pin.updateFramePlacement(m, d, fid)
            pin.getFrameVelocity(m, d, fid, lwa)
            pin.aba(m, d, q, v, tau, fext)

    fl = best_of(floor, args.repeat)
    total = plan + euler
    print(f"{args.robot} {args.trajectory}: {T:.1f} s simulated, step {args.dt:g} s "
          f"({steps} steps), control {args.control_dt:g} s")
    print(f"  reference (IK + spline)  {plan * 1e3:8.1f} ms")
    print(f"  euler loop               {euler * 1e3:8.1f} ms  {euler / steps * 1e6:6.2f} us/step"
          f"  {euler / fl:5.2f} x floor")
    print(f"  rk4 loop                 {rk4 * 1e3:8.1f} ms  {rk4 / steps * 1e6:6.2f} us/step"
          f"  {rk4 / fl:5.2f} x floor")
    print(f"  floor (fk+placement+velocity+aba) {fl / steps * 1e6:6.2f} us/step")
    print(f"  simulate() euler: {T / total:5.1f} simulated s per wall s "
          f"(target >= 5; {'met' if T / total >= 5 else 'NOT met'})")
    print(f"  simulate() rk4:   {T / (plan + rk4):5.1f} simulated s per wall s")


if __name__ == "__main__":
    main()
