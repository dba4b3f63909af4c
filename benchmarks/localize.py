"""Contact localization on simulated pushes: isolation, point and force errors, speed (issue 15).

Run: ``.venv/bin/python benchmarks/localize.py [--cases 100] [--robots panda,ulna7]
[--figures docs/contact]``. Each case: a random posture, the arm moving (every joint a sinusoid
of 0.1-0.25 rad at 0.3-0.6 Hz), one push on a random link from the third joint outward at a
random point of its collision surface (sampled with another seed than the localizer's surface),
10-50 N into the surface inside the friction cone (mu = 0.5), 0.6 s with 50 ms ramps, the
``encoder`` noise preset; the momentum observer at K = 200 1/s, the batch localizer.

Per case, over the hold part of the push from 0.1 s after its ramp: the link (the most frequent
estimate), the median point error and the median relative force-magnitude error. Observability
is decided from the truth, not by the estimator: the point is locally identifiable when the
Fisher information of its two tangential coordinates (the force free at every sample, the
residual noise measured on the free-motion part) gives a standard deviation below 1 cm; it is
unique on its line of action unless another surface point on it, pushed by the same force inside
that point's friction cone, gives the same joint torques (to the noise); and it is globally
unique unless a surface point more than 2 cm away, on any link, explains the noise-free torques
over the hold within chi^2 = 4 with its best push per sample (the cone least squares on the push
points' own surface). Unobservable cases are counted and reported; the localizer's own
``ambiguous`` flag is compared with that classification. Isolation is scored by rigid body (the
links fixed to one joint give the same torques) and by link name.

Speed: CPU time (``time.process_time``) of ``ContactLocalizer.update`` (observer + filter) per
sample during a contact on a 7-DoF arm, mean, 99th percentile and max, against the floor of the
Pinocchio calls it needs (the observer's three, the joint Jacobians) measured in the same run
(``--speed-only`` times only that).
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from _timing import best_cpu

import forceobs
from forceobs.observers import estimate_residual
from forceobs.observers.contact.detect import Uncertainty
from forceobs.observers.contact.localize import ContactLocalizer, localize_contact
from forceobs.observers.contact.surface import surface_from_robot
from forceobs.sim.pushes import Push, push_links, push_truth, random_push, simulate_pushes

MU = 0.5
GAIN = 200.0
OPTIONS: dict[str, object] = {}      # extra localize_contact() options (--causal)
START, DURATION, RISE, RUN = 0.3, 0.6, 0.05, 1.0
#: The plant's actual model error: the simulator uses the robot's own inertia and friction law,
#: so only a stuck joint's static friction (stick/slip) differs from what the observer models.
PLANT_BANDS = Uncertainty(coulomb=0.0, viscous=0.0, mass=0.0, armature=0.0, stiction=True)


def make_case(robot, surf, links, rng):
    push = random_push(robot, surf, links, rng, start=START, duration=DURATION, rise=RISE,
                       mu=MU)
    lo, hi = robot.lower_limits, robot.upper_limits
    q0 = lo + (hi - lo) * rng.uniform(0.25, 0.75, robot.nq)
    motion = {"amplitude": rng.uniform(0.1, 0.25, robot.nq),
              "frequency": rng.uniform(0.3, 0.6, robot.nq),
              "phase": rng.uniform(0, 2 * np.pi, robot.nq)}
    return push, q0, motion


def observability(robot, log, truth, sigma, surf, eval_k):
    """(local std in m of the point, globally unique) from the truth at the evaluation samples."""
    model, data = robot.model, robot.model.createData()
    fid = robot.model.getFrameId(truth.pushes[0].link, pin.FrameType.BODY)
    j = model.frames[fid].parentJoint
    p_link = truth.pushes[0].point
    info = np.zeros((2, 2))
    n_corr = 1.0 / (GAIN * float(np.mean(np.diff(log.t))))
    # tangent basis at the point: from the surface normal of the nearest sample
    jMb = model.frames[fid].placement
    li = surf.names.index(truth.pushes[0].link)
    pts = surf.in_link_frame(model, np.flatnonzero(surf.link == li))
    nn = np.flatnonzero(surf.link == li)[np.argmin(np.linalg.norm(pts - p_link, axis=1))]
    n_l = jMb.rotation.T @ surf.normals[nn]
    t1 = np.cross(n_l, [1.0, 0, 0] if abs(n_l[0]) < 0.9 else [0, 1.0, 0])
    t1 /= np.linalg.norm(t1)
    T_l = np.column_stack([t1, np.cross(n_l, t1)])
    for k in eval_k[::5]:
        pin.computeJointJacobians(model, data, log.q[k])
        pin.updateFramePlacements(model, data)
        oMf = data.oMf[fid]
        p = oMf.act(p_link)
        J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        d = p - data.oMi[j].translation
        A = (J[:3] - np.cross(d, J[3:].T).T).T / sigma[:, None]          # (nv, 3) = J_p^T
        f = truth.force[k, 0]
        T = oMf.rotation @ T_l
        G = -(J[3:].T @ pin.skew(f) @ T) / sigma[:, None]                # d tau / d tangent
        Q, _ = np.linalg.qr(A)
        Gp = G - Q @ (Q.T @ G)
        info += 5.0 * Gp.T @ Gp / n_corr
    lam = np.linalg.eigvalsh(info)[0]
    std = 1.0 / math.sqrt(lam) if lam > 0 else math.inf
    # global: other surface points on the true line of action giving the same torques
    k = eval_k[len(eval_k) // 2]
    pin.computeJointJacobians(model, data, log.q[k])
    pin.updateFramePlacements(model, data)
    p = data.oMf[fid].act(p_link)
    f = truth.force[k, 0]
    u = f / np.linalg.norm(f)
    pos, nrm = surf.world(data)
    rel = pos - p
    along = rel @ u
    # pushed by the same force: it must lie in that point's friction cone (mu = MU)
    near = (np.linalg.norm(rel - along[:, None] * u, axis=1) < 0.005) & \
        (np.abs(along) > 0.02) & (-(nrm @ u) >= math.cos(math.atan(MU)))
    tau = log.tau_ext[k]
    unique = True
    # global, any point: another surface point more than 2 cm away whose best pushes (free per
    # sample, in the cone) explain the noise-free torques over the hold within 2 standard
    # deviations (chi^2 <= 4 in independent samples): the residual cannot tell them apart
    truth_fit = _truth_localizer(robot, surf)
    ks = eval_k[::20]
    acc = np.zeros(len(surf))
    for kk in ks:
        acc += truth_fit.fit(log.q[kk], log.tau_ext[kk], sigma)[1]
    acc *= len(eval_k) / len(ks) / n_corr
    pos, _ = surf.world(data)
    dist = np.linalg.norm(pos - p, axis=1)
    chi = acc - acc[dist < 0.01].min() if (dist < 0.01).any() else acc - acc.min()
    rival = (dist > 0.02) & (chi <= 4.0)
    rival_dist = float(dist[rival].max()) if rival.any() else 0.0
    for i in np.flatnonzero(near):
        jj = int(surf.joints[surf.link[i]])
        J = pin.getJointJacobian(model, data, jj, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        x = p + along[i] * u                       # where the line crosses the surface there
        d = x - data.oMi[jj].translation
        tau_i = J[:3].T @ f + J[3:].T @ np.cross(d, f)
        if np.linalg.norm((tau_i - tau) / sigma) < 3.0:
            unique = False
            break
    return std, unique, not rival.any(), rival_dist


_TRUTH: dict[str, object] = {}


def _truth_localizer(robot, surf):
    """The cone least squares on the push points' surface (seed 99), for the truth's check."""
    if robot.name not in _TRUTH:
        _TRUTH[robot.name] = ContactLocalizer(robot, surface=surf, mu=MU, noise_std=1.0)
    return _TRUTH[robot.name]


_SURFACES: dict[str, object] = {}


def loc_surface(robot):
    """The localizer's surface (seed 0, sampled once per robot)."""
    if robot.name not in _SURFACES:
        _SURFACES[robot.name] = surface_from_robot(robot, seed=0)
    return _SURFACES[robot.name]


def run_case(robot, surf, links, seed):
    rng = np.random.default_rng(seed)
    push, q0, motion = make_case(robot, surf, links, rng)
    log = simulate_pushes(robot, [push], q0=q0, duration=RUN, noise="encoder", seed=seed,
                          **motion)
    truth = push_truth(robot, log)
    r = estimate_residual(robot, log, gain=GAIN)
    free = log.t < START - 0.02
    sigma = np.maximum(r[free][20:].std(axis=0), 1e-3)
    thr = np.maximum(6.0 * sigma, 0.3)
    res = localize_contact(robot, log, residual=r, detection=OPTIONS.get("detection", "constant"),
                           threshold=thr, gain=GAIN, mu=MU, seed=seed,
                           surface=loc_surface(robot),
                           **{k: v for k, v in OPTIONS.items()
                              if k not in ("detection", "perturbed")})
    t = log.t
    ev = np.flatnonzero((t >= START + RISE + 0.1) & (t <= START + DURATION - RISE))
    ok = res.detected[ev]
    link_true = res.links.index(push.link)
    links_est = res.link[ev][ok]
    link_mode = int(np.bincount(links_est).argmax()) if len(links_est) else -1
    joints = loc_surface(robot).joints
    body_ok = link_mode >= 0 and joints[link_mode] == joints[link_true]
    err = np.linalg.norm(res.point_world[ev] - truth.point[ev, 0], axis=1)
    fe = np.abs(np.linalg.norm(res.force[ev], axis=1) / np.linalg.norm(truth.force[ev, 0],
                                                                       axis=1) - 1)
    std, unique, alone, rival_dist = observability(robot, log, truth, sigma, surf, ev)
    robust, moved = (_within_bands(robot, log, truth, thr, seed, ev, link_true)
                     if OPTIONS.get("perturbed") else (None, math.nan))
    t_mid = t[ev[len(ev) // 2]]
    events = [e for e in res.settings.get("events", []) if e["start"] <= t_mid <= e["end"]]
    err_med = float(np.median(err[ok])) if ok.any() else math.inf
    return {"link": push.link, "link_ok": link_mode == link_true, "body_ok": bool(body_ok),
            "near_ok": link_mode == link_true or err_med < 0.005,
            "detected": float(ok.mean()), "err": float(np.median(err[ok])) if ok.any() else
            math.inf, "force_err": float(np.median(fe[ok])) if ok.any() else math.inf,
            "ambiguous": bool(ok.any()) and float(res.ambiguous[ev][ok].mean()) > 0.5,
            "std": std, "unique": unique,
            "alone": alone, "rival_dist": rival_dist,
            "observable_line": std <= 0.01 and unique,
            "observable": std <= 0.01 and unique and alone,
            "est_link": res.links[link_mode] if link_mode >= 0 else "",
            "false_alarms": int((res.detected & ~truth.active[:, 0]).sum()),
            "magnitude": float(np.linalg.norm(push.force)),
            "reasons": _reasons(events[0]) if events else "",
            "robust": robust, "moved": moved}


def _within_bands(robot, log, truth, thr, seed, ev, link_true):
    """Whether the estimate stays put when the observer's model is off by its default bands (the
    independent check of what ``ambiguous`` claims under them): the observer's Coulomb and
    viscous friction 10 % higher and every link inertia 5 % higher, then both 10 % / 5 % lower
    (the plant stays nominal). Returns (every estimate within 1 cm on the right body, the largest
    median point error in m)."""
    from dataclasses import replace

    from forceobs.friction.presets import load_friction
    from forceobs.sensitivity import perturb

    fr = load_friction("robot", robot)
    worst, ok = 0.0, True
    joints = loc_surface(robot).joints
    for sgn in (1.0, -1.0):
        rp = perturb.with_inertia_changes(robot, [(part, 0.05 * sgn)
                                                  for part in perturb.link_parts(robot)])
        fp = replace(fr, Fc=fr.Fc * (1 + 0.1 * sgn), Fv=fr.Fv * (1 + 0.1 * sgn))
        r = estimate_residual(rp, log, gain=GAIN, friction=fp)
        res = localize_contact(rp, log, residual=r, friction=fp, detection="constant",
                               threshold=thr, gain=GAIN, mu=MU, seed=seed,
                               surface=loc_surface(robot),
                               **{k: v for k, v in OPTIONS.items()
                                  if k not in ("detection", "perturbed", "uncertainty")})
        det = res.detected[ev]
        if not det.any():
            return False, math.inf
        err = float(np.median(np.linalg.norm(res.point_world[ev][det]
                                              - truth.point[ev, 0][det], axis=1)))
        mode = int(np.bincount(res.link[ev][det]).argmax())
        worst = max(worst, err)
        ok = ok and err < 0.01 and joints[mode] == joints[link_true]
    return ok, worst


def _reasons(e: dict) -> str:
    """Why the localizer flagged the event holding the hold's middle (its settings["events"])."""
    std = e.get("local_std")
    out = [f"std {std * 1000:.1f} mm" if std is not None else "std inf"]
    if e.get("far_consistent"):
        out.append(f"far {e['far_consistent']} up to {e.get('far_distance', 0) * 1000:.0f} mm")
    if e.get("line_of_action"):
        out.append(f"line {e['line_of_action']}")
    if e.get("few_joints"):
        out.append(f"few joints ({e.get('loaded_joints')} loaded)")
    return ", ".join(out)


def speed(robot, n: int = 1000, detector: bool = False, freeze: bool = True) -> dict[str, float]:
    """CPU time (process time) per ``ContactLocalizer.update`` on one simulated push, every
    update of the run timed (contact-free samples, the onsets, the contact), summarised over
    the samples where a contact is detected: mean, 99th percentile and max in us, the onsets'
    max, the updates over 1 ms; and the floor (the Pinocchio calls the update needs: the
    observer's three, the joint Jacobians) timed in the same run. The constant threshold (0.5
    N m) is at the Panda's residual noise, so the run has many onsets (noise bursts before the
    push), each timed: the onset is the costliest update. ``detector``: with the
    uncertainty-aware streaming ``ContactDetector`` (its bounds and isolation every sample;
    its noise measured on the first 0.3 s, before the push). ``freeze``: ``gc.freeze()`` after
    the set-up, as a real-time loop should (docs/contact.md)."""
    surf = surface_from_robot(robot, seed=99)
    links = push_links(surf, robot.model)
    rng = np.random.default_rng(3)
    push, q0, motion = make_case(robot, surf, links, rng)
    push.start, push.duration = (0.3, 0.6) if detector else (0.05, 0.9)
    log = simulate_pushes(robot, [push], q0=q0, duration=RUN, noise="encoder", seed=3, **motion)
    if detector:
        from forceobs.observers.contact import ContactDetector

        det = ContactDetector(robot, log.slice(0, 250), gain=GAIN)
        loc = ContactLocalizer(robot, gain=GAIN, detector=det, mu=MU, seed=3)
    else:
        loc = ContactLocalizer(robot, gain=GAIN, threshold=0.5, noise_std=0.05, mu=MU)
    n = min(n, len(log.t))
    per, det = np.zeros(n), np.zeros(n, bool)
    # what a real-time loop in Python does once set up: the objects that exist now (Pinocchio's,
    # numba's, the surface's) leave the garbage collector's scans; a full scan of them costs
    # 0.5-2 ms and lands in whichever update triggers it
    gc.collect()
    if freeze:
        gc.freeze()
    for k in range(n):
        t0 = time.process_time()
        det[k] = loc.update(log.t[k], log.q[k], log.v[k], log.tau[k]).detected
        per[k] = time.process_time() - t0
    gc.unfreeze()
    model, data = robot.model, robot.model.createData()
    nog = model.copy()
    nog.gravity = pin.Motion.Zero()
    nd = nog.createData()
    z = np.zeros(robot.nv)
    joints = [int(j) for j in np.unique(surf.joints)]

    def floor() -> None:
        for k in range(n):
            q, v = log.q[k], log.v[k]
            pin.rnea(nog, nd, q, z, v)
            pin.computeCoriolisMatrix(model, data, q, v)
            pin.computeGeneralizedGravity(model, data, q)
            pin.computeJointJacobians(model, data, q)
            for j in joints:
                pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)

    fl = best_cpu(floor, 3) / n
    us = per[det] * 1e6
    onset = np.flatnonzero(det & ~np.concatenate([[False], det[:-1]]))
    return {"mean": float(us.mean()), "p99": float(np.percentile(us, 99)),
            "max": float(us.max()), "onset_max": float(per[onset].max() * 1e6),
            "onsets": len(onset), "over_1ms": int((us > 1000).sum()), "detected": len(us),
            "floor": fl * 1e6}


def figures(results: dict[str, list[dict]], folder: Path) -> None:
    from forceobs.plotting import pyplot

    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, rows in results.items():
        obs = [r for r in rows if r["observable"]]
        e = np.sort([r["err"] * 1000 for r in obs])
        f = np.sort([r["force_err"] * 100 for r in obs])
        y = (np.arange(len(e)) + 1) / max(1, len(e))
        ax[0].step(e, y, where="post", label=f"{name} ({len(obs)} observable)")
        ax[1].step(f, y, where="post", label=name)
    ax[0].axvline(10, ls=":", c="k")
    ax[0].axvline(30, ls="--", c="k")
    ax[1].axvline(5, ls="--", c="k")
    ax[0].set(xlabel="point error (mm)", ylabel="fraction of pushes", xscale="log",
              title="localization, observable pushes")
    ax[1].set(xlabel="force magnitude error (%)", xscale="log", title="force")
    ax[0].legend()
    fig.tight_layout()
    fig.savefig(folder / "errors.png", dpi=110)
    plt.close(fig)


def picture(out: Path, link: str = "panda_link6") -> None:
    """A localized push on a link of the Panda, facing the view's camera, as a screenshot of
    ``forceobs view --localize`` in headless Chromium (tests/browser.py)."""
    import sys
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    import browser

    from forceobs.viz import View
    from forceobs.viz.contact import show_localization
    from forceobs.viz.keyframes import CAMERA_DIRECTION

    robot = forceobs.load_robot("panda")
    q0 = np.array([0.2, -0.3, 0.1, -2.0, 0.1, 1.9, 0.6])
    surf = surface_from_robot(robot, [link], seed=7)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q0)
    pos, nrm = surf.world(data)
    cam = CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION)
    i = int(np.argmax(nrm @ cam - 2.0 * np.abs(pos[:, 2] - pos[:, 2].mean())))
    point = surf.in_link_frame(robot.model, i)[0]
    jMb = robot.model.frames[int(surf.frames[0])].placement
    n = jMb.rotation.T @ surf.normals[i]
    push = Push(link, point, -35.0 * n, start=0.2, duration=0.8, rise=0.05)
    log = simulate_pushes(robot, [push], q0=q0, duration=1.2, amplitude=0.1, frequency=0.4,
                          noise="encoder", seed=2)
    res = localize_contact(robot, log, gain=GAIN, detection="constant", threshold=1.5,
                           record_particles=True, seed=1)
    view = View(robot)
    view.show_log(log)
    show_localization(view, res)
    view.animate(play=False)
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(tmp) / "push.html"
        view.save_html(html)
        out.parent.mkdir(parents=True, exist_ok=True)
        browser.screenshot(html.as_uri(), out, size=(900, 600))
    k = np.flatnonzero(res.detected)
    k = k[len(k) // 2]
    truth = push_truth(robot, log)
    err = np.linalg.norm(res.point_world[k] - truth.point[k, 0]) * 1000
    print(f"wrote {out}: push of {np.linalg.norm(push.force):.0f} N on {link}, "
          f"estimate {err:.1f} mm from it, force {np.linalg.norm(res.force[k]):.1f} N")


def summary(name: str, rows: list[dict], links: list[str], seconds: float) -> None:
    """Print the table's numbers for one arm (and every miss)."""
    obs = [r for r in rows if r["observable"]]
    un = [r for r in rows if not r["observable"]]
    pct = lambda sel, key: np.mean([r[key] for r in sel]) * 100 if sel else math.nan  # noqa: E731
    print(f"{name}: {len(rows)} pushes on {', '.join(links)} in {seconds:.0f} s")
    print(f"  observable {len(obs)}, unobservable {len(un)} (local std > 1 cm: "
          f"{sum(r['std'] > 0.01 for r in un)}, same torques on the line of action: "
          f"{sum(not r['unique'] for r in un)}, another point within chi^2 4 more than 2 cm "
          f"away: {sum(not r['alone'] for r in un)})")
    obs_line = [r for r in rows if r["observable_line"]]
    print("  body right (the links fixed to one joint are one rigid body): "
          f"{pct(obs, 'body_ok'):.1f} % of observable, {pct(rows, 'body_ok'):.1f} % of all; "
          f"link name right {pct(obs, 'link_ok'):.1f} % / {pct(rows, 'link_ok'):.1f} %")
    print(f"  with the former criterion (line of action only, {len(obs_line)} observable): body "
          f"right {pct(obs_line, 'body_ok'):.1f} %, link {pct(obs_line, 'link_ok'):.1f} %")
    for label, sel in (("observable", obs), ("former criterion", obs_line)):
        e = np.array([r["err"] for r in sel]) * 1000
        fe = np.array([r["force_err"] for r in sel]) * 100
        if len(e):
            print(f"  {label}: point error median {np.median(e):.1f} mm, 95th pct "
                  f"{np.percentile(e, 95):.1f} mm, max {e.max():.1f} mm; force magnitude error "
                  f"median {np.median(fe):.2f} %, 95th pct {np.percentile(fe, 95):.2f} %, "
                  f"max {fe.max():.1f} %")
    fe_un = np.array([r["force_err"] for r in un if np.isfinite(r["force_err"])]) * 100
    if len(fe_un):
        print(f"  unobservable: force magnitude error median {np.median(fe_un):.1f} %, 95th pct "
              f"{np.percentile(fe_un, 95):.1f} %")
    print(f"  flagged ambiguous: {pct(un, 'ambiguous'):.0f} % of unobservable, "
          f"{pct(obs, 'ambiguous'):.0f} % of observable; pushes never detected in the hold: "
          f"{sum(r['detected'] == 0 for r in rows)} ({sum(r['detected'] == 0 for r in obs)} "
          f"observable); false alarms {sum(r['false_alarms'] for r in rows)} samples")
    if rows and rows[0].get("robust") is not None:
        rob = [r for r in rows if r["robust"]]
        frail = [r for r in rows if not r["robust"]]
        n_ro, n_fo = sum(r["observable"] for r in rob), sum(r["observable"] for r in frail)
        print(f"  within the default bands (observer friction +-10 %, link inertias +-5 %): "
              f"{len(rob)} pushes stay within 1 cm on the right body ({n_ro} of them "
              f"observable), {len(frail)} do not ({n_fo} observable); flagged ambiguous: "
              f"{pct(frail, 'ambiguous'):.0f} % of those that move, "
              f"{pct(rob, 'ambiguous'):.0f} % of those that stay")
    by_link: dict[str, list[int]] = {}
    for r in rows:
        by_link.setdefault(r["link"], [0, 0])
        by_link[r["link"]][0 if r["observable"] else 1] += 1
    print("  observable / unobservable per link: " + ", ".join(
        f"{k} {v[0]}/{v[1]}" for k, v in by_link.items()))
    for r in rows:
        if r["observable"] and (not r["body_ok"] or r["err"] > 0.03 or r["force_err"] > 0.05) \
                or r["observable"] == r["ambiguous"]:
            print(f"    case {r['case']}: {r['link']} -> {r['est_link']}, {r['magnitude']:.0f} N,"
                  f" observable {r['observable']} (std {r['std'] * 1000:.1f} mm, line "
                  f"{r['unique']}, rival {r['rival_dist'] * 1000:.0f} mm), error "
                  f"{r['err'] * 1000:.1f} mm, force {r['force_err'] * 100:.1f} %, ambiguous "
                  f"{r['ambiguous']} ({r['reasons']})"
                  + (f", moved {r['moved'] * 1000:.1f} mm in the bands"
                     if r.get("robust") is not None else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100, help="pushes per robot (100)")
    ap.add_argument("--robots", default="panda,ulna7")
    ap.add_argument("--figures", type=Path, default=None,
                    help="folder for errors.png and push.png (the view, needs chromium)")
    ap.add_argument("--picture-only", action="store_true", help="only write push.png")
    ap.add_argument("--speed-only", action="store_true", help="only time the update")
    ap.add_argument("--verbose", action="store_true", help="one line per push")
    ap.add_argument("--seed", type=int, default=1000, help="seed of the first case (1000)")
    ap.add_argument("--detection", choices=("constant", "model"), default="constant",
                    help="constant: 6 x the free-motion noise; model: forceobs detect's "
                         "thresholds and isolation")
    ap.add_argument("--bands", choices=("default", "plant"), default="default",
                    help="model-error bands the localizer is told: default (forceobs detect's: "
                         "10 %% friction, 5 %% mass, 10 %% rotor inertia) or plant (the "
                         "simulated plant's actual error: a stuck joint's static friction only)")
    ap.add_argument("--perturbed", action="store_true",
                    help="also localize each push with the observer's model off by the default "
                         "bands (both signs): does the estimate stay within 1 cm? (3x the time)")
    ap.add_argument("--causal", action="store_true",
                    help="the streaming filter's answer (no per-event batch search)")
    args = ap.parse_args()
    if args.causal:
        OPTIONS["refine_events"] = False
    OPTIONS["detection"] = args.detection
    if args.perturbed:
        OPTIONS["perturbed"] = True
    if args.bands == "plant":
        OPTIONS["uncertainty"] = PLANT_BANDS
    if args.picture_only:
        picture((args.figures or Path(".")) / "push.png")
        return
    results: dict[str, list[dict]] = {}
    for name in args.robots.split(",") if not args.speed_only else []:
        robot = forceobs.load_robot(name)
        surf = surface_from_robot(robot, seed=99)      # push points: not the localizer's samples
        links = push_links(surf, robot.model)
        rows = []
        t0 = time.perf_counter()
        for c in range(args.cases):
            rows.append(run_case(robot, surf, links, args.seed + c))
            rows[-1]["case"] = c
            if args.verbose:
                r = rows[-1]
                print(f"  case {c}: {r['link']} {r['magnitude']:.0f} N, observable "
                      f"{r['observable']} (std {r['std'] * 1000:.1f} mm, unique {r['unique']}),"
                      f" link {r['link_ok']}, error {r['err'] * 1000:.1f} mm, force "
                      f"{r['force_err'] * 100:.1f} %, ambiguous {r['ambiguous']} "
                      f"({r['reasons']})" + (f", moved {r['moved'] * 1000:.1f} mm in the bands"
                                             if r.get("robust") is not None else ""),
                      flush=True)
        results[name] = rows
        summary(name, rows, links, time.perf_counter() - t0)
    for name in ("panda", "ulna7"):
        if name in results or (args.speed_only and name in args.robots.split(",")):
            for det, freeze in ((False, True), (True, True), (True, False)):
                sp = speed(forceobs.load_robot(name), detector=det, freeze=freeze)
                how = (" with the uncertainty-aware detector" if det else "") + \
                    ("" if freeze else ", the garbage collector not frozen")
                print(f"{name} single-contact update{how}, CPU time over {sp['detected']} "
                      f"updates in contact: mean {sp['mean']:.0f} us ({1e3 / sp['mean']:.2f} "
                      f"kHz), 99th pct "
                      f"{sp['p99']:.0f} us, max {sp['max']:.0f} us, {sp['over_1ms']} over 1 ms; "
                      f"{sp['onsets']} onsets, slowest {sp['onset_max']:.0f} us; floor "
                      f"{sp['floor']:.0f} us, mean / floor {sp['mean'] / sp['floor']:.0f}; load "
                      f"{os.getloadavg()[0]:.1f}")
    if args.figures is not None:
        figures(results, args.figures)
        print(f"wrote {args.figures / 'errors.png'}")
        picture(args.figures / "push.png")


if __name__ == "__main__":
    main()
