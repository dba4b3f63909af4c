"""Two simultaneous contacts on simulated pushes: one or two, which pair, where, how hard.

Run: ``.venv/bin/python benchmarks/localize_two.py [--cases 30] [--singles 10]
[--robots panda,ulna7] [--figures docs/two-contacts]``. Each two-push case: a random posture,
the arm moving (every joint a sinusoid of 0.1-0.25 rad at 0.3-0.6 Hz), a first push on a random
link from the third joint outward, a second on a link of another joint (another rigid body)
from the third joint outward, each at a random point of its collision surface (sampled with
another seed than the localizer's), 10-50 N into the surface inside the friction cone
(mu = 0.5), 50 ms ramps, the ``encoder`` noise preset; the first from 0.2 s for 1.0 s, the
second overlapping it: alternately *nested* (it begins 0.25-0.35 s later and ends before the
first, 0.4-0.5 s) and *staggered* (it begins 0.3-0.4 s later and outlasts the first, 0.8 s).
The single-push cases (the first push alone) count how often one push is reported as two.
Observer K = 200 1/s; detection at 6 times the residual's free-motion noise (as
benchmarks/localize.py); ``localize_two_contacts`` and, on the same log, the single-contact
``localize_contact``.

Per case, over the samples where both pushes are at full force (from 0.05 s after the second's
ramp to its ramp down): two detected (reported at more than half of them), the pair of links
right (the most frequent pair, matched to the truth), the median point error of each contact and
its median relative force-magnitude error.

**Identifiability is decided from the truth**, not by the estimator: every surface point of the
other bodies (a coarse sample) and of the second push's body (the links of its joint; within
3 cm of the true point excluded: a point whose standard deviation along the surface is below
1 cm) stands in for the
second push; its misfit on the simulated residual is summed over the event: paired with the
first push at its true point (both forces free per sample in their cones) while both push, alone
(a single contact) while the second pushes alone. The second is identifiable when no such point
explains the residual within 9 of -2 log-likelihood of the true point; the same for the first.
Unidentifiable pairs are counted and reported.

``--setting distal``: the restricted setting in which pairs are mostly identifiable: both
pushes on links moved by at least five joints (the fifth joint outward).

``ambiguous`` against the truth: the pairs detected as two, identifiable or not, flagged or not
(either contact, on most of the overlap), and the force tails (an identifiable pair with a force
magnitude off by half or more) flagged or not. ``--waste``: the CPU of ``localize_two_contacts``
on a log with a single push and then a pair, against the former way (the single-contact
``localize_contact``
settling the pair's event too).

Speed: CPU time (``time.process_time``) of ``localize_two_contacts`` per detected sample, as a
ratio to the single-contact ``localize_contact`` on the same log in the same run.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
from localize import loc_surface, make_case

import forceobs
from forceobs.observers import estimate_residual
from forceobs.observers.contact.localize import localize_contact
from forceobs.observers.contact.multi import PairScorer, localize_two_contacts
from forceobs.observers.contact.surface import Surface, surface_from_robot
from forceobs.sim.pushes import push_links, push_truth, simulate_pushes

GAIN = 200.0
OPTIONS: dict[str, object] = {}      # extra localize_two_contacts() options (--block)
RUN = 1.5
A_START, A_DURATION, RISE = 0.2, 1.0, 0.05


def make_two(robot, surf, links, rng, kind: str):
    """Two pushes on two bodies, overlapping in time (``nested`` or ``staggered``)."""
    pA, q0, motion = make_case(robot, surf, links, rng)
    jA = surf.joints[surf.names.index(pA.link)]
    others = [n for n in links if surf.joints[surf.names.index(n)] != jA]
    pB, _, _ = make_case(robot, surf, others, rng)
    pA.start, pA.duration = A_START, A_DURATION
    if kind == "nested":
        pB.start = A_START + rng.uniform(0.25, 0.35)
        pB.duration = rng.uniform(0.4, 0.5)
    else:
        pB.start = A_START + rng.uniform(0.3, 0.4)
        pB.duration = 0.8
    pB.rise = pA.rise = RISE
    return [pA, pB], q0, motion


def truth_surface(surf: Surface, robot, pushes, coarse: np.ndarray) -> Surface:
    """The coarse candidates plus the true points (last), as one surface."""
    model = robot.model
    pts, nrm, lk = [surf.points[coarse]], [surf.normals[coarse]], [surf.link[coarse]]
    for p in pushes:
        li = surf.names.index(p.link)
        pj = surf.to_joint_frame(model, li, p.point)
        on = np.flatnonzero(surf.link == li)
        near = on[np.argmin(np.linalg.norm(surf.points[on] - pj, axis=1))]
        pts.append(pj[None])
        nrm.append(surf.normals[near][None])
        lk.append(np.array([li]))
    return Surface(list(surf.names), surf.frames, surf.joints, np.concatenate(lk),
                   np.vstack(pts), np.vstack(nrm), surf.spacing)


def identifiable(robot, surf, pushes, log, r, sigma, n_corr, rng) -> tuple[bool, bool]:
    """(first, second) identifiable from the truth (see the module doc)."""
    coarse = np.sort(rng.choice(len(surf), min(len(surf), 1500), replace=False))
    S = truth_surface(surf, robot, pushes, coarse)
    sc = PairScorer(robot, S, sigma, 0.5)
    n = len(coarse)
    iA, iB = n, n + 1
    t = log.t
    on = [(t >= p.start + 0.01) & (t <= p.end - 0.01) for p in pushes]
    both = np.flatnonzero(on[0] & on[1])[::10]
    alone = [np.flatnonzero(on[0] & ~on[1])[::10], np.flatnonzero(on[1] & ~on[0])[::10]]
    out = []
    for which, (moving, fixed) in enumerate(((iA, iB), (iB, iA))):
        # points of its own body (the links of one joint, whose frame holds the points) count
        # beyond 3 cm only: nearer, the local standard deviation is what tells
        own = S.joints[S.link[:n]] == S.joints[S.link[moving]]
        far = np.linalg.norm(S.points[:n] - S.points[moving], axis=1) > 0.03
        body = S.joints[S.link[:n]] != S.joints[S.link[fixed]]
        cand = np.concatenate([np.flatnonzero(body & (~own | far)), [moving]])
        acc = np.zeros(len(cand))
        for k in both:                   # together: the pair, the other at its true point
            kin = sc.at(log.q[k])
            if moving == iA:
                acc += sc.pair(cand, fixed, kin, r[k])[2]
            else:
                acc += sc.pair(fixed, cand, kin, r[k])[2]
        for k in alone[which]:           # alone: the single contact
            acc += sc.single(cand, sc.at(log.q[k]), r[k])[1]
        acc *= 10.0 / n_corr             # every 10th sample, in -2 log-likelihood
        out.append(bool(acc[:-1].min() > acc[-1] + 9.0))
    return out[0], out[1]


def run_case(robot, surf, links, seed, kind):
    rng = np.random.default_rng(seed)
    if kind == "single":
        p, q0, motion = make_case(robot, surf, links, rng)
        p.start, p.duration, p.rise = A_START, A_DURATION, RISE
        pushes = [p]
    else:
        pushes, q0, motion = make_two(robot, surf, links, rng, kind)
    log = simulate_pushes(robot, pushes, q0=q0, duration=RUN, noise="encoder", seed=seed,
                          **motion)
    truth = push_truth(robot, log)
    r = estimate_residual(robot, log, gain=GAIN)
    free = log.t < A_START - 0.02
    sigma = np.maximum(r[free][20:].std(axis=0), 1e-3)
    thr = np.maximum(6.0 * sigma, 0.3)
    opts = {"residual": r, "detection": "constant", "threshold": thr, "noise_std": sigma,
            "gain": GAIN, "seed": seed, "surface": loc_surface(robot)}
    c0 = time.process_time()
    one = localize_contact(robot, log, mu=0.5, **opts)
    c1 = time.process_time()
    two = localize_two_contacts(robot, log, mu=0.5, **opts, **OPTIONS)
    c2 = time.process_time()
    n_det = max(1, int(two.detected.sum()))
    row = {"kind": kind, "links": [p.link for p in pushes], "t_one": (c1 - c0) / n_det,
           "t_two": (c2 - c1) / n_det, "magnitudes": [float(np.linalg.norm(p.force))
                                                      for p in pushes]}
    t = log.t
    if kind == "single":
        hold = (t >= A_START + RISE) & (t <= A_START + A_DURATION - RISE)
        row["false_two"] = bool((two.n_contacts[hold] == 2).mean() > 0.05)
        row["two_frac"] = float((two.n_contacts == 2).mean())
        e = np.linalg.norm(two.point_world[hold, 0] - truth.point[hold, 0], axis=1)
        row["err_single"] = float(np.nanmedian(e))
        return row
    pB = pushes[1]
    ev = np.flatnonzero((t >= pB.start + RISE + 0.05) & (t <= pB.end - RISE)
                        & (t <= pushes[0].end - RISE))
    row["two"] = bool((two.n_contacts[ev] == 2).mean() > 0.5)
    names = two.links
    true_li = [names.index(p.link) for p in pushes]
    body = loc_surface(robot).joints
    ok = ev[two.n_contacts[ev] == 2]
    if len(ok):
        pairs = [tuple(x) for x in two.link[ok]]
        mode = max(set(pairs), key=pairs.count)
        # match the two slots to the two pushes (the assignment with the smaller point error)
        errs = []
        for perm in ((0, 1), (1, 0)):
            e = [np.linalg.norm(two.point_world[ok, perm[i]] - truth.point[ok, i], axis=1)
                 for i in range(2)]
            errs.append((np.median(e[0]) + np.median(e[1]), perm, e))
        _, perm, e = min(errs, key=lambda x: x[0])
        row["pair_ok"] = sorted(mode) == sorted(true_li)
        row["body_ok"] = sorted(body[list(mode)].tolist()) == sorted(body[true_li].tolist())
        row["err"] = [float(np.median(e[i])) for i in range(2)]
        fe = [np.abs(np.linalg.norm(two.force[ok, perm[i]], axis=1)
                     / np.linalg.norm(truth.force[ok, i], axis=1) - 1) for i in range(2)]
        row["force_err"] = [float(np.median(f)) for f in fe]
        row["ambiguous"] = [bool(two.ambiguous[ok, perm[i]].mean() > 0.5) for i in range(2)]
        row["pairs"] = two.settings["pairs"]
    else:
        row.update(pair_ok=False, body_ok=False, err=[math.inf, math.inf],
                   force_err=[math.inf, math.inf], ambiguous=[False, False])
    e1 = np.linalg.norm(one.point_world[ev] - truth.point[ev, 0], axis=1)
    e2 = np.linalg.norm(one.point_world[ev] - truth.point[ev, 1], axis=1)
    row["single_err"] = float(np.nanmedian(np.minimum(e1, e2)))
    n_corr = 1.0 / (GAIN * float(np.median(np.diff(t))))
    row["ident"] = identifiable(robot, loc_surface(robot), pushes, log, r, sigma, n_corr,
                                np.random.default_rng(seed + 7))
    return row


def _misfit_only(r: dict) -> bool:
    """The pair flagged only because even the best pair leaves a misfit beyond its limit."""
    pairs = r.get("pairs", [])
    if not pairs:
        return False
    p = max(pairs, key=lambda x: x["end"] - x["start"])
    other = any((w["point_sd"] or 0) > 0.01 or w["force_sd"] is None or w["force_sd"] > 0.5
                or (w["rival_chi2"] is not None and w["rival_chi2"] < 9) or w["few_joints"]
                for w in p["why"])
    return p["misfit"] > 1 and not other


def summary(name: str, rows: list[dict]) -> dict:
    twos = [r for r in rows if r["kind"] != "single"]
    singles = [r for r in rows if r["kind"] == "single"]
    idn = [r for r in twos if all(r["ident"])]
    un = [r for r in twos if not all(r["ident"])]
    s: dict = {"robot": name, "n_two": len(twos), "n_single": len(singles),
               "identifiable": len(idn), "unidentifiable": len(un),
               "un_first": sum(not r["ident"][0] for r in un),
               "un_second": sum(not r["ident"][1] for r in un)}
    for label, sel in (("all", twos), ("id", idn), ("un", un)):
        if not sel:
            continue
        s[f"two_{label}"] = 100 * np.mean([r["two"] for r in sel])
        s[f"pair_{label}"] = 100 * np.mean([r["pair_ok"] for r in sel])
        s[f"body_{label}"] = 100 * np.mean([r["body_ok"] for r in sel])
        s[f"amb_{label}"] = 100 * np.mean([any(r["ambiguous"]) for r in sel])
        det2 = [r for r in sel if r["two"]]
        s[f"amb2_{label}"] = (sum(any(r["ambiguous"]) for r in det2), len(det2))
    # force tails: a pair detected as two whose force magnitude is off by half or more on
    # either contact (the identifiable ones: the point found, the forces not)
    tails = [r for r in idn if r["two"] and max(r["force_err"]) >= 0.5]
    good = [r for r in idn if r["two"] and max(r["force_err"]) < 0.5]
    s["tails"] = (sum(any(r["ambiguous"]) for r in tails), len(tails))
    # flagged by the pair's misfit beyond its limit alone (no point, rival or force reason):
    # the residual is not that of two fixed pushes (ulna7: its unmodelled stiction)
    s["misfit_only"] = (sum(any(r["ambiguous"]) and _misfit_only(r) for r in idn if r["two"]),
                        sum(any(r["ambiguous"]) and _misfit_only(r) for r in un if r["two"]))
    s["amb_good"] = (sum(any(r["ambiguous"]) for r in good), len(good))
    for kind in ("nested", "staggered"):
        sel = [r for r in twos if r["kind"] == kind]
        ok = [r for r in sel if all(r["ident"]) and r["two"]]
        s[f"kind_{kind}"] = (len(sel), sum(all(r["ident"]) for r in sel),
                             sum(r["pair_ok"] for r in ok), len(ok),
                             [float(np.median([r["err"][i] for r in ok]) * 1000) if ok else
                              math.nan for i in range(2)])
    det = [r for r in idn if r["two"]]
    if det:
        e = np.array([r["err"] for r in det]) * 1000
        f = np.array([r["force_err"] for r in det]) * 100
        s["err"] = [(np.median(e[:, i]), np.percentile(e[:, i], 95)) for i in range(2)]
        s["force"] = [(np.median(f[:, i]), np.percentile(f[:, i], 95)) for i in range(2)]
        s["single_err"] = np.median([r["single_err"] for r in det]) * 1000
    if singles:
        s["false_two"] = sum(r["false_two"] for r in singles)
        s["err_single"] = np.median([r["err_single"] for r in singles]) * 1000
    s["t_one"] = np.median([r["t_one"] for r in rows]) * 1e3
    s["t_two"] = np.median([r["t_two"] for r in rows]) * 1e3
    s["ratio"] = np.median([r["t_two"] / r["t_one"] for r in rows])
    by_pair: dict[str, list[int]] = {}
    for r in twos:
        key = "+".join(sorted(r["links"]))
        by_pair.setdefault(key, [0, 0])
        by_pair[key][0 if all(r["ident"]) else 1] += 1
    s["by_pair"] = by_pair
    return s


def report(s: dict) -> None:
    print(f"{s['robot']}: {s['n_two']} two-push cases, {s['n_single']} single-push cases")
    print(f"  identifiable pairs (from the truth) {s['identifiable']}, unidentifiable "
          f"{s['unidentifiable']} (first not {s['un_first']}, second not {s['un_second']})")
    for label, what in (("id", "identifiable"), ("un", "unidentifiable"), ("all", "all")):
        if f"two_{label}" in s:
            print(f"  {what}: two detected {s[f'two_{label}']:.0f} %, link pair right "
                  f"{s[f'pair_{label}']:.0f} %, body pair right {s[f'body_{label}']:.0f} %, "
                  f"flagged ambiguous {s[f'amb_{label}']:.0f} %")
    a_id, n_id = s.get("amb2_id", (0, 0))
    a_un, n_un = s.get("amb2_un", (0, 0))
    print(f"  flagged ambiguous, pairs detected as two: identifiable {a_id} of {n_id}, "
          f"unidentifiable {a_un} of {n_un}; identifiable with both forces within 50 %: "
          f"{s['amb_good'][0]} of {s['amb_good'][1]}, force tails (>= 50 %): "
          f"{s['tails'][0]} of {s['tails'][1]}; by the pair's misfit alone: "
          f"{s['misfit_only'][0]} identifiable, {s['misfit_only'][1]} unidentifiable")
    if "err" in s:
        for i, lab in enumerate(("first", "second")):
            print(f"  identifiable and detected, {lab} contact: point error median "
                  f"{s['err'][i][0]:.1f} mm, 95th pct {s['err'][i][1]:.1f} mm; force "
                  f"magnitude median {s['force'][i][0]:.1f} %, 95th pct "
                  f"{s['force'][i][1]:.1f} %")
        print(f"  (the single-contact localizer on the same overlap: median distance to the "
              f"nearer push {s['single_err']:.0f} mm)")
    for kind in ("nested", "staggered"):
        n, n_id, n_ok, n_det, med = s[f"kind_{kind}"]
        print(f"  {kind}: identifiable {n_id} of {n}; of those detected as two, link pair right "
              f"{n_ok} of {n_det}, point error median first {med[0]:.1f} mm, second "
              f"{med[1]:.1f} mm")
    if "false_two" in s:
        print(f"  single pushes reported as two: {s['false_two']} of {s['n_single']} "
              f"(point error of the one reported: median {s['err_single']:.1f} mm)")
    print(f"  CPU per detected sample: localize_two_contacts {s['t_two']:.2f} ms, localize "
          f"{s['t_one']:.2f} ms, ratio {s['ratio']:.1f}")
    print("  identifiable / unidentifiable per link pair: " + ", ".join(
        f"{k} {v[0]}/{v[1]}" for k, v in sorted(s["by_pair"].items())))


def figures(results: dict[str, list[dict]], folder: Path, filename: str) -> None:
    """Point errors of the identifiable, detected pairs: staggered and nested seconds."""
    from matplotlib.ticker import NullFormatter

    from forceobs.plotting import pyplot

    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for a, kind in zip(ax, ("staggered", "nested"), strict=True):
        for name, rows in results.items():
            det = [r for r in rows if r["kind"] == kind and all(r["ident"]) and r["two"]]
            for i, (lab, ls) in enumerate((("first", "-"), ("second", "--"))):
                e = np.sort([r["err"][i] * 1000 for r in det])
                y = (np.arange(len(e)) + 1) / max(1, len(e))
                a.step(e, y, ls=ls, where="post", label=f"{name}, {lab} ({len(det)} pairs)")
        a.axvline(10, ls=":", c="k")
        a.set(xlabel="point error (mm)", xscale="log",
              title=f"{kind} second push: identifiable pairs")
        a.xaxis.set_minor_formatter(NullFormatter())
        a.legend(fontsize=8)
    ax[0].set(ylabel="fraction of pairs")
    fig.tight_layout()
    fig.savefig(folder / filename, dpi=110)
    plt.close(fig)


def waste(robot_name: str = "panda", seed: int = 7) -> None:
    """CPU of ``localize_two_contacts`` on a log with a single push and, later, a pair (a staggered
    second): now the single-contact ``localize`` settles only the single push's event
    (``settle_events`` with their sample ranges); formerly it settled the pair's event too and
    the answer was dropped (measured here by settling every event). Ratios to ``localize`` on
    the same log, all in the same run."""
    import forceobs.observers.contact.multi as multi

    robot = forceobs.load_robot(robot_name)
    surf = surface_from_robot(robot, seed=99)
    links = [n for n in push_links(surf, robot.model)
             if robot.model.joints[int(surf.joints[surf.names.index(n)])].idx_v >= 4]
    rng = np.random.default_rng(seed)
    (pA, pB), q0, motion = make_two(robot, surf, links, rng, "staggered")
    alone, _, _ = make_case(robot, surf, links, rng)
    alone.start, alone.duration, alone.rise = 0.2, 0.6, RISE
    pA.start += 1.0
    pB.start += 1.0
    log = simulate_pushes(robot, [alone, pA, pB], q0=q0, duration=RUN + 1.0, noise="encoder",
                          seed=seed, **motion)
    r = estimate_residual(robot, log, gain=GAIN)
    free = log.t < 0.18
    sigma = np.maximum(r[free][20:].std(axis=0), 1e-3)
    opts = {"residual": r, "detection": "constant", "threshold": np.maximum(6.0 * sigma, 0.3),
            "noise_std": sigma, "gain": GAIN, "seed": seed, "surface": loc_surface(robot),
            "mu": 0.5}
    former = multi.settle_events

    def settle_all(run, within=None, **kw):
        return former(run, None, **kw)

    times = {}
    for label in ("localize", "localize_two_contacts", "localize_two_contacts, former",
                  "localize again"):
        c0 = time.process_time()
        if label.startswith("localize_two_contacts"):
            multi.settle_events = settle_all if "former" in label else former
            two = localize_two_contacts(robot, log, **opts)
        else:
            localize_contact(robot, log, **opts)
        times[label] = time.process_time() - c0
    multi.settle_events = former
    base = 0.5 * (times["localize"] + times["localize again"])
    print(f"{robot_name}: a single push ({alone.link}), then {pA.link} + {pB.link}; "
          f"{int(two.detected.sum())} detected samples, {int((two.n_contacts == 2).sum())} "
          f"of them two contacts")
    for label, tcpu in times.items():
        print(f"  {label}: {tcpu:.1f} s CPU ({tcpu / base:.2f} x localize)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=30, help="two-push cases per robot (30)")
    ap.add_argument("--singles", type=int, default=10, help="single-push cases per robot (10)")
    ap.add_argument("--robots", default="panda,ulna7")
    ap.add_argument("--seed", type=int, default=2000, help="first case seed (2000)")
    ap.add_argument("--figures", type=Path, default=None,
                    help="folder for errors-SETTING.png")
    ap.add_argument("--verbose", action="store_true", help="one line per case")
    ap.add_argument("--setting", choices=("general", "distal"), default="general",
                    help="general: both pushes from the third joint outward; distal: from the "
                         "fifth joint outward (links moved by at least five joints)")
    ap.add_argument("--waste", action="store_true",
                    help="only the CPU of localize_two_contacts on a log with a single push and a "
                         "pair, now and in the former way (the pair's event settled by "
                         "localize too)")
    ap.add_argument("--block", type=float, default=0.0,
                    help="localize_two_contacts's block: forces held in their link frames over "
                         "this many s in the pair search (0: free per sample, the default)")
    args = ap.parse_args()
    OPTIONS["block"] = args.block
    if args.waste:
        for name in args.robots.split(","):
            waste(name, args.seed)
        return
    results: dict[str, list[dict]] = {}
    for name in args.robots.split(","):
        robot = forceobs.load_robot(name)
        surf = surface_from_robot(robot, seed=99)      # push points: not the localizer's samples
        links = push_links(surf, robot.model)
        if args.setting == "distal":
            links = [n for n in links if robot.model.joints[int(surf.joints[
                surf.names.index(n)])].idx_v >= 4]
        rows = []
        t0 = time.perf_counter()
        kinds = (["nested", "staggered"] * args.cases)[:args.cases] + ["single"] * args.singles
        for c, kind in enumerate(kinds):
            rows.append(run_case(robot, surf, links, args.seed + c, kind))
            if args.verbose:
                r = rows[-1]
                if kind == "single":
                    print(f"  case {c} single {r['links'][0]}: two {r['false_two']} "
                          f"({r['two_frac'] * 100:.0f} % of samples), error "
                          f"{r['err_single'] * 1000:.1f} mm", flush=True)
                else:
                    print(f"  case {c} {kind} {'+'.join(r['links'])} "
                          f"({r['magnitudes'][0]:.0f}, {r['magnitudes'][1]:.0f} N): "
                          f"identifiable {r['ident']}, two {r['two']}, pair {r['pair_ok']}, "
                          f"errors {r['err'][0] * 1000:.0f} / {r['err'][1] * 1000:.0f} mm, "
                          f"force {r['force_err'][0] * 100:.0f} / {r['force_err'][1] * 100:.0f}"
                          f" %, ambiguous {r['ambiguous']}", flush=True)
                    for p in r.get("pairs", []):
                        print(f"      {p['start']:.2f}-{p['end']:.2f} s, misfit "
                              f"{p['misfit']:.2f} of its limit: " + " | ".join(", ".join(
                                  f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                                  for k, v in x.items()) for x in p["why"]), flush=True)
        results[name] = rows
        print(f"({name}, {args.setting} setting, links {', '.join(links)}: "
              f"{time.perf_counter() - t0:.0f} s)")
        report(summary(name, rows))
    if args.figures is not None:
        figures(results, args.figures, f"errors-{args.setting}.png")
        print(f"wrote {args.figures / f'errors-{args.setting}.png'}")


if __name__ == "__main__":
    main()
