"""The localizer's compiled kernels (observers/contact/kernel.py) against independent answers:
scipy's nnls and SLSQP on the same cone, Pinocchio frame Jacobians at a point between two
surface samples, brute-force geometry."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize, nnls

from forceobs.errors import InvalidParameter
from forceobs.observers.contact.core import cone_generators
from forceobs.observers.contact.kernel import (
    greedy_representatives,
    points_near_line,
    wrench_misfits,
)
from forceobs.observers.contact.localize import ContactLocalizer, cone_lsq

Q0 = np.array([0.3, 0.5, 0.2, -1.0, 0.3, 0.6, 0.0])


def test_a_jacobian_of_rank_one_gets_the_optimal_cost_with_the_least_force(rng):
    """A point moved by one joint: the torque sees one direction of the force, every edge of
    the cone reaches the same cost, and the force reported is the least edge push reaching
    it: within the cone's aperture (``sqrt(1 + mu^2)``) of the least force of the whole cone,
    a bounded push, not one blown up along what the joint cannot feel."""
    for _ in range(20):
        e = rng.normal(size=3)
        a = rng.normal(size=2)                                  # J_p^T = a e^T, (2, 3)
        A = np.outer(a, e)
        r = rng.normal(size=2) * 5
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        D = cone_generators(n[None], 0.5, 8)
        f, cost = cone_lsq((A.T @ A)[None], (A.T @ r)[None], float(r @ r), D)
        lam, res = nnls(A @ D[0].T, r)
        assert cost[0] == pytest.approx(res ** 2, rel=1e-9, abs=1e-9)
        # the least force over the cone with the optimal torque, by SLSQP on the multipliers
        tq = float(e @ (D[0].T @ lam))
        E = D[0].T

        def norm2(x: np.ndarray, E: np.ndarray = E) -> float:
            return float(np.sum((E @ x) ** 2))

        def torque(x: np.ndarray, E: np.ndarray = E, e: np.ndarray = e, tq: float = tq) -> float:
            return float(e @ (E @ x)) - tq

        sol = minimize(norm2, lam, method="SLSQP", bounds=[(0, None)] * 8,
                       constraints=[{"type": "eq", "fun": torque}],
                       options={"ftol": 1e-14, "maxiter": 500})
        least = float(np.linalg.norm(D[0].T @ sol.x))
        assert least - 1e-9 <= np.linalg.norm(f[0]) <= least * math.sqrt(1 + 0.5 ** 2) + 1e-9
        assert float(e @ f[0]) == pytest.approx(tq, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("shift", [0.0, 0.0015, 0.0025])
def test_a_push_between_two_samples_is_found_within_a_tenth_of_a_millimetre(ulna7, shift):
    """The slide along the surface: a push at a point ``shift`` from a surface sample, its
    torques from a Pinocchio frame placed at that point; the sample's score reports the point
    to 0.1 mm (the cell is 3 mm), the force to 1 % and a misfit that is rounding."""
    loc = ContactLocalizer(ulna7, noise_std=0.01)
    S = loc.surface
    li = S.names.index("link6")
    i = int(np.flatnonzero(S.link == li)[40])
    jid = int(S.joints[li])
    d, n = S.points[i], S.normals[i]
    t = np.cross(n, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    model = ulna7.model.copy()
    fid = model.addFrame(pin.Frame("push", jid, pin.SE3(np.eye(3), d + shift * t),
                                   pin.FrameType.OP_FRAME))
    data = model.createData()
    pin.computeJointJacobians(model, data, Q0)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    f_true = data.oMi[jid].rotation @ (-20.0 * n + 4.0 * np.cross(n, t))
    r = J.T @ f_true
    F, C, P = loc.fit(Q0, r, 0.01, np.array([i]))
    assert np.linalg.norm(P[0] - data.oMf[fid].translation) < 1e-4
    assert np.linalg.norm(F[0] - f_true) < 0.01 * np.linalg.norm(f_true)
    assert C[0] < 1e-5 * float((r / 0.01) @ (r / 0.01))


def test_points_near_a_line_and_their_representatives_equal_brute_force(rng):
    pts = rng.uniform(-0.1, 0.1, size=(500, 3))
    nrm = rng.normal(size=(500, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    link = rng.integers(0, 3, 500)
    order = np.argsort(link, kind="stable")
    start = np.searchsorted(link[order], np.arange(4))
    pl = rng.uniform(-0.05, 0.05, size=(3, 3))
    ul = rng.normal(size=(3, 3))
    ul /= np.linalg.norm(ul, axis=1, keepdims=True)
    links = np.array([2, 0])
    got, along = points_near_line(pts, nrm, start, order, links, pl, ul, 0.03, 0.02, 0.5)
    want = []
    for li in links:
        for i in np.flatnonzero(link == li):
            rel = pts[i] - pl[li]
            s = rel @ ul[li]
            if (np.linalg.norm(rel - s * ul[li]) < 0.03 and abs(s) > 0.02
                    and -nrm[i] @ ul[li] >= 0.5):
                want.append((i, s))
    assert len(want) > 3
    assert got.tolist() == [i for i, _ in want]
    np.testing.assert_allclose(along, [s for _, s in want], atol=1e-15)
    X = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.03, 0, 0], [0.0, 0.025, 0], [0.031, 0, 0]])
    assert greedy_representatives(X, 0.02).tolist() == [0, 2, 3]


def test_the_onset_is_spread_and_its_option_checked(ulna7):
    """With the grid scored in parts the filter still starts on the pushed link (a push on
    link6 at the first detected sample), and a bad part size is refused by name."""
    with pytest.raises(InvalidParameter, match="onset_chunk"):
        ContactLocalizer(ulna7, onset_chunk=0)
    loc = ContactLocalizer(ulna7, noise_std=0.01, n_init=1000, onset_chunk=100)
    S = loc.surface
    li = S.names.index("link6")
    i = int(np.flatnonzero(S.link == li)[40])
    jid = int(S.joints[li])
    model = ulna7.model.copy()
    fid = model.addFrame(pin.Frame("push", jid, pin.SE3(np.eye(3), S.points[i]),
                                   pin.FrameType.OP_FRAME))
    data = model.createData()
    pin.computeJointJacobians(model, data, Q0)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    r = J.T @ (data.oMi[jid].rotation @ (-25.0 * S.normals[i]))
    n_parts = math.ceil(1000 / 100)
    for k in range(n_parts + 2):
        est = loc.step(Q0, r, detected=True, h=1e-3)
        assert est.detected
        if k == n_parts:            # the whole grid seen
            assert est.link_name == "link6"
            assert np.linalg.norm(est.point_world - data.oMf[fid].translation) < 0.01


def test_the_isolation_misfit_equals_numpy_least_squares(rng):
    """The wrench misfit of a link hypothesis against ``numpy.linalg.lstsq`` on the same
    bound-weighted system, for full-rank links and links moved by 1-3 joints (zero columns
    beyond them: rank 1-3 wrenches), and a residual a wrench explains exactly (misfit 0)."""
    n, nv = 60, 7
    J = rng.normal(size=(n, 6, nv))
    for s in range(0, n, 4):
        J[s, :, 1 + s % 3:] = 0.0                    # a link moved by the first joints only
    r = rng.normal(size=(n, nv))
    B = rng.uniform(0.05, 2.0, size=(n, nv))
    got = wrench_misfits(J, r, B, 1e-10)
    for s in range(n):
        A = J[s].T / B[s][:, None]
        b = r[s] / B[s]
        w = np.linalg.lstsq(A, b, rcond=1e-10)[0]
        assert got[s] == pytest.approx(np.abs(b - A @ w).max(), rel=1e-9, abs=1e-12)
    w_true = rng.normal(size=6)
    exact = (J[1].T @ w_true)[None]
    assert wrench_misfits(J[1:2], exact, B[1:2], 1e-10)[0] < 1e-12


def test_a_residual_the_kernels_cannot_score_is_refused_by_name(ulna7):
    """NaN would become weights of NaN in the compiled scoring (and the particles be drawn
    from nothing): the step names the value instead."""
    loc = ContactLocalizer(ulna7, noise_std=0.01)
    r = np.full(7, 5.0)
    with pytest.raises(InvalidParameter, match="residual"):
        loc.step(Q0, np.where(np.arange(7) == 3, np.nan, r), detected=True)
    with pytest.raises(InvalidParameter, match="residual"):
        loc.step(Q0, r[:6], detected=True)
    with pytest.raises(InvalidParameter, match="sigma"):
        loc.step(Q0, r, detected=True, sigma=np.zeros(7))
    assert loc.step(Q0, r, detected=True, sigma=np.full(7, 0.01)).detected
    with pytest.raises(InvalidParameter, match="idx"):
        loc.fit(Q0, r, 0.01, np.array([0, len(loc.surface)]))
    with pytest.raises(InvalidParameter, match="idx"):
        loc.fit(Q0, r, 0.01, np.array([-1]))
    with pytest.raises(InvalidParameter, match="residual"):
        loc.fit(Q0, np.full(7, np.inf), 0.01)


def test_cone_lsq_refuses_arrays_that_do_not_match_by_name():
    D = cone_generators(np.array([[0.0, 0.0, 1.0]] * 4), 0.5, 6)
    with pytest.raises(InvalidParameter, match=r"^H="):
        cone_lsq(np.zeros((3, 3, 3)), np.zeros((4, 3)), 0.0, D)
    with pytest.raises(InvalidParameter, match=r"^b="):
        cone_lsq(np.zeros((4, 3, 3)), np.zeros((5, 3)), 0.0, D)
    with pytest.raises(InvalidParameter, match=r"^D="):
        cone_lsq(np.zeros((4, 3, 3)), np.zeros((4, 3)), 0.0, D[:, :2])
