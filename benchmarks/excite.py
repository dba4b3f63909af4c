"""`forceobs excite` speed and quality: the exact-gradient design against finite differences.

Run: ``.venv/bin/python benchmarks/excite.py [--robot panda] [--no-legacy]``. Printed, all from
this run:

- the default design (60 L-BFGS-B iterations, exact gradients, clearance 0.03 m to the base plane
  and between links): wall and CPU seconds, condition number, clearance, limits used;
- one gradient: exact (``_Design.value_and_grad``) against a finite-difference gradient of the
  same cost (2 nv H + 1 evaluations, what scipy does without ``jac``), clearance off for both;
- the legacy design (finite-difference L-BFGS-B, 30 iterations, no clearance: the method before
  issue 16) for its time and condition number, and how low it drives the robot (its floor
  distance, negative = below the base plane).

Targets (issue 16): default on the Panda under 30 s with the same or a better condition number.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import best_of

import forceobs
from forceobs.identification import excitation as E
from forceobs.identification.clearance import Clearance


def timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--no-legacy", action="store_true", help="skip the slow legacy design")
    args = ap.parse_args()
    robot = forceobs.load_robot(args.robot)

    ex, wall, cpu = timed(lambda: E.design_excitation(robot))
    c = ex.clearance
    print(f"{args.robot}: default design (period 10 s, 5 harmonics, 60 iterations, clearance "
          f"0.03 m)")
    print(f"  {wall:.1f} s wall, {cpu:.1f} s CPU (target < 30 s); condition "
          f"{ex.initial_condition:.2f} -> {ex.condition:.2f} in {ex.iterations} iterations")
    print(f"  closest to the floor {c.floor_min:.3f} m ({c.floor_geometry}), between links "
          f"{c.self_min:.3f} m ({' / '.join(c.self_pair)}), amplitude kept {ex.shrink:.2f}")
    u = ex.limits_used
    print(f"  limits used: position {u['position']:.3f}, velocity {u['velocity']:.3f}, "
          f"acceleration {u['acceleration']:.3f}")

    prob = E._Design(robot, 10.0, 5, 100, 0.9, 8.0, True, None, 0.06, 10.0)
    x = np.random.default_rng(0).normal(size=2 * robot.nv * 5)
    t_exact = best_of(lambda: prob.value_and_grad(x), 3)
    base = E._Design(robot, 10.0, 5, 100, 0.9, 8.0, True, None, 0.06, 10.0)

    def value_only() -> float:
        traj = base.trajectory(x)
        return float(np.log(base.condition(traj)))
    t_cost = best_of(value_only, 3)
    n_fd = 2 * robot.nv * 5 + 1
    print(f"  one gradient: exact {t_exact * 1e3:.0f} ms, finite differences {n_fd} x "
          f"{t_cost * 1e3:.1f} ms = {n_fd * t_cost * 1e3:.0f} ms: "
          f"{n_fd * t_cost / t_exact:.1f}x faster")

    if not args.no_legacy:
        from scipy.optimize import minimize

        def legacy() -> tuple[float, np.ndarray]:
            rng = np.random.default_rng(0)
            x0 = (rng.normal(size=(2, robot.nv, 5)) / np.arange(1, 6)).ravel()
            res = minimize(value_only_at, x0, method="L-BFGS-B",
                           options={"maxiter": 30, "eps": 1e-4})
            return float(np.exp(res.fun)), res.x

        def value_only_at(xx: np.ndarray) -> float:
            cond = base.condition(base.trajectory(xx))
            return float(np.log(cond)) if np.isfinite(cond) else 50.0
        (cond, xl), lwall, lcpu = timed(legacy)
        chk = Clearance(robot)
        chk.drop_pairs_closer_than(base.center, 0.03)
        q, _, _ = base.trajectory(xl).sample(base.t_check)
        rep = chk.report(q[::4])
        print(f"  legacy (finite-difference L-BFGS-B, 30 iterations, no clearance): {lwall:.1f} s "
              f"wall, {lcpu:.1f} s CPU, condition {cond:.2f}; closest to the floor "
              f"{rep.floor_min:+.3f} m ({rep.floor_geometry}), between links "
              f"{rep.self_min:+.3f} m")
        print(f"  ratio default / legacy: {wall / lwall:.2f} wall, {cpu / lcpu:.2f} CPU; "
              f"condition {ex.condition / cond:.2f}")


if __name__ == "__main__":
    main()
