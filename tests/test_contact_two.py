"""Two simultaneous contacts (observers/contact/multi.py): the pair least squares against NNLS,
the cone faces of a constrained optimum by hand, two pushes on the Panda found against the
simulation's truth (and not flagged), a second push the residual cannot place flagged, one push
never reported as two and its point the least misfit over the event (by brute force), options
and the CLI's second-contact columns."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from forceobs.cli import main
from forceobs.errors import InvalidParameter
from forceobs.observers.contact import localize_two_contacts
from forceobs.observers.contact.core import cone_generators
from forceobs.observers.contact.multi import free_directions, pair_lsq
from forceobs.sim.pushes import Push, push_truth, simulate_pushes

Q0 = np.array([0.2, -0.3, 0.1, -2.0, 0.1, 1.9, 0.6])
MOTION = {"amplitude": 0.2, "frequency": 0.5}
# a push on the hand from 0.1 s, a second on link 5 (two joints nearer the base) from 0.3 s that
# outlasts it: both at once over 0.3-0.55 s (points on the collision surface, forces along the
# inward normals)
HAND = Push("panda_hand", [0.0292, 0.0031, 0.0158], [-29.1, 0.0, -7.4], start=0.1,
            duration=0.45, rise=0.05)
LINK5 = Push("panda_link5", [-0.0354, -0.042, -0.2556], [14.5, 20.4, 0.6], start=0.3,
             duration=0.55, rise=0.05)
# later in the same log, the hand pushed alone: an event of one contact
ALONE = Push("panda_hand", HAND.point, HAND.force, start=1.05, duration=0.45, rise=0.05)
# a push on link 4 (joints 1-4 only) nested in a push on the hand: its few equations are shared
# with the hand's force, so the residual cannot place it (surface point and inward normal)
LINK4 = Push("panda_link4", [-0.0903, 0.0896, 0.0622], [14.81, 0.13, -20.14], start=0.3,
             duration=0.3, rise=0.05)


# ---------------------------------------------------------------------- pair least squares
def test_pair_lsq_matches_nnls_on_both_cones(rng):
    P, nv, m = 60, 7, 6
    A1 = rng.normal(size=(P, 3, nv))
    A2 = rng.normal(size=(P, 3, nv)) * rng.random((P, 3, 1))      # some ill-conditioned
    n1 = rng.normal(size=(P, 3))
    n2 = rng.normal(size=(P, 3))
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    D1, D2 = cone_generators(n1, 0.5, m), cone_generators(n2, 0.5, m)
    for p in range(P):
        # half the residuals made by two pushes inside the cones (the optimum is interior)
        if p % 2:
            lam1, lam2 = rng.random(m), rng.random(m)
            r = A1[p].T @ (D1[p].T @ lam1) + A2[p].T @ (D2[p].T @ lam2)
        else:
            r = rng.normal(size=nv) * 3
        f1, f2, c = pair_lsq(A1[p:p + 1], D1[p:p + 1], A2[p:p + 1], D2[p:p + 1], r)
        G = np.hstack([A1[p].T @ D1[p].T, A2[p].T @ D2[p].T])    # (nv, 2 m) generators
        _, res = nnls(G, r)
        # never below the exact optimum, and at it to 1e-3 of |r|^2
        assert c[0] >= res ** 2 - 1e-9
        assert c[0] <= res ** 2 + 1e-3 * (r @ r)
        if p % 2:               # a residual the two cones produce: explained exactly
            assert c[0] == pytest.approx(0.0, abs=1e-9)
        # the forces lie in their cones: angle to the inward normal at most atan(mu)
        for f, n in ((f1[0], n1[p]), (f2[0], n2[p])):
            if np.linalg.norm(f) > 1e-9:
                assert -f @ n / np.linalg.norm(f) >= np.cos(np.arctan(0.5)) - 1e-6
    # all the pairs at once, one residual each: the same optima
    R = np.array([A1[p].T @ (D1[p].T @ rng.random(m)) + A2[p].T @ (D2[p].T @ rng.random(m))
                  if p % 2 else rng.normal(size=nv) * 3 for p in range(P)])
    _, _, c = pair_lsq(A1, D1, A2, D2, R)
    for p in range(P):
        G = np.hstack([A1[p].T @ D1[p].T, A2[p].T @ D2[p].T])
        _, res = nnls(G, R[p])
        assert res ** 2 - 1e-9 <= c[p] <= res ** 2 + 1e-3 * (R[p] @ R[p])


def test_free_directions_are_the_active_face_of_the_cone():
    D = cone_generators(np.array([[0.0, 0.0, 1.0]]), 0.5, 8)[0]       # about -z
    assert free_directions(D, np.array([0.0, 0.0, -10.0])).shape == (3, 3)   # inside
    assert free_directions(D, np.zeros(3)).shape == (3, 0)                   # the apex
    E = free_directions(D, 7.0 * D[2])                                       # an edge
    assert E.shape == (3, 1) and abs(abs(E[:, 0] @ D[2]) - 1) < 1e-12
    F = free_directions(D, 3.0 * D[4] + 2.0 * D[5])                          # a facet
    assert F.shape == (3, 2)
    # the facet's plane: both edges in the span, its normal orthogonal to it
    for d in (D[4], D[5]):
        assert np.linalg.norm(d - F @ (F.T @ d)) < 1e-12
    assert np.linalg.norm(F.T @ np.cross(D[4], D[5])) < 1e-12


# ---------------------------------------------------------------------- against the truth
@pytest.fixture(scope="module")
def two_pushes(panda):
    log = simulate_pushes(panda, [HAND, LINK5, ALONE], q0=Q0, duration=1.6, noise="encoder",
                          seed=3, **MOTION)
    return log, localize_two_contacts(panda, log, detection="constant", threshold=1.0, seed=1)


def test_two_pushes_on_links_far_apart_are_both_found(panda, two_pushes):
    log, res = two_pushes
    truth = push_truth(panda, log)
    t = log.t
    both = (t > 0.4) & (t < 0.5)              # both at full force
    assert (res.n_contacts[both] == 2).all()
    assert set(np.array(res.link_names(0))[both]) == {"panda_hand"}
    assert set(np.array(res.link_names(1))[both]) == {"panda_link5"}
    e1 = np.linalg.norm(res.point_world[both, 0] - truth.point[both, 0], axis=1)
    e2 = np.linalg.norm(res.point_world[both, 1] - truth.point[both, 1], axis=1)
    # the hand, localized alone before the second push began: within 1 cm; link 5, found on
    # the overlap and in its own segment after the hand let go: within 2.5 cm
    assert np.median(e1) < 0.01 and np.median(e2) < 0.025
    f1 = np.linalg.norm(res.force[both, 0], axis=1) / np.linalg.norm(truth.force[both, 0],
                                                                      axis=1)
    assert abs(np.median(f1) - 1) < 0.1
    f2 = np.linalg.norm(res.force[both, 1], axis=1) / np.linalg.norm(truth.force[both, 1],
                                                                      axis=1)
    assert abs(np.median(f2) - 1) < 0.1
    # alone before and after: one contact, in the slot of the push that is there
    alone1 = (t > 0.15) & (t < 0.28)
    alone2 = (t > 0.62) & (t < 0.8)
    assert (res.n_contacts[alone1] == 1).all() and (res.n_contacts[alone2] == 1).all()
    assert set(np.array(res.link_names(0))[alone1]) == {"panda_hand"}
    assert set(np.array(res.link_names(1))[alone2]) == {"panda_link5"}
    # one contact does not explain the overlap: the test's statistic is far over its limit
    assert res.single_misfit[both].min() > 2 and res.single_misfit[alone1].max() < 1
    # the second contact as a single-contact Localization
    loc = res.contact(1)
    assert loc.detected[both].all() and not loc.detected[alone1].any()
    # both are located (the hand alone first, link 5 alone after): neither is flagged, and
    # the reasons say why (each point's evidence within 1 cm, no far rival, the forces'
    # magnitudes determined)
    assert not res.ambiguous[both].any()
    (pair,) = [p for p in res.settings["pairs"] if p["start"] < 0.45 < p["end"]]
    for why in pair["why"]:
        assert why["point_sd"] < 0.01 and why["rival_chi2"] > 9 and why["force_sd"] < 0.5


def test_a_second_push_the_residual_cannot_place_is_flagged(panda):
    hand = Push("panda_hand", HAND.point, HAND.force, start=0.1, duration=0.6, rise=0.05)
    log = simulate_pushes(panda, [hand, LINK4], q0=Q0, duration=0.8, noise="encoder",
                          seed=3, **MOTION)
    res = localize_two_contacts(panda, log, detection="constant", threshold=1.0, seed=1)
    truth = push_truth(panda, log)
    both = (log.t > 0.4) & (log.t < 0.55)
    assert (res.n_contacts[both] == 2).mean() > 0.8
    two = both & (res.n_contacts == 2)
    # the hand, alone before: found and not flagged; the second, flagged on every sample
    e1 = np.linalg.norm(res.point_world[two, 0] - truth.point[two, 0], axis=1)
    assert np.median(e1) < 0.01 and not res.ambiguous[two, 0].any()
    assert res.ambiguous[two, 1].all()
    # and why: other points explain the overlap as well as the one reported
    (pair,) = [p for p in res.settings["pairs"] if p["start"] < 0.45 < p["end"]]
    assert pair["why"][1]["rival_chi2"] < 9 or pair["why"][1]["point_sd"] > 0.01


def test_a_single_push_is_not_reported_as_two(panda, two_pushes):
    log, res = two_pushes
    truth = push_truth(panda, log)
    later = log.t > 1.0                       # the hand pushed alone, after the pair
    hold = (log.t > 1.15) & (log.t < 1.45)
    assert (res.n_contacts[later] <= 1).all() and (res.n_contacts[hold] == 1).all()
    assert (res.link[later, 1] == -1).all()
    assert set(np.array(res.link_names(0))[hold]) == {"panda_hand"}
    err = np.linalg.norm(res.point_world[hold, 0] - truth.point[hold, 2], axis=1)
    assert np.median(err) < 0.01
    assert np.nanmax(res.single_misfit[later]) < 1
    # the push's event, one contact throughout: the point of the least misfit summed over the
    # hold, found here independently (every surface sample of the hand, each force by NNLS in
    # its friction cone, Pinocchio's joint Jacobian; the best few samples then moved along
    # their tangent planes by Nelder-Mead), and the NNLS force at the reported point
    ref, f_ref = _least_misfit_point(panda, log, res, hold, "panda_hand")
    mid = np.flatnonzero(hold)[len(np.flatnonzero(hold)) // 2]
    # measured 0.15 mm; a point 5 mm off fails
    assert np.linalg.norm(res.point_world[mid, 0] - ref) < 0.0015
    rel = np.linalg.norm(res.force[hold, 0] - f_ref, axis=1) / np.linalg.norm(f_ref, axis=1)
    assert np.median(rel) < 0.03
    assert not res.ambiguous[hold, 0].any()     # seven joints move the hand: determined


def _least_misfit_point(robot, log, res, hold, link, mu=0.5, m=8, stride=15):
    """World point (at the middle sample of ``hold``) on ``link`` whose best push per sample
    (NNLS in an ``m``-edge cone about the inward normal) explains the residual summed over every
    ``stride``-th sample of ``hold`` best, weighted by the reported noise; and the NNLS force
    (N, world axes) at the reported point per sample of ``hold``."""
    import pinocchio as pin
    from scipy.optimize import minimize

    from forceobs.observers.contact.surface import surface_from_robot

    model, data = robot.model, robot.model.createData()
    S = surface_from_robot(robot, [link], seed=1)
    j = int(S.joints[0])
    sigma = np.asarray(res.settings["noise_std"])

    def at(k):
        pin.computeJointJacobians(model, data, log.q[k])
        J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J, data.oMi[j].rotation.copy(), data.oMi[j].translation.copy()

    def tangents(n):
        t1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.5 else [0, 1.0, 0])
        t1 /= np.linalg.norm(t1)
        return t1, np.cross(n, t1)

    def push(kin, p, n, r):
        """Best push at joint-frame point ``p`` (normal ``n``): world force, weighted misfit."""
        J, R, o = kin
        A = (J[:3] - pin.skew(R @ p) @ J[3:]).T / sigma[:, None]             # (nv, 3)
        t1, t2 = tangents(R @ n)
        th = 2 * np.pi * np.arange(m) / m
        E = -(R @ n)[:, None] + mu * (np.cos(th) * t1[:, None] + np.sin(th) * t2[:, None])
        lam, rn = nnls(A @ E, r / sigma)
        return E @ lam, rn * rn

    ks = np.flatnonzero(hold)
    kins = {k: at(k) for k in ks[::stride]}

    def summed(i, uv):
        t1, t2 = tangents(S.normals[i])
        p = S.points[i] + uv[0] * t1 + uv[1] * t2
        return sum(push(kin, p, S.normals[i], res.residual[k])[1] for k, kin in kins.items())

    cost = np.array([summed(i, np.zeros(2)) for i in range(len(S))])
    fits = [(minimize(lambda uv, i=i: summed(i, uv), np.zeros(2), method="Nelder-Mead",
                      options={"xatol": 1e-5, "fatol": 1e-6}), i) for i in np.argsort(cost)[:4]]
    fit, i = min(fits, key=lambda x: x[0].fun)
    t1, t2 = tangents(S.normals[i])
    J, R, o = at(ks[len(ks) // 2])
    ref = R @ (S.points[i] + fit.x[0] * t1 + fit.x[1] * t2) + o
    forces = []
    for k in ks:
        kin = at(k)
        p = kin[1].T @ (res.point_world[k, 0] - kin[2])                     # joint frame
        forces.append(push(kin, p, S.normals[i], res.residual[k])[0])
    return ref, np.array(forces)


def test_a_noisy_log_keeps_its_measured_noise(two_pushes):
    """The resolution floor is for noise-free logs only: with the encoder noise it is 0."""
    _, res = two_pushes
    assert res.settings["resolution_noise"] == 0.0
    assert min(res.settings["noise_std"]) < max(res.settings["noise_std"]) / 3


def test_options_are_checked(panda, two_pushes):
    log, res = two_pushes
    with pytest.raises(InvalidParameter, match="detection"):
        localize_two_contacts(panda, log, detection="often")
    with pytest.raises(InvalidParameter, match="alpha"):
        localize_two_contacts(panda, log, alpha=1.5)
    with pytest.raises(InvalidParameter, match="window"):
        localize_two_contacts(panda, log, window=0.0)
    with pytest.raises(InvalidParameter, match="noise_std"):
        localize_two_contacts(panda, log, noise_std=[0.1, 0.2])
    with pytest.raises(InvalidParameter, match="slot"):
        res.contact(2)


def test_cli_writes_the_second_contact(panda, two_pushes, tmp_path, capsys):
    log, _ = two_pushes
    log = log.slice(0, int(np.searchsorted(log.t, 0.95)))        # the pair only
    path = tmp_path / "run.npz"
    log.save(path)
    out = tmp_path / "loc.csv"
    assert main(["localize", str(path), "--robot", "panda", "--detection", "constant",
                 "--threshold", "1.0", "--contacts", "2", "--seed", "1",
                 "--links", "panda_link5,panda_link6,panda_link7,panda_hand",
                 "--out", str(out)]) == 0
    assert "two contacts in" in capsys.readouterr().err
    lines = out.read_text().splitlines()
    cols = lines[1].split(",")
    for c in ("n_contacts", "link2", "ambiguous2", "point_world2_x", "force2_z",
              "uncertainty2", "single_misfit"):
        assert c in cols
    data = np.loadtxt(lines[2:], delimiter=",")
    t = data[:, cols.index("t")]
    both = (t > 0.4) & (t < 0.5)
    assert (data[both, cols.index("n_contacts")] == 2).all()
    assert main(["localize", str(path), "--robot", "panda", "--contacts", "2",
                 "--record-particles", "--out", str(tmp_path / "bad.npz")]) == 2
    assert "--record-particles" in capsys.readouterr().err
    assert not (tmp_path / "bad.npz").exists()


# ---------------------------------------------------------------------- noise-free logs
@pytest.mark.slow
def test_sequential_pushes_on_a_noise_free_log_are_one_contact_each(panda):
    """Without noise the measured residual noise is rounding (1e-6 N m): every push failed the
    one-contact test and both pushes were reported as two contacts on every sample (issue 22).
    The test's noise is at least what the surface's resolution leaves."""
    later = Push("panda_link5", LINK5.point, LINK5.force, start=0.8, duration=0.5, rise=0.05)
    log = simulate_pushes(panda, [HAND, later], q0=Q0, duration=1.5, **MOTION)
    res = localize_two_contacts(panda, log, detection="constant", threshold=1.0, seed=1)
    truth = push_truth(panda, log)
    assert res.detected.sum() > 500
    assert (res.n_contacts[res.detected] == 1).all()
    assert (res.link[:, 1] == -1).all()
    for k, (push, t0, t1) in enumerate(((HAND, 0.15, 0.55), (later, 0.85, 1.3))):
        held = (log.t > t0) & (log.t < t1)
        hold = held & res.detected
        assert hold.sum() > 0.8 * held.sum()
        assert set(np.array(res.link_names(0))[hold]) == {push.link}
        err = np.linalg.norm(res.point_world[hold, 0] - truth.point[hold, k], axis=1)
        assert np.median(err) < 0.01
    assert res.settings["resolution_noise"] > 1e-3


@pytest.mark.slow
def test_overlapping_pushes_on_a_noise_free_log_are_still_two(panda):
    log = simulate_pushes(panda, [HAND, LINK5], q0=Q0, duration=1.0, **MOTION)
    res = localize_two_contacts(panda, log, detection="constant", threshold=1.0, seed=1)
    truth = push_truth(panda, log)
    both = (log.t > 0.4) & (log.t < 0.5)
    assert (res.n_contacts[both] == 2).all()
    assert set(np.array(res.link_names(1))[both]) == {"panda_link5"}
    e2 = np.linalg.norm(res.point_world[both, 1] - truth.point[both, 1], axis=1)
    assert np.median(e2) < 0.025


def test_one_result_type_with_a_contacts_axis():
    """A hand-built two-slot result: a slot without the axis, its link names, its flags; a
    one-contact result is its own slot 0 and has no slot 1."""
    from forceobs.observers.contact import Localization

    n = 3
    link = np.array([[0, -1], [0, 1], [-1, -1]])
    pw = np.arange(n * 2 * 3, dtype=float).reshape(n, 2, 3)
    two = Localization(np.arange(n) * 1e-3, np.array([True, True, False]), link, ["a", "b"],
                       pw, pw + 1, pw + 2, np.ones((n, 2)), np.array([[0, 0], [0, 1], [0, 0]],
                                                                      bool),
                       np.zeros(n), np.zeros((n, 7)), n_contacts=np.array([1, 2, 0]))
    assert two.n_slots == 2
    second = two.contact(1)
    assert second.n_slots == 1
    assert second.detected.tolist() == [False, True, False]
    assert second.point_link[1].tolist() == [9.0, 10.0, 11.0]
    assert second.ambiguous.tolist() == [False, True, False]
    assert two.link_names(0) == ["a", "a", ""] and two.link_names(1) == ["", "b", ""]
    one = two.contact(0)
    assert one.contact(0) is one
    with pytest.raises(InvalidParameter, match="slot"):
        one.contact(1)
