"""KinematicsSnapshot (``robot.dynamics.at(q)``) against the per-call Dynamics methods (each
its own Pinocchio pass on other data) and against finite differences of its own placements."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import FrameNotFound, InvalidParameter
from forceobs.model.snapshot import KinematicsSnapshot

REFERENCES = ("world", "local", "local_world_aligned")


def _random_q(robot, rng):
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi)


def test_placements_and_jacobians_match_per_call(ulna7, rng):
    dyn = ulna7.dynamics
    frames = list(range(ulna7.model.nframes))
    for _ in range(3):
        q = _random_q(ulna7, rng)
        kin = dyn.at(q, jacobians=True)
        assert isinstance(kin, KinematicsSnapshot) and kin.has_jacobians
        P, R = kin.translations(frames), kin.rotations(frames)
        assert P.shape == (len(frames), 3) and R.shape == (len(frames), 3, 3)
        for fid in frames:
            ref = dyn.frame_placement(q, fid)
            np.testing.assert_allclose(kin.placement(fid).homogeneous, ref.homogeneous,
                                       atol=1e-12)
            np.testing.assert_allclose(kin.translation(fid), ref.translation, atol=1e-12)
            np.testing.assert_allclose(kin.rotation(fid), ref.rotation, atol=1e-12)
            np.testing.assert_allclose(P[fid], ref.translation, atol=1e-12)
            np.testing.assert_allclose(R[fid], ref.rotation, atol=1e-12)
        for reference in REFERENCES:
            J = kin.jacobians(frames, reference)
            assert J.shape == (len(frames), 6, ulna7.nv)
            for fid in frames:
                ref = dyn.frame_jacobian(q, fid, reference)
                np.testing.assert_allclose(kin.jacobian(fid, reference), ref, atol=1e-12)
                np.testing.assert_allclose(J[fid], ref, atol=1e-12)


def test_default_frame_is_the_tool_and_names_work(ulna7, rng):
    q = _random_q(ulna7, rng)
    kin = ulna7.dynamics.at(q)
    tool = ulna7.tool_frame
    np.testing.assert_allclose(kin.placement().homogeneous,
                               ulna7.dynamics.frame_placement(q, tool).homogeneous, atol=1e-12)
    np.testing.assert_allclose(kin.jacobian(), ulna7.dynamics.frame_jacobian(q, tool),
                               atol=1e-12)
    np.testing.assert_allclose(kin.translations([tool]), kin.translation(tool)[None])


def test_lazy_jacobians_equal_eager(ulna7, rng):
    q = _random_q(ulna7, rng)
    lazy = ulna7.dynamics.at(q)
    assert not lazy.has_jacobians
    eager = ulna7.dynamics.at(q, jacobians=True)
    tool = ulna7.tool_frame
    for reference in REFERENCES:
        np.testing.assert_allclose(lazy.jacobian(tool, reference), eager.jacobian(tool, reference),
                                   atol=1e-14)
    assert lazy.has_jacobians
    # the Jacobian pass at the same q left the placements as they were
    np.testing.assert_allclose(lazy.placement(tool).homogeneous, eager.placement(tool).homogeneous,
                               atol=1e-14)


def test_jacobian_is_the_derivative_of_the_placements(ulna7, rng):
    """Independent of Pinocchio's Jacobian: central differences of the snapshot's placements."""
    q = _random_q(ulna7, rng)
    tool = ulna7.tool_frame
    J = ulna7.dynamics.at(q).jacobian(tool, "local_world_aligned")
    eps = 1e-6
    fd = np.empty_like(J)
    for j in range(ulna7.nv):
        e = np.zeros(ulna7.nv)
        e[j] = eps
        plus, minus = ulna7.dynamics.at(q + e), ulna7.dynamics.at(q - e)
        fd[:3, j] = (plus.translation(tool) - minus.translation(tool)) / (2 * eps)
        fd[3:, j] = pin.log3(plus.rotation(tool) @ minus.rotation(tool).T) / (2 * eps)
    np.testing.assert_allclose(J, fd, atol=1e-7)


def test_relative_placement(ulna7, rng):
    q = _random_q(ulna7, rng)
    kin = ulna7.dynamics.at(q)
    a, b = 3, ulna7.frame_id(ulna7.tool_frame)
    oMa = ulna7.dynamics.frame_placement(q, a)
    oMb = ulna7.dynamics.frame_placement(q, b)
    aMb = kin.relative_placement(b, a)
    # b's origin seen from a, by hand: R_a^T (p_b - p_a)
    np.testing.assert_allclose(aMb.translation,
                               oMa.rotation.T @ (oMb.translation - oMa.translation), atol=1e-12)
    np.testing.assert_allclose(aMb.rotation, oMa.rotation.T @ oMb.rotation, atol=1e-12)


def test_update_and_independence(ulna7, rng):
    q1, q2 = _random_q(ulna7, rng), _random_q(ulna7, rng)
    tool = ulna7.tool_frame
    kin = ulna7.dynamics.at(q1, jacobians=True)
    other = ulna7.dynamics.at(q2, jacobians=True)
    M1, p1, J1 = kin.placement(tool), kin.translation(tool), kin.jacobian(tool)
    # per-call methods and another snapshot use other data: kin still reads q1
    ulna7.dynamics.frame_placement(q2, tool)
    ulna7.dynamics.frame_jacobian(q2, tool)
    np.testing.assert_allclose(kin.translation(tool), p1, atol=0)
    np.testing.assert_allclose(kin.jacobian(tool), J1, atol=0)
    assert np.abs(other.translation(tool) - p1).max() > 1e-3
    # update reuses the data; what was read before stays as it was (reads are copies)
    assert kin.update(q2) is kin
    assert not kin.has_jacobians
    np.testing.assert_allclose(kin.q, q2)
    np.testing.assert_allclose(kin.translation(tool), other.translation(tool), atol=1e-12)
    np.testing.assert_allclose(kin.jacobian(tool), other.jacobian(tool), atol=1e-12)
    np.testing.assert_allclose(M1.homogeneous,
                               ulna7.dynamics.frame_placement(q1, tool).homogeneous, atol=1e-12)
    np.testing.assert_allclose(p1, ulna7.dynamics.frame_placement(q1, tool).translation,
                               atol=1e-12)
    np.testing.assert_allclose(J1, ulna7.dynamics.frame_jacobian(q1, tool), atol=1e-12)
    kin.q[0] += 1.0                       # q is a copy
    np.testing.assert_allclose(kin.q, q2)


def test_bad_input(ulna7):
    with pytest.raises(InvalidParameter, match="give 7 finite joint positions"):
        ulna7.dynamics.at(np.zeros(6))
    q = np.zeros(7)
    q[2] = np.nan
    with pytest.raises(InvalidParameter, match=r"q=\[0.0, 0.0, nan"):
        ulna7.dynamics.at(q)
    kin = ulna7.dynamics.at(np.zeros(7))
    with pytest.raises(InvalidParameter):
        kin.update(np.full(7, np.inf))
    with pytest.raises(FrameNotFound):
        kin.placement("no_such_frame")
    with pytest.raises(FrameNotFound):
        kin.jacobians([ulna7.tool_frame, "no_such_frame"])
    with pytest.raises(InvalidParameter, match="reference"):
        kin.jacobian(None, "body")
