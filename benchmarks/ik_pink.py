"""Does pink (differential IK on a QP) fit forceobs' inverse-kinematics jobs? Measured against
our own solver, :func:`forceobs.model.kinematics.solve_ik`, in the same run.

Run: `.venv/bin/python benchmarks/ik_pink.py` (needs `pip install pin-pink qpsolvers daqp`;
without them the script says it is skipped and exits 0, so `make bench` goes on).
On ulna7 and the Panda:

(a) the wiping path: the knots ``plan_reference`` gives ``solve_ik`` for wipe1 (tool position +
    tool "down" orientation, the start posture as null-space posture), warm-started knot to
    knot. pink iterates ``pink.solve_ik`` velocity steps (dt = 1e-2 s; without a velocity limit
    the step ``v dt`` does not depend on dt) with a ``FrameTask`` (cost 1 m^-1, 1 rad^-1), a
    ``PostureTask`` on the same posture at a low cost and its ``ConfigurationLimit``, solver
    daqp, until the task error is below 1e-9 (m + rad, the norm ``solve_ik`` uses) or 200 steps
    (2000 for the first knot, as ``solve_ik``).
(b) single full-pose targets like the flange rig's (``solve_pose``): random reachable poses
    (FK of a random configuration inside the limits), started 0.01 rad (flange-like warm start)
    and 0.3 rad away.

pink variants: its usual set-up (frame and posture tasks both weighted costs, posture cost 1e-2
and 1e-4), no posture task, and the frame task as a hard equality constraint of each QP with the
posture as the cost (our algorithm written as a QP), plain and with an infeasible step retried
at a fifth of the task gain.

Columns: steps (kinematics + Jacobian evaluations that moved q) and time per target, targets
not reached to 1e-9, worst final task error, the largest joint distance to our null-space
solution (does pink resolve the redundancy the same way?), the smallest joint-limit margin, and
along the path the largest joint jump between consecutive knots. Time ratios are against our
solver in the same run (best of 3).
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pinocchio as pin

import forceobs
from forceobs.model.kinematics import solve_ik
from forceobs.sim.ik import tool_rotation
from forceobs.sim.setup import start_posture
from forceobs.sim.simulate import default_table
from forceobs.sim.trajectory import builtin_task

try:
    import pink
    from pink.limits import ConfigurationLimit
    from pink.tasks import FrameTask, PostureTask
except ImportError:  # pragma: no cover - optional peer, not a forceobs dependency
    print("benchmarks/ik_pink.py skipped: the peer is not installed "
          "(pip install pin-pink qpsolvers daqp)")
    sys.exit(0)   # `make bench` goes on: pink is only measured, never required

TOL = 1e-9
DT = 1e-2
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def task_error(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int, p: np.ndarray,
               R: np.ndarray | None) -> float:
    """The task error norm ``solve_ik`` stops on: position (m) and rotation log (rad)."""
    pin.framesForwardKinematics(model, data, q)
    oMf = data.oMf[frame]
    e = p - oMf.translation
    if R is None:
        return float(np.linalg.norm(e))
    return float(np.linalg.norm(np.concatenate([e, pin.log3(oMf.rotation.T @ R)])))


class Counted:
    """``forceobs.model.kinematics.pin`` stand-in counting the kinematics passes of ``solve_ik``."""

    def __init__(self) -> None:
        self.calls = 0

    def __getattr__(self, name: str) -> object:
        return getattr(pin, name)

    def framesForwardKinematics(self, *args: object) -> None:  # noqa: N802 - Pinocchio's name
        self.calls += 1
        pin.framesForwardKinematics(*args)


def ours(robot: forceobs.Robot, fid: int, P: np.ndarray, R: np.ndarray | None,
         q0: np.ndarray, posture: np.ndarray, **kw: object) -> tuple[np.ndarray, int]:
    """Our solver and its number of steps (kinematics passes minus the final check)."""
    import forceobs.model.kinematics as kin

    counter = Counted()
    kin.pin = counter
    try:
        Q = solve_ik(robot, fid, P, R, q0, posture, **kw)
    finally:
        kin.pin = pin
    return Q, counter.calls - len(P)


def pink_path(robot: forceobs.Robot, fid: int, P: np.ndarray, R: np.ndarray | None,
              q0: np.ndarray, posture: np.ndarray, posture_cost: float, *, max_iter: int = 200,
              predict: bool = True, hard: bool = False,
              shorten: bool = False) -> tuple[np.ndarray, int, int]:
    """pink, warm-started along the targets as ``solve_ik`` is (same linear prediction).

    ``hard``: the frame task is an equality constraint of each QP (pink's ``constraints``) and
    the posture the cost, i.e. the posture in the task's null space, as ``solve_ik`` does;
    otherwise both are weighted costs (pink's usual set-up). ``shorten``: when that QP is
    infeasible (a dead-beat step the limits forbid), retry the step with a fifth of the task
    gain (what ``solve_ik``'s 0.2 rad step clamp does for far targets)."""
    model = robot.model
    data = model.createData()
    lo, hi = robot.lower_limits, robot.upper_limits
    frame = model.frames[fid].name
    ftask = FrameTask(frame, position_cost=1.0, orientation_cost=1.0 if R is not None else 0.0)
    tasks, constraints = ([], [ftask]) if hard else ([ftask], [])
    if posture_cost > 0:
        ptask = PostureTask(cost=posture_cost)
        ptask.set_target(posture)
        tasks.append(ptask)
    limits = [ConfigurationLimit(model)]
    Rt = np.eye(3) if R is None else R
    conf = pink.Configuration(model, model.createData(), np.clip(q0, lo, hi))
    out = np.empty((len(P), model.nq))
    steps = failed = 0
    for i, p in enumerate(P):
        if predict and i >= 2:
            conf.update(np.clip(2.0 * out[i - 1] - out[i - 2], lo, hi))
        ftask.set_target(pin.SE3(Rt, p))
        for _ in range(max_iter * (10 if i == 0 else 1)):
            if task_error(model, data, conf.q, fid, p, R) < TOL:
                break
            try:
                v = pink.solve_ik(conf, tasks, DT, solver="daqp", limits=limits,
                                  constraints=constraints)
            except pink.exceptions.NoSolutionFound:   # infeasible QP (task against a limit)
                if not (hard and shorten):
                    failed += 1
                    break
                ftask.gain = 0.2                       # a fifth of the dead-beat step, once
                try:
                    v = pink.solve_ik(conf, tasks, DT, solver="daqp", limits=limits,
                                      constraints=constraints)
                except pink.exceptions.NoSolutionFound:
                    failed += 1
                    break
                finally:
                    ftask.gain = 1.0
            conf.integrate_inplace(v, DT)
            steps += 1
        else:
            failed += task_error(model, data, conf.q, fid, p, R) >= TOL
        out[i] = conf.q
    return out, steps, failed


def timed(fn, repeat: int = 3):  # noqa: ANN001, ANN202 - benchmark helper
    best, res = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fn()
        best = min(best, time.perf_counter() - t0)
    return best, res


def summary(robot: forceobs.Robot, fid: int, P: np.ndarray, R: np.ndarray | None,
            Q: np.ndarray, Q_ref: np.ndarray) -> dict:
    model, data = robot.model, robot.model.createData()
    errs = [task_error(model, data, q, fid, p, R) for q, p in zip(Q, P, strict=True)]
    margin = np.minimum(Q - robot.lower_limits, robot.upper_limits - Q).min()
    return {"err": max(errs), "failed": int(sum(e >= TOL for e in errs)),
            "dist": float(np.abs(Q - Q_ref).max()), "margin": float(margin),
            "jump": float(np.abs(np.diff(Q, axis=0)).max()) if len(Q) > 1 else float("nan")}


def row(name: str, n: int, steps: int, t: float, t_ref: float, s: dict) -> str:
    per_step = f"{1e6 * t / steps:.0f} us" if steps else "-"
    return (f"| {name} | {steps / n:.1f} | {1e3 * t / n:.2f} ms | {per_step} | {t / t_ref:.1f} | "
            f"{s['failed']}/{n} | {s['err']:.1e} | {s['dist']:.2e} | {s['margin']:.3f} | "
            f"{s['jump']:.4f} |")


HEADER = ("| solver | steps/target | time/target | time/step | time ratio | not at 1e-9 | "
          "worst error | max distance to ours (rad) | min limit margin (rad) | "
          "max knot jump (rad) |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
# (posture cost, frame task as a hard constraint, infeasible step retried shorter)
VARIANTS = ((1e-2, False, False), (1e-4, False, False), (0.0, False, False),
            (1.0, True, False), (1.0, True, True))


def label(cost: float, hard: bool, shorten: bool) -> str:
    if hard:
        return ("pink, frame task as constraint, posture cost 1"
                + (", infeasible step retried at gain 0.2" if shorten else ""))
    return f"pink, posture cost {cost:g}" if cost else "pink, no posture task"


def wiping_case(name: str) -> None:
    robot = forceobs.load_robot(name)
    fid = robot.frame_id(None)
    task = builtin_task("wipe1", robot, frame=fid)
    table = default_table(robot, fid)
    posture = start_posture(robot)
    # the knots plan_reference builds (its defaults: 10 N, knot_dt 0.01 s)
    depth = table.penetration_for_force(10.0)
    starts = task.phase_starts
    pieces = [np.linspace(starts[i], starts[i + 1],
                          max(int(np.ceil(task.durations[i] / 0.01)), 4) + 1) for i in range(5)]
    tk = np.unique(np.concatenate(pieces))
    P = table.to_world(task.cartesian(tk, depth)[0])
    R = tool_rotation(robot, fid, table, task, posture)
    t_ref, (Q_ref, steps_ref) = timed(lambda: ours(robot, fid, P, R, posture, posture))
    print(f"\n(a) {name}, wipe1 path: {len(P)} knots, position + tool down, null-space posture")
    print(HEADER)
    print(row("forceobs solve_ik", len(P), steps_ref, t_ref, t_ref,
              summary(robot, fid, P, R, Q_ref, Q_ref)))
    for c, hard, short in VARIANTS:
        t, (Q, steps, _) = timed(lambda c=c, hard=hard, short=short: pink_path(
            robot, fid, P, R, posture, posture, c, hard=hard, shorten=short), repeat=1)
        print(row(label(c, hard, short), len(P), steps, t, t_ref,
                  summary(robot, fid, P, R, Q, Q_ref)))


def pose_case(name: str, n: int = 30, seed: int = 0) -> None:
    robot = forceobs.load_robot(name)
    fid = robot.frame_id(None)
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_limits, robot.upper_limits
    for spread in (0.01, 0.3):
        Qt = lo + (hi - lo) * rng.uniform(0.1, 0.9, (n, robot.nq))
        Q0 = np.clip(Qt + spread * rng.standard_normal(Qt.shape), lo, hi)
        targets = []
        for q in Qt:
            pin.framesForwardKinematics(model, data, q)
            targets.append(data.oMf[fid].copy())

        def run_ours(Q0=Q0, targets=targets):  # noqa: ANN001, ANN202
            Q, steps = np.empty_like(Q0), 0
            for k, (q0, T) in enumerate(zip(Q0, targets, strict=True)):
                # solve_pose's settings; its 1e-11 tolerance relaxed to the common 1e-9
                Qk, s = ours(robot, fid, T.translation[None], T.rotation, q0, q0,
                             damping=1e-6, tol=TOL, max_iter=20)
                Q[k], steps = Qk[0], steps + s
            return Q, steps

        def run_pink(c: float, hard: bool, short: bool,  # noqa: ANN202
                     Q0=Q0, targets=targets):  # noqa: ANN001
            Q, steps, failed = np.empty_like(Q0), 0, 0
            for k, (q0, T) in enumerate(zip(Q0, targets, strict=True)):
                Qk, s, f = pink_path(robot, fid, T.translation[None], T.rotation, q0, q0, c,
                                     max_iter=20, hard=hard, shorten=short)
                Q[k], steps, failed = Qk[0], steps + s, failed + f
            return Q, steps

        t_ref, (Q_ref, steps_ref) = timed(run_ours)
        print(f"\n(b) {name}, {n} random full poses, start {spread} rad away "
              "(posture = start, as solve_pose)")
        print(HEADER.replace("max knot jump (rad)", "-"))

        def pose_summary(Q: np.ndarray, targets=targets, Q_ref=Q_ref) -> dict:  # noqa: ANN001
            errs = [task_error(model, data, q, fid, T.translation, T.rotation)
                    for q, T in zip(Q, targets, strict=True)]
            return {"err": max(errs), "failed": int(sum(e >= TOL for e in errs)),
                    "dist": float(np.abs(Q - Q_ref).max()),
                    "margin": float(np.minimum(Q - lo, hi - Q).min()), "jump": float("nan")}

        print(row("forceobs solve_pose settings", n, steps_ref, t_ref, t_ref,
                  pose_summary(Q_ref)))
        for c, hard, short in VARIANTS:
            t, (Q, steps) = timed(lambda c=c, hard=hard, short=short: run_pink(c, hard, short),
                                  repeat=1)
            print(row(label(c, hard, short), n, steps, t, t_ref, pose_summary(Q)))


def main() -> None:
    import pinocchio
    import qpsolvers

    print(f"pinocchio {pinocchio.__version__}, pink {pink.__version__}, "
          f"qpsolvers {qpsolvers.__version__} (daqp)")
    for name in ("ulna7", "panda"):
        wiping_case(name)
    for name in ("ulna7", "panda"):
        pose_case(name)


if __name__ == "__main__":
    main()
