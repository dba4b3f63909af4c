"""Do the stated uncertainties cover the error on data held out from the fit? (real UR10e)

Run: ``.venv/bin/python benchmarks/held_out.py [--data DIR]`` (data: ``--data``, else
``$FORCEOBS_UR10E_DATA``, else ``../shared/data/ur10e`` beside the checkout; skips without it).

Friction: ``identify_friction`` (Coulomb-viscous, default ``blocks`` intervals) on each half of
the 30 s excitation, on the whole excitation and on the moving samples of the ptp run (another
trajectory of the same arm). For each ordered pair of fits on disjoint data (a half against the
other half; the excitation, or a half of it, against the ptp run and back) it counts how many of
the other fit's Fc, Fv, F0 fall inside this fit's 95 % interval, and the friction level: the
other fit's ``mean |tau_f(qd) - tau_f(0)|`` over this fit's samples against this fit's level
interval.

Force (CLI only, the commands of docs/real-robots.md): ``forceobs identify`` on the excitation,
``forceobs observe`` on the held-out ptp run with that friction (``--gain auto --deadband
0.003``, the model error of the fit in the band): the share of the observable moving and
standstill samples where the force lies inside the per-sample band, and the ghost force
(``ghost_figure``) against the published model's 9.2 N.

``--gain auto``: chosen on one half of a run (``--free``, the published model), its ghost
predicted for the other half (the stretch's residual RMS per joint, model error included, mapped
on the other half's poses: :func:`forceobs.observers.gain.predicted_ghost`) against the ghost
measured there at that gain; target: within 15 %. Beside it the prediction's own stated 95 %
range (:func:`forceobs.observers.gain.predicted_ghost_range`, from the spread over 8 blocks of
the stretch) and whether the measured ghost lies inside it.

Each figure is printed beside its target; ``--figures docs/figures`` also writes them to
``numbers/ur10e-coverage.json`` there, the JSON the docs quote.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _figures import write as write_figure

import forceobs
from forceobs.identification.differentiate import Differentiator
from forceobs.identification.friction_id import identify_friction, prepare
from forceobs.io.log import load_log
from forceobs.observers.uncertainty import ghost_figure
from forceobs.observers.wrench import WrenchEstimate

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("FORCEOBS_UR10E_DATA", ROOT.parent / "shared" / "data" / "ur10e"))
COLUMNS = ROOT / "robots" / "ur10e" / "ur10e_csv.toml"
IDENT = "ur-20_02_10-30sec_12harm.csv"
PTP = "ur-20_01_17-ptp_10_points.csv"
TARGET = 0.9
#: The published identified model's ghost force on the ptp run (issue 13), N.
PUBLISHED_BOUND = 9.2


def forceobs_cli(*args) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run([sys.executable, "-m", "forceobs", *map(str, args)],
                         capture_output=True, text=True, env=env)
    if res.returncode:
        sys.exit(f"forceobs {args[0]} failed:\n{res.stderr}")


def force_band_coverage(d: Path) -> dict[str, float]:
    """CLI identify on the excitation, observe on the ptp run: band coverage and ghost."""
    with tempfile.TemporaryDirectory() as tmp:
        fr, est = Path(tmp) / "friction.json", Path(tmp) / "ptp.npz"
        forceobs_cli("identify", d / IDENT, "--columns", COLUMNS, "--robot", "ur10e",
                     "--out", fr)
        forceobs_cli("observe", d / PTP, "--columns", COLUMNS, "--robot", "ur10e",
                     "--friction", fr, "--gain", "auto", "--deadband", "0.003", "--out", est)
        e = dict(np.load(est, allow_pickle=False))
    v = load_log(d / PTP, None, columns=COLUMNS).v
    w = WrenchEstimate(e["force"], e["condition"], "tool0", "local_world_aligned", "force")
    inside = (np.abs(e["force"]) <= e["force_uncertainty"]).all(axis=1)
    ok = e["condition"] < 20
    fast = np.abs(v).max(axis=1) > 0.01
    g = ghost_figure(w, v)
    return {"moving": float(inside[ok & fast].mean()),
            "standstill": float(inside[ok & ~fast].mean()), "ghost": g.value,
            "ghost_text": g.text()}


def friction_fits(robot, d: Path, intervals: str) -> tuple[dict, dict]:
    """Fits by name and the (v, mask) of the samples each used."""
    ex = load_log(d / IDENT, None, columns=COLUMNS).for_robot(robot)
    ptp = load_log(d / PTP, None, columns=COLUMNS).for_robot(robot)
    n = len(ex)
    logs = {"excitation 1st half": ex.slice(0, n // 2), "excitation 2nd half": ex.slice(n // 2, n),
            "excitation": ex, "ptp run": ptp}
    fits, used = {}, {}
    for name, log in logs.items():
        fits[name] = identify_friction(robot, log, intervals=intervals)
        p = prepare(robot, log, v_min=fits[name].settings["v_min"],
                    differentiator=Differentiator())
        used[name] = (p.v, p.mask)
    return fits, used


PAIRS = [("excitation 1st half", "excitation 2nd half"),
         ("excitation 2nd half", "excitation 1st half"),
         ("excitation", "ptp run"), ("ptp run", "excitation"),
         ("excitation 1st half", "ptp run"), ("excitation 2nd half", "ptp run"),
         ("ptp run", "excitation 1st half"), ("ptp run", "excitation 2nd half")]


def level_on(fit, v: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``mean |tau_f(qd) - tau_f(0)|`` of ``fit``'s model over the samples ``v[mask]``, N m."""
    rest = fit.model.torque(np.zeros(v.shape[1]))
    tf = fit.model.torque(v)
    return np.array([np.mean(np.abs(tf[m, j] - rest[j])) for j, m in enumerate(mask.T)])


def friction_coverage(fits: dict, used: dict) -> dict[str, tuple[int, int]]:
    """Counts (inside, total) per parameter and for the level over :data:`PAIRS`."""
    out = {p: [0, 0] for p in ("Fc", "Fv", "F0", "level")}
    for a, b in PAIRS:
        fa, fb = fits[a], fits[b]
        for p in ("Fc", "Fv", "F0"):
            inside = (fb.params[p] >= fa.ci_low[p]) & (fb.params[p] <= fa.ci_high[p])
            out[p][0] += int(inside.sum())
            out[p][1] += inside.size
        v, m = used[a]
        half = fa.level_half_width()
        other = level_on(fb, v, m)
        inside = np.abs(other - level_on(fa, v, m)) <= half
        out["level"][0] += int(inside.sum())
        out["level"][1] += inside.size
    return {k: (a, b) for k, (a, b) in out.items()}


def gain_prediction(robot, d: Path) -> list[tuple[str, float, float, tuple[float, float]]]:
    """(label, predicted, measured, stated 95 % range) ghost on the held-out half of each run,
    N."""
    from forceobs.observers.gain import choose_gain, predicted_ghost, predicted_ghost_range
    from forceobs.observers.momentum import estimate_residual
    from forceobs.observers.uncertainty import ghost_mask
    from forceobs.observers.wrench import WrenchEstimator

    out = []
    for name in (IDENT, PTP):
        log = load_log(d / name, None, columns=COLUMNS).for_robot(robot)
        t = log.t - log.t[0]
        mid = 0.5 * (6.0 + t[-1])          # the ptp run rests for its first 6 s
        for a, b in (((6.0, mid), (mid, t[-1])), ((mid, t[-1]), (6.0, mid))):
            choice = choose_gain(robot, log, free=a)
            est = WrenchEstimator(robot)
            r = estimate_residual(robot, log, gain=choice.gain)
            held = (t >= b[0]) & (t <= b[1])
            measured = ghost_figure(est.batch(log.q, r), log.v, mask=held).value
            predicted = predicted_ghost(est, log.q[held], log.v[held], choice.model_error)
            own = (t >= a[0]) & (t <= a[1])
            e = est.batch(log.q[own], r[own])
            on = ghost_mask(log.v[own], e.condition)
            stated = predicted_ghost_range(est, log.q[held], log.v[held], r[own][on])
            run = "excitation" if name == IDENT else "ptp run"
            out.append((f"{run} {a[0]:.0f}-{a[1]:.0f} s -> {b[0]:.0f}-{b[1]:.0f} s",
                        predicted, measured, stated))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--figures", type=Path, default=None, metavar="DIR",
                    help="also write numbers/ur10e-coverage.json there (docs/figures)")
    args = ap.parse_args()
    quoted: dict = {"friction_pct": {}}
    if not (args.data / PTP).is_file():
        print(f"skipped: the UR10e logs are not at {args.data} (pass --data or set "
              "FORCEOBS_UR10E_DATA)")
        return
    robot = forceobs.load_robot("ur10e")
    print("friction: share of the values identified on other data inside the stated 95 % "
          f"interval ({len(PAIRS)} ordered pairs x 6 joints), target >= {TARGET:.0%}")
    print(f"{'intervals':<34}{'Fc':>8}{'Fv':>8}{'F0':>8}{'level':>8}")
    for intervals in ("blocks", "hac"):
        fits, used = friction_fits(robot, args.data, intervals)
        cov = friction_coverage(fits, used)
        label = {"blocks": "blocks (model error, the default)",
                 "hac": "hac (noise only)"}[intervals]
        print(f"{label:<34}" + "".join(f"{a / b:>8.0%}" for a, b in cov.values()))
        quoted["friction_pct"][intervals] = {k: 100.0 * a / b for k, (a, b) in cov.items()}
        quoted["friction_cases"] = {k: b for k, (a, b) in cov.items()}
        if intervals == "blocks":
            print("  per pair (Fc, Fv inside of 6 joints each):")
            for a, b in PAIRS:
                fa, fb = fits[a], fits[b]
                ins = [int(((fb.params[p] >= fa.ci_low[p]) & (fb.params[p] <= fa.ci_high[p])).sum())
                       for p in ("Fc", "Fv")]
                print(f"    {b:>20} in {a:<20} {ins[0]}/6, {ins[1]}/6")
    band = force_band_coverage(args.data)
    print("\nforce band on the held-out ptp run (friction identified on the excitation):")
    print(f"  inside the band, moving samples     {band['moving']:>6.1%}   target >= {TARGET:.0%}")
    print(f"  inside the band, standstill samples {band['standstill']:>6.1%}   target >= "
          f"{TARGET:.0%}")
    print(f"  ghost {band['ghost_text']}   target <= {PUBLISHED_BOUND} N")
    print("\n--gain auto on one half (published model), ghost predicted for the other half:")
    print(f"  {'run, stretch -> held out':<40}{'predicted N':>12}{'measured N':>12}{'ratio':>8}"
          f"{'target':>14}{'stated 95 % N':>16}{'measured inside':>17}")
    quoted["gain_prediction"] = []
    for label, pred, meas, (lo, hi) in gain_prediction(robot, args.data):
        print(f"  {label:<40}{pred:>12.2f}{meas:>12.2f}{pred / meas:>8.2f}{'0.85..1.15':>14}"
              f"{f'{lo:.2f}..{hi:.2f}':>16}{'yes' if lo <= meas <= hi else 'no':>17}")
        quoted["gain_prediction"].append({"run": label, "predicted_N": pred, "measured_N": meas,
                                          "ratio": pred / meas, "stated_95_N": [lo, hi]})
    if args.figures is not None:
        quoted["band_pct"] = {"moving": 100.0 * band["moving"],
                              "standstill": 100.0 * band["standstill"]}
        ratios = [abs(r["ratio"] - 1.0) for r in quoted["gain_prediction"]]
        quoted["gain_prediction_worst_pct"] = 100.0 * max(ratios) if ratios else None
        write_figure(args.figures / "numbers" / "ur10e-coverage.json", quoted,
                     data={"excitation": IDENT, "ptp": PTP, "robot": "ur10e",
                           "pairs": [list(p) for p in PAIRS]},
                     samples="friction: each ordered pair of fits on disjoint data, 6 joints; "
                             "band: the ptp run's observable moving / standstill samples "
                             "(ghost_figure's masks)")


if __name__ == "__main__":
    main()
