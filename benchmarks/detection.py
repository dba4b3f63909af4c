"""Detection on simulated arms: false-alarm rate, detection delay, isolation (docs/detection.md).

Per robot (Panda, ulna7): the true arm has every link's inertia off by a random +-3 % and its
Coulomb and viscous friction by a random +-8 %; the simulator (ABA plant with stick/slip joint
friction, computed torque + PD) moves it along a multi-sine around its set-up posture, logged at
1 kHz with the ``encoder`` noise preset. The observer (K = 50 1/s) has the nominal model; the
bands are 10 % friction, 5 % inertia, 10 % rotor inertia; the noise is measured on a separate
8 s free run. On a 60 s free run: alarm events and the false-alarm rate. Then random pushes
(a link from the third joint outward, a point within 8 cm of the link's joint origin, a random
direction, 10-50 N, 0.5 s) are added to that run as ``tau_ext = J_point^T f`` with the arm's
motion unchanged (the logged torque carries ``-tau_ext``: a controller that holds the path):
per push detected or not, delay, the isolated link.

    python benchmarks/detection.py [--pushes 100] [--seed 0] [--robot NAME] [--surface]
                                   [--streaming]

The streaming ``ContactDetector.update`` is timed in CPU time on 2 s of the calibration run,
contact-free and with a 40 N push added, against ``MomentumObserver.update`` and against the
former design of its inertia bounds (one observer per part); ``--streaming`` does only that.

With ``--surface`` each push is also simulated in the plant at a collision-surface point (the
cases of benchmarks/localize.py, whose ``make_case`` it imports).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin
from _timing import best_cpu

import forceobs
from forceobs.io.log import JointLog
from forceobs.observers.contact import (
    ContactDetector,
    Uncertainty,
    detect_in_residual,
    isolate,
    score,
    thresholds,
)
from forceobs.observers.momentum import MomentumObserver, MomentumTerms, estimate_residual
from forceobs.observers.parts import PartResponses
from forceobs.sensitivity import perturb
from forceobs.sim.ik import start_posture
from forceobs.sim.simulate import simulate_reference

GAIN = 50.0
BANDS = Uncertainty(coulomb=0.1, viscous=0.1, mass=0.05, armature=0.1)


def reference(robot, q0, duration, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1e-3)
    amp = rng.uniform(0.15, 0.35, robot.nv)
    w = 2 * np.pi * rng.uniform(0.2, 0.5, robot.nv)
    ph = rng.uniform(0, 2 * np.pi, robot.nv)
    arg = np.outer(t, w) + ph
    q = q0 + amp * (np.sin(arg) - np.sin(ph))
    return t, q, amp * w * np.cos(arg), -amp * w ** 2 * np.sin(arg)


def true_arm(robot, rng):
    parts = perturb.link_parts(robot)
    arm = perturb.with_inertia_changes(robot, [(p, rng.uniform(-0.03, 0.03)) for p in parts])
    fr = robot.friction.scaled(fc=1 + rng.uniform(-0.08, 0.08, robot.nv),
                               fv=1 + rng.uniform(-0.08, 0.08, robot.nv))
    return arm, fr


def push_torque(robot, Q, joint, point, force):
    """``J^T f`` per sample of a world force at a point fixed in joint ``joint``'s frame."""
    model, data = robot.model, robot.model.createData()
    out = np.empty((len(Q), robot.nv))
    for k, q in enumerate(Q):
        pin.forwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        J = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
        lever = data.oMi[joint].rotation @ point
        out[k] = J.T @ np.concatenate([force, np.cross(lever, force)])
    return out


def cpu_per_sample(fn, n: int, repeat: int = 3) -> float:
    """Best CPU time (process time: the machine is shared) of ``fn`` in us per sample of ``n``."""
    return 1e6 * best_cpu(fn, repeat) / n


def streaming(robot, part: JointLog, sigma: np.ndarray, rng) -> None:
    """CPU time of ``ContactDetector.update`` on contact-free samples and on a push (alarm and
    isolation every sample), against the observer's update (the floor: the detector runs it),
    and the former design: one ``MomentumObserver`` per inertia part on the model holding that
    part alone in place of the one-pass ``PartResponses`` (the detector's time minus its parts'
    plus the per-part observers', all measured here)."""
    online = ContactDetector(robot, sigma, uncertainty=BANDS, gain=GAIN)
    obs = MomentumObserver(robot, GAIN)
    chosen = perturb.link_parts(robot)
    parts = PartResponses(robot, chosen, np.full(robot.nv, GAIN), "exact")
    former = [MomentumObserver(perturb.only_part(robot, p), GAIN, None) for p in chosen]
    zero = np.zeros(robot.nv)
    n = len(part)

    def feed(observers, log) -> None:
        for o in observers:
            o.reset()
        for k in range(n):        # the torque does not change the cost: zero for all
            t, q, v = log.t[k], log.q[k], log.v[k]
            for o in observers:
                o.update(t, q, v, zero)

    def one_pass() -> None:
        parts.reset()
        for k in range(n):
            parts.update(float(part.t[k]), part.q[k], part.v[k])

    joint = robot.model.njoints - 2
    f = rng.normal(size=3)
    f *= 40.0 / np.linalg.norm(f)
    tau_ext = push_torque(robot, part.q, joint, np.array([0.0, 0.03, 0.04]), f)
    pushed = JointLog(part.t, part.q, part.v, part.tau - tau_ext)
    alarms = online.run(pushed)["detected"].mean()
    best = dict.fromkeys(("free", "push", "obs", "parts", "former"), float("inf"))
    runs = {"free": lambda: online.run(part), "push": lambda: online.run(pushed),
            "obs": lambda: feed([obs], part), "parts": one_pass,
            "former": lambda: feed(former, part)}
    for _ in range(3):                       # alternated, so that a load change hits all
        for key, fn in runs.items():
            best[key] = min(best[key], cpu_per_sample(fn, n, 1))
    old = best["free"] - best["parts"] + best["former"]
    print(f"  streaming ContactDetector.update, CPU: {best['free']:.0f} us contact-free, "
          f"{best['push']:.0f} us during a 40 N push (alarm + isolation, {100 * alarms:.0f} % "
          f"of the samples); MomentumObserver.update {best['obs']:.1f} us: ratio "
          f"{best['free'] / best['obs']:.1f} / {best['push'] / best['obs']:.1f}")
    print(f"  its inertia bounds: {len(chosen)} parts in one pass {best['parts']:.0f} us, one "
          f"observer per part (the former design) {best['former']:.0f} us; the former detector "
          f"{old:.0f} us contact-free, {old / best['free']:.1f}x")


def study(name: str, n_pushes: int, seed: int) -> None:
    robot = forceobs.load_robot(name)
    rng = np.random.default_rng(seed)
    arm, fr = true_arm(robot, rng)
    q0 = start_posture(robot)
    t0 = time.perf_counter()
    logs = [simulate_reference(arm, *reference(robot, q0, T, seed + i), friction=fr,
                               noise="encoder", seed=seed + i)
            for i, T in enumerate((8.0, 60.0))]
    calib, free = (JointLog(lg.t, lg.q, lg.v, lg.tau) for lg in logs)
    t_sim = time.perf_counter() - t0
    terms = MomentumTerms.compute(robot, free.q, free.v)
    r = estimate_residual(robot, free, gain=GAIN, terms=terms)
    th = thresholds(robot, free, r, uncertainty=BANDS, gain=GAIN, noise=calib)
    # CPU time (both RNEA threads counted), best of two, alternated with the floor
    t_th = floor = float("inf")
    for _ in range(2):
        t_th = min(t_th, cpu_per_sample(lambda: thresholds(
            robot, free, r, uncertainty=BANDS, gain=GAIN, noise=calib), len(free), 1))
        floor = min(floor, cpu_per_sample(lambda: estimate_residual(robot, free, gain=GAIN),
                                          len(free), 1))
    det = detect_in_residual(r, th)
    minutes = (free.t[-1] - free.t[0]) / 60
    print(f"\n{name}: {len(free)} samples ({free.t[-1] - free.t[0]:.0f} s) simulated in "
          f"{t_sim:.1f} s; thresholds {t_th:.1f} us/sample of CPU, one observer run (the floor) "
          f"{floor:.1f} us/sample: ratio {t_th / floor:.1f}")
    streaming(robot, calib.slice(0, 2000), th.sigma, np.random.default_rng(seed + 7))
    print(f"  contact-free: {len(det.onset)} alarm event(s) ({len(det.onset) / minutes:.2f} per "
          f"minute), {100 * det.detected.mean():.3f} % of the samples, largest |r|/bound "
          f"{det.ratio.max():.2f}; noise sigma {np.round(th.sigma, 3)} N m")
    first = 3 if robot.nv >= 3 else 1
    delays, hits, iso_ok, iso_n, false, missed_small = [], 0, 0, 0, 0, []
    seen_ok = seen_n = proximal = distal = 0
    for _ in range(n_pushes):
        joint = int(rng.integers(first, robot.model.njoints))
        point = rng.normal(size=3)
        point *= rng.uniform(0.0, 0.08) / np.linalg.norm(point)
        f = rng.normal(size=3)
        f *= rng.uniform(10.0, 50.0) / np.linalg.norm(f)
        start = rng.uniform(2.0, free.t[-1] - 1.5)
        win = (free.t >= start) & (free.t < start + 0.5)
        tau_ext = np.zeros_like(free.tau)
        tau_ext[win] = push_torque(robot, free.q[win], joint, point, f)
        log = JointLog(free.t, free.q, free.v, free.tau - tau_ext, tau_ext=tau_ext, contact=win)
        rp = estimate_residual(robot, log, gain=GAIN, terms=terms)
        d = detect_in_residual(rp, th)
        sc = score(d, win)
        false += sc.false_events
        if sc.missed:
            missed_small.append(float(np.max(np.abs(tau_ext[win]) / th.bound[win])))
            continue
        hits += 1
        delays.append(sc.delays[0])
        iso = isolate(robot, log.q, rp, d)
        settled = d.detected & win & (free.t >= start + 0.05)
        iso_ok += int((iso.link[settled] == joint).sum())
        iso_n += int(settled.sum())
        # can the link be told at all: does its own joint feel more than twice its bound
        # (then the residual clears the bound whatever the model error, within the bands)?
        dof = robot.model.idx_vs[joint]
        own = np.abs(tau_ext[settled, dof]) > 2 * th.bound[settled, dof]
        seen_ok += int((iso.link[settled][own] == joint).sum())
        seen_n += int(own.sum())
        proximal += int((iso.link[settled] < joint).sum())
        distal += int((iso.link[settled] > joint).sum())
    delays = 1e3 * np.array(delays)
    print(f"  {n_pushes} pushes of 10-50 N on links {first}..{robot.model.njoints - 1}: "
          f"{hits} detected, {n_pushes - hits} missed, {false} false event(s) beside them")
    if hits:
        print(f"  delay median {np.median(delays):.1f} ms, 95th percentile "
              f"{np.percentile(delays, 95):.1f} ms, max {delays.max():.1f} ms")
        print(f"  isolation right on {100 * iso_ok / max(iso_n, 1):.1f} % of the detected "
              f"contact samples 50 ms after the push starts ({100 * proximal / max(iso_n, 1):.1f}"
              f" % a more proximal link, {100 * distal / max(iso_n, 1):.1f} % a deeper one); "
              f"{100 * seen_ok / max(seen_n, 1):.1f} % of the samples where the pushed link's "
              f"own joint feels more than twice its bound ({100 * seen_n / max(iso_n, 1):.0f} % "
              "of them)")
    if missed_small:
        print(f"  missed pushes: largest |tau_ext| / bound in their window "
              f"{np.round(sorted(missed_small), 2)} (a push is only seen where its torque "
              "clears the model's uncertainty, through the observer's lag)")


def study_streaming(name: str, seed: int) -> None:
    """Only the streaming timing, on a 3 s run (``--streaming``)."""
    robot = forceobs.load_robot(name)
    rng = np.random.default_rng(seed)
    arm, fr = true_arm(robot, rng)
    lg = simulate_reference(arm, *reference(robot, start_posture(robot), 3.0, seed), friction=fr,
                            noise="encoder", seed=seed)
    calib = JointLog(lg.t, lg.q, lg.v, lg.tau)
    sigma = thresholds(robot, calib, estimate_residual(robot, calib, gain=GAIN),
                       uncertainty=BANDS, gain=GAIN).sigma
    print(f"\n{name}:")
    streaming(robot, calib.slice(0, 2000), sigma, rng)


def study_surface(name: str, n_pushes: int, seed: int) -> None:
    """Pushes simulated by the plant (sim/pushes.py: the arm yields, the controller does not
    know them) at random points of the links' collision surfaces, into the surface inside a
    friction cone (the cases of benchmarks/localize.py), on the true arm off inside the bands."""
    from localize import DURATION, RISE, RUN, START, make_case

    from forceobs.observers.contact.surface import surface_from_robot
    from forceobs.sim.pushes import push_links, simulate_pushes

    robot = forceobs.load_robot(name)
    rng = np.random.default_rng(seed)
    arm, fr = true_arm(robot, rng)
    calib = simulate_reference(arm, *reference(robot, start_posture(robot), 8.0, seed),
                               friction=fr, noise="encoder", seed=seed)
    calib = JointLog(calib.t, calib.q, calib.v, calib.tau)
    sigma = thresholds(robot, calib, estimate_residual(robot, calib, gain=GAIN),
                       uncertainty=BANDS, gain=GAIN).sigma
    surf = surface_from_robot(robot, seed=99)
    links = push_links(surf, robot.model)
    delays, missed, false, right, cand, n_iso, proximal, deeper = [], 0, 0, 0, 0, 0, 0, 0
    for i in range(n_pushes):
        push, q0, motion = make_case(robot, surf, links, np.random.default_rng(seed + 1000 + i))
        log = simulate_pushes(arm, [push], q0=q0, duration=RUN, noise="encoder",
                              seed=seed + i, friction=fr, **motion)
        r = estimate_residual(robot, log, gain=GAIN)
        th = thresholds(robot, log, r, uncertainty=BANDS, gain=GAIN, noise=sigma)
        d = detect_in_residual(r, th)
        win = (log.t >= START) & (log.t < START + DURATION)
        sc = score(d, win)
        false += sc.false_events
        if sc.missed:
            missed += 1
            continue
        delays.append(sc.delays[0])
        joint = int(robot.model.frames[robot.frame_id(push.link)].parentJoint)
        iso = isolate(robot, log.q, r, d)
        ev = np.flatnonzero(d.detected & (log.t >= START + RISE + 0.05)
                            & (log.t <= START + DURATION - RISE))
        n_iso += len(ev)
        right += int((iso.link[ev] == joint).sum())
        proximal += int((iso.link[ev] < joint).sum())
        deeper += int((iso.link[ev] > joint).sum())
        cand += sum(joint in iso.candidates(int(k)) for k in ev)
    delays = 1e3 * np.array(delays)
    print(f"\n{name}, surface pushes: {n_pushes} pushes of 10-50 N into random surface points "
          f"of links from the third joint, {RUN:g} s runs: {n_pushes - missed} detected, "
          f"{missed} missed, {false} false event(s)")
    if len(delays):
        print(f"  delay from the push start (its {1e3 * RISE:.0f} ms ramp included): median "
              f"{np.median(delays):.1f} ms, 95th percentile {np.percentile(delays, 95):.1f} ms")
        print(f"  isolation on the detected samples of the held push: right "
              f"{100 * right / max(n_iso, 1):.1f} %, more proximal "
              f"{100 * proximal / max(n_iso, 1):.1f} %, deeper {100 * deeper / max(n_iso, 1):.1f} "
              f"%; the pushed link among the candidates {100 * cand / max(n_iso, 1):.1f} %")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pushes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robot", action="append", default=None)
    ap.add_argument("--surface", action="store_true",
                    help="also simulate each push in the plant at a collision-surface point")
    ap.add_argument("--streaming", action="store_true",
                    help="only time the streaming detector (a 3 s run per robot)")
    args = ap.parse_args()
    for name in args.robot or ["panda", "ulna7"]:
        if args.streaming:
            study_streaming(name, args.seed)
            continue
        study(name, args.pushes, args.seed)
        if args.surface:
            study_surface(name, args.pushes, args.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
