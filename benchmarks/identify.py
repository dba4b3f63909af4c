"""Friction identification speed: microseconds per log sample against the Pinocchio floor.

Run: ``.venv/bin/python benchmarks/identify.py [--robot ulna7] [--seconds 5]``. The log is the
reference of an excitation trajectory (1 kHz) with the robot's friction added to the feedforward
torque, so every method sees a contact-free log with known friction. The floor is one RNEA over
the log in C++ threads (the rigid-body torque every acceleration-based fit needs), measured in the
same run; ratios against it are what to compare across machines. The "jittered clock" row times
the same log with its time stamps moved by up to +-0.3 ms (a real controller's clock): the
Savitzky-Golay filters then fit their polynomials in time (identification/differentiate.py).
"""

from __future__ import annotations

import argparse

import numpy as np
from _timing import best_of

import forceobs
from forceobs.identification.differentiate import _WEIGHTS
from forceobs.identification.excitation import design_excitation, excitation_log
from forceobs.identification.friction_id import identify_friction
from forceobs.identification.momentum_id import identify_friction_momentum
from forceobs.identification.online import adapt_coulomb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ulna7")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    robot = forceobs.load_robot(args.robot)
    ex = design_excitation(robot, period=args.seconds, harmonics=3, samples=60, maxiter=3)
    log = excitation_log(robot, ex.trajectory, args.seconds, 1e-3, friction="robot")
    n = len(log)
    rng = np.random.default_rng(0)
    jittered = forceobs.JointLog(log.t + rng.uniform(-3e-4, 3e-4, n), log.q, log.v, log.tau,
                                 joint_names=log.joint_names)
    floor = best_of(lambda: robot.dynamics.rnea_batch(log.q, log.v, log.v), args.repeat)
    rows = [
        ("coulomb-viscous (acceleration)", lambda: identify_friction(robot, log)),
        ("coulomb-viscous, jittered clock", lambda: (_WEIGHTS.clear(),  # no reuse across runs
                                                     identify_friction(robot, jittered))),
        ("coulomb-viscous (momentum)", lambda: identify_friction_momentum(robot, log)),
        ("with inertia (base parameters)", lambda: identify_friction(robot, log,
                                                                      with_inertia=True)),
        ("tanh (CasADi)", lambda: identify_friction(robot, log, model="tanh")),
        ("online Coulomb (streaming)", lambda: adapt_coulomb(robot, log)),
    ]
    print(f"{robot.name}: {n} samples, {robot.nv} joints; floor (RNEA over the log) "
          f"{1e6 * floor / n:.2f} us/sample")
    print(f"{'method':<34}{'us/sample':>12}{'x floor':>10}{'total s':>10}")
    for name, fn in rows:
        t = best_of(fn, 1 if "CasADi" in name or "online" in name else args.repeat)
        print(f"{name:<34}{1e6 * t / n:>12.2f}{t / floor:>10.1f}{t:>10.3f}")


if __name__ == "__main__":
    main()
