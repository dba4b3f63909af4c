"""Inertial identification on a plant whose links differ from the model's by 20-30 %: the
log-Cholesky fit (every link physical by construction) against base parameters + projection.

Run: ``.venv/bin/python benchmarks/identify_physical.py [--seeds 3]``. Plant: RK4 simulation
of ulna7 (its URDF, armature, friction), an identification run A (6 s of multi-sine motion)
and a held-out run B (4 s, other frequencies and phases). Model: ulna7 with every moving
link's mass, first moment and inertia scaled by 0.7-0.8 or 1.2-1.3 (one seed each). For each
``--inertia-fit`` the CLI ``identify A --with-inertia --validate B --validate-gain 50`` is run;
printed: the fit residual on A (RMS over joints, N m), the ghost force on B (N, RMS ``|f|``
at the tool while moving, K = 50 1/s) beside the true and the wrong model's, the time.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import tempfile
import time
from pathlib import Path

import numpy as np

import forceobs
from forceobs.cli import main
from forceobs.model.sources import link_inertias, shipped_robots_dir
from forceobs.sim import simulate_reference

K = 50.0


def wrong_description(seed: int) -> str:
    urdf = shipped_robots_dir() / "ulna7" / "ulna7.urdf"
    true = forceobs.load_robot("ulna7")
    moved = {f.name for f in true.model.frames if f.type.name == "BODY" and f.parentJoint > 0}
    rng = np.random.default_rng(seed)
    lines = [f'urdf = "{urdf.as_posix()}"', 'tool_frame = "tool"', 'friction = "ulna7"', "",
             "[armature]"] + [f"joint{i} = {a}" for i, a in
                              enumerate([0.4, 0.4, 0.25, 0.25, 0.1, 0.05, 0.05], 1)]
    lines += ["", "[inertia]", 'reference = "origin"']
    for name, li in link_inertias(urdf).items():
        if name not in moved or li.mass == 0:
            continue
        f = rng.choice([-1, 1]) * rng.uniform(0.2, 0.3) + 1.0
        lines += ["", f"[inertia.links.{name}]", f"mass = {float(li.mass * f)!r}",
                  "first_moment = [" + ", ".join(repr(float(x * f)) for x in li.first_moment)
                  + "]", "inertia = [" + ", ".join(repr(float(x * f)) for x in li.inertia) + "]"]
    return "\n".join(lines) + "\n"


def multisine(seconds: float, scale: float, phase: float, harmonics: int = 3,
              gain: float = 1.0):
    t = np.arange(0, seconds, 1e-3)
    w = 2 * np.pi * scale * np.array([[0.5, 0.9, 1.4], [0.7, 1.3, 0.4], [0.6, 1.1, 1.7],
                                      [0.8, 1.7, 0.3], [0.9, 1.5, 0.5], [1.1, 1.9, 0.6],
                                      [1.2, 2.1, 0.45]])
    amp = gain * np.array([0.8, 0.6, 0.8, 0.7, 0.8, 0.7, 0.8])
    q, v, a = (np.zeros((len(t), 7)) for _ in range(3))
    for k in range(harmonics):
        arg = w[:, k][None, :] * t[:, None] + phase * (k + 1)
        q += amp / (k + 1) * np.sin(arg)
        v += amp / (k + 1) * w[:, k] * np.cos(arg)
        a -= amp / (k + 1) * w[:, k] ** 2 * np.sin(arg)
    return t, q + np.array([0, 0.3, 0, 0.8, 0, 0.4, 0]), v, a


def run(argv: list[str]) -> tuple[str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    if rc != 0:
        raise SystemExit(f"forceobs {' '.join(argv)} failed:\n{err.getvalue()}")
    return out.getvalue(), err.getvalue()


def ghosts(text: str) -> dict[str, float]:
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\s+(nominal model|nominal inertias|identified model).*?([\d.]+) N$", line)
        if m:
            rows[m.group(1)] = float(m.group(2))
    return rows


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--poor", action="store_true",
                    help="a poorly exciting run A (3 s, one harmonic, half the amplitude): "
                         "the pull toward the URDF then decides most of the links")
    ap.add_argument("--tau-noise", type=float, default=0.0,
                    help="white torque noise on both runs, N m (0)")
    args = ap.parse_args()
    d = Path(tempfile.mkdtemp(prefix="identify-physical-"))
    true = forceobs.load_robot("ulna7")
    runs = {"a": (3.0, 1.0, 0.0, 1, 0.5) if args.poor else (6.0, 1.0, 0.0),
            "b": (4.0, 0.8, 1.0)}
    for i, (name, spec) in enumerate(runs.items()):
        noise = {"tau_std": args.tau_noise} if args.tau_noise > 0 else None
        simulate_reference(true, *multisine(*spec), dt=1e-3, integrator="rk4",
                           friction="ulna7", noise=noise, seed=i).save(d / f"{name}.npz")
    # the true model's ghost on B: validate with the true ulna7 as the nominal model
    out, _ = run(["identify", str(d / "a.npz"), "--robot", "ulna7", "--out", str(d / "t.json"),
                  "--validate", str(d / "b.npz"), "--validate-gain", str(K)])
    g_true = ghosts(out)["nominal model"]
    print(f"true model's ghost on B: {g_true:.3f} N (K = {K:g} 1/s)")
    print(f"{'seed':>4}  {'fit':<13}{'residual A N m':>15}{'ghost B N':>11}{'x true':>8}"
          f"{'wrong N':>9}{'time s':>8}")
    summary = []
    for seed in range(args.seeds):
        (d / f"w{seed}.toml").write_text(wrong_description(seed))
        for how in ("projection", "log-cholesky"):
            fr = d / f"{how}-{seed}.json"
            t0 = time.perf_counter()
            out, _ = run(["identify", str(d / "a.npz"), "--robot", str(d / f"w{seed}.toml"),
                          "--with-inertia", "--inertia-fit", how, "--out", str(fr),
                          "--validate", str(d / "b.npz"), "--validate-gain", str(K)])
            dt = time.perf_counter() - t0
            g = ghosts(out)
            joints = json.loads(fr.read_text())["identification"]["joints"]
            res = float(np.sqrt(np.mean([j["residual_rms"] ** 2 for j in joints.values()])))
            summary.append({"seed": seed, "fit": how, "residual": res,
                            "ghost": g["identified model"], "wrong": g["nominal model"]})
            print(f"{seed:>4}  {how:<13}{res:>15.4f}{g['identified model']:>11.3f}"
                  f"{g['identified model'] / g_true:>8.2f}{g['nominal model']:>9.2f}{dt:>8.1f}")


if __name__ == "__main__":
    main_()
