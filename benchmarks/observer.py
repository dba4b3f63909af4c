"""Observer speed per sample: batch, CLI, streaming, uneven clock -- against floors and KDL's C++.

Run: ``.venv/bin/python benchmarks/observer.py [--samples 20000] [--no-kdl]``. Every figure is a
ratio measured in the same run:

- against the Pinocchio floor (the C++ calls the observer needs, timed here: the two RNEA
  passes at ``q -/+ e v`` in threads, and ``computeFrameJacobian`` a sample -- which the
  vectorized chain kinematics of ``frame_jacobian_batch`` now beat, so the "+ force" rows can
  fall below 1x their floor);
- against orocos KDL's ``ChainExternalWrenchEstimator`` (C++, ``benchmarks/kdl/harness.cpp``,
  built with g++ against Debian's ``liborocos-kdl-dev``, apt-get installed when missing and
  possible, skipped otherwise) on the same Panda log, its chain written from the same Pinocchio
  model. Both estimate the same constant tool force; their errors are printed beside the times.
- ``forceobs observe`` through the CLI: start-up removed by differencing a long and a short log.
- uneven clock (0.7-8.8 ms jitter, as on a real Panda) against the uniform one, batch and
  streaming.

Targets (issue 16): CLI residual + force <= 0.5x KDL, streaming update <= 10 us and below KDL,
uneven within 10 % of uniform.

Times are CPU time (``time.process_time``, the child's rusage, ``std::clock`` in the harness): on a
machine shared with other jobs wall times swing 3x between runs, CPU time does not. It counts
both of forceobs' RNEA threads, so it is the conservative side for forceobs against KDL's single
thread.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from _timing import best_of

import forceobs
from forceobs.observers import MomentumObserver, WrenchEstimator, estimate_residual

HERE = Path(__file__).resolve().parent
SRC = str(HERE.parent / "src")
FORCE = np.array([6.0, -4.0, 9.0])          # N, constant, at the tool, world axes


def make_log(robot: forceobs.Robot, n: int, dt: float = 1e-3, jitter: bool = False
             ) -> forceobs.JointLog:
    """Multi-sine motion inside the limits, tau = M a + C v + g - J^T F exactly (no friction)."""
    rng = np.random.default_rng(0)
    h = dt * (rng.uniform(0.7, 8.8, n - 1) if jitter else np.ones(n - 1))
    t = np.concatenate([[0.0], np.cumsum(h)])
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    mid, amp = 0.5 * (lo + hi), 0.25 * (hi - lo)
    w = 2 * np.pi * rng.uniform(0.1, 0.4, robot.nq)
    ph = rng.uniform(0, 2 * np.pi, robot.nq)
    q = mid + amp * np.sin(w * t[:, None] + ph)
    v = amp * w * np.cos(w * t[:, None] + ph)
    a = -amp * w ** 2 * np.sin(w * t[:, None] + ph)
    J = robot.dynamics.frame_jacobian_batch(q, robot.tool_frame, "local_world_aligned")[:, :3]
    # tau_ext = J^T F acts on the arm: the motors supply M a + C v + g - J^T F
    tau = robot.dynamics.rnea_batch(q, v, a) - np.einsum("nij,i->nj", J, FORCE)
    return forceobs.JointLog(t, q, v, tau)


# --------------------------------------------------------------------------------------- KDL
def chain_file(robot: forceobs.Robot, path: Path) -> None:
    """The serial revolute chain of a Pinocchio model as the harness' text format."""
    m = robot.model
    axes = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
    lines = [str(m.njoints - 1), " ".join(f"{x:.17g}" for x in m.gravity.linear)]
    for i in range(1, m.njoints):
        jm = m.joints[i]
        if m.parents[i] != i - 1:
            raise SystemExit(f"KDL peer needs a serial chain; joint {m.names[i]} is a branch")
        name = jm.shortname()
        if name in axes:
            ax = axes[name]
        elif name == "JointModelRevoluteUnaligned":
            ax = tuple(jm.extract().axis)
        else:
            raise SystemExit(f"KDL peer handles revolute joints only, not {name}")
        M, I = m.jointPlacements[i], m.inertias[i]
        Ic = I.inertia
        vals = [*M.translation, *M.rotation.ravel(), *ax, I.mass, *I.lever,
                Ic[0, 0], Ic[0, 1], Ic[0, 2], Ic[1, 1], Ic[1, 2], Ic[2, 2]]
        lines.append(" ".join(f"{x:.17g}" for x in vals))
    f = m.frames[robot.frame_id()]
    if f.parentJoint != m.njoints - 1:
        raise SystemExit("the tool frame must hang on the last joint for the KDL chain")
    lines.append(" ".join(f"{x:.17g}" for x in [*f.placement.translation,
                                                *f.placement.rotation.ravel()]))
    path.write_text("\n".join(lines) + "\n")


def build_kdl(workdir: Path) -> Path | None:
    """Compile the harness; install liborocos-kdl-dev with apt-get if missing (as root)."""
    header = Path("/usr/include/kdl/chainexternalwrenchestimator.hpp")
    if not header.exists() and shutil.which("apt-get") and os.geteuid() == 0:
        subprocess.run(["apt-get", "install", "-y", "-qq", "liborocos-kdl-dev",
                        "libeigen3-dev"], check=False, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, env=dict(os.environ,
                                                           DEBIAN_FRONTEND="noninteractive"))
    if not header.exists() or not shutil.which("g++"):
        print("KDL peer skipped: needs g++ and liborocos-kdl-dev (apt-get install "
              "liborocos-kdl-dev)", file=sys.stderr)
        return None
    exe = workdir / "kdl_harness"
    cmd = ["g++", "-O2", "-std=c++17", "-I/usr/include/eigen3", str(HERE / "kdl" / "harness.cpp"),
           "-o", str(exe), "-lorocos-kdl"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        print(f"KDL peer skipped: build failed:\n{res.stderr[-2000:]}", file=sys.stderr)
        return None
    return exe


def run_kdl(exe: Path, robot: forceobs.Robot, log: forceobs.JointLog, gain: float,
            workdir: Path, repeat: int = 3) -> tuple[float, float, np.ndarray]:
    """Best CPU and wall us/sample of the harness loop and its wrench estimates (N, 6)."""
    chain_file(robot, workdir / "chain.txt")
    np.column_stack([log.t, log.q, log.v, log.tau]).astype(float).tofile(workdir / "log.bin")
    # the chain is the same robot: KDL's M, C v and g at the first sample against Pinocchio's
    dyn = subprocess.run([str(exe), str(workdir / "chain.txt"), str(workdir / "log.bin"),
                          str(workdir / "out.bin"), str(gain), "dynamics"],
                         capture_output=True, text=True, check=True).stdout.splitlines()
    nv = robot.nv
    M = np.array(dyn[0].split(), float).reshape(nv, nv)
    cv, g = np.array(dyn[1].split(), float), np.array(dyn[2].split(), float)
    q0, v0 = log.q[0], log.v[0]
    d = robot.dynamics
    err = max(np.abs(M - d.mass_matrix(q0)).max(), np.abs(g - d.gravity(q0)).max(),
              np.abs(cv - (d.nonlinear_effects(q0, v0) - d.gravity(q0))).max())
    print(f"KDL chain vs Pinocchio at sample 0: max |M, C v, g| difference {err:.1e}")
    if err > 1e-9:
        raise SystemExit("the KDL chain does not match the Pinocchio model")
    best, wall = np.inf, np.inf
    for _ in range(repeat):
        out = subprocess.run([str(exe), str(workdir / "chain.txt"), str(workdir / "log.bin"),
                              str(workdir / "out.bin"), str(gain)],
                             capture_output=True, text=True, check=True).stdout.split()
        best, wall = min(best, float(out[3])), min(wall, float(out[2]))
    return best, wall, np.fromfile(workdir / "out.bin").reshape(-1, 6)


# --------------------------------------------------------------------------------------- CLI
def cli_seconds(log_path: Path, out: Path, robot: str, gain: float, repeat: int,
                extra: tuple[str, ...] = ()) -> tuple[float, float]:
    """Best CPU and best wall seconds of ``forceobs observe`` in a child process."""
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "forceobs", "observe", str(log_path), "--robot", robot,
           "--friction", "none", "--gain", str(gain), "--out", str(out), *extra]

    best, wall = np.inf, np.inf
    for _ in range(repeat):                     # CPU seconds of the child (all its threads)
        t0 = time.perf_counter()
        pid = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL).pid
        _, status, ru = os.wait4(pid, 0)
        if status != 0:
            raise SystemExit(f"{' '.join(cmd)} failed")
        best = min(best, ru.ru_utime + ru.ru_stime)
        wall = min(wall, time.perf_counter() - t0)
    return best, wall


def cpu_best_of(fn, repeat: int) -> float:
    """Best CPU seconds of ``repeat`` calls (process time: every thread, immune to other load)."""
    best = np.inf
    for _ in range(max(1, repeat)):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--cli-samples", type=int, default=200000,
                    help="long log of the CLI timing (start-up removed against 1000 samples)")
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--no-kdl", action="store_true")
    args = ap.parse_args()
    n, gain = args.samples, 100.0
    robot = forceobs.load_robot(args.robot)
    log = make_log(robot, n)
    jit = make_log(robot, n, jitter=True)
    dyn, m, d = robot.dynamics, robot.model, robot.model.createData()
    fid = robot.frame_id()
    Q, V = log.q, log.v
    us = lambda f, reps=5: cpu_best_of(f, reps) / n * 1e6  # noqa: E731

    # floors: the C++ work the observer needs, timed in this run
    QQ = np.concatenate([Q, Q])
    VV = np.concatenate([V, V])
    floor_terms = us(lambda: dyn.rnea_batch(QQ, VV, VV))     # two RNEA passes a sample
    floor_jac = us(lambda: [pin.computeFrameJacobian(m, d, Q[i], fid, pin.LOCAL_WORLD_ALIGNED)
                            for i in range(n)])
    nog = m.copy()
    nog.gravity = pin.Motion.Zero()
    dn = nog.createData()
    z = np.zeros(robot.nv)

    def floor_stream() -> None:
        for i in range(n):
            pin.rnea(nog, dn, Q[i], z, V[i])
            pin.computeCoriolisMatrix(m, d, Q[i], V[i])
            pin.computeGeneralizedGravity(m, d, Q[i])

    est3 = WrenchEstimator(robot)            # the CLI's default: force at the tool, world axes
    # KDL's estimator gives the 6-D wrench in end-effector axes: the same work here
    est = WrenchEstimator(robot, components="wrench", reference="local")
    # uniform and jittered clocks timed alternately (the same load for both)
    t_batch, t_batch_jit = np.inf, np.inf
    for _ in range(7):
        t_batch = min(t_batch, us(lambda: estimate_residual(robot, log, gain=gain,
                                                            friction=None), 1))
        t_batch_jit = min(t_batch_jit, us(lambda: estimate_residual(robot, jit, gain=gain,
                                                                    friction=None), 1))
    t_force = us(lambda: est3.batch(Q, estimate_residual(robot, log, gain=gain, friction=None)))
    w_force = best_of(lambda: est3.batch(Q, estimate_residual(robot, log, gain=gain,
                                                              friction=None)), 5) / n * 1e6
    t_wrench = us(lambda: est.batch(Q, estimate_residual(robot, log, gain=gain, friction=None)))

    def stream(run: forceobs.JointLog) -> None:
        obs = MomentumObserver(robot, gain=gain, friction=None)
        for s in zip(run.t, run.q, run.v, run.tau, strict=True):
            obs.update(*s)
    t_stream, t_stream_jit = np.inf, np.inf
    for _ in range(3):                       # the two clocks alternately, as the batch above
        t_stream = min(t_stream, us(lambda: stream(log), 1))
        t_stream_jit = min(t_stream_jit, us(lambda: stream(jit), 1))
    t_floor_stream = us(floor_stream, 3)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        short, n_cli = 1000, max(args.cli_samples, 2000)
        make_log(robot, n_cli).save(work / "long.npz")
        log.slice(0, short).save(work / "short.npz")
        per = {}
        for what, extra in (("force", ()), ("wrench", ("--components", "wrench",
                                                       "--reference", "local"))):
            t_long, _ = cli_seconds(work / "long.npz", work / "e.npz", args.robot, gain, 3,
                                    extra)
            t_short, w_short = cli_seconds(work / "short.npz", work / "e.npz", args.robot, gain,
                                           5, extra)
            per[what] = (t_long - t_short) / (n_cli - short) * 1e6
        t_start = (t_short, w_short)
        kdl, kdl_wall, kdl_w = np.nan, np.nan, None
        if not args.no_kdl:
            exe = build_kdl(work)
            if exe is not None:
                kdl, kdl_wall, kdl_w = run_kdl(exe, robot, log, gain, work)

    r = estimate_residual(robot, log, gain=gain, friction=None)
    f = est.batch(Q, r).values[:, :3]
    _, rot = dyn.frame_placement_batch(Q)
    true_local = np.einsum("nji,j->ni", rot, FORCE)          # R^T F: the force in tool axes
    settle = log.t > 10.0 / gain
    err_fo = np.abs(f[settle] - true_local[settle]).max()
    rows.append(("batch residual", t_batch, floor_terms, np.nan, "<= floor x 1.3"))
    rows.append(("batch residual, uneven clock", t_batch_jit, t_batch, np.nan,
                 "<= uniform x 1.1"))
    rows.append(("batch residual + force", t_force, floor_terms + floor_jac, kdl, ""))
    rows.append(("batch residual + force, wall", w_force, np.nan, kdl_wall, "(2 RNEA threads)"))
    rows.append(("batch residual + 6-D wrench", t_wrench, floor_terms + floor_jac, kdl, ""))
    rows.append(("CLI observe, force", per["force"], floor_terms + floor_jac, kdl,
                 "<= 0.5 KDL"))
    rows.append(("CLI observe, 6-D wrench (as KDL)", per["wrench"], floor_terms + floor_jac,
                 kdl, ""))
    rows.append(("streaming update", t_stream, t_floor_stream, kdl, "<= 10 us"))
    rows.append(("streaming update, uneven clock", t_stream_jit, t_stream, np.nan,
                 "<= uniform x 1.1"))
    print(f"{args.robot}, {n} samples at 1 kHz, K = {gain:g}/s, friction none; "
          f"CPU us per sample, ratios measured in this run")
    head = ("what", "us", "floor", "x floor", "KDL", "x KDL", "target")
    print("{:32s} {:>7s} {:>7s} {:>7s} {:>7s} {:>6s}  {}".format(*head))
    for what, val, floor, ref, target in rows:
        kd = f"{ref:7.2f} {val / ref:6.2f}" if np.isfinite(ref) else f"{'-':>7s} {'-':>6s}"
        fl = f"{floor:7.2f} {val / floor:7.2f}" if np.isfinite(floor) else f"{'-':>7s} {'-':>7s}"
        print(f"{what:32s} {val:7.2f} {fl} {kd}  {target}")
    print(f"CLI on a {short}-sample log (start-up included): {t_start[1]:.2f} s wall, "
          f"{t_start[0]:.2f} s CPU (target < 0.6 s wall)")
    print(f"force error after 10/K s, max |f - F| in tool axes: forceobs {err_fo:.2e} N", end="")
    if kdl_w is not None:
        err_kdl = np.abs(kdl_w[settle, :3] - true_local[settle]).max()
        print(f", KDL {err_kdl:.2e} N (its dM/dt by a backward difference, forward Euler)")
    else:
        print()


if __name__ == "__main__":
    main()
