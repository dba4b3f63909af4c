"""The one IK solver: a planar two-link arm against its closed-form solution, and joint limits
as constraints of the iteration (not a check afterwards)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.errors import ConvergenceError
from forceobs.model.kinematics import dls_step, solve_ik, solve_pose
from forceobs.model.urdf import UrdfBuilder

L1, L2 = 0.5, 0.4


@pytest.fixture(scope="module")
def planar(tmp_path_factory) -> forceobs.Robot:
    """Two revolute joints about y, links along z; elbow limited to [0.1, 1.0] rad."""
    b = UrdfBuilder("planar")
    b.link("base")
    rod = pin.Inertia.FromCylinder(1.0, 0.02, L1)
    b.joint("shoulder", "revolute", "base", "upper", axis=(0, 1, 0), limit=(-3, 3, 10, 1))
    b.link("upper", rod)
    b.joint("elbow", "revolute", "upper", "fore", xyz=(0, 0, L1), axis=(0, 1, 0),
            limit=(0.1, 1.0, 10, 1))
    b.link("fore", rod)
    b.frame("tip", "fore", (0, 0, L2))
    path = b.write(tmp_path_factory.mktemp("planar") / "planar.urdf")
    return forceobs.load_robot(path)


def _closed_form(x: float, z: float, elbow_up: bool = False) -> np.ndarray:
    """Shoulder and elbow angles of the planar arm (rotation about y takes z towards x)."""
    c2 = (x * x + z * z - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = np.arccos(np.clip(c2, -1, 1)) * (-1 if elbow_up else 1)
    q1 = np.arctan2(x, z) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    return np.array([q1, q2])


def _tip(q1: float, q2: float) -> np.ndarray:
    """Forward kinematics by hand: a rotation q about y turns z into (sin q, 0, cos q)."""
    return np.array([L1 * np.sin(q1) + L2 * np.sin(q1 + q2), 0.0,
                     L1 * np.cos(q1) + L2 * np.cos(q1 + q2)])


def test_planar_targets_match_the_closed_form(planar):
    tip = planar.frame_id("tip")
    targets = np.array([_tip(0.3, 0.5), _tip(0.2, 0.8), _tip(-0.4, 0.95)])
    Q = solve_ik(planar, tip, targets, None, np.array([0.0, 0.5]))
    for q, (x, _, z) in zip(Q, targets, strict=True):
        assert np.allclose(q, _closed_form(x, z), atol=1e-7)


def test_a_target_only_reachable_past_a_limit_is_an_error_naming_the_joint(planar):
    tip = planar.frame_id("tip")
    q_far = np.array([0.2, 1.5])                       # elbow 1.5 rad: above its 1.0 limit
    data = planar.model.createData()
    pin.framesForwardKinematics(planar.model, data, q_far)
    target = data.oMf[tip].translation.copy()
    with pytest.raises(ConvergenceError, match="elbow"):
        solve_ik(planar, tip, target[None], None, np.array([0.0, 0.5]))
    # without the constraint the iteration walks straight past the limit
    q = solve_ik(planar, tip, target[None], None, np.array([0.0, 0.5]), respect_limits=False)[0]
    assert q[1] > 1.0


def test_iterates_never_leave_the_limits(planar):
    tip = planar.frame_id("tip")
    # reachable with the elbow at 0.9 rad, started from the elbow's lower limit
    q_true = np.array([-0.4, 0.9])
    data = planar.model.createData()
    pin.framesForwardKinematics(planar.model, data, q_true)
    q = solve_ik(planar, tip, data.oMf[tip].translation[None], None, np.array([1.0, 0.1]))[0]
    assert np.allclose(q, q_true, atol=1e-7)


def test_full_pose_on_ulna7(ulna7):
    tool = ulna7.frame_id("tool")
    q_true = np.array([0.3, 0.6, -0.2, 1.1, 0.4, -0.5, 0.2])
    target = ulna7.dynamics.frame_placement(q_true, tool)
    q = solve_pose(ulna7, tool, target, q_true + 0.05, max_iter=50)
    reached = ulna7.dynamics.frame_placement(q, tool)
    assert np.linalg.norm(pin.log6(reached.actInv(target)).vector) < 1e-9


def test_dls_step_is_the_damped_pseudo_inverse():
    J = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 1.0]])
    e = np.array([0.3, -0.1])
    lam = 0.1
    expect = np.linalg.solve(J.T @ J + lam**2 * np.eye(3), J.T @ e)   # the normal equations
    assert np.allclose(dls_step(J, e, lam), expect)
