"""Stewart estimator with the paper's noisy potentiometers on an independent platform (issue 23).

Run: ``.venv/bin/python benchmarks/stewart_noise.py [--cases 30] [--seed 1]
[--zero-times 0,0.0125,0.1,0.25,0.5]``. The platform, its legs (the paper's eq. (17) impedance,
K = 6.0e4 N/m, T1 = 0.13 s) and sensors (6.1 um rms noise, 12.2 um quantisation) are written in
``tests/stewart_truth.py``, not taken from ``forceobs.sensors.stewart``; the estimator sees only
the URDF, the measured legs and the reference, with the eq. (17) impedance.

Each case: 0.6 s unloaded, a push at a random shell point (alpha uniform, beta 10-70 deg), into
the shell within 30 deg of the normal, 5-30 N (a third of the cases at 5 N), 0.3 s rise, 1.0 s
hold. Scored over the hold: the great-circle angle between the estimated contact point
(``estimate_shell_contact``, r = 0.15 m) and the true one, and the relative force-magnitude
error; pooled over all cases (median, 95th percentile) and over the 5 N cases. One line per
``zero_time`` (0 = the first sample as the zero; 0.0125 s = 5 samples), plus the noise-free line.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import stewart_truth as truth  # noqa: E402

from forceobs.sensors.stewart.contact import estimate_shell_contact  # noqa: E402
from forceobs.sensors.stewart.estimate import estimate_stewart_wrench  # noqa: E402
from forceobs.sensors.stewart.impedance import LegImpedance  # noqa: E402
from forceobs.sensors.stewart.platform import StewartPlatform  # noqa: E402

DT = 0.0025


def cases(n: int, seed: int) -> list[tuple[float, float, np.ndarray]]:
    """(alpha, beta, force direction into the shell, magnitude N) per case."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        a, b = rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(10, 70))
        normal = np.array([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)])
        # a direction within 30 deg of -normal
        tilt, spin = np.radians(30) * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        e1 = np.cross(normal, [0.0, 0.0, 1.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(normal, e1)
        d = -np.cos(tilt) * normal + np.sin(tilt) * (np.cos(spin) * e1 + np.sin(spin) * e2)
        mag = 5.0 if i % 3 == 0 else rng.uniform(5.0, 30.0)
        out.append((a, b, d, mag))
    return out


def profile(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Push shape 0..1 and the hold mask: 0.6 s still, 0.3 s cosine rise, 1.0 s hold, release."""
    up = np.clip((t - 0.6) / 0.3, 0, 1)
    down = np.clip((t - 1.9) / 0.3, 0, 1)
    s = 0.5 - 0.5 * np.cos(np.pi * up) - (0.5 - 0.5 * np.cos(np.pi * down))
    return s, (t >= 0.9) & (t < 1.9)


def run(n: int, seed: int, zero_times: list[float]) -> dict[str, dict[str, float]]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "truth_stewart.urdf"
        path.write_text(truth.urdf())
        plat = StewartPlatform(str(path), stroke=truth.STROKE)
    imp = LegImpedance(truth.K, truth.T1)
    t = np.arange(int(round(2.4 / DT))) * DT
    shape, hold = profile(t)
    rng = np.random.default_rng(seed + 1000)
    rows: dict[str, dict[str, list[float]]] = {}
    for a, b, d, mag in cases(n, seed):
        F = (mag * shape)[:, None] * d
        for noisy in (False, True):
            l, l0 = truth.push_run(t, F, a, b, rng if noisy else None)
            for z in (zero_times if noisy else [zero_times[-1]]):
                est = estimate_stewart_wrench(plat, t, l, l0, impedance=imp, zero_time=z)
                ang, rel = [], []
                for k in np.flatnonzero(hold):
                    cp = estimate_shell_contact(est.wrench_local[k], truth.RADIUS)
                    ang.append(float(truth.shell_angle_deg(np.radians(cp.alpha_deg),
                                                           np.radians(cp.beta_deg), a, b)))
                    rel.append(abs(est.magnitude[k] / (mag * shape[k]) - 1))
                key = f"noisy, zero_time {z:g} s" if noisy else "noise-free"
                r = rows.setdefault(key, {"ang": [], "rel": [], "ang5": []})
                r["ang"] += ang
                r["rel"] += rel
                if mag == 5.0:
                    r["ang5"] += ang
    out = {}
    for key, r in rows.items():
        out[key] = {"angle_median_deg": float(np.median(r["ang"])),
                    "angle_p95_deg": float(np.percentile(r["ang"], 95)),
                    "angle_median_5N_deg": float(np.median(r["ang5"])),
                    "force_median_pct": float(100 * np.median(r["rel"])),
                    "force_p95_pct": float(100 * np.percentile(r["rel"], 95))}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--zero-times", default="0,0.0125,0.1,0.25,0.5")
    a = ap.parse_args()
    zs = [float(x) for x in a.zero_times.split(",")]
    res = run(a.cases, a.seed, zs)
    print(f"{a.cases} cases, seed {a.seed}; contact-angle error over the hold (deg), force "
          f"magnitude error (%)")
    print(f"{'':28s} {'ang med':>8s} {'ang p95':>8s} {'5 N med':>8s} {'F med':>7s} {'F p95':>7s}")
    for key, r in res.items():
        print(f"{key:28s} {r['angle_median_deg']:8.3f} {r['angle_p95_deg']:8.3f} "
              f"{r['angle_median_5N_deg']:8.3f} {r['force_median_pct']:7.2f} "
              f"{r['force_p95_pct']:7.2f}")


if __name__ == "__main__":
    main()
