"""The momentum observer on the independent MuJoCo plant, through the CLI with its defaults.

Run: ``.venv/bin/python benchmarks/observer_plant.py [--robots panda-nohand,ulna7] [--logs 2]
[--pushes 4] [--seed 0]``. Needs the ``bench`` extra (mujoco, trimesh).

Logs of ``benchmarks/plant`` (the arm moving, pushes as in ``contact_plant.py``) are given to
``forceobs observe LOG --robot R --out res.npz``. The residual is compared, per joint, with the
plant's true external torque ``J_p^T f`` low-passed by ``K / (s + K)`` (the observer's ideal
response, K from the output's settings, the filter integrated exactly per sample here): its RMS
error on contact-free samples (5 / K after the start) and over the pushes' holds (from 5 / K
after the ramp), beside the push's typical joint torque. What is left is the log's noise and
the plant's differences from the model (friction near rest, the integration).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from plant.model import build_plant
from plant.run import Sensors, cli_env, random_motion, sample_push, settings_of, simulate

ROOT = Path(__file__).resolve().parents[1]
PERIOD, START, DURATION, RISE = 1.5, 0.5, 0.6, 0.05


def lowpass(x: np.ndarray, t: np.ndarray, gain: float) -> np.ndarray:
    """First-order ``K / (s + K)`` of a signal held between samples (exact per step)."""
    y = np.zeros_like(x)
    for k in range(1, len(t)):
        a = np.exp(-gain * (t[k] - t[k - 1]))
        y[k] = a * y[k - 1] + (1 - a) * x[k - 1]
    return y


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="panda-nohand,ulna7")
    ap.add_argument("--logs", type=int, default=2)
    ap.add_argument("--pushes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    env = cli_env()
    sensors = Sensors()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots.split(","):
            plant = build_plant(name)
            free_err, hold_err, scale = [], [], []
            for li in range(args.logs):
                seed = args.seed + 1000 * li
                rng = np.random.default_rng(seed)
                motion = random_motion(plant, rng)
                pushes = [sample_push(plant, rng, start=START + PERIOD * j, duration=DURATION,
                                      rise=RISE) for j in range(args.pushes)]
                run = simulate(plant, motion, pushes, duration=START + PERIOD * args.pushes,
                               sensors=sensors, rng=rng)
                log = Path(tmp) / f"{name}_{li}.npz"
                run.write(log, plant, settings_of(plant, motion, sensors, seed))
                out = log.with_suffix(".obs.npz")
                res = subprocess.run([sys.executable, "-m", "forceobs", "observe", str(log),
                                      "--robot", name, "--out", str(out)], env=env,
                                     capture_output=True, text=True)
                if res.returncode:
                    print(res.stderr, file=sys.stderr)
                    return 1
                with np.load(out, allow_pickle=False) as o:
                    r = o["residual"]
                    gain = json.loads(str(o["settings"]))["gain"]
                gain = float(np.mean(gain))
                truth = lowpass(run.tau_ext, run.t, gain)
                err = r - truth
                settle = run.t > 5.0 / gain
                free = settle & (run.push_index < 0)
                hold = np.zeros(len(run.t), bool)
                for p in pushes:
                    hold |= (run.t >= p.start + RISE + 5.0 / gain) & \
                        (run.t <= p.start + p.duration - RISE)
                free_err.append(err[free])
                hold_err.append(err[hold])
                scale.append(np.abs(run.tau_ext[hold]))
            fe, he = np.concatenate(free_err), np.concatenate(hold_err)
            sc = np.concatenate(scale)
            print(f"\n== {name}: forceobs observe with its defaults (K = {gain:g} 1/s), "
                  f"{args.logs} logs, {args.logs * args.pushes} pushes")
            print(f"{'joint':<14} {'RMS free':>9} {'p99 free':>9} {'RMS hold':>9} "
                  f"{'|tau_ext| hold median':>22}  N m")
            for j, jn in enumerate(plant.joint_names):
                print(f"{jn:<14} {np.sqrt(np.mean(fe[:, j] ** 2)):9.3f} "
                      f"{np.percentile(np.abs(fe[:, j]), 99):9.3f} "
                      f"{np.sqrt(np.mean(he[:, j] ** 2)):9.3f} {np.median(sc[:, j]):22.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
