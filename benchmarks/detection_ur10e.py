"""Contact detection on the real UR10e logs: the numbers and figures of docs/detection.md.

The shipped ``ur10e`` (published identified parameters), its friction's sign smoothed over
0.01 rad/s, K = 10 1/s on the 100 Hz logs, torque = drive gain x current, bands 20 % friction,
10 % link inertia, 20 % rotor inertia, 0.5 N m friction offset, noise measured on the 30 s
excitation run. Prints per log the alarm events, the largest |r|/bound per joint, the range of
the bounds, the events of one constant threshold per joint (the excitation run's largest |r|),
the isolated links, and the factor `calibrate` finds; writes the figures and, beside each, the
JSON of the numbers docs/detection.md quotes (the excitation run and the calibration factor in
``numbers/detection-ur10e-excitation.json`` under ``--figures``).

    python benchmarks/detection_ur10e.py [--data ../shared/data/ur10e] [--figures docs/figures]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
from _figures import write as write_figure

import forceobs
from forceobs.friction.law import CoulombViscous
from forceobs.io.log import JointLog
from forceobs.observers import estimate_residual
from forceobs.observers.contact import (
    Thresholds,
    Uncertainty,
    calibrate,
    detect_in_residual,
    isolate,
    thresholds,
)
from forceobs.viz.detection import plot_detection

#: Drive gains in N m/A (UR10E_parameters.txt, drvGains): torque = gain x current.
DRIVE_GAINS = np.array([10.0, 10.6956, 8.4566, 9.0029, 9.4800, 10.1232])
GAIN = 10.0
BANDS = Uncertainty(coulomb=0.2, viscous=0.2, mass=0.1, armature=0.2, offset=0.5)
PUSHES = [(202.4, 204.0), (205.0, 206.7), (208.5, 210.4), (212.3, 214.3)]
LOGS = ("ur-20_02_10-30sec_12harm.csv", "ur-20_01_17-ptp_10_points.csv",
        "ur-20_01_22-push_pose_1.csv")


def read(path: Path) -> JointLog:
    """t, q (6), qd (6), current (6), ... without a header (the data's README)."""
    a = np.loadtxt(path, delimiter=",")
    return JointLog(a[:, 0], a[:, 1:7], a[:, 7:13], a[:, 13:19] * DRIVE_GAINS)


def main() -> int:
    default = Path(os.environ.get("FORCEOBS_UR10E_DATA") or
                   Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ur10e")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=default)
    ap.add_argument("--figures", type=Path, default=Path(__file__).resolve().parents[1] /
                    "docs" / "figures")
    args = ap.parse_args()
    if not (args.data / LOGS[0]).is_file():
        print(f"UR10e logs not found in {args.data}; pass --data")
        return 2
    robot = forceobs.load_robot("ur10e")
    fr = robot.friction
    robot.friction = CoulombViscous(fr.joint_names, fr.Fc, fr.Fv, fr.F0, velocity_scale=0.01)
    free = read(args.data / LOGS[0])
    r_free = estimate_residual(robot, free, gain=GAIN)
    constant = np.abs(r_free).max(axis=0)
    quoted: dict[str, dict] = {}
    print(f"constant thresholds (largest |r| of the excitation run): {np.round(constant, 1)} N m")
    for name in LOGS:
        log = read(args.data / name)
        r = estimate_residual(robot, log, gain=GAIN)
        th = thresholds(robot, log, r, uncertainty=BANDS, gain=GAIN, noise=free)
        det = detect_in_residual(r, th)
        iso = isolate(robot, log.q, r, det)
        flat = Thresholds(np.tile(constant, (len(log), 1)), th.model, th.parts, th.noise,
                          th.sigma, log.t)
        const = detect_in_residual(r, flat)
        print(f"\n{name}: {log.t[-1] - log.t[0]:.1f} s, {len(det.onset)} alarm event(s) "
              f"{[(round(a, 2), round(b, 2)) for a, b in det.events]}")
        print(f"  largest |r|/bound per joint: {np.round(det.ratio.max(axis=0), 2)}")
        print(f"  bound range per joint: {np.round(th.bound.min(axis=0), 1)} .. "
              f"{np.round(th.bound.max(axis=0), 1)} N m; noise sigma {np.round(th.sigma, 2)}")
        print(f"  constant thresholds: {len(const.onset)} event(s) "
              f"{[(round(a, 2), round(b, 2)) for a, b in const.events]}")
        events = []
        for a, b in zip(det.onset, det.end, strict=True):
            links, counts = np.unique(iso.link[a:b], return_counts=True)
            k = int(links[np.argmax(counts)])
            print(f"  event at {log.t[a]:.2f} s: link {iso.names[k]}, confidence up to "
                  f"{iso.confidence[a:b].max():.2f}, first joint {det.joint[a] + 1}")
            events.append({"start_s": float(log.t[a] - log.t[0]), "link": iso.names[k],
                           "confidence": float(iso.confidence[a:b].max()),
                           "first_joint": int(det.joint[a] + 1)})
        quoted[name] = {
            "duration_s": float(log.t[-1] - log.t[0]), "events": len(det.onset),
            "event_start_s": [e["start_s"] for e in events],
            "event_confidence": [e["confidence"] for e in events],
            "event_link": [e["link"] for e in events],
            "largest_ratio": det.ratio.max(axis=0).tolist(),
            "bound_min_Nm": th.bound.min(axis=0).tolist(),
            "bound_max_Nm": th.bound.max(axis=0).tolist(), "noise_sigma_Nm": th.sigma.tolist(),
            "noise_sigma_range_Nm": [float(th.sigma.min()), float(th.sigma.max())],
            "constant_events": len(const.onset),
            "constant_event_s": [[float(a), float(b)] for a, b in const.events]}
        if name != LOGS[0]:
            stem = "push" if "push" in name else "ptp"
            path = args.figures / f"detection_ur10e_{stem}.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            plot_detection(path, r, th, det, joint_names=robot.dof_names,
                           windows=PUSHES if stem == "push" else (),
                           title=f"UR10e, {name} (K = {GAIN:g} 1/s)")
            print(f"  wrote {path}")
            write_figure(path.with_suffix(".json"), quoted[name],
                         data=_data(name), samples="every sample of the log")
    shape = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.1, armature=0.2, offset=0.5)
    _, factor = calibrate(robot, free, uncertainty=shape, gain=GAIN)
    print(f"\ncalibrate on the excitation run (shape 10 % friction, 10 % inertia, 20 % rotor, "
          f"0.5 N m offset): factor {factor:.3f} (margin x 1.1 included)")
    write_figure(args.figures / "numbers" / "detection-ur10e-excitation.json",
                 quoted[LOGS[0]] | {"constant_threshold_Nm": constant.tolist(),
                                    "calibrate_factor": float(factor)},
                 data=_data(LOGS[0]) | {"calibrate_shape": "10 % friction, 10 % inertia, "
                                                           "20 % rotor, 0.5 N m offset"},
                 samples="every sample of the log")
    return 0


def _data(name: str) -> dict:
    return {"log": name, "robot": "ur10e, friction sign smoothed over 0.01 rad/s",
            "gain_per_s": GAIN, "torque": "drive gain x current",
            "bands": "20 % friction, 10 % link inertia, 20 % rotor, 0.5 N m offset",
            "noise": LOGS[0]}


if __name__ == "__main__":
    raise SystemExit(main())
