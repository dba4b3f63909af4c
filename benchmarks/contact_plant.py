"""Contact detection, isolation and localization on the independent MuJoCo plant, run through the
CLI with its defaults (issue 24, items 1 and 3).

Run: ``.venv/bin/python benchmarks/contact_plant.py [--robots panda-nohand,ulna7] [--logs 4]
[--pushes 8] [--free 2] [--seed 0] [--quick] [--keep DIR] [--json FILE] [--figures
docs/figures]``. Needs the ``bench`` extra (mujoco, trimesh). ``--figures`` writes the figures
docs/contact.md quotes to ``numbers/contact-plant-A.json`` (``--seed 0``; ``-B``: ``--seed
5000``). ``--reuse DIR`` scores the outputs a ``--keep DIR`` run left (the logs made again);
``--relocalize DIR`` runs the CLI again on the logs a ``--keep DIR`` run left, with the code of
``$FORCEOBS_SRC`` (default this checkout's ``src``), and scores it without simulating: another
tree's code on identical logs.

Per robot: ``--logs`` logs of the arm moving (every joint a sinusoid of 0.1-0.25 rad at
0.3-0.6 Hz around a posture in the middle half of its range) with ``--pushes`` pushes each, 1.5 s
apart (0.6 s, 50 ms ramps, 10-50 N into the surface inside the friction cone mu = 0.5, at a point
drawn by area from the collision surface of a link from the third joint outward, where a probe
can touch it throughout the push), and ``--free``
contact-free logs of 10 s. The plant is MuJoCo (``benchmarks/plant``): its own dynamics and
integrator, friction as constraints, the controller at 1 kHz with zero-order hold, drive noise.
Each log is handed to ``forceobs detect LOG --robot R --out ...`` and ``forceobs localize LOG
--robot R --out ...`` as a user would, with no other option, and the outputs are compared with
the plant's truth. What is observable and isolable is decided by ``plant.verdict`` (MuJoCo's
Jacobians, its own least squares, thresholds from the log's noise).

Scored per push over its hold from 0.1 s after the ramp in to the ramp out: detected (any alarm
from the push's start to 0.2 s after its end), the link (the most frequent estimate; by rigid
body), the median point error (world, against the true point moved by MuJoCo's kinematics) and
the median relative force error ``|f_est - f| / |f|`` (vector, world axes).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
from plant.model import build_plant
from plant.run import PushSpec, Run, Sensors, random_motion, sample_push, settings_of, simulate
from plant.verdict import Judge

RATE = 1000.0
PERIOD, START, DURATION, RISE, SETTLE = 1.5, 0.5, 0.6, 0.05, 0.1
FREE_DURATION = 10.0
ROOT = Path(__file__).resolve().parents[1]


def forceobs_src() -> Path:
    """The ``src`` folder the CLI runs from: this checkout's, or ``$FORCEOBS_SRC`` (another tree's
    code on the same logs, e.g. a branch checked against ``--relocalize``)."""
    return Path(os.environ.get("FORCEOBS_SRC") or ROOT / "src").resolve()


def cli_env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(forceobs_src()) + os.pathsep
                + os.environ.get("PYTHONPATH", ""), OPENBLAS_NUM_THREADS="1")


def forceobs_cli(*args: str) -> None:
    """``python -m forceobs ARGS`` with ``forceobs_src()`` first on the path; raise on failure."""
    res = subprocess.run([sys.executable, "-m", "forceobs", *args], env=cli_env(),
                         capture_output=True, text=True)
    if res.returncode:
        raise RuntimeError(f"forceobs {' '.join(args)} failed ({res.returncode}):\n{res.stderr}")


def cli_code() -> dict[str, str]:
    """Which forceobs the CLI subprocess really imports, and that tree's commit."""
    res = subprocess.run([sys.executable, "-c", "import forceobs; print(forceobs.__file__)"],
                         env=cli_env(), capture_output=True, text=True, check=True)
    where = Path(res.stdout.strip()).resolve()
    if forceobs_src() not in where.parents:
        raise RuntimeError(f"the CLI imports {where}, not the code under {forceobs_src()}")
    git = ["git", "-C", str(forceobs_src())]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run([*git, "status", "--porcelain", "--", "."], capture_output=True,
                           text=True)
    try:
        shown = where.parent.relative_to(ROOT).as_posix()
    except ValueError:
        shown = str(where.parent)
    return {"forceobs": shown, "commit": head.stdout.strip() or "?",
            "src_modified": bool(dirty.stdout.strip())}


def push_bodies(plant) -> list[str]:
    """Links from the third joint outward (a push on the first two loads two joints at most: no
    3-D force is determined there), by the MuJoCo body carrying each."""
    m = plant.model
    out = []
    for name in plant.bodies:
        root = plant.body_id(plant.rigid[name])
        if m.body_dofadr[root] >= 2:
            out.append(name)
    return out


def true_point_force(plant, run, i, ks):
    """World point (n, 3) and force (n, 3) of push i at samples ks, from MuJoCo's kinematics."""
    m, d = plant.model, mujoco.MjData(plant.model)
    p = run.pushes[i]
    bid = plant.body_id(p.body)
    pts, fs = np.zeros((len(ks), 3)), np.zeros((len(ks), 3))
    for n, k in enumerate(ks):
        d.qpos[:] = run.q_true[k]
        mujoco.mj_kinematics(m, d)
        rot = d.xmat[bid].reshape(3, 3)
        pts[n] = d.xpos[bid] + rot @ np.asarray(p.point)
        fs[n] = p.scale(run.t[k]) * (rot @ np.asarray(p.force))
    return pts, fs


def alarm_events(detected: np.ndarray) -> np.ndarray:
    """Sample indices where an alarm starts."""
    x = detected.astype(int)
    return np.flatnonzero(np.diff(np.concatenate([[0], x])) == 1)


def force_uncertainty_key(loc) -> str | None:
    """The localize output's force uncertainty column, if it writes one."""
    for k in loc.files:
        if "force" in k and ("uncert" in k or "sigma" in k or "std" in k):
            return k
    return None


def write_truth(path: Path, run) -> None:
    """What scoring needs beside the log and is not in it (the true joint states, the pushes'
    surface normals): ``--relocalize`` scores a kept run from these without simulating."""
    with open(path, "wb") as fh:
        np.savez(fh, q_true=run.q_true, v_true=run.v_true, stuck=run.stuck,
                 push_normal=np.array([p.normal for p in run.pushes]).reshape(-1, 3),
                 push_rise=np.array([p.rise for p in run.pushes]))


def run_cli(log: Path, robot: str) -> float:
    """``forceobs detect`` and ``forceobs localize`` on ``log`` with their defaults, the outputs
    beside it; the wall time."""
    w0 = time.perf_counter()
    forceobs_cli("detect", str(log), "--robot", robot, "--out", str(log.with_suffix(".det.npz")))
    forceobs_cli("localize", str(log), "--robot", robot, "--out",
                 str(log.with_suffix(".loc.npz")))
    return time.perf_counter() - w0


def kept_run(log: Path, pushes_per_log: int):
    """The Run of a log an earlier ``--keep`` run left (with its ``.truth.npz``), no simulation:
    the pushes as ``run_robot`` drew them (their times from the constants, checked against the
    log's ``push_window``)."""
    truth = log.with_suffix(".truth.npz")
    if not truth.exists():
        raise RuntimeError(f"{truth}: missing (kept by an older version?); rescore with --reuse")
    with np.load(log, allow_pickle=False) as f, np.load(truth, allow_pickle=False) as g:
        n = len(f["push_window"])
        if n not in (0, pushes_per_log):
            raise RuntimeError(f"{log}: {n} pushes, not {pushes_per_log}: give the kept run's "
                               "--logs/--pushes/--free")
        pushes = [PushSpec(str(f["push_body"][i]), tuple(f["push_point"][i]),
                           tuple(g["push_normal"][i]), tuple(f["push_force"][i]),
                           START + PERIOD * i, DURATION, float(g["push_rise"][i]))
                  for i in range(n)]
        for p, w in zip(pushes, f["push_window"], strict=True):
            if not np.allclose([p.start, p.start + p.duration, p.rise], w, rtol=0, atol=1e-9):
                raise RuntimeError(f"{log}: push window {w} is not this script's")
        if "stuck" not in g.files:
            raise RuntimeError(f"{truth}: no 'stuck' (kept by an older version); run afresh")
        run = Run(f["t"], f["q"], f["v"], f["tau"], g["q_true"], g["v_true"], f["tau_ext"],
                  f["push_index"], pushes, g["stuck"])
        seed = json.loads(str(f["settings"]))["seed"]
    return run, seed


def cached_verdict(judge, run, i: int, cache: dict, path: Path | None) -> dict:
    """The verdict of push i as the fields scoring reads; from ``cache`` (the ``.verdict.json``
    beside a kept log, written by ``--keep``, ``--reuse`` or the first ``--relocalize``) when
    there, else judged and written to ``path``."""
    key = str(i)
    if key not in cache:
        v = judge.judge(run, i)
        cache[key] = {"point_std": float(v.point_std), "force_std": float(v.force_std),
                      "isolable": bool(v.isolable), "observable": bool(v.observable),
                      "reason": v.reason, "fine": bool(v.fine)}
        if path is not None:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(cache))
            tmp.replace(path)
    return cache[key]


def run_robot(name: str, args, workdir: Path) -> dict:
    plant = build_plant(name)
    sensors = Sensors(v_std=args.v_std, tau_std=args.tau_std)
    judge = Judge(plant, sensors, RATE)
    bodies = push_bodies(plant)
    rows: list[dict] = []
    free_alarms = {"detect": 0, "localize": 0, "seconds": 0.0}
    outside = {"detect": 0, "localize": 0}
    fkey = None
    clock = {"simulate": 0.0, "cli": 0.0, "verdict": 0.0}
    n_logs = args.logs + args.free
    for li in range(n_logs):
        free = li >= args.logs
        seed = args.seed + 1000 * li
        verdicts: dict = {}
        vpath = None
        if args.relocalize:
            # a kept run's log, the CLI of forceobs_src() on it again, into workdir
            src = args.relocalize / f"{name}_{li}.npz"
            run, kept_seed = kept_run(src, 0 if free else args.pushes)
            if kept_seed != seed or (len(run.pushes) == 0) != free:
                raise RuntimeError(f"{src}: seed {kept_seed}, {len(run.pushes)} pushes; give "
                                   "the kept run's --seed/--logs/--pushes/--free")
            pushes = run.pushes
            vpath = src.with_suffix(".verdict.json")
            if vpath.exists():
                verdicts = json.loads(vpath.read_text())
            log = workdir / src.name
            if log != src:
                log.write_bytes(src.read_bytes())
            clock["cli"] += run_cli(log, name)
        else:
            rng = np.random.default_rng(seed)
            motion = random_motion(plant, rng)
            if free:
                pushes, duration = [], FREE_DURATION if not args.quick else 3.0
            else:
                pushes = [sample_push(plant, rng, start=START + PERIOD * j, duration=DURATION,
                                      bodies=bodies, rise=RISE, motion=motion)
                          for j in range(args.pushes)]
                duration = START + PERIOD * args.pushes
            c0 = time.process_time()
            run = simulate(plant, motion, pushes, duration=duration, rate=RATE,
                           sensors=sensors, rng=rng)
            clock["simulate"] += time.process_time() - c0
            log = workdir / f"{name}_{li}.npz"
            if args.keep or args.reuse:
                vpath = log.with_suffix(".verdict.json")
                if args.reuse and vpath.exists():
                    verdicts = json.loads(vpath.read_text())
            if args.reuse:
                # the outputs of an earlier run of the same logs: the log must be this one
                with np.load(log, allow_pickle=False) as old:
                    if not (np.array_equal(old["q"], run.q)
                            and np.array_equal(old["tau"], run.tau)):
                        raise RuntimeError(f"{log}: not the log these settings make; run afresh")
            else:
                run.write(log, plant, settings_of(plant, motion, sensors, seed))
            if args.reuse is None or not log.with_suffix(".truth.npz").exists():
                write_truth(log.with_suffix(".truth.npz"), run)
            if args.reuse is None:
                clock["cli"] += run_cli(log, name)
        det = np.load(log.with_suffix(".det.npz"), allow_pickle=False)
        loc = np.load(log.with_suffix(".loc.npz"), allow_pickle=False)
        det_links = json.loads(str(det["settings"]))["link_names"]
        loc_links = [str(x) for x in loc["links"]]
        fkey = fkey or force_uncertainty_key(loc)
        t = run.t
        if free:
            free_alarms["detect"] += len(alarm_events(det["detected"]))
            free_alarms["localize"] += len(alarm_events(loc["detected"]))
            free_alarms["seconds"] += float(t[-1])
            continue
        # alarms starting outside every push's [start, end + 0.2 s]
        inside = np.zeros(len(t), bool)
        for p in pushes:
            inside |= (t >= p.start) & (t <= p.start + p.duration + 0.2)
        outside["detect"] += int(np.sum(~inside[alarm_events(det["detected"])]))
        outside["localize"] += int(np.sum(~inside[alarm_events(loc["detected"])]))
        for i, p in enumerate(pushes):
            c0 = time.process_time()
            v = SimpleNamespace(**cached_verdict(judge, run, i, verdicts, vpath))
            clock["verdict"] += time.process_time() - c0
            win = (t >= p.start) & (t <= p.start + p.duration + 0.2)
            hold = np.flatnonzero((t >= p.start + RISE + SETTLE)
                                  & (t <= p.start + p.duration - RISE))
            pts, fs = true_point_force(plant, run, i, hold)
            root = plant.rigid[p.body]
            row = {"log": li, "push": i, "body": p.body, "force": float(np.linalg.norm(p.force)),
                   "point_std": v.point_std, "force_std": v.force_std,
                   "isolable": v.isolable, "observable": v.observable, "reason": v.reason,
                   "fine": v.fine,
                   "detected": bool(det["detected"][win].any()),
                   "detected_localize": bool(loc["detected"][win].any())}
            dl = det["link"][hold]
            dl = dl[dl >= 0]
            row["detect_body"] = (plant.rigid.get(det_links[np.bincount(dl).argmax()], "?")
                                  if len(dl) else "")
            ok = loc["detected"][hold] & (loc["link"][hold] >= 0)
            row["localized"] = float(ok.mean())
            if ok.any():
                ll = loc["link"][hold][ok]
                row["loc_body"] = plant.rigid.get(loc_links[np.bincount(ll).argmax()], "?")
                perr = np.linalg.norm(loc["point_world"][hold] - pts, axis=1)
                ferr = np.linalg.norm(loc["force"][hold] - fs, axis=1) / np.linalg.norm(fs, axis=1)
                unc = loc["uncertainty"][hold]
                amb = loc["ambiguous"][hold]
                row["point_err"] = float(np.median(perr[ok]))
                row["force_err"] = float(np.median(ferr[ok]))
                row["has_unc"] = bool(np.all(np.isfinite(unc[ok])))
                funcs = loc[fkey][hold] if fkey else None
                if funcs is not None and funcs.ndim == 2:
                    funcs = np.linalg.norm(funcs, axis=1)
                row["has_func"] = bool(funcs is not None and np.all(np.isfinite(funcs[ok])))
                sel = ok & ~amb
                row["n_unflagged"] = int(sel.sum())
                within = perr[sel] <= unc[sel]
                if funcs is not None:
                    within &= ferr[sel] * np.linalg.norm(fs[sel], axis=1) <= funcs[sel]
                row["n_within"] = int(within.sum()) if funcs is not None else -1
                row["n_point_within"] = int((perr[sel] <= unc[sel]).sum())
                row["max_unflagged_err"] = float(perr[sel].max()) if sel.any() else 0.0
                row["flagged"] = float(amb[ok].mean())
            else:
                row.update(loc_body="", point_err=np.nan, force_err=np.nan, has_unc=False,
                           has_func=False, n_unflagged=0, n_within=0, n_point_within=0,
                           max_unflagged_err=0.0, flagged=np.nan)
            row["root"] = root
            rows.append(row)
    return {"robot": name, "rows": rows, "free": free_alarms, "outside": outside,
            "force_uncertainty_column": fkey, "clock": clock,
            "sensors": {"v_std": sensors.v_std, "tau_std": sensors.tau_std,
                        "counts": sensors.counts, "tau_step": sensors.tau_step}}


def pct(x, q):
    return float(np.percentile(x, q)) if len(x) else float("nan")


def summary(res: dict) -> list[tuple[str, str, str, str]]:
    """(target, figure, count, met) lines."""
    rows = res["rows"]
    iso = [r for r in rows if r["isolable"]]
    obs = [r for r in rows if r["observable"]]
    big = [r for r in obs if r["force"] >= 10.0]
    out = []

    def frac(sel, key):
        return sum(1 for r in sel if key(r)) / len(sel) if sel else float("nan")

    iso_ok = frac(iso, lambda r: r["loc_body"] == r["root"])
    out.append(("isolation >= 99 % of the isolable pushes (localize)", f"{100 * iso_ok:.1f} %",
                f"{len(iso)} isolable", "yes" if iso_ok >= 0.99 else "NO"))
    det_iso = frac(iso, lambda r: r["detect_body"] == r["root"])
    out.append(("  the same by forceobs detect (informative)", f"{100 * det_iso:.1f} %",
                f"{len(iso)}", "-"))
    missed = sum(1 for r in big if not r["detected"])
    out.append(("no observable push >= 10 N missed (detect)", f"{missed} missed",
                f"{len(big)} observable", "yes" if missed == 0 else "NO"))
    missed_l = sum(1 for r in big if not r["detected_localize"])
    out.append(("  the same by localize's detection", f"{missed_l} missed", f"{len(big)}", "-"))
    fa = res["free"]
    out.append(("no false alarm on contact-free runs (detect / localize)",
                f"{fa['detect']} / {fa['localize']} alarms", f"{fa['seconds']:.0f} s",
                "yes" if fa["detect"] == fa["localize"] == 0 else "NO"))
    out.append(("  alarms starting outside the pushes in the push logs (detect / localize)",
                f"{res['outside']['detect']} / {res['outside']['localize']}", "", "-"))
    pe = np.array([r["point_err"] for r in obs if np.isfinite(r["point_err"])]) * 1e3
    fe = np.array([r["force_err"] for r in obs if np.isfinite(r["force_err"])]) * 100
    never = sum(1 for r in obs if not np.isfinite(r["point_err"]))
    out.append(("point error median <= 2 mm (observable)", f"{pct(pe, 50):.2f} mm",
                f"{len(pe)} (+{never} never localized)", "yes" if pct(pe, 50) <= 2 else "NO"))
    out.append(("point error 95th pct <= 10 mm", f"{pct(pe, 95):.2f} mm", f"{len(pe)}",
                "yes" if pct(pe, 95) <= 10 else "NO"))
    out.append(("force error median <= 1 %", f"{pct(fe, 50):.2f} %", f"{len(fe)}",
                "yes" if pct(fe, 50) <= 1 else "NO"))
    out.append(("force error 95th pct <= 5 %", f"{pct(fe, 95):.2f} %", f"{len(fe)}",
                "yes" if pct(fe, 95) <= 5 else "NO"))
    fine = [r for r in obs if r["fine"] and np.isfinite(r["point_err"])]
    pf = np.array([r["point_err"] for r in fine]) * 1e3
    ff = np.array([r["force_err"] for r in fine]) * 100
    out.append(("  where the noise allows the medians (verdict 'fine'): point median / p95",
                f"{pct(pf, 50):.2f} / {pct(pf, 95):.2f} mm", f"{len(fine)}", "-"))
    out.append(("  ... force median / p95", f"{pct(ff, 50):.2f} / {pct(ff, 95):.2f} %",
                f"{len(fine)}", "-"))
    loc_rows = [r for r in rows if np.isfinite(r["point_err"])]
    unc_all = all(r["has_unc"] for r in loc_rows)
    func_all = all(r["has_func"] for r in loc_rows)
    out.append(("a force uncertainty on every estimate",
                "yes" if func_all else f"no ({res['force_uncertainty_column'] or 'no column'})",
                f"{len(loc_rows)} pushes", "yes" if func_all else "NO"))
    out.append(("  a point uncertainty on every estimate", "yes" if unc_all else "no",
                f"{len(loc_rows)}", "-"))
    n_un = sum(r["n_unflagged"] for r in rows)
    n_pw = sum(r["n_point_within"] for r in rows)
    if func_all:
        n_w = sum(r["n_within"] for r in rows)
        out.append((">= 90 % of unflagged estimates within their point and force uncertainty",
                    f"{100 * n_w / max(n_un, 1):.1f} %", f"{n_un} samples",
                    "yes" if n_w >= 0.9 * n_un else "NO"))
    out.append(("  unflagged estimates within their point uncertainty",
                f"{100 * n_pw / max(n_un, 1):.1f} %", f"{n_un} samples",
                "-" if func_all else ("NO" if n_pw < 0.9 * n_un else "-")))
    worst = max([r["max_unflagged_err"] for r in rows] or [0.0]) * 1e3
    out.append(("no unflagged estimate more than 3 cm off", f"max {worst:.1f} mm",
                f"{n_un} samples", "yes" if worst <= 30 else "NO"))
    def flagged(sel):
        x = [r["flagged"] for r in sel if np.isfinite(r["flagged"])]
        return f"{100 * np.mean(x):.0f} %" if x else "-"

    out.append(("  estimates flagged ambiguous: observable / not observable",
                f"{flagged(obs)} / {flagged([r for r in rows if not r['observable']])}", "", "-"))
    return out


def figures(res: dict) -> dict:
    """The figures docs/contact.md quotes for one robot (the units it prints: %, mm, s), counted
    as ``summary`` and ``verdict_counts`` print them."""
    rows = res["rows"]
    iso = [r for r in rows if r["isolable"]]
    obs = [r for r in rows if r["observable"]]
    big = [r for r in obs if r["force"] >= 10.0]

    def count(sel, key):
        return sum(1 for r in sel if key(r))

    def pct_of(n, sel):
        return 100 * n / len(sel) if sel else float("nan")

    right = count(iso, lambda r: r["loc_body"] == r["root"])
    right_obs = count(obs, lambda r: r["loc_body"] == r["root"])
    pe = np.array([r["point_err"] for r in obs if np.isfinite(r["point_err"])]) * 1e3
    fe = np.array([r["force_err"] for r in obs if np.isfinite(r["force_err"])]) * 100
    fine = [r for r in obs if r["fine"] and np.isfinite(r["point_err"])]
    pf = np.array([r["point_err"] for r in fine]) * 1e3
    ff = np.array([r["force_err"] for r in fine]) * 100
    loc_rows = [r for r in rows if np.isfinite(r["point_err"])]
    n_un = sum(r["n_unflagged"] for r in rows)
    n_w = sum(r["n_within"] for r in rows)
    n_pw = sum(r["n_point_within"] for r in rows)

    def flagged(sel):
        x = [r["flagged"] for r in sel if np.isfinite(r["flagged"])]
        return 100 * float(np.mean(x)) if x else float("nan")

    wrong_obs = [r for r in obs if np.isfinite(r["point_err"]) and r["loc_body"] != r["root"]]
    return {
        "pushes": len(rows), "observable": len(obs), "fine": sum(r["fine"] for r in rows),
        "isolable": len(iso),
        "isolation_pct": pct_of(right, iso), "isolated": right,
        "observable_isolation_pct": pct_of(right_obs, obs), "observable_isolated": right_obs,
        "observable_wrong_body": len(wrong_obs),
        # unflagged: flagged ambiguous on fewer than half of its samples
        "observable_wrong_body_unflagged": count(wrong_obs, lambda r: r["flagged"] < 0.5),
        "detect_isolation_pct": pct_of(count(iso, lambda r: r["detect_body"] == r["root"]), iso),
        "observable_10N": len(big),
        "missed_detect": count(big, lambda r: not r["detected"]),
        "missed_localize": count(big, lambda r: not r["detected_localize"]),
        "free_s": res["free"]["seconds"],
        "free_alarms_detect": res["free"]["detect"],
        "free_alarms_localize": res["free"]["localize"],
        "outside_alarms_detect": res["outside"]["detect"],
        "outside_alarms_localize": res["outside"]["localize"],
        "point_median_mm": pct(pe, 50), "point_p95_mm": pct(pe, 95),
        "force_median_pct": pct(fe, 50), "force_p95_pct": pct(fe, 95),
        "observable_localized": len(pe),
        "observable_never_localized": count(obs, lambda r: not np.isfinite(r["point_err"])),
        "fine_point_median_mm": pct(pf, 50), "fine_point_p95_mm": pct(pf, 95),
        "fine_force_median_pct": pct(ff, 50), "fine_force_p95_pct": pct(ff, 95),
        "localized_pushes": len(loc_rows),
        "inf_force_uncertainty": count(loc_rows, lambda r: not r["has_func"]),
        "inf_point_uncertainty": count(loc_rows, lambda r: not r["has_unc"]),
        "unflagged_samples": n_un,
        "within_pct": 100 * n_w / max(n_un, 1),
        "point_within_pct": 100 * n_pw / max(n_un, 1),
        "max_unflagged_mm": max([r["max_unflagged_err"] for r in rows] or [0.0]) * 1e3,
        "flagged_observable_pct": flagged(obs),
        "flagged_unobservable_pct": flagged([r for r in rows if not r["observable"]]),
    }


def write_figures(args, results: list[dict], code: dict) -> Path:
    """``FIGURES/numbers/contact-plant-SAMPLE.json`` (docs/design.md, quoted figures)."""
    from _figures import write

    default = {"robots": "panda-nohand,ulna7", "logs": 4, "pushes": 8, "free": 2, "seed": 0,
               "v_std": Sensors.v_std, "tau_std": Sensors.tau_std}
    opts = [f"--{k.replace('_', '-')} {getattr(args, k)}" for k in default
            if getattr(args, k) != default[k]]
    if args.quick:
        opts = ["--quick"] + [o for o in opts if o.split()[0] not in
                              ("--logs", "--pushes", "--free")]
    sample = args.sample or {0: "A", 5000: "B"}.get(args.seed, f"seed{args.seed}")
    if args.quick and not args.sample:
        sample += "-quick"
    how = (f"the CLI run again on the logs kept in {args.relocalize} (--relocalize)"
           if args.relocalize else "simulated; the CLI's outputs of an earlier --keep run of "
           "the same logs scored (--reuse)" if args.reuse else "simulated, run through the CLI")
    seeds = [args.seed + 1000 * li for li in range(args.logs + args.free)]
    data = {"plant": f"MuJoCo {mujoco.__version__} (benchmarks/plant)", "how": how,
            "seeds": seeds, "push_log_seeds": seeds[:args.logs],
            "free_log_seeds": seeds[args.logs:], "cli": code}
    samples = (f"per robot {args.logs} logs of {args.pushes} pushes (10-50 N, 0.6 s) while "
               f"moving and {args.free} contact-free logs; per push its hold")
    values = {res["robot"]: {k: None if isinstance(v, float) and not np.isfinite(v) else v
                             for k, v in figures(res).items()} for res in results}
    command = " ".join(["python benchmarks/contact_plant.py", *opts,
                        "--figures docs/figures"])
    return write(args.figures / "numbers" / f"contact-plant-{sample}.json", values, data=data,
                 samples=samples, command=command)


def verdict_counts(res: dict) -> str:
    rows = res["rows"]
    reasons: dict[str, int] = {}
    for r in rows:
        for part in (r["reason"].split(", ") if r["reason"] else []):
            reasons[part] = reasons.get(part, 0) + 1
    n_obs = sum(r["observable"] for r in rows)
    n_iso = sum(r["isolable"] for r in rows)
    n_fine = sum(r["fine"] for r in rows)
    return (f"{len(rows)} pushes: {n_obs} observable ({n_fine} of them fine), {n_iso} isolable; "
            "not observable because "
            + (", ".join(f"{k} {v}" for k, v in sorted(reasons.items())) or "-"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="panda-nohand,ulna7")
    ap.add_argument("--logs", type=int, default=4, help="push logs per robot (4)")
    ap.add_argument("--pushes", type=int, default=8, help="pushes per log (8)")
    ap.add_argument("--free", type=int, default=2, help="contact-free logs of 10 s (2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--v-std", type=float, default=Sensors.v_std, help="velocity noise rad/s")
    ap.add_argument("--tau-std", type=float, default=Sensors.tau_std, help="torque noise N m")
    ap.add_argument("--quick", action="store_true", help="1 log of 2 pushes, 1 free log of 3 s")
    ap.add_argument("--keep", type=Path, default=None, help="write the logs and outputs here")
    ap.add_argument("--json", type=Path, default=None, help="write the per-push rows here")
    ap.add_argument("--reuse", type=Path, default=None,
                    help="score the CLI outputs an earlier --keep run left in this folder "
                         "(the logs are made again and must be the same)")
    ap.add_argument("--relocalize", type=Path, default=None,
                    help="run the CLI (of $FORCEOBS_SRC, default this checkout's src) again on "
                         "the logs an earlier --keep run left in this folder and score it, "
                         "without simulating (give that run's --seed etc.; outputs to --keep "
                         "or a temporary folder)")
    ap.add_argument("--figures", type=Path, default=None,
                    help="write the figures docs/contact.md quotes to "
                         "FIGURES/numbers/contact-plant-SAMPLE.json (docs/figures)")
    ap.add_argument("--sample", default=None,
                    help="the sample's name in that file (A: --seed 0, B: --seed 5000)")
    args = ap.parse_args()
    if args.quick:
        args.logs, args.pushes, args.free = 1, 2, 1
    if args.relocalize and args.reuse:
        ap.error("--relocalize and --reuse: one or the other")
    if args.relocalize and args.keep and args.keep.resolve() == args.relocalize.resolve():
        ap.error("--keep must not be the --relocalize folder (its outputs are the reference)")
    code = cli_code()
    print(f"forceobs CLI from {code['forceobs']} ({code['commit']}"
          f"{', modified' if code['src_modified'] else ''})")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        workdir = args.reuse or args.keep or Path(tmp)
        if args.keep is not None and args.reuse is None:
            if args.keep.exists() and any(args.keep.iterdir()):
                print(f"--keep {args.keep}: not empty; give a new or empty folder",
                      file=sys.stderr)
                return 2
            args.keep.mkdir(parents=True, exist_ok=True)
        for name in args.robots.split(","):
            res = run_robot(name, args, workdir)
            results.append(res)
            s = res["sensors"]
            print(f"\n== {name} on MuJoCo {mujoco.__version__}: CLI defaults; noise v {s['v_std']}"
                  f" rad/s, tau {s['tau_std']} N m, {s['counts']} counts/turn")
            print(verdict_counts(res))
            lines = summary(res)
            w = max(len(a) for a, *_ in lines)
            for target, fig, count, met in lines:
                print(f"{target:<{w}}  {fig:>22}  {count:>26}  {met}")
            c = res["clock"]
            print(f"(CPU: plant {c['simulate']:.0f} s, verdict {c['verdict']:.0f} s; "
                  f"CLI wall {c['cli']:.0f} s)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=float))
    if args.figures:
        write_figures(args, results, code)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
