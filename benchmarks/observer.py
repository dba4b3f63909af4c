"""Observer speed: microseconds per sample, batch and streaming, against the Pinocchio floor.

Run: ``.venv/bin/python benchmarks/observer.py [--samples 5000]``. The floor is the cost of the
Pinocchio calls the observer needs (M v and g by RNEA in C++ threads, the Coriolis matrix and the
frame Jacobian per sample) measured in the same run; ratios against it are what to compare across
machines. Targets on a 7-DoF arm (issue 2): batch residual <= 3 us, residual + wrench <= 5 us,
streaming <= 10 us per update.
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin
from _timing import best_of

import forceobs
from forceobs.observers import MomentumObserver, WrenchEstimator, momentum_residual


def _log(robot: forceobs.Robot, n: int) -> forceobs.JointLog:
    rng = np.random.default_rng(0)
    t = np.arange(n) * 1e-3
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    mid, amp = 0.5 * (lo + hi), 0.3 * (hi - lo)
    phase = rng.uniform(0, 2 * np.pi, robot.nq)
    q = mid + amp * np.sin(2 * np.pi * 0.3 * t[:, None] + phase)
    v = np.gradient(q, t, axis=0)[:, : robot.nv]
    tau = robot.dynamics.gravity_batch(q) + rng.normal(size=(n, robot.nv))
    return forceobs.JointLog(t, q, v, tau)


def bench(name: str, n: int) -> dict[str, float]:
    robot = forceobs.load_robot(name)
    log = _log(robot, n)
    dyn = robot.dynamics
    m, d = robot.model, robot.model.createData()
    fid = robot.frame_id()
    Q, V = log.q, log.v

    def floor_batch() -> None:
        dyn.momentum_batch(Q, V)
        dyn.gravity_batch(Q)
        for i in range(n):
            pin.computeCoriolisMatrix(m, d, Q[i], V[i])

    def floor_jac() -> None:
        for i in range(n):
            pin.computeFrameJacobian(m, d, Q[i], fid, pin.LOCAL_WORLD_ALIGNED)

    nog = m.copy()
    nog.gravity = pin.Motion.Zero()
    dn = nog.createData()
    z = np.zeros(robot.nv)

    def floor_stream() -> None:
        for i in range(n):
            pin.rnea(nog, dn, Q[i], z, V[i])
            pin.computeCoriolisMatrix(m, d, Q[i], V[i])
            pin.computeGeneralizedGravity(m, d, Q[i])

    est = WrenchEstimator(robot)
    res = momentum_residual(robot, log)

    def batch() -> None:
        momentum_residual(robot, log)

    def batch_wrench() -> None:
        est.batch(Q, momentum_residual(robot, log))

    def stream() -> None:
        obs = MomentumObserver(robot)
        for s in zip(log.t, Q, V, log.tau, strict=True):
            obs.update(*s)

    us = lambda f, reps=5: best_of(f, reps) / n * 1e6  # noqa: E731
    out = {
        "floor_batch": us(floor_batch), "floor_jacobian": us(floor_jac),
        "floor_stream": us(floor_stream, 3),
        "batch": us(batch), "batch_wrench": us(batch_wrench), "stream": us(stream, 3),
    }
    assert res.shape == (n, robot.nv)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=5000)
    args = ap.parse_args()
    head = ("robot", "what", "us/sample", "floor", "ratio", "target")
    print("{:8s} {:24s} {:>10s} {:>8s} {:>6s} {:>7s}".format(*head))
    for name in ("panda", "ulna7"):
        r = bench(name, args.samples)
        fb, fj, fs = r["floor_batch"], r["floor_jacobian"], r["floor_stream"]
        rows = [("batch residual", r["batch"], fb, 3.0),
                ("batch residual + wrench", r["batch_wrench"], fb + fj, 5.0),
                ("streaming update", r["stream"], fs, 10.0)]
        for what, val, floor, target in rows:
            print(f"{name:8s} {what:24s} {val:10.2f} {floor:8.2f} {val / floor:6.2f} {target:7.1f}")


if __name__ == "__main__":
    main()
