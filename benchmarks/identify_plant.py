"""Friction identification on the independent MuJoCo plant, through the CLI with its defaults.

Run: ``.venv/bin/python benchmarks/identify_plant.py [--robots panda-nohand,ulna7] [--logs 2]
[--seconds 20] [--seed 0]``. Needs the ``bench`` extra (mujoco, trimesh).

Per robot, ``--logs`` contact-free logs (each joint a sinusoid of 0.4-0.8 rad at 0.2-0.5 Hz
around a posture in the middle half of its range, the plant of ``benchmarks/plant``: MuJoCo with
the robot's friction as ``frictionloss`` and ``damping``, drive noise) are given to
``forceobs identify LOG --robot R --out fit.json``. Printed per joint: the plant's Fc and Fv, the
identified ones with their 95 % intervals, and how many intervals hold the plant's value.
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
from plant.run import Sensors, cli_env, random_motion, settings_of, simulate

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="panda-nohand,ulna7")
    ap.add_argument("--logs", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    env = cli_env()
    sensors = Sensors()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots.split(","):
            plant = build_plant(name)
            held = total = 0
            errs_c, errs_v = [], []
            print(f"\n== {name}: forceobs identify with its defaults, {args.logs} logs of "
                  f"{args.seconds:.0f} s (noise v {sensors.v_std} rad/s, tau {sensors.tau_std} "
                  "N m)")
            print(f"{'log':>3} {'joint':<14} {'Fc plant':>9} {'Fc fit [95 %]':>28} "
                  f"{'Fv plant':>9} {'Fv fit [95 %]':>28}")
            for li in range(args.logs):
                seed = args.seed + 1000 * li
                rng = np.random.default_rng(seed)
                motion = random_motion(plant, rng, amplitude=(0.4, 0.8), frequency=(0.2, 0.5))
                run = simulate(plant, motion, [], duration=args.seconds, sensors=sensors,
                               rng=rng)
                log = Path(tmp) / f"{name}_{li}.npz"
                run.write(log, plant, settings_of(plant, motion, sensors, seed))
                out = log.with_suffix(".json")
                res = subprocess.run([sys.executable, "-m", "forceobs", "identify", str(log),
                                      "--robot", name, "--out", str(out)], env=env,
                                     capture_output=True, text=True)
                if res.returncode:
                    print(res.stderr, file=sys.stderr)
                    return 1
                fit = json.loads(out.read_text())
                for j, jn in enumerate(plant.joint_names):
                    v = fit["joints"][jn]
                    ci = fit["identification"]["joints"][jn]
                    fc, fv = plant.fc[j], plant.fv[j]
                    for key, true in (("Fc", fc), ("Fv", fv)):
                        lo, hi = ci[f"{key}_ci"]
                        held += lo <= true <= hi
                        total += 1
                    errs_c.append(abs(v["Fc"] - fc) / fc)
                    errs_v.append(abs(v["Fv"] - fv) / fv)
                    print(f"{li:>3} {jn:<14} {fc:9.4f} {v['Fc']:9.4f} [{ci['Fc_ci'][0]:8.4f}, "
                          f"{ci['Fc_ci'][1]:8.4f}] {fv:9.4f} {v['Fv']:9.4f} "
                          f"[{ci['Fv_ci'][0]:8.4f}, {ci['Fv_ci'][1]:8.4f}]")
            print(f"relative error Fc: median {100 * np.median(errs_c):.2f} %, max "
                  f"{100 * np.max(errs_c):.2f} %; Fv: median {100 * np.median(errs_v):.2f} %, "
                  f"max {100 * np.max(errs_v):.2f} %; 95 % intervals holding the plant's value: "
                  f"{held} / {total} (target ~95 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
