"""The real UR10e: from the raw vendor CSVs to a force estimate, with CLI commands only.

Run: ``.venv/bin/python benchmarks/real_robot.py [--data DIR] [--out DIR]`` (data: ``--data``,
else ``$FORCEOBS_UR10E_DATA``, else ``../shared/data/ur10e`` beside the checkout).

Every step is a ``forceobs`` command run as a user would (``python -m forceobs ...``) on the
header-less CSVs of ``shamilmamedov/dynamic_calibration`` read through the column map
``robots/ur10e/ur10e_csv.toml`` (torque = drive gain x current):

1. ``forceobs check`` on each log (the pre-flight report);
2. ``forceobs identify`` on the 30 s excitation ``ur-20_02_10-30sec_12harm.csv`` with the shipped
   ``ur10e`` (its published identified inertias and rotor inertias);
3. ``forceobs observe`` on the point-to-point validation run ``ur-20_01_17-ptp_10_points.csv``
   with (a) the nominal URDF and the published friction, (b) the published model (``ur10e``),
   (c) ``ur10e`` with the friction identified in 2; the ghost force is
   :func:`forceobs.observers.uncertainty.ghost_figure`, the one definition ``check`` and the
   docs use: RMS of ``|f|`` at ``tool0`` over the samples where a joint is faster than
   0.01 rad/s and the Jacobian condition is below 20 ("moving"); the other observable samples
   ("standstill") are reported apart, with the share of them (and of the moving ones) where
   the force lies inside the per-sample band observe writes (``+-Fc`` of slow joints plus the
   model error of an identified friction file);
4. the ghost force against the gain K (the published model), for docs/real-robots.md;
5. ``forceobs observe`` on ``ur-20_01_22-push_pose_1.csv`` (a person pushes the held arm): the
   pushes are found from the joint velocities alone (the arm yields to a push), and each push's
   force rise is compared with the force fluctuation in the quiet stretches.

Writes ``summary.json`` and the figures (residual and force against time, ghost against K) to
``--out`` (default ``results/real-robot``) and prints the table of docs/real-robots.md. With
``--figures docs/figures/real-robot`` it also writes the docs' figures there, each with the JSON
beside it that the docs quote (``ptp-published``, ``ghost-vs-gain``, ``push``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _figures import write as write_figure

from forceobs.io.log import load_log
from forceobs.observers.uncertainty import ghost_figure
from forceobs.observers.wrench import WrenchEstimate

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("FORCEOBS_UR10E_DATA", ROOT.parent / "shared" / "data" / "ur10e"))
COLUMNS = ROOT / "robots" / "ur10e" / "ur10e_csv.toml"
IDENT = "ur-20_02_10-30sec_12harm.csv"
PTP = "ur-20_01_17-ptp_10_points.csv"
PUSH = "ur-20_01_22-push_pose_1.csv"
#: Standstill deadband, rad/s: 10x the velocity noise at the stops of the ptp run (3e-4 rad/s).
DEADBAND = "0.003"
GAINS = (5, 10, 20, 50, 100, 200, 500, 1000)
#: The published identified model's ghost force on the ptp run (issue 13), N.
PUBLISHED_BOUND = 9.2


def forceobs(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run one ``forceobs`` command as a user would; echo it and its stderr."""
    cmd = [sys.executable, "-m", "forceobs", *map(str, args)]
    print("$ forceobs " + " ".join(map(str, args)), flush=True)
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env())
    if check and res.returncode != 0:
        sys.exit(f"forceobs {args[0]} failed ({res.returncode}):\n{res.stderr}")
    return res


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def ghost(est: Path, csv: Path) -> dict[str, float]:
    """Ghost figures of an ``observe`` output (moving, standstill) and the band's coverage."""
    e = np.load(est, allow_pickle=False)
    v = load_log(csv, None, columns=COLUMNS).v
    w = WrenchEstimate(e["force"], e["condition"], "tool0", "local_world_aligned", "force")
    moving, still = ghost_figure(w, v, "moving"), ghost_figure(w, v, "standstill")
    out = {"moving": moving.value, "standstill": still.value, "mask": moving.mask_text,
           "moving_samples": moving.samples, "standstill_samples": still.samples,
           "total": moving.total}
    if "force_uncertainty" in e:
        inside = (np.abs(e["force"]) <= e["force_uncertainty"] + 1e-9).all(axis=1)
        ok = e["condition"] < 20
        fast = np.abs(v).max(axis=1) > 0.01
        out["band_moving"] = float(inside[ok & fast].mean())
        out["band_standstill"] = float(inside[ok & ~fast].mean())
    return out


def pushes(csv: Path, est: Path) -> list[dict[str, float]]:
    """Pushes found from the joint velocities; each push's force rise against the quiet noise."""
    raw = np.loadtxt(csv, delimiter=",")
    t = raw[:, 0] - raw[0, 0]
    speed = np.abs(raw[:, 7:13]).max(axis=1)
    moving = speed > 1e-3
    # merge moving samples closer than 0.3 s into one push; keep pushes longer than 0.2 s
    idx = np.flatnonzero(moving)
    groups = np.split(idx, np.flatnonzero(np.diff(t[idx]) > 0.3) + 1) if idx.size else []
    spans = [(t[g[0]], t[g[-1]]) for g in groups if t[g[-1]] - t[g[0]] > 0.2]
    e = np.load(est, allow_pickle=False)
    f = e["force"]
    near = np.zeros(len(t), bool)
    for a, b in spans:
        near |= (t > a - 1.5) & (t < b + 0.5)
    quiet = ~near
    # the quiet force fluctuates around a level that changes after each push (static friction
    # settles anew): fluctuation = RMS distance from the mean of its own quiet stretch
    edges = np.flatnonzero(np.diff(quiet.astype(int)) != 0) + 1
    dev = []
    for seg in np.split(np.arange(len(t)), edges):
        if quiet[seg[0]] and len(seg) > 10:
            dev.append(f[seg] - f[seg].mean(axis=0))
    sigma = float(np.sqrt(np.mean(np.sum(np.concatenate(dev) ** 2, axis=1))))
    out = []
    for a, b in spans:
        # static friction holds the arm before it yields: the force rises up to 1 s earlier
        pre = (t > a - 1.6) & (t < a - 1.1)
        f0 = f[pre].mean(axis=0) if pre.any() else f[quiet].mean(axis=0)
        inside = (t > a - 1.1) & (t <= b)
        rise = float(np.linalg.norm(f[inside] - f0, axis=1).max())
        out.append({"start": float(a), "end": float(b), "rise": rise, "quiet_rms": sigma,
                    "ratio": rise / sigma})
    return out


def plot_run(est: Path, title: str, path: Path, spans: list[dict] | None = None) -> None:
    from forceobs.plotting import plots_available, pyplot

    if not plots_available():
        print(f"(matplotlib missing: no {path.name})")
        return
    plt = pyplot()
    e = np.load(est, allow_pickle=False)
    t = e["t"] - e["t"][0]
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    names = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    for j in range(e["residual"].shape[1]):
        ax[0].plot(t, e["residual"][:, j], lw=0.8, label=names[j])
    ax[0].set_ylabel("residual, N m")
    ax[0].legend(ncol=6, fontsize=7, loc="upper right")
    for k, axis in enumerate("xyz"):
        ax[1].plot(t, e["force"][:, k], lw=0.8, label=f"f{axis}")
    ax[1].plot(t, np.linalg.norm(e["force"], axis=1), "k", lw=0.8, label="|f|")
    if "force_uncertainty" in e:
        b = np.linalg.norm(e["force_uncertainty"], axis=1)
        ax[1].fill_between(t, 0, b, color="0.85", label="standstill band |b|", zorder=0)
    for s in spans or []:
        ax[1].axvspan(s["start"], s["end"], color="tab:red", alpha=0.1)
    ax[1].set_ylabel("force at tool0, N")
    ax[1].set_xlabel("time, s")
    ax[1].legend(ncol=5, fontsize=7, loc="upper right")
    ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_gains(rows: list[dict], path: Path) -> None:
    from forceobs.plotting import plots_available, pyplot

    if not plots_available():
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    K = [r["K"] for r in rows]
    ax.semilogx(K, [r["moving"] for r in rows], "o-", label="moving")
    ax.semilogx(K, [r["standstill"] for r in rows], "s--", label="standstill")
    ax.axhline(PUBLISHED_BOUND, color="0.5", lw=0.8, label=f"{PUBLISHED_BOUND} N (published)")
    ax.set_xlabel("observer gain K, 1/s")
    ax.set_ylabel("ghost force RMS |f|, N")
    ax.set_title("UR10e ptp run, published model")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "real-robot")
    ap.add_argument("--figures", type=Path, default=None, metavar="DIR",
                    help="also write the docs' figures and their JSON there "
                         "(docs/figures/real-robot)")
    args = ap.parse_args()
    d, out = args.data, args.out
    if not (d / PTP).is_file():
        print(f"skipped: the UR10e logs are not at {d} (pass --data or set FORCEOBS_UR10E_DATA)")
        return
    out.mkdir(parents=True, exist_ok=True)
    cols = ("--columns", COLUMNS)
    t0 = time.perf_counter()
    summary: dict = {"deadband": float(DEADBAND)}

    # contact-free stretches: the whole of the two contact-free runs, the held pose after the
    # last push
    free = {IDENT: "0:40", PTP: "0:58", PUSH: "14:18"}
    for name in (IDENT, PTP, PUSH):
        extra = ("--free", free[name])
        res = forceobs("check", d / name, *cols, "--robot", "ur10e", "--max-ghost",
                       str(PUBLISHED_BOUND), "--deadband", DEADBAND, *extra, check=False)
        print(res.stdout, end="")
        summary.setdefault("check", {})[name] = {"exit": res.returncode,
                                                 "lines": res.stdout.splitlines()}

    fr = out / "friction.json"
    res = forceobs("identify", d / IDENT, *cols, "--robot", "ur10e", "--out", fr)
    print(res.stdout, end="")
    summary["identified"] = json.loads(fr.read_text())

    runs = {
        "nominal URDF + published friction": ("--robot", d / "ur10e.urdf", "--friction", "ur10e"),
        "published model (ur10e)": ("--robot", "ur10e"),
        "ur10e + friction identified here": ("--robot", "ur10e", "--friction", fr),
    }
    summary["ptp"] = {}
    for i, (label, robot) in enumerate(runs.items()):
        est = out / f"ptp-{i}.npz"
        forceobs("observe", d / PTP, *cols, *robot, "--gain", "auto", "--deadband", DEADBAND,
                 "--out", est)
        summary["ptp"][label] = g = ghost(est, d / PTP)
        plot_run(est, f"UR10e ptp run: {label}", out / f"ptp-{i}.png")
        print(f"   ghost {g['moving']:.2f} N moving ({g['moving_samples']} of {g['total']} "
              f"samples: {g['mask']}), {g['standstill']:.2f} N at standstill "
              f"({g['standstill_samples']} samples)")

    rows = []
    for K in GAINS:
        est = out / f"ptp-K{K}.npz"
        forceobs("observe", d / PTP, *cols, "--robot", "ur10e", "--gain", str(K),
                 "--deadband", DEADBAND, "--out", est)
        rows.append({"K": K, **ghost(est, d / PTP)})
        est.unlink()
    summary["ghost_vs_gain"] = rows
    plot_gains(rows, out / "ghost-vs-gain.png")

    est = out / "push.npz"
    res = forceobs("observe", d / PUSH, *cols, "--robot", "ur10e", "--friction", fr,
                   "--gain", "auto", "--free", "14:18", "--deadband", DEADBAND, "--out", est)
    summary["push"] = found = pushes(d / PUSH, est)
    plot_run(est, "UR10e held pose, pushed by hand (red: pushes found from joint velocity)",
             out / "push.png", found)
    summary["seconds"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    first = next(iter(summary["ptp"].values()))
    print(f"\nptp run, ghost force at tool0 (RMS |f|; {first['mask']}), N; band: share "
          "of the observable samples inside the per-sample band")
    print(f"{'model':<38}{'moving':>8}{'target':>8}{'standstill':>12}{'band moving':>13}"
          f"{'band still':>12}{'target':>8}")
    for label, g in summary["ptp"].items():
        print(f"{label:<38}{g['moving']:>8.2f}{f'<= {PUBLISHED_BOUND}':>8}{g['standstill']:>12.2f}"
              f"{g.get('band_moving', np.nan):>13.0%}{g.get('band_standstill', np.nan):>12.0%}"
              f"{'>= 90%':>8}")
    print("\nghost against K (published model), moving / standstill, N: " + ", ".join(
        f"K={r['K']}: {r['moving']:.2f} / {r['standstill']:.2f}" for r in rows))
    print("\npushes (found from joint velocity): " + "; ".join(
        f"{p['start']:.1f}-{p['end']:.1f} s rise {p['rise']:.0f} N = {p['ratio']:.0f}x the quiet "
        f"{p['quiet_rms']:.2f} N" for p in found))
    print(f"\n{summary['seconds']:.0f} s; figures and summary.json in {out}")
    if args.figures is not None:
        docs_figures(summary, out, args.figures)


def docs_figures(summary: dict, out: Path, where: Path) -> None:
    """The docs' figures of this run and, beside each, the JSON of the numbers they quote."""
    import shutil

    where.mkdir(parents=True, exist_ok=True)
    for src, dst in (("ptp-1.png", "ptp-published.png"), ("ghost-vs-gain.png", None),
                     ("push.png", None)):
        if (out / src).is_file():
            shutil.copyfile(out / src, where / (dst or src))
    gauge = "moving: a joint faster than 0.01 rad/s, Jacobian condition < 20 (ghost_figure)"
    keys = dict(zip(("nominal", "published", "identified"), summary["ptp"].values(),
                    strict=True))
    first = keys["published"]
    samples = {"mask": first["mask"], "moving": first["moving_samples"],
               "standstill": first["standstill_samples"], "total": first["total"],
               "definition": gauge}

    def pct(x: float | None) -> float | None:
        return None if x is None else 100.0 * x

    write_figure(where / "ptp-published.json", {
        k: {"moving_N": g["moving"], "standstill_N": g["standstill"],
            "band_moving_pct": pct(g.get("band_moving")),
            "band_standstill_pct": pct(g.get("band_standstill"))} for k, g in keys.items()
    } | {"moving_samples": first["moving_samples"],
         "standstill_samples": first["standstill_samples"], "total_samples": first["total"],
         "nominal_over_published": keys["nominal"]["moving"] / first["moving"]},
        data={"log": PTP, "columns": "robots/ur10e/ur10e_csv.toml",
              "models": {"nominal": "the bare URDF + --friction ur10e",
                         "published": "--robot ur10e",
                         "identified": f"--robot ur10e --friction (identify on {IDENT})"},
              "observe": f"--gain auto --deadband {DEADBAND}"}, samples=samples)
    rows = summary["ghost_vs_gain"]
    write_figure(where / "ghost-vs-gain.json", {
        "K": [r["K"] for r in rows], "moving_N": [r["moving"] for r in rows],
        "standstill_N": [r["standstill"] for r in rows],
        "growth_pct": 100.0 * (rows[-1]["moving"] / rows[0]["moving"] - 1.0)},
        data={"log": PTP, "model": "--robot ur10e", "observe": f"--deadband {DEADBAND}"},
        samples=samples)
    found = summary["push"]
    write_figure(where / "push.json", {
        "start_s": [p["start"] for p in found], "end_s": [p["end"] for p in found],
        "rise_N": [p["rise"] for p in found], "ratio": [p["ratio"] for p in found],
        "quiet_rms_N": found[0]["quiet_rms"] if found else None},
        data={"log": PUSH, "model": "--robot ur10e --friction (identify on the excitation)",
              "observe": f"--gain auto --free 14:18 --deadband {DEADBAND}"},
        samples="pushes: joint speed above 1e-3 rad/s, merged within 0.3 s, longer than 0.2 s; "
                "rise: largest |f - f0| from 1.1 s before to the end, f0 the mean 1.6-1.1 s "
                "before; quiet: RMS distance from the mean of each quiet stretch")


if __name__ == "__main__":
    main()
