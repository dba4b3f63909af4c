"""Peak memory of `forceobs observe` on a one-hour log at 1 kHz of a 7-DoF arm (3.6 M samples).

Run: ``.venv/bin/python benchmarks/memory.py [--minutes 60] [--robot panda]``. Writes the log
(.npz, ~0.6 GB) to a temporary folder, runs ``forceobs observe`` on it in a child process for a
``.npz`` and a ``.csv`` result, and prints the child's peak resident memory against the floor:
a child that only loads the same log (what any tool reading it holds). Target (issue 16): peak
below 2 GB; the observer's own share is the difference to the floor.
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

import forceobs

SRC = str(Path(__file__).resolve().parents[1] / "src")


def write_log(robot: forceobs.Robot, n: int, path: Path) -> None:
    """A smooth multi-sine motion with gravity torques and a push, written chunk by chunk."""
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    mid, amp = 0.5 * (lo + hi), 0.25 * (hi - lo)
    f = rng.uniform(0.05, 0.4, robot.nq)
    ph = rng.uniform(0, 2 * np.pi, robot.nq)
    q = mid + amp * np.sin(2 * np.pi * f * t[:, None] + ph)
    v = amp * 2 * np.pi * f * np.cos(2 * np.pi * f * t[:, None] + ph)
    tau = np.empty_like(v)
    for s in range(0, n, 200_000):
        tau[s:s + 200_000] = robot.dynamics.gravity_batch(q[s:s + 200_000])
    np.savez(path, t=t, q=q, v=v, tau=tau)


def peak_rss(cmd: list[str]) -> tuple[float, float]:
    """Peak RSS in MB and wall time in s of a child process (one child at a time)."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    pid = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL).pid
    _, status, usage = os.wait4(pid, 0)
    if status != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({status})")
    return usage.ru_maxrss / 1024.0, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--csv", action="store_true", help="also write a .csv result (slow)")
    args = ap.parse_args()
    robot = forceobs.load_robot(args.robot)
    n = int(args.minutes * 60_000)
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "long.npz"
        write_log(robot, n, log)
        floor, t_floor = peak_rss([py, "-c", "import sys, forceobs; r = forceobs.load_robot("
                                   f"{args.robot!r}); forceobs.load_log(sys.argv[1], r)",
                                   str(log)])
        rows = [("load the log only (floor)", floor, t_floor)]
        suffixes = (".npz", ".csv") if args.csv else (".npz",)
        for suffix in suffixes:
            mb, wall = peak_rss([py, "-m", "forceobs", "observe", str(log), "--robot",
                                 args.robot, "--out", str(Path(tmp) / f"est{suffix}")])
            rows.append((f"forceobs observe -> {suffix}", mb, wall))
    print(f"{args.robot}, {n} samples ({args.minutes:g} min at 1 kHz), "
          f"log {n * (1 + robot.nq + 2 * robot.nv) * 8 / 1e6:.0f} MB in memory")
    print(f"{'what':32s} {'peak RSS MB':>12s} {'x floor':>8s} {'wall s':>8s} {'target':>8s}")
    for what, mb, wall in rows:
        print(f"{what:32s} {mb:12.0f} {mb / floor:8.2f} {wall:8.1f} {'< 2048':>8s}")


if __name__ == "__main__":
    main()
