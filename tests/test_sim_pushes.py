"""Pushes anywhere on a link (sim/pushes.py): the plant feels J_p^T f, the log carries the truth."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import FrameNotFound, InvalidParameter
from forceobs.observers import estimate_residual
from forceobs.sim.pushes import Push, push_truth, simulate_pushes

Q0 = np.array([0.3, 0.5, 0.2, -1.0, 0.3, 0.6, 0.0])


def point_jacobian_fd(robot, q, link, point, eps=1e-7):
    """World position Jacobian (3, nv) of a link-fixed point by central differences."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(link, pin.FrameType.BODY)

    def pos(qq):
        pin.framesForwardKinematics(model, data, qq)
        return data.oMf[fid].act(point)

    J = np.zeros((3, robot.nv))
    for j in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[j] = eps
        J[:, j] = (pos(q + dq) - pos(q - dq)) / (2 * eps)
    return J


def test_logged_tau_ext_is_the_point_jacobian_times_the_force(ulna7):
    point = np.array([0.03, -0.02, 0.15])
    push = Push("link5", point, [-20.0, 5.0, 3.0], start=0.05, duration=0.2, rise=0.02)
    log = simulate_pushes(ulna7, [push], q0=Q0, duration=0.3, amplitude=0.2, frequency=0.5,
                          friction=None)
    truth = push_truth(ulna7, log)
    k = 150                                                  # in the hold part
    J = point_jacobian_fd(ulna7, log.q[k], "link5", point)
    fid = ulna7.model.getFrameId("link5", pin.FrameType.BODY)
    R = ulna7.dynamics.frame_placement(log.q[k], fid).rotation
    f_world = R @ push.force                                 # the force is fixed in the link
    np.testing.assert_allclose(truth.force[k, 0], f_world, atol=1e-12)
    np.testing.assert_allclose(log.tau_ext[k], J.T @ f_world, atol=1e-6)
    # joints after the link's joint feel nothing
    assert np.all(log.tau_ext[:, 5:] == 0.0)


def test_the_plant_feels_the_push(ulna7):
    """The observer only reads q, v, tau: its residual matching J^T f shows the plant applied it."""
    push = Push("link6", [0.0, 0.035, 0.03], [0.0, -25.0, 0.0], start=0.1, duration=0.4,
                rise=0.05)
    log = simulate_pushes(ulna7, [push], q0=Q0, duration=0.6, friction=None)   # holds the pose
    r = estimate_residual(ulna7, log, gain=1000.0, friction=None)
    hold = (log.t > 0.2) & (log.t < 0.44)
    scale = np.abs(log.tau_ext[hold]).max()
    assert scale > 1.0
    assert np.abs(r[hold] - log.tau_ext[hold]).max() < 2e-3 * scale
    assert np.abs(r[log.t < 0.09]).max() < 1e-3


def test_profile_window_and_truth_in_the_log(ulna7):
    pushes = [Push("link4", [0.042, 0.0, 0.04], [-10.0, 0, 0], start=0.05, duration=0.1,
                   rise=0.02),
              Push("link6", [0.0, 0.0, 0.06], [0, 0, -10.0], start=0.2, duration=0.05, rise=0.0,
                   frame="world")]
    log = simulate_pushes(ulna7, pushes, q0=Q0, duration=0.3, friction=None)
    assert [p["link"] for p in log.settings["pushes"]] == ["link4", "link6"]
    truth = push_truth(ulna7, log)
    t = log.t
    inside = ((t >= 0.05) & (t < 0.15)) | ((t >= 0.2) & (t < 0.25))
    np.testing.assert_array_equal(log.contact, truth.active.any(axis=1))
    edge = np.min(np.abs(t[:, None] - np.array([0.05, 0.15, 0.2, 0.25])), axis=1) < 1e-6
    assert np.array_equal(log.contact[~edge], inside[~edge])
    # smoothstep: half the force half-way up the ramp, full force on the hold, zero after
    k = np.argmin(np.abs(t - 0.06))
    assert np.linalg.norm(truth.force[k, 0]) == pytest.approx(5.0, abs=1e-9)
    k = np.argmin(np.abs(t - 0.1))
    assert np.linalg.norm(truth.force[k, 0]) == pytest.approx(10.0, abs=1e-9)
    assert not truth.active[np.argmin(np.abs(t - 0.17)), 0]
    # the world-frame push keeps its world direction while the arm holds
    k = np.argmin(np.abs(t - 0.22))
    np.testing.assert_allclose(truth.force[k, 1], [0, 0, -10.0], atol=1e-12)


def test_bad_pushes_are_named(ulna7):
    with pytest.raises(FrameNotFound, match="link55"):
        simulate_pushes(ulna7, [Push("link55", [0, 0, 0], [1, 0, 0], 0.0, 0.1)], q0=Q0,
                        duration=0.1)
    with pytest.raises(InvalidParameter, match="rise"):
        Push("link5", [0, 0, 0], [1, 0, 0], 0.0, 0.1, rise=0.08)
    with pytest.raises(InvalidParameter, match="point"):
        Push("link5", [0, 0], [1, 0, 0], 0.0, 0.1)
    with pytest.raises(InvalidParameter, match="missing keys"):
        Push.from_dict({"link": "link5"})
    with pytest.raises(InvalidParameter, match="fixed to the world"):
        simulate_pushes(ulna7, [Push("base_link", [0, 0, 0], [1, 0, 0], 0.0, 0.1)], q0=Q0,
                        duration=0.1)


def test_two_pushes_on_one_link_at_once_add_up(ulna7):
    """Overlapping pushes on the same link are supported: the plant feels the sum of both."""
    a = Push("link5", [0.03, -0.02, 0.15], [-20.0, 5.0, 3.0], start=0.05, duration=0.2)
    b = Push("link5", [0.0, 0.038, 0.1], [0.0, 0.0, -12.0], start=0.1, duration=0.2,
             frame="world")
    log = simulate_pushes(ulna7, [a, b], q0=Q0, duration=0.35, amplitude=0.2, frequency=0.5,
                          friction=None)
    k = 200                                                  # both held
    fid = ulna7.model.getFrameId("link5", pin.FrameType.BODY)
    R = ulna7.dynamics.frame_placement(log.q[k], fid).rotation
    expect = point_jacobian_fd(ulna7, log.q[k], "link5", a.point).T @ (R @ a.force) \
        + point_jacobian_fd(ulna7, log.q[k], "link5", b.point).T @ b.force
    np.testing.assert_allclose(log.tau_ext[k], expect, atol=1e-6)
    truth = push_truth(ulna7, log)
    assert truth.active[k].all() and not truth.active[260, 0] and truth.active[260, 1]
