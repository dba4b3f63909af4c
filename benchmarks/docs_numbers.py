"""The numbers the docs quote from CLI runs, measured by running those commands.

Run: ``.venv/bin/python benchmarks/docs_numbers.py [TOPIC ...] [--data ../shared/data/ur10e]``.
Each topic runs its ``forceobs`` commands as a user would (from the repository's folder), reads
the figures off their output and writes ``docs/figures/numbers/<topic>.json`` (the command, the
data, the samples and the values; docs/design.md, Conventions). ``tests/test_docs_figures.py``
reruns the fast ones and compares. Topics:

- ``excite-panda``: ``forceobs excite --robot panda`` (docs/friction.md);
- ``sweep-ulna7``: ``forceobs sweep`` with its defaults (docs/overview.md, docs/sweep.md);
- ``ur10e-check``: ``forceobs check`` on the three UR10e logs and on the nominal URDF
  (docs/real-robots.md);
- ``ur10e-pairing``: the ghost force at K = 50 1/s with ``ur10e``, its bare URDF and
  example-robot-data's ``ur10``, both with the ``ur10e`` friction (docs/robots.md);
- ``ur10e-validate``: ``identify --with-inertia --validate`` from the bare URDF, and the
  published model (docs/robots.md, docs/friction.md, docs/overview.md);
- ``ur10e-detect``: ``forceobs detect`` on the push and ptp runs (docs/detection.md);
- ``ur10e-localize``: ``forceobs localize`` on the push run, with and without the arm's
  meshes (docs/real-robots.md).

The UR10e topics are skipped when the logs are absent.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from _figures import FIGURES, ROOT
from _figures import write as write_figure

DATA = Path(os.environ.get("FORCEOBS_UR10E_DATA", ROOT.parent / "shared" / "data" / "ur10e"))
#: How the docs name the data folder in their commands (relative to the repository).
D = "../shared/data/ur10e"
C = "--columns robots/ur10e/ur10e_csv.toml"
IDENT = "ur-20_02_10-30sec_12harm.csv"
PTP = "ur-20_01_17-ptp_10_points.csv"
PUSH = "ur-20_01_22-push_pose_1.csv"
#: check's options on the UR10e logs (docs/real-robots.md)
CHECK = "--deadband 0.003 --max-ghost 9.2"

_NUM = r"([-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?)"


def run(command: str, data: Path) -> str:
    """Run one ``forceobs ...`` command line from the repository's folder; its stdout."""
    args = shlex.split(command.replace(D, str(data)))
    assert args[0] == "forceobs"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    print(f"$ {command}", flush=True)
    res = subprocess.run([sys.executable, "-m", "forceobs", *args[1:]], cwd=ROOT, env=env,
                         capture_output=True, text=True)
    if res.returncode not in (0, 1):          # check exits 1 when it finds a problem
        raise RuntimeError(f"{command} exited {res.returncode}:\n{res.stderr}")
    return res.stdout


def parse_check(out: str) -> dict[str, Any]:
    """The figures of a ``forceobs check`` report: the ghost and standstill lines, the gain."""
    v: dict[str, Any] = {}
    m = re.search(rf"ghost\s+{_NUM} N RMS \|f\| at \S+ over (\d+) of (\d+) samples", out)
    if m:
        v |= {"ghost_N": float(m[1]), "moving_samples": int(m[2]), "total_samples": int(m[3])}
    m = re.search(rf"standstill\s+{_NUM} N RMS \|f\| at \S+ over (\d+) of (\d+) samples", out)
    if m:
        v |= {"standstill_N": float(m[1]), "standstill_samples": int(m[2])}
    m = re.search(r"inside their \+-Fc band on (\d+)% of those samples, the force inside its "
                  r"band \(reported per sample by observe\) on (\d+)%", out)
    if m:
        v |= {"residuals_inside_pct": float(m[1]), "force_inside_pct": float(m[2])}
    m = re.search(r"suggested --gain ([\d.,]+)", out)
    if m:
        v["suggested_gain"] = [float(x) for x in m[1].split(",")]
    return v


def excite_panda(data: Path) -> dict[str, Any]:
    cmd = "forceobs excite --robot panda --out {tmp}/exc.npz --no-progress"
    with tempfile.TemporaryDirectory() as tmp:
        out = run(cmd.format(tmp=tmp), data)
    m = re.search(rf"condition number {_NUM} -> {_NUM}", out)
    f = re.search(rf"floor z = \S+ m: closest {_NUM} m \((\S+)\)", out)
    s = re.search(rf"self-collision: closest {_NUM} m \((\S+) / (\S+)\)", out)
    if not (m and f and s):
        raise RuntimeError(f"unexpected output of {cmd}:\n{out}")
    return {"command": cmd.format(tmp="TMP").replace("TMP/", ""),
            "data": "none: the design runs on the panda model (defaults: period 10 s, "
                    "5 harmonics, seed 0, clearance 0.03 m)",
            "samples": "the final design, checked on the dense grid",
            "values": {"condition_initial": float(m[1]), "condition_final": float(m[2]),
                       "floor_min_m": float(f[1]), "floor_geometry": f[2],
                       "self_min_m": float(s[1]), "self_pair": [s[2], s[3]]}}


#: the runs of ``ur10e-check``: name -> command
CHECK_RUNS = {
    "ptp": f"forceobs check {D}/{PTP} {C} --robot ur10e --free 0:58 {CHECK}",
    "excitation": f"forceobs check {D}/{IDENT} {C} --robot ur10e --free 0:40 {CHECK}",
    "push": f"forceobs check {D}/{PUSH} {C} --robot ur10e --free 14:18 {CHECK}",
    "ptp_nominal": f"forceobs check {D}/{PTP} {C} --robot {D}/ur10e.urdf --friction ur10e "
                   f"--free 0:58 {CHECK}",
}
#: the runs of ``ur10e-pairing``
PAIRING_RUNS = {
    "ur10e": f"forceobs check {D}/{PTP} {C} --robot ur10e --free 0:58 --gain 50",
    "bare_urdf": f"forceobs check {D}/{PTP} {C} --robot {D}/ur10e.urdf --friction ur10e "
                 "--free 0:58 --gain 50",
    "ur10": f"forceobs check {D}/{PTP} {C} --robot ur10 --friction ur10e --free 0:58 --gain 50",
}


def _checks(runs: dict[str, str], data: Path, only: list[str] | None = None) -> dict[str, Any]:
    names = [n for n in runs if only is None or n in only]
    values = {n: parse_check(run(runs[n], data)) for n in names}
    return {"command": {n: runs[n] for n in names},
            "data": f"{D} (Mamedov & Mikhel 2020), torque = drive gain x current",
            "samples": "check's ghost figure (observers.uncertainty.ghost_figure): moving = a "
                       "joint faster than 0.01 rad/s, Jacobian condition < 20, after the "
                       "observer settled; standstill = the other observable samples",
            "values": values}


def ur10e_check(data: Path, only: list[str] | None = None) -> dict[str, Any]:
    return _checks(CHECK_RUNS, data, only)


def ur10e_pairing(data: Path, only: list[str] | None = None) -> dict[str, Any]:
    return _checks(PAIRING_RUNS, data, only)


def ur10e_validate(data: Path) -> dict[str, Any]:
    ident = f"forceobs identify {D}/{IDENT} {C}"
    cmds = {"log_cholesky": f"{ident} --robot {{tmp}}/bare.toml --with-inertia --out "
                            f"{{tmp}}/fi.json --validate {D}/{PTP}",
            "projection": f"{ident} --robot {{tmp}}/bare.toml --with-inertia --inertia-fit "
                          f"projection --out {{tmp}}/fp.json --validate {D}/{PTP}",
            "published": f"{ident} --robot ur10e --out {{tmp}}/pub.json --validate {D}/{PTP}"}
    values: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "bare.toml").write_text(
            f'urdf = "{(data / "ur10e.urdf").as_posix()}"\ntool_frame = "tool0"\n'
            'missing_meshes = "ignore"\n')
        for name, cmd in cmds.items():
            out = run(cmd.format(tmp=tmp), data)
            m = re.search(r"over (\d+) of (\d+) samples .*?, K = ([\d.]+) 1/s", out)
            rows = {k: float(x) for k, x in re.findall(
                rf"^\s+(nominal model|nominal inertias|identified model)\b.*?{_NUM} N$",
                out, re.M)}
            if not (m and rows):
                raise RuntimeError(f"unexpected output of {cmd}:\n{out}")
            values[name] = {"moving_samples": int(m[1]), "total_samples": int(m[2]),
                            "gain_per_s": float(m[3])} | {
                {"nominal model": "nominal_model_N",
                 "nominal inertias": "nominal_inertias_identified_friction_N",
                 "identified model": "identified_model_N"}[k]: x for k, x in rows.items()}
    return {"command": {k: c.format(tmp="TMP").replace("TMP/", "") for k, c in cmds.items()},
            "data": f"{D}: identified on {IDENT}, validated on {PTP}; bare.toml = "
                    f"{D}/ur10e.urdf with tool_frame tool0; the rows as printed: nominal model "
                    "(the --robot given, with its friction: none for bare.toml), nominal "
                    "inertias + identified friction, identified model (--with-inertia)",
            "samples": "the validation run's ghost figure (as check): moving = a joint faster "
                       "than 0.01 rad/s, Jacobian condition < 20, after the observer settled",
            "values": values}


#: ``detect`` as docs/detection.md gives it (sign smoothed, K = 10 1/s, the bands in %)
DETECT = (f"{C} --robot ur10e --friction robots/ur10e/ur10e_friction_smooth.json --gain 10 "
          "--coulomb 20 --viscous 20 --mass 10 --rotor 20 --offset 0.5")
DETECT_RUNS = {"push": f"forceobs detect {D}/{PUSH} {DETECT} --out {{tmp}}/det.npz",
               "ptp": f"forceobs detect {D}/{PTP} {DETECT} --out {{tmp}}/det.npz"}


def parse_detect(out: str) -> dict[str, Any]:
    """The events of a ``forceobs detect`` summary: start, end, peak, link, confidence."""
    m = re.search(r"^(\d+) alarm event\(s\) in", out, re.M)
    if not m:
        raise RuntimeError(f"unexpected output of detect:\n{out}")
    rows = re.findall(rf"^\s+{_NUM} - {_NUM} s: .*?peak {_NUM} x, link (\S+) \(confidence up "
                      rf"to {_NUM}\)", out, re.M)
    return {"events": int(m[1]), "start_s": [float(r[0]) for r in rows],
            "end_s": [float(r[1]) for r in rows], "peak_ratio": [float(r[2]) for r in rows],
            "link": [r[3] for r in rows], "confidence": [float(r[4]) for r in rows]}


def ur10e_detect(data: Path, only: list[str] | None = None) -> dict[str, Any]:
    names = [n for n in DETECT_RUNS if only is None or n in only]
    values = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in names:
            values[n] = parse_detect(run(DETECT_RUNS[n].format(tmp=tmp), data))
    return {"command": {n: DETECT_RUNS[n].format(tmp="TMP").replace("TMP/", "") for n in names},
            "data": f"{D} (Mamedov & Mikhel 2020), torque = drive gain x current",
            "samples": "every sample of the log; times from its first sample",
            "values": values}


#: ``localize`` as docs/real-robots.md gives it, with and without the arm's meshes
LOCALIZE = f"{C} --robot ur10e --friction robots/ur10e/ur10e_friction_smooth.json"
LOCALIZE_RUNS = {
    "meshes": f"forceobs localize {D}/{PUSH} {LOCALIZE} --package-dir {D} --out {{tmp}}/loc.npz",
    "no_meshes": f"forceobs localize {D}/{PUSH} {LOCALIZE} --out {{tmp}}/loc.npz"}


def parse_localize(out: str) -> dict[str, Any]:
    """The event table of a ``forceobs localize`` summary, column by column."""
    rows = re.findall(rf"^\s+{_NUM} - {_NUM}\s+(\S+)\s+(\S+)\s+\(([^)]*)\)\s+(\S+)\s+{_NUM}"
                      rf"\s+(\S+)\s+(yes|no)\s*$", out, re.M)
    if not rows:
        raise RuntimeError(f"unexpected output of localize:\n{out}")

    def num(x: str) -> float | None:
        return None if x in ("-", "n/a", "None") else float(x)
    cols = {"start_s": [float(r[0]) for r in rows], "end_s": [float(r[1]) for r in rows],
            "link": [r[2] for r in rows], "confidence": [num(r[3]) for r in rows],
            "point_mm": [[float(x) for x in r[4].split(",")] for r in rows],
            "point_uncertainty_mm": [num(r[5]) for r in rows],
            "force_N": [float(r[6]) for r in rows],
            "force_uncertainty_N": [num(r[7]) for r in rows],
            "ambiguous": [r[8] == "yes" for r in rows]}
    for key in ("point_uncertainty_mm", "force_uncertainty_N"):
        known = [x for x in cols[key] if x is not None]
        cols[key.replace("_mm", "_range_mm").replace("_N", "_range_N")] = (
            [min(known), max(known)] if known else None)
    return cols


def ur10e_localize(data: Path, only: list[str] | None = None) -> dict[str, Any]:
    names = [n for n in LOCALIZE_RUNS if only is None or n in only]
    values = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in names:
            values[n] = parse_localize(run(LOCALIZE_RUNS[n].format(tmp=tmp), data))
    return {"command": {n: LOCALIZE_RUNS[n].format(tmp="TMP").replace("TMP/", "")
                        for n in names},
            "data": f"{D}/{PUSH} (a person pushes the held arm four times; no force sensor)",
            "samples": "per detected event; the point in the link frame and the uncertainties "
                       "at the event's middle, |f| the median while detected",
            "values": values}


SWEEP = "forceobs sweep --no-view --out {tmp}/sweep1"


def sweep_ulna7(data: Path) -> dict[str, Any]:
    """``forceobs sweep`` with its defaults (ulna7, wipe1 + wipe2, Coulomb -10..+10 %): the
    figures of its ``summary.json`` that docs/overview.md and docs/sweep.md quote."""
    import json

    with tempfile.TemporaryDirectory() as tmp:
        run(SWEEP.format(tmp=tmp), data)
        summary = json.loads((Path(tmp) / "sweep1" / "summary.json").read_text())
    values: dict[str, Any] = {}
    for traj, ideal in summary["ideal"].items():
        force = ideal["table_4_2_force"]
        values[traj] = {f"ideal_{m}_N": [force[a][m] for a in "xyz"] for m in ("mae", "rmse")}
        values[traj]["ideal_mape_pct"] = [force[a]["mape"] for a in "xyz"]
        values[traj]["S_all"] = [next(
            r["S"] for r in summary["sensitivity"] if r["trajectory"] == traj
            and r["metric"] == "mae" and r["target"] == "all" and r["axis"] == a) for a in "xyz"]
        rows = [r for r in summary["sensitivity"] if r["trajectory"] == traj
                and r["metric"] == "mae" and r["target"] != "all"]
        for axis in "xyz":
            best = max((r for r in rows if r["axis"] == axis), key=lambda r: r["S"])
            values[traj][f"S_max_{axis}"] = best["S"]
            values[traj][f"S_max_{axis}_target"] = best["target"]
            values[traj][f"mape10_level_{axis}_pct"] = next(
                t["level"] for t in summary["thresholds"]
                if t["trajectory"] == traj and t["axis"] == axis)
        checks = [r for r in summary["residual_check"] if r["trajectory"] == traj]
        values[traj]["residual_injected_Nm"] = checks[0]["injected"]
        values[traj]["residual_deviation_max_Nm"] = max(
            abs(r["residual_error"] - r["injected"]) for r in checks)
    res = [v["mae"] for ideal in summary["ideal"].values()
           for v in ideal["table_4_1_residual"].values()]
    values["both"] = {"ideal_residual_mae_range_Nm": [min(res), max(res)]}
    return {"command": SWEEP.format(tmp="TMP").replace("TMP/", ""),
            "data": "simulated: ulna7, wipe1 and wipe2, the exact model's run as the truth",
            "samples": "the contact window of each trajectory (MAE, RMSE), MAPE in "
                       "its mape_window_s; S = slope of MAE against the level, per target",
            "values": values}


TOPICS: dict[str, tuple[Callable[..., dict[str, Any]], bool]] = {
    # name: (measure, needs the UR10e logs)
    "excite-panda": (excite_panda, False),
    "sweep-ulna7": (sweep_ulna7, False),
    "ur10e-check": (ur10e_check, True),
    "ur10e-pairing": (ur10e_pairing, True),
    "ur10e-validate": (ur10e_validate, True),
    "ur10e-detect": (ur10e_detect, True),
    "ur10e-localize": (ur10e_localize, True),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("topics", nargs="*", metavar="TOPIC", help=", ".join(TOPICS))
    ap.add_argument("--data", type=Path, default=DATA)
    args = ap.parse_args()
    unknown = set(args.topics) - set(TOPICS)
    if unknown:
        ap.error(f"unknown topic(s) {sorted(unknown)}: choose from {', '.join(TOPICS)}")
    for name in args.topics or TOPICS:
        measure, needs_data = TOPICS[name]
        if needs_data and not (args.data / PTP).is_file():
            print(f"{name}: skipped, the UR10e logs are not at {args.data}")
            continue
        doc = measure(args.data)
        write_figure(FIGURES / "numbers" / f"{name}.json", doc["values"], data=doc["data"],
                     samples=doc["samples"], command=doc["command"])


if __name__ == "__main__":
    main()
