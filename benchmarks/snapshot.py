"""Kinematics snapshot (``robot.dynamics.at(q)``) against a pass per frame, and its floor.

Run: `.venv/bin/python benchmarks/snapshot.py`. For k frames of one configuration (2: the flange
tool's sensor and TCP; 8: most of ulna7's frames; 12: a Stewart platform's attachment points) it
times, in the same run:

* per call: ``frame_placement`` + ``frame_jacobian`` for each frame (one kinematics pass each);
* snapshot: one ``update(q, jacobians=True)`` of a kept snapshot, then the reads;
* a fresh ``at(q)`` (the snapshot's own ``pinocchio.Data`` is created, the reason loops keep one);
* floor: the bare Pinocchio calls (``computeJointJacobians``, ``updateFramePlacements``, then
  ``getFrameJacobian`` and ``oMf[i]`` per frame) from Python.

Then the Stewart platform's per-sample work in the estimator (Newton-Raphson forward kinematics
warm-started at the previous pose, then ``StewartPlatform.at``) in microseconds.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _timing import best_of

import forceobs
from forceobs.sensors.stewart.platform import StewartPlatform

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frames_case(robot: forceobs.Robot, frames: list[int], n: int = 300) -> None:
    rng = np.random.default_rng(0)
    Q = rng.uniform(np.maximum(robot.model.lowerPositionLimit, -3),
                    np.minimum(robot.model.upperPositionLimit, 3), (n, robot.nq))
    dyn = robot.dynamics
    kin = dyn.at(Q[0])
    model, data = robot.model, robot.model.createData()

    def per_call() -> None:
        for q in Q:
            for f in frames:
                dyn.frame_placement(q, f)
                dyn.frame_jacobian(q, f)

    def snapshot() -> None:
        for q in Q:
            kin.update(q, jacobians=True)
            for f in frames:
                kin.placement(f)
            kin.jacobians(frames)

    def fresh() -> None:
        for q in Q:
            k = dyn.at(q, jacobians=True)
            for f in frames:
                k.placement(f)
            k.jacobians(frames)

    def floor() -> None:
        for q in Q:
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            oMf = data.oMf
            for f in frames:
                pin.SE3(oMf[f])
                pin.getFrameJacobian(model, data, f, LWA)

    t = {name: best_of(fn, repeat=9) / n * 1e6 for name, fn in
         (("per call", per_call), ("snapshot", snapshot), ("fresh at()", fresh),
          ("floor", floor))}
    print(f"{robot.name}, {len(frames)} frames (placement + Jacobian each), us/configuration: "
          + ", ".join(f"{k} {v:.1f}" for k, v in t.items())
          + f"; per call / snapshot {t['per call'] / t['snapshot']:.2f}x, "
          f"snapshot / floor {t['snapshot'] / t['floor']:.2f}")


def stewart_case(n: int = 300) -> None:
    plat = StewartPlatform("stewart6")
    s = np.linspace(0, 2 * np.pi, n)
    H = np.column_stack([4e-3 * np.sin(s), 3e-3 * np.cos(s), 2e-3 * np.sin(2 * s),
                         0.03 * np.sin(s), 0.02 * np.cos(3 * s), 0.04 * np.sin(s)])
    L = np.array([plat.inverse_kinematics(h) for h in H])

    def estimate() -> None:
        h = H[0]
        for l in L:
            h = plat.forward_kinematics(l, h)
            plat.at(h)

    per = best_of(estimate, repeat=5) / n * 1e6
    iters = []
    h = H[0]
    for l in L:                 # kinematics passes of the Newton iteration per sample
        target = l + plat.retracted_length
        steps = 0
        while steps < 30 and np.max(np.abs(plat.legs(h).length - target)) >= 1e-13:
            h = h - np.linalg.lstsq(plat.leg_jacobian(h), plat.legs(h).length - target,
                                    rcond=None)[0]
            steps += 1
        iters.append(steps + 1)
    model, data = plat.model, plat.model.createData()
    ids = plat.base_ids + plat.plate_ids
    passes = int(round(np.mean(iters))) + 1     # one per iterate, one for the statics

    def floor() -> None:
        for q in H:
            for _ in range(passes):
                pin.computeJointJacobians(model, data, q)
                pin.updateFramePlacements(model, data)
                oMf = data.oMf
                points = [oMf[f].translation for f in ids]
                J = [pin.getFrameJacobian(model, data, f, LWA) for f in ids]
                del points, J

    fl = best_of(floor, repeat=5) / n * 1e6
    print(f"stewart6 estimator kinematics: {per:.0f} us/sample (forward kinematics, "
          f"{np.mean(iters):.1f} Newton iterates on average, + statics); floor {fl:.0f} us "
          f"({passes} bare passes reading 12 frames); ratio {per / fl:.2f}")


def main() -> None:
    ulna7 = forceobs.load_robot("ulna7")
    tool = ulna7.frame_id(ulna7.tool_frame)
    frames_case(ulna7, [tool - 1, tool])
    frames_case(ulna7, list(range(ulna7.model.nframes - 8, ulna7.model.nframes)))
    stewart = forceobs.load_robot("stewart6")
    frames_case(stewart, [stewart.frame_id(f"{s}_{n}") for s in ("base", "plate")
                          for n in "abcdef"])
    stewart_case()


if __name__ == "__main__":
    main()
