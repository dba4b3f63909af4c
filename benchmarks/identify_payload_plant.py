"""Payload identification on the independent MuJoCo plant: ulna7 carrying a known load.

Run: ``.venv/bin/python benchmarks/identify_payload_plant.py [--seconds 20] [--seeds 2]``.
Needs the ``bench`` extra (mujoco, trimesh). The plant (``benchmarks/plant``) is compiled from a
description extending ulna7 with a 1.6 kg box at its tool frame (the load enters MuJoCo's body
inertia; MuJoCo's dynamics, stiff Coulomb friction and drive noise do the rest). Each run (random
sinusoids per joint, 0.4-0.8 rad, 0.2-0.5 Hz) goes to ``forceobs identify RUN --robot ulna7
--payload``; printed: mass and COM error, whether the 95 % intervals hold the truth.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np
from plant.model import build_plant
from plant.run import Sensors, cli_env, random_motion, settings_of, simulate

ROOT = Path(__file__).resolve().parents[1]
MASS, COM = 1.6, np.array([0.03, -0.02, 0.07])
BOX = np.array([0.06, 0.10, 0.14])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    env = cli_env()
    I = MASS / 12 * np.array([BOX[1] ** 2 + BOX[2] ** 2, 0, 0, BOX[0] ** 2 + BOX[2] ** 2, 0,
                              BOX[0] ** 2 + BOX[1] ** 2])
    sensors = Sensors()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        desc = d / "loaded.toml"
        desc.write_text('extends = "ulna7"\n\n[payload]\nframe = "tool"\n'
                        f"mass = {MASS}\ncom = {COM.tolist()}\ninertia = {I.tolist()}\n")
        plant = build_plant(str(desc))
        print(f"{'seed':>4}{'mass kg':>9}{'err %':>7}{'95 % CI':>18}{'COM err mm':>12}"
              f"{'CI holds COM':>14}")
        for seed in range(args.seeds):
            rng = np.random.default_rng(seed)
            motion = random_motion(plant, rng, amplitude=(0.4, 0.8), frequency=(0.2, 0.5))
            run = simulate(plant, motion, [], duration=args.seconds, sensors=sensors, rng=rng)
            log = d / f"run{seed}.npz"
            run.write(log, plant, settings_of(plant, motion, sensors, seed))
            out = d / f"p{seed}.toml"
            res = subprocess.run([sys.executable, "-m", "forceobs", "identify", str(log),
                                  "--robot", "ulna7", "--payload", "--out", str(out)], env=env,
                                 capture_output=True, text=True)
            if res.returncode:
                print(res.stderr, file=sys.stderr)
                return 1
            p = tomllib.loads(out.read_text())["payload"]
            lo, hi = (float(x) for x in res.stdout.split("CI ")[1].split("]")[0].split(","))
            com_ci = [tuple(float(v) for v in line.split("[")[1].rstrip("]").split(","))
                      for line in res.stdout.splitlines() if line.strip().startswith("com ")]
            holds = all(a <= c <= b for c, (a, b) in zip(COM, com_ci, strict=True))
            err = 1e3 * np.linalg.norm(np.array(p["com"]) - COM)
            print(f"{seed:>4}{p['mass']:>9.4f}{100 * (p['mass'] / MASS - 1):>7.2f}"
                  f"{f'[{lo:.3f}, {hi:.3f}]':>18}{err:>12.2f}{str(holds):>14}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
