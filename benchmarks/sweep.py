"""Sweep speed: superposition vs brute-force observer re-runs on the default study.

The default sweep is ulna7, wipe1 + wipe2, Coulomb friction at 21 levels on each of the 7 joints
and on all joints (168 observer runs per trajectory). Prints microseconds per evaluated level for
both paths, the floor (one nominal observer run: residual + force estimate), the speed-up, and
the largest relative difference between the two paths. With ``--e2e`` also times the whole
``forceobs sweep`` (both simulations, the study and the report) in a fresh folder.

    python benchmarks/sweep.py [--e2e]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import best_of

import forceobs
from forceobs.observers import WrenchEstimator, estimate_residual
from forceobs.sensitivity.superposition import Superposition, rerun
from forceobs.sensitivity.sweep import SweepSettings, ground_truth


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--e2e", action="store_true", help="also time 'forceobs sweep' end to end")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "forceobs-bench")
    args = ap.parse_args()

    robot = forceobs.load_robot("ulna7")
    settings = SweepSettings()
    t0 = time.perf_counter()
    logs = ground_truth(settings, args.cache, robot, jobs=2)
    print(f"ground truth (simulated or cached in {args.cache}): {time.perf_counter() - t0:.2f} s")
    levels = np.asarray(settings.levels)
    n_runs = (robot.nv + 1) * len(levels)

    for traj, log in logs.items():
        est = WrenchEstimator(robot, log.frame or None, components="force")

        def floor(log=log, est=est) -> None:
            r = estimate_residual(robot, log)
            est.solve(est.jacobians(log.q), r)

        t_floor = best_of(floor)

        def superpose(log=log) -> list:
            sup = Superposition(robot, log)
            return [sup.one_at_a_time("coulomb", levels, u) for u in [*range(robot.nv), None]]

        t_sup = best_of(superpose)
        sup = Superposition(robot, log)
        targets = [*robot.dof_names, "all"]

        def brute(log=log, sup=sup, targets=targets) -> list:
            return [rerun(robot, log, "coulomb", tg, lv, terms=sup.terms)
                    for tg in targets for lv in levels]

        t0 = time.perf_counter()
        out = brute()
        t_brute = time.perf_counter() - t0
        # agreement on every run, relative to the largest force
        dev = 0.0
        for i, u in enumerate([*range(robot.nv), None]):
            _, F = sup.one_at_a_time("coulomb", levels, u)
            for k in range(len(levels)):
                fb = out[i * len(levels) + k][1]
                dev = max(dev, float(np.abs(F[k] - fb).max() / np.abs(fb).max()))
        print(f"\n[{traj}] {len(log)} samples, {n_runs} Coulomb runs (7 joints + all, "
              f"{len(levels)} levels)")
        print(f"  floor: one observer run (residual + force)     {1e6 * t_floor:10.0f} us")
        print(f"  brute force re-using M v, C^T v, g (friction      {1e6 * t_brute / n_runs:10.0f}"
              f" us   ({t_brute:.2f} s total, {t_brute / t_floor / n_runs:.2f} x floor)")
        print("    leaves them unchanged), per level")
        print(f"  superposition, per level (incl. its set-up)     {1e6 * t_sup / n_runs:10.0f}"
              f" us   ({t_sup:.3f} s total, {t_sup / t_floor:.2f} x floor for all {n_runs})")
        print(f"  speed-up vs that brute force                    {t_brute / t_sup:10.1f} x")
        print(f"  speed-up vs full re-runs ({n_runs} x floor)          "
              f"{t_floor * n_runs / t_sup:10.1f} x")
        print(f"  largest relative difference                     {dev:10.2e}")

    if args.e2e:
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "forceobs", "sweep", "--quiet", "--out",
                            str(Path(tmp) / "sweep")], check=True, env=env,
                           stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - t0
        print(f"\nforceobs sweep (defaults, fresh folder: 2 simulations + 336 runs + report): "
              f"{wall:.2f} s wall (target <= 10 s; load average now "
              f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
