"""Inertial identification on the independent MuJoCo plant: the model's links 20-30 % off.

Run: ``.venv/bin/python benchmarks/identify_inertia_plant.py [--seconds 20] [--seeds 2]``.
Needs the ``bench`` extra (mujoco, trimesh). The plant (``benchmarks/plant``) is ulna7 in
MuJoCo (stiff Coulomb friction, drive noise); run A (identification) and run B (held out) are
random sinusoids per joint (0.4-0.8 rad, 0.2-0.5 Hz) of different seeds. The model is ulna7 with
every moving link's mass, first moment and inertia scaled by 0.7-0.8 or 1.2-1.3
(``identify_physical.wrong_description``). Printed per seed and ``--inertia-fit``: the ghost
force on B (``identify A --with-inertia --validate B --validate-gain 50``) beside the true
model's (``identify A --robot ulna7 --validate B``: the nominal row) and the wrong model's.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from identify_physical import ghosts, wrong_description
from plant.model import build_plant
from plant.run import Sensors, cli_env, random_motion, settings_of, simulate

ROOT = Path(__file__).resolve().parents[1]
K = "50"


def forceobs(env, *args) -> str:
    res = subprocess.run([sys.executable, "-m", "forceobs", *map(str, args)], env=env,
                         capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(res.stderr)
    return res.stdout


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    env = cli_env()
    plant = build_plant("ulna7")
    sensors = Sensors()
    print(f"{'seed':>4}  {'fit':<13}{'ghost B N':>10}{'true N':>8}{'x true':>8}{'wrong N':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for seed in range(args.seeds):
            logs = []
            for k in range(2):
                s = 100 * seed + k
                rng = np.random.default_rng(s)
                motion = random_motion(plant, rng, amplitude=(0.4, 0.8), frequency=(0.2, 0.5))
                run = simulate(plant, motion, [], duration=args.seconds, sensors=sensors,
                               rng=rng)
                path = d / f"run{seed}_{k}.npz"
                run.write(path, plant, settings_of(plant, motion, sensors, s))
                logs.append(path)
            a, b = logs
            true = ghosts(forceobs(env, "identify", a, "--robot", "ulna7", "--out",
                                   d / "t.json", "--validate", b, "--validate-gain", K))
            (d / "wrong.toml").write_text(wrong_description(seed))
            for how in ("projection", "log-cholesky"):
                g = ghosts(forceobs(env, "identify", a, "--robot", d / "wrong.toml",
                                    "--with-inertia", "--inertia-fit", how, "--out",
                                    d / f"{how}.json", "--validate", b, "--validate-gain", K,
                                    "--overwrite"))
                gt = true["nominal model"]
                print(f"{seed:>4}  {how:<13}{g['identified model']:>10.3f}{gt:>8.3f}"
                      f"{g['identified model'] / gt:>8.2f}{g['nominal model']:>9.2f}",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
