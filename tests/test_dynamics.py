"""Dynamics core: Coriolis identities by finite differences, batched = single-sample, frames."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import forceobs
from forceobs.model.dynamics import SampleTerms
from forceobs.model.spatial import (
    change_reference,
    reference_frame,
    shift_wrench,
    transform_wrench,
)


def _kinetic_energy_gradient(robot, q, v, eps):
    """``d/dq (v^T M(q) v / 2)`` by central differences of CRBA (it is ``C^T v``)."""
    dyn = robot.dynamics
    grad = np.zeros(robot.nv)
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = eps
        Tp = 0.5 * v @ dyn.mass_matrix(pin.integrate(robot.model, q, e)) @ v
        Tm = 0.5 * v @ dyn.mass_matrix(pin.integrate(robot.model, q, -e)) @ v
        grad[i] = (Tp - Tm) / (2 * eps)
    return grad


def _random_state(robot, rng):
    q = pin.randomConfiguration(robot.model, -np.ones(robot.nq) * 1.5, np.ones(robot.nq) * 1.5) \
        if robot.nq == robot.nv else pin.randomConfiguration(robot.model)
    return q, rng.normal(size=robot.nv)


@pytest.mark.parametrize("name", ["ulna7", "panda", "ur5", "kinova"])
def test_coriolis_identities_by_finite_differences(name, rng):
    """C + C^T = dM/dt and C^T v = dM/dt v - C v, with dM/dt from central differences of CRBA."""
    robot = forceobs.load_robot(name)
    dyn = robot.dynamics
    for _ in range(3):
        q, v = _random_state(robot, rng)
        eps = 1e-6
        Mp = dyn.mass_matrix(pin.integrate(robot.model, q, eps * v))
        Mm = dyn.mass_matrix(pin.integrate(robot.model, q, -eps * v))
        Mdot = (Mp - Mm) / (2 * eps)
        C = dyn.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(Mdot).max())
        assert np.abs(C + C.T - Mdot).max() < 1e-6 * scale
        ctv = dyn.coriolis_transpose_v(q, v)
        assert np.allclose(ctv, Mdot @ v - C @ v, atol=1e-6 * scale)
        # kinetic-energy gradient: C^T v = d/dq (v^T M v / 2)
        grad = _kinetic_energy_gradient(robot, q, v, eps)
        assert np.allclose(ctv, grad, atol=1e-6 * scale)


@pytest.mark.parametrize("name", ["ulna7", "kinova"])
def test_sample_terms_are_the_momentum_and_the_kinetic_energy_gradient(name, rng):
    """The streaming observer's terms (SampleTerms): p = M v from CRBA, and
    C^T v - g with C^T v = d/dq (v^T M v / 2) by central differences of CRBA."""
    robot = forceobs.load_robot(name)
    dyn = robot.dynamics
    terms = SampleTerms(robot.model)
    for _ in range(3):
        q, v = _random_state(robot, rng)
        p, w = terms(q, v)
        assert np.allclose(p, dyn.mass_matrix(q) @ v, rtol=0, atol=1e-12 * np.abs(p).max())
        eps = 1e-6
        grad = _kinetic_energy_gradient(robot, q, v, eps)
        scale = max(1.0, np.abs(grad).max())
        assert np.allclose(w + dyn.gravity(q), grad, rtol=0, atol=1e-6 * scale)
        p2, w2 = dyn.momentum_terms(q, v)
        assert np.array_equal(p2, p) and np.array_equal(w2, w)


def test_batched_terms_equal_single_sample(ulna7, rng):
    dyn = ulna7.dynamics
    Q = np.array([_random_state(ulna7, rng)[0] for _ in range(20)])
    V = rng.normal(size=(20, ulna7.nv))
    A = rng.normal(size=(20, ulna7.nv))
    p = dyn.momentum_batch(Q, V)
    g = dyn.gravity_batch(Q)
    ctv = dyn.coriolis_transpose_v_batch(Q, V)
    tau = dyn.rnea_batch(Q, V, A)
    J = dyn.frame_jacobian_batch(Q, "tool", "world")
    pos, rot = dyn.frame_placement_batch(Q, "tool")
    for i in range(20):
        assert np.allclose(p[i], dyn.mass_matrix(Q[i]) @ V[i], atol=1e-12)
        assert np.allclose(g[i], dyn.gravity(Q[i]), atol=1e-12)
        # the batch's directional derivative: measured 1.2e-10 (every kernel): 10x margin
        assert np.allclose(ctv[i], dyn.coriolis_transpose_v(Q[i], V[i]), rtol=0, atol=2e-9)
        assert np.allclose(tau[i], dyn.mass_matrix(Q[i]) @ A[i]
                           + dyn.nonlinear_effects(Q[i], V[i]), atol=1e-10)
        assert np.allclose(J[i], dyn.frame_jacobian(Q[i], "tool", "world"))
        M = dyn.frame_placement(Q[i], "tool")
        assert np.allclose(pos[i], M.translation) and np.allclose(rot[i], M.rotation)


def test_gravity_is_the_potential_energy_gradient(pendulum):
    """g(q) is the gradient of the potential energy (by central differences)."""
    dyn = pendulum.dynamics
    m = pendulum.model
    q = np.array([np.pi / 2, 0.3])
    # potential energy finite difference is the gravity torque
    eps = 1e-6
    U = lambda x: pin.computePotentialEnergy(m, m.createData(), x)  # noqa: E731
    expected = [(U(q + eps * e) - U(q - eps * e)) / (2 * eps) for e in np.eye(2)]
    assert np.allclose(dyn.gravity(q), expected, atol=1e-6)


def test_frame_velocity_and_acceleration_by_finite_differences(ulna7, rng):
    dyn = ulna7.dynamics
    q, v = _random_state(ulna7, rng)
    a = rng.normal(size=ulna7.nv)
    h = 1e-6
    x = lambda qq: dyn.frame_placement(qq, "tool").translation  # noqa: E731
    vel = dyn.frame_velocity(q, v, "tool")
    ahead, behind = pin.integrate(ulna7.model, q, h * v), pin.integrate(ulna7.model, q, -h * v)
    fd = (x(ahead) - x(behind)) / (2 * h)
    assert np.allclose(vel[:3], fd, atol=1e-6)
    acc = dyn.frame_acceleration(q, v, a, "tool")
    lin_vel = lambda qq, vv: dyn.frame_velocity(qq, vv, "tool")[:3]  # noqa: E731
    fd_acc = (lin_vel(pin.integrate(ulna7.model, q, h * v), v + h * a)
              - lin_vel(pin.integrate(ulna7.model, q, -h * v), v - h * a)) / (2 * h)
    assert np.allclose(acc[:3], fd_acc, atol=1e-5)


def test_wrench_algebra_by_hand():
    f = np.array([1.0, 2.0, 3.0])
    w = np.r_[f, 0.0, 0.0, 0.0]
    r = np.array([0.5, 0.0, 0.0])
    # the same force about a point 0.5 m along +x: m = -r x f
    assert np.allclose(shift_wrench(w, r)[3:], -np.cross(r, f))
    R = pin.rpy.rpyToMatrix(0.3, -0.2, 0.9)
    p = np.array([0.1, 0.2, 0.3])
    aMb = pin.SE3(R, p)
    assert np.allclose(transform_wrench(w, aMb), transform_wrench(w, (R, p)))
    series = (np.tile(R, (4, 1, 1)), np.tile(p, (4, 1)))
    assert np.allclose(transform_wrench(np.tile(w, (4, 1)), series),
                       aMb.act(pin.Force(w)).vector)
    local = change_reference(w, R, p, "local_world_aligned", "local")
    assert np.allclose(local[:3], R.T @ f)
    world = change_reference(w, R, p, "local_world_aligned", "world")
    assert np.allclose(world[3:], np.cross(p, f))
    back = change_reference(world, R, p, "world", "local")
    assert np.allclose(back, local)


def test_line_of_action_by_hand():
    """A 4 N force along y through (0.2, 0, 0.1), plus 0.3 N m about its own line."""
    from forceobs.model.spatial import line_of_action

    f = np.array([0.0, 4.0, 0.0])
    r = np.array([0.2, 0.0, 0.1])
    w = np.r_[f, np.cross(r, f) + 0.3 * f / 4.0]
    point, direction, pitch = line_of_action(w)
    assert np.allclose(point, r) and np.allclose(direction, [0, 1, 0])
    assert pitch == pytest.approx(0.3 / 4.0)
    with pytest.raises(forceobs.InvalidParameter, match="min_force"):
        line_of_action(np.r_[0.0, 0.0, 0.1, 1.0, 0.0, 0.0])


@pytest.mark.parametrize("name", ["ulna7", "panda", "kinova"])
def test_batched_coriolis_transpose_v_against_the_coriolis_matrix(name, rng):
    """The O(n) batched C^T v (no Coriolis matrix) equals computeCoriolisMatrix(q, v)^T v.

    Independent truth: Pinocchio's Coriolis matrix times v, a sample at a time. kinova has
    continuous joints (nq != nv): the directional derivative then goes through pin.integrate.
    """
    robot = forceobs.load_robot(name)
    m, d = robot.model, robot.model.createData()
    Q = np.array([_random_state(robot, rng)[0] for _ in range(50)])
    V = 2.0 * rng.normal(size=(50, robot.nv))
    V[0] = 0.0                                    # standstill: exactly zero
    V[1] = 1e-9 * V[1]                            # creeping: scaled step, no 0/0
    ctv = robot.dynamics.coriolis_transpose_v_batch(Q, V)
    p, w = robot.dynamics.momentum_terms_batch(Q, V)
    for i in range(50):
        ref = pin.computeCoriolisMatrix(m, d, Q[i], V[i]).T @ V[i]
        g = pin.computeGeneralizedGravity(m, d, Q[i])
        scale = np.abs(pin.crba(m, d, Q[i])).max() * max(np.abs(V[i]).max() ** 2, 1e-300)
        # plus rounding of the gravity the batched terms carry along (w = C^T v - g)
        tol = 1e-8 * scale + 1e-12 * np.abs(g).max()
        assert np.abs(ctv[i] - ref).max() <= tol
        assert np.abs(w[i] - (ref - g)).max() <= tol
        # p from the two displaced passes: error e^2 of the derivatives along v (the displaced
        # gravity's e^2 dg/dq v included), ~1e-10 of |M| |v|
        Mv = dyn_M(robot, Q[i]) @ V[i]
        # (+ the displaced gravity's e^2 dg/dq v, e <= 3e-6 s: what matters at creeping v)
        vmax = np.abs(V[i]).max()
        tol_p = 1e-9 * np.abs(Mv).max() + 1e-10 * vmax * np.abs(g).max() + 1e-300
        assert np.abs(p[i] - Mv).max() <= tol_p
    assert np.abs(ctv[0]).max() <= 1e-12 * np.abs(robot.dynamics.gravity(Q[0])).max()


def dyn_M(robot, q):
    return robot.dynamics.mass_matrix(q)


def test_batched_dynamics_follow_an_in_place_inertia_change(rng):
    """After model.inertias[k] is changed in place, batched == single sample (no stale pool)."""
    robot = forceobs.load_robot("ulna7")
    dyn = robot.dynamics
    Q = np.array([_random_state(robot, rng)[0] for _ in range(5)])
    V = rng.normal(size=(5, robot.nv))
    before = dyn.gravity_batch(Q)                 # builds the pools
    inertia = robot.model.inertias[4]
    robot.model.inertias[4] = pin.Inertia(inertia.mass + 2.0, inertia.lever + 0.05,
                                          inertia.inertia * 1.5)
    after = dyn.gravity_batch(Q)
    p = dyn.momentum_batch(Q, V)
    pt, w = dyn.momentum_terms_batch(Q, V)
    for i in range(5):
        assert np.allclose(after[i], dyn.gravity(Q[i]), rtol=0, atol=1e-10)
        assert np.allclose(p[i], dyn.mass_matrix(Q[i]) @ V[i], rtol=0, atol=1e-10)
        ref = dyn.coriolis_transpose_v(Q[i], V[i]) - dyn.gravity(Q[i])
        assert np.allclose(w[i], ref, rtol=0, atol=1e-7)
        assert np.allclose(pt[i], p[i], rtol=0, atol=1e-8)
    assert np.abs(after - before).max() > 0.1     # the change is visible, not a no-op
    robot.model.armature[2] += 0.5                # armature too
    p2 = dyn.momentum_batch(Q, V)
    assert np.allclose(p2[:, 2] - p[:, 2], 0.5 * V[:, 2], rtol=0, atol=1e-10)


def test_one_joint_robot_jacobians_by_hand(tmp_path):
    """A single revolute joint about y with a tip at L on z: J = [L cos q, 0, -L sin q, 0, 1, 0]
    (eigenpy hands a 6x1 matrix over as a vector; every path must still give (6, 1))."""

    from forceobs.model.urdf import UrdfBuilder

    L = 0.7
    b = UrdfBuilder("one")
    b.link("base")
    b.joint("j", "revolute", "base", "rod", axis=(0, 1, 0), limit=(-3, 3, 10, 1))
    b.link("rod", pin.Inertia.FromCylinder(1.0, 0.02, L))
    b.frame("tip", "rod", (0, 0, L))
    robot = forceobs.load_robot(b.write(tmp_path / "one.urdf"))
    Q = np.array([[0.0], [0.4], [-1.1]])
    expect = np.array([[L * np.cos(q), 0, -L * np.sin(q), 0, 1, 0] for (q,) in Q])[:, :, None]
    np.testing.assert_allclose(robot.dynamics.frame_jacobian_batch(Q, "tip"), expect, atol=1e-12)
    np.testing.assert_allclose(robot.dynamics.frame_jacobian(Q[1], "tip"), expect[1], atol=1e-12)
    np.testing.assert_allclose(robot.dynamics.at(Q[2]).jacobian("tip", "local_world_aligned"),
                               expect[2], atol=1e-12)


def _odd_chain(tmp_path):
    """Every joint kind the vectorized chain handles, on two branches: revolute about a tilted
    and a negative axis, continuous (nq = 2) about a tilted axis, prismatic about a tilted axis,
    a frame axis with a rotated placement."""
    from forceobs.model.urdf import UrdfBuilder

    lim = (-2.5, 2.5, 10, 1)
    b = UrdfBuilder("odd")
    b.link("base")
    body = pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.3)
    b.joint("a", "revolute", "base", "l1", xyz=(0.1, 0, 0.2), axis=(0.6, 0, 0.8), limit=lim)
    b.link("l1", body)
    b.joint("b", "continuous", "l1", "l2", xyz=(0, 0.2, 0.1), rpy=(0.3, -0.2, 0.5),
            axis=(0, 0.8, -0.6))
    b.link("l2", body)
    b.joint("c", "prismatic", "l2", "l3", xyz=(0.2, 0, 0), axis=(0.48, 0.6, 0.64), limit=lim)
    b.link("l3", body)
    b.joint("d", "revolute", "l3", "l4", xyz=(0, 0, 0.3), rpy=(0.7, 0.1, -0.4), axis=(0, 0, -1),
            limit=lim)
    b.link("l4", body)
    b.frame("tip", "l4", (0.05, -0.02, 0.15), (0.2, 0.3, 0.4))
    b.joint("e", "revolute", "l1", "side", xyz=(0, -0.2, 0), axis=(1, 0, 0), limit=lim)
    b.link("side", body)
    b.frame("side_tip", "side", (0, 0, 0.2))
    return forceobs.load_robot(b.write(tmp_path / "odd.urdf"), tool_frame="tip")


@pytest.mark.parametrize("name", ["panda", "kinova", "stewart6", "odd"])
def test_vectorized_frame_kinematics_equal_pinocchio(name, tmp_path, rng):
    """frame_jacobian_batch and frame_placement_batch (numpy over the samples, model/chain.py)
    against Pinocchio's computeFrameJacobian and framesForwardKinematics a sample at a time, in
    the three reference frames, for the tool and for frames on other branches."""
    from forceobs.model.chain import chain_of

    robot = _odd_chain(tmp_path) if name == "odd" else forceobs.load_robot(name)
    m, d = robot.model, robot.model.createData()
    Q = np.array([_random_state(robot, rng)[0] for _ in range(3000)])   # two blocks and a bit
    frames = [robot.frame_id()] + [k for k in range(1, m.nframes)
                                   if m.frames[k].type == pin.FrameType.BODY][::3]
    kinds = {j.shortname() for j in m.joints[1:]}
    if name == "odd":
        assert {"JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned",
                "JointModelPrismaticUnaligned"} <= kinds
        frames.append(robot.frame_id("side_tip"))
    for fid in frames:
        assert chain_of(m, m.frames[fid].parentJoint) is not None     # the vectorized path
        pos, rot = robot.dynamics.frame_placement_batch(Q, fid)
        for ref in ("world", "local", "local_world_aligned"):
            J = robot.dynamics.frame_jacobian_batch(Q, fid, ref)
            for i in range(0, len(Q), 97):
                expect = pin.computeFrameJacobian(m, d, Q[i], fid, reference_frame(ref))
                np.testing.assert_allclose(J[i], expect.reshape(6, -1), rtol=0, atol=1e-12)
        for i in range(0, len(Q), 97):
            pin.framesForwardKinematics(m, d, Q[i])
            np.testing.assert_allclose(pos[i], d.oMf[fid].translation, rtol=0, atol=1e-12)
            np.testing.assert_allclose(rot[i], d.oMf[fid].rotation, rtol=0, atol=1e-12)


def test_joints_the_vectorized_chain_does_not_handle_fall_back(tmp_path):
    """A free-flying base: chain_of says no, and frame_jacobian_batch / frame_placement_batch
    on a long series (the vectorized length) still equal Pinocchio a sample at a time."""
    from forceobs.model.chain import chain_of
    from forceobs.model.urdf import UrdfBuilder

    b = UrdfBuilder("floating")
    b.link("base")
    body = pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.3)
    b.joint("free", "floating", "base", "l1")
    b.link("l1", body)
    b.joint("a", "revolute", "l1", "l2", xyz=(0, 0, 0.3), axis=(0, 1, 0), limit=(-2, 2, 10, 1))
    b.link("l2", body)
    b.frame("tip", "l2", (0, 0, 0.2))
    robot = forceobs.load_robot(b.write(tmp_path / "floating.urdf"), tool_frame="tip")
    m, d = robot.model, robot.model.createData()
    fid = robot.frame_id()
    assert chain_of(m, m.frames[fid].parentJoint) is None
    assert chain_of(m, 0) == []
    lo, hi = np.full(m.nq, -1.0), np.full(m.nq, 1.0)
    Q = np.array([pin.randomConfiguration(m, lo, hi) for _ in range(300)])
    J = robot.dynamics.frame_jacobian_batch(Q, fid, "world")
    pos, rot = robot.dynamics.frame_placement_batch(Q, fid)
    for i in range(0, 300, 37):
        np.testing.assert_allclose(J[i], pin.computeFrameJacobian(m, d, Q[i], fid, pin.WORLD),
                                   rtol=0, atol=1e-12)
        pin.framesForwardKinematics(m, d, Q[i])
        np.testing.assert_allclose(pos[i], d.oMf[fid].translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rot[i], d.oMf[fid].rotation, rtol=0, atol=1e-12)
