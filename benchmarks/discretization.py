"""Thesis 001, appendix A.1: error of F_z versus step size and observer gain, Euler vs exact.

Run: ``.venv/bin/python benchmarks/discretization.py [--robot ulna7] [--trajectory wipe1]``.

For each observer step h (1e-2, 1e-3, 1e-4 s) the wiping task is simulated and logged at h, and
the momentum observer is run with gains K = 100, 1000, 10000 with the thesis' forward Euler and
with the exact first-order discretization. Two plant set-ups:

- ``plant 1e-4``: the plant integrates at 1e-4 s whatever h is (control and log at h), so the
  table isolates the observer's discretization;
- ``plant = h``: plant, control and observer share the step, as in the thesis' Matlab set-up.

Printed: RMS and max |F_z error| in N over the 5 s; ``diverged`` when the estimate blows up
(forward Euler is unstable for K h > 2: the thesis' K = 10000 at 1 ms). Friction: the thesis'
Fc = 3 N m, Fv = 3 N m s/rad with the sign smoothed over 0.05 rad/s (see docs/simulator.md).
"""

from __future__ import annotations

import argparse

import numpy as np

import forceobs
from forceobs.errors import ForceobsError
from forceobs.friction.law import CoulombViscous
from forceobs.observers import estimate_residual, estimate_wrench
from forceobs.sim import simulate

STEPS = (1e-2, 1e-3, 1e-4)
GAINS = (100.0, 1000.0, 10000.0)


def fz_errors(robot, log, friction, K: float, method: str) -> tuple[float, float]:
    with np.errstate(all="ignore"):
        r = estimate_residual(robot, log, gain=K, friction=friction, method=method)
        if not np.all(np.isfinite(r)) or np.abs(r).max() > 1e6:
            return np.inf, np.inf
        fz = estimate_wrench(robot, log.q, r).values[:, 2]
    e = fz - log.wrench[:, 2]
    return float(np.sqrt(np.mean(e ** 2))), float(np.abs(e).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ulna7")
    ap.add_argument("--trajectory", default="wipe1")
    args = ap.parse_args()
    robot = forceobs.load_robot(args.robot)
    fr = CoulombViscous(robot.dof_names, 3.0, 3.0, velocity_scale=0.05)
    print(f"{args.robot} {args.trajectory}: F_z error (RMS / max, N) of the momentum observer")
    for setup in ("plant 1e-4", "plant = h"):
        print(f"\n[{setup}]")
        print(f"{'h (s)':>8} {'K':>7} | {'euler RMS':>10} {'euler max':>10} | "
              f"{'exact RMS':>10} {'exact max':>10}")
        for h in STEPS:
            dt = 1e-4 if setup == "plant 1e-4" else h
            try:
                log = simulate(robot, args.trajectory, dt=dt, control_dt=h, friction=fr)
            except ForceobsError as exc:
                print(f"{h:8.0e}   simulation failed: {exc}")
                continue
            for K in GAINS:
                cells = []
                for method in ("euler", "exact"):
                    rms, mx = fz_errors(robot, log, fr, K, method)
                    cells.append(f"{'diverged':>21}" if not np.isfinite(rms)
                                 else f"{rms:10.4f} {mx:10.4f}")
                print(f"{h:8.0e} {K:7.0f} | {cells[0]} | {cells[1]}")
    print("\nThesis (fig. A.1, h = 1e-3 s, K = 1000, Euler): E_rms(F_z) = 0.0128 N (wipe1), "
          "0.0118 N (wipe2);\nK = 10000 diverges at h = 1e-3 and K >= 1000 at h = 1e-2.")


if __name__ == "__main__":
    main()
