"""Two simultaneous contacts (observers/contact/multi.py): the pair least squares against NNLS,
two pushes on the Panda found against the simulation's truth, one push never reported as two,
options and the CLI's second-contact columns."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from forceobs.cli import main
from forceobs.errors import InvalidParameter
from forceobs.observers.contact import localize_two
from forceobs.observers.contact.localize import cone_generators, localize
from forceobs.observers.contact.multi import pair_lsq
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
    interior = 0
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
        if p % 2:
            interior += 1
            assert c[0] == pytest.approx(0.0, abs=1e-9)
        # the forces lie in their cones: angle to the inward normal at most atan(mu)
        for f, n in ((f1[0], n1[p]), (f2[0], n2[p])):
            if np.linalg.norm(f) > 1e-9:
                assert -f @ n / np.linalg.norm(f) >= np.cos(np.arctan(0.5)) - 1e-6
    assert interior == P // 2


# ---------------------------------------------------------------------- against the truth
@pytest.fixture(scope="module")
def two_pushes(panda):
    log = simulate_pushes(panda, [HAND, LINK5], q0=Q0, duration=0.95, noise="encoder",
                          seed=3, **MOTION)
    return log, localize_two(panda, log, detection="constant", threshold=1.0, seed=1)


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


def test_a_single_push_is_not_reported_as_two(panda):
    push = Push("panda_hand", HAND.point, HAND.force, start=0.1, duration=0.6, rise=0.05)
    log = simulate_pushes(panda, [push], q0=Q0, duration=0.8, noise="encoder", seed=4,
                          **MOTION)
    res = localize_two(panda, log, detection="constant", threshold=1.0, seed=1)
    truth = push_truth(panda, log)
    hold = (log.t > 0.2) & (log.t < 0.6)
    assert (res.n_contacts <= 1).all() and (res.n_contacts[hold] == 1).all()
    assert (res.link[:, 1] == -1).all()
    assert set(np.array(res.link_names(0))[hold]) == {"panda_hand"}
    err = np.linalg.norm(res.point_world[hold, 0] - truth.point[hold, 0], axis=1)
    assert np.median(err) < 0.01
    assert np.nanmax(res.single_misfit) < 1
    # the push's event, one contact throughout, is answered as the single-contact localizer
    # answers it
    one = localize(panda, log, detection="constant", threshold=1.0, seed=1,
                   force_smoothing=0.0)
    ev = hold
    np.testing.assert_array_equal(res.link[ev, 0], one.link[ev])
    np.testing.assert_array_equal(res.ambiguous[ev, 0], one.ambiguous[ev])
    np.testing.assert_allclose(res.point_world[ev, 0], one.point_world[ev], atol=1e-12)


def test_options_are_checked(panda, two_pushes):
    log, res = two_pushes
    with pytest.raises(InvalidParameter, match="detection"):
        localize_two(panda, log, detection="often")
    with pytest.raises(InvalidParameter, match="alpha"):
        localize_two(panda, log, alpha=1.5)
    with pytest.raises(InvalidParameter, match="window"):
        localize_two(panda, log, window=0.0)
    with pytest.raises(InvalidParameter, match="noise_std"):
        localize_two(panda, log, noise_std=[0.1, 0.2])
    with pytest.raises(InvalidParameter, match="slot"):
        res.contact(2)


def test_cli_writes_the_second_contact(panda, two_pushes, tmp_path, capsys):
    log, _ = two_pushes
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
    assert not (tmp_path / "bad.npz").exists()
    assert main(["localize", str(path), "--robot", "panda", "--contacts", "2",
                 "--record-particles", "--out", str(tmp_path / "bad.npz")]) == 2
    assert "--record-particles" in capsys.readouterr().err
    assert not (tmp_path / "bad.npz").exists()
