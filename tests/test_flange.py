"""Compliant-flange sensor (paper 002): sensor model, poses, detection, inhibition, design.

Ground truth: homogeneous transforms and rotation matrices built here by hand (Rodrigues), the
paper's own closed forms (eq. 12, 15, 25-27, 31-36), and loads applied by hand.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import FrameNotFound, InvalidParameter
from forceobs.sensors.flange import (
    CompliantSensor,
    PointSurfaceDetector,
    SurfaceOrientationKF,
    ToolGeometry,
    design_large_sensor,
    desired_offset,
    desired_pose,
    desired_pose_eq15,
    desired_pose_point_surface,
    detect_point_surface,
    displaced_tcp,
    inhibit_rotation,
    inhibit_translation,
    inhibition_weight,
    object_pose,
    predicted_rotation,
    spring_positions,
    spring_stiffness_matrix,
    tcp_displacement,
    tcp_wrench,
    twist_error,
)
from forceobs.sim.rigs import default_robot

C_DIAG = np.array([3e-6, 4e-6, 5e-6, 2e-4, 3e-4, 4e-4])
D = np.array([-0.25, 0.0, 0.35])


def rodrigues(phi: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(phi)
    if th == 0:
        return np.eye(3)
    k = phi / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def hom(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


@pytest.fixture(scope="module")
def tool_robot():
    return default_robot()


@pytest.fixture
def sensor() -> CompliantSensor:
    # the hand-built deflections below put the load on the tool-side flange (lever d)
    return CompliantSensor(C_DIAG, frame="tool")


@pytest.fixture
def geom() -> ToolGeometry:
    return ToolGeometry(pin.SE3(np.eye(3), D.copy()))


# ---------------------------------------------------------------- sensor model (eq. 19-20)
def test_wrench_deflection_round_trip_full_matrix(rng):
    A = rng.standard_normal((6, 6))
    C = A @ A.T * 1e-6 + np.diag(C_DIAG)
    s = CompliantSensor(C)
    w = rng.standard_normal((20, 6)) * [50, 50, 50, 5, 5, 5]
    assert np.allclose(s.wrench(s.deflection(w)), w, rtol=1e-9, atol=1e-9)
    assert np.allclose(s.deflection(w[0]), C @ w[0])


def test_schunk_unit_matches_the_paper_ranges():
    s = CompliantSensor.schunk_unit()
    xi = s.deflection([300, 0, 0, 0, 7.0, 0])
    assert xi[0] == pytest.approx(1e-3)
    assert xi[4] == pytest.approx(np.deg2rad(1.0))
    assert s.deflection([0, 0, 0, 15.0, 0, 0])[3] == pytest.approx(np.deg2rad(1.0))


@pytest.mark.parametrize("bad", [np.r_[C_DIAG[:5], 0.0], np.r_[C_DIAG[:5], -1e-4]])
def test_singular_compliance_is_rejected(bad):
    with pytest.raises(InvalidParameter, match="singular or not positive definite"):
        CompliantSensor(bad)


def test_nan_and_bad_shapes_are_rejected(sensor):
    with pytest.raises(InvalidParameter, match="NaN"):
        CompliantSensor(np.r_[C_DIAG[:5], np.nan])
    with pytest.raises(InvalidParameter, match="6 diagonal"):
        CompliantSensor(np.ones(5))
    with pytest.raises(InvalidParameter, match="NaN"):
        sensor.wrench([0, 0, np.nan, 0, 0, 0])
    M = np.diag(C_DIAG)
    M[0, 1] = 1e-7
    with pytest.raises(InvalidParameter, match="symmetric"):
        CompliantSensor(M)


# ---------------------------------------------------------------- poses (eq. 10-16, 23-24)
def test_exact_displacement_is_the_homogeneous_transform_of_eq_11(rng):
    R_sa = rodrigues(np.array([0.2, -0.4, 0.7]))
    sTa = pin.SE3(R_sa, D.copy())
    xi = np.r_[rng.normal(0, 1e-3, 3), rng.normal(0, 2e-2, 3)]
    T_sa = hom(R_sa, D)
    T_ss = hom(rodrigues(xi[3:]), xi[:3])
    expect = np.linalg.inv(T_sa) @ T_ss @ T_sa
    got = displaced_tcp(sTa, xi, "exact")
    assert np.allclose(got.homogeneous, expect, atol=1e-14)


def test_eq_12_13_for_parallel_sensor_and_tcp(geom):
    xi = np.array([1e-4, -2e-4, 3e-4, 2e-3, -1e-3, 4e-3])
    R = rodrigues(xi[3:])
    M = displaced_tcp(geom.sensor_T_tcp, xi)
    assert np.allclose(M.translation, xi[:3] + (R - np.eye(3)) @ D, atol=1e-15)   # eq. (12)
    assert np.allclose(M.rotation, R, atol=1e-15)                                 # eq. (13)


def test_twist_eq_23_24_and_its_error_shrinks_quadratically(geom):
    xi = np.array([2e-4, 1e-4, -3e-4, 1e-3, -2e-3, 1.5e-3])
    tw = tcp_displacement(geom.sensor_T_tcp, xi, "twist")
    assert np.allclose(tw[:3], xi[:3] - np.cross(D, xi[3:]), atol=1e-16)          # eq. (23)
    assert np.allclose(tw[3:], xi[3:])                                            # eq. (24)
    e1, _ = twist_error(geom.sensor_T_tcp, xi)
    e2, _ = twist_error(geom.sensor_T_tcp, xi / 2)
    assert e1 < 2e-6                       # 1-2 mrad deflection on a 0.43 m lever: ~um
    assert e2 == pytest.approx(e1 / 4, rel=0.05)


def test_desired_pose_full_and_point_surface_eq_7_8_15(geom, sensor):
    T_a = pin.SE3(rodrigues(np.array([0.0, 0.1, 0.05])), np.array([0.3, -0.2, 0.9]))
    xi = np.array([1e-5, 0, -2e-4, 0, 1.2e-3, 0])
    f_td = np.array([0.0, 0.0, 80.0])
    T_o = object_pose(T_a, displaced_tcp(geom.sensor_T_tcp, xi))
    oTd = desired_offset(sensor, np.r_[f_td, 0, 0, 0])
    assert np.allclose(oTd.translation, C_DIAG[:3] * f_td)                        # eq. (5)
    assert np.allclose(oTd.rotation, np.eye(3))                        # eq. (6) with m_td = 0
    T_d = desired_pose(T_o, oTd)
    assert np.allclose(T_d.homogeneous, T_o.homogeneous @ oTd.homogeneous)        # eq. (7)
    R_r = rodrigues(np.array([0.0, 0.1, 0.0]))
    ps = desired_pose_point_surface(T_o, oTd, R_r)
    eq15 = desired_pose_eq15(T_a, geom.sensor_T_tcp, xi, R_r, C_DIAG[:3] * f_td)
    assert np.allclose(ps.translation, eq15.translation, atol=1e-15)
    assert np.allclose(ps.rotation, R_r) and np.allclose(eq15.rotation, R_r)      # eq. (16)
    mixed = desired_pose(T_o, oTd, pin.SE3(R_r, np.zeros(3)), sensed=[1, 1, 1, 0, 0, 0])
    assert np.allclose(mixed.rotation, R_r, atol=1e-12)
    assert np.allclose(mixed.translation, T_d.translation, atol=1e-15)   # sensed x, y, z kept
    T_r = pin.SE3(R_r, np.array([0.31, -0.18, 0.95]))
    depth = desired_pose(T_o, oTd, T_r, sensed=[0, 0, 1, 1, 1, 1])         # only z and rotation
    e = R_r.T @ (depth.translation - T_r.translation)
    assert np.allclose(e, [0, 0, (R_r.T @ (T_d.translation - T_r.translation))[2]], atol=1e-15)
    assert np.allclose(depth.rotation, T_d.rotation, atol=1e-14)


def test_desired_offset_at_tcp_is_the_inverse_of_the_tcp_stiffness(geom, sensor):
    w = np.array([5.0, -3.0, 80.0, 0.5, 1.0, -0.2])
    oTd = desired_offset(sensor, w, geom, mode="tcp")
    # hand: a TCP wrench loads the sensor with [f; m + d x f], the TCP moves by R^T(p - d x phi)
    ws = np.r_[w[:3], w[3:] + np.cross(D, w[:3])]
    xi = C_DIAG * ws
    assert np.allclose(oTd.translation, xi[:3] - np.cross(D, xi[3:]), rtol=1e-12)
    with pytest.raises(InvalidParameter, match="mode"):
        desired_offset(sensor, w, geom, mode="bogus")


def test_tool_geometry_from_the_urdf(tool_robot, ulna7):
    g = ToolGeometry.from_robot(tool_robot)
    assert np.allclose(g.d, [-0.25, 0.0, 0.35])     # SENSOR_TO_TCP of robots/flange_tool
    assert np.allclose(g.sensor_T_tcp.rotation, np.eye(3))
    with pytest.raises(FrameNotFound):
        ToolGeometry.from_robot(tool_robot, "no_sensor")
    with pytest.raises(InvalidParameter, match="rigidly"):
        ToolGeometry.from_robot(ulna7, "link1", "tool")


def test_tool_mounted_on_ulna7_has_the_same_geometry():
    from forceobs.model.robot import load_robot
    from forceobs.model.sources import shipped_robots_dir

    r = load_robot(shipped_robots_dir() / "flange_tool" / "ulna7_flange.urdf", tool_frame="tcp")
    g = ToolGeometry.from_robot(r)
    assert np.allclose(g.d, [-0.25, 0.0, 0.35], atol=1e-9)
    assert r.nv == 7


# ---------------------------------------------------------------- detection (eq. 17-27)
def test_tcp_wrench_eq_17_18(geom, rng):
    f, m_t = rng.normal(0, 30, 3), rng.normal(0, 2, 3)
    ws = np.r_[f, m_t + np.cross(D, f)]
    assert np.allclose(tcp_wrench(geom, ws), np.r_[f, m_t])


def test_predicted_rotation_against_paper_eq_25_27(geom, sensor):
    cx, cy, cz, ca, cb, cg = C_DIAG
    dx, _, dz = D
    x, y, z = 1e-4, 2e-4, -3e-4
    phi = predicted_rotation(geom, sensor, np.array([x, y, z]))
    den = cy + dx * dx * cg + dz * dz * ca
    beta = (cb * cz * dz * x - cb * cx * dx * z) / (cx * cz + dz * dz * cb * cz + dx * dx * cb * cx)
    assert phi[1] == pytest.approx(beta, rel=1e-12)                               # eq. (26)
    # eq. (25) and (27) as printed swap alpha and gamma: the d_x c_gamma term is gamma
    assert phi[2] == pytest.approx(dx * cg * y / den, rel=1e-12)
    assert phi[0] == pytest.approx(-dz * ca * y / den, rel=1e-12)


def test_predicted_rotation_general_geometry_by_a_hand_load(rng):
    R_sa = rodrigues(np.array([0.3, 0.2, -0.5]))
    d = np.array([0.1, -0.2, 0.4])
    A = rng.standard_normal((6, 6))
    C = A @ A.T * 1e-7 + np.diag(C_DIAG)
    s, g = CompliantSensor(C), ToolGeometry(pin.SE3(R_sa, d))
    f_tcp = np.array([10.0, -20.0, 60.0])                   # pure force, TCP axes
    f_s = R_sa @ f_tcp
    xi = C @ np.r_[f_s, np.cross(d, f_s)]
    p_a = R_sa.T @ (xi[:3] - np.cross(d, xi[3:]))
    phi_a = R_sa.T @ xi[3:]
    assert np.allclose(predicted_rotation(g, s, p_a), phi_a, rtol=1e-9)


def test_kalman_converges_to_the_object_orientation(rng):
    truth = np.array([0.002, -0.004, 0.001])
    kf = SurfaceOrientationKF(sigma0=0.05, measurement=2e-4, torque_ref=5.0, process=1e-9)
    assert not kf.update(rodrigues(truth), torque=0.1)          # no torque: no information
    assert kf.sigma == pytest.approx(0.05)
    for _ in range(200):
        kf.predict(0.01)
        kf.update(rodrigues(truth + rng.normal(0, 2e-4, 3)), torque=5.0)
    assert np.allclose(kf.x, truth, atol=5e-5)
    assert kf.sigma < 3e-5                 # ~ 2e-4 / sqrt(200) with a slow random walk
    s = kf.sigma
    kf.predict(100.0)
    assert kf.sigma > s


def test_detector_flags_point_contact_not_a_torque(geom, sensor):
    T_a = pin.SE3.Identity()
    f = np.array([0, 0, -80.0])
    xi_point = sensor.deflection(np.r_[f, np.cross(D, f)])
    det = PointSurfaceDetector(geom, sensor)
    d = det.step(T_a, xi_point, 0.012)
    assert d.delta == pytest.approx(1.0) and d.torque < 1e-9
    assert d.residual < 1e-3 * np.linalg.norm(d.phi_measured)   # eq. (25-27) are first order
    det2 = PointSurfaceDetector(geom, sensor)
    m_t = np.array([0.0, 5.0, 0.0])
    d2 = det2.step(T_a, sensor.deflection(np.r_[f, m_t + np.cross(D, f)]), 0.012)
    assert d2.torque == pytest.approx(5.0) and d2.delta == 0.0
    # after full contact the orientation is known: a vanishing torque is the goal pose, not a
    # point contact (no oscillation, sec. 4.1)
    for _ in range(50):
        det2.step(T_a, sensor.deflection(np.r_[f, m_t + np.cross(D, f)]), 0.012)
    T_goal = pin.SE3(det2.kalman.rotation, np.zeros(3)) * displaced_tcp(
        geom.sensor_T_tcp, xi_point).inverse()                 # TCP aligned with the object
    d3 = det2.step(T_goal, xi_point, 0.012)
    assert d3.delta < 0.2


# ---------------------------------------------------------------- inhibition (eq. 28-30)
def test_inhibition_weight_band():
    assert inhibition_weight(1.0, 0.0, 2e-3) == 1.0
    assert inhibition_weight(1.0, 1e-3, 2e-3) == pytest.approx(0.5)
    assert inhibition_weight(0.5, 1e-3, 2e-3) == pytest.approx(0.25)
    assert inhibition_weight(1.0, 3e-3, 2e-3) == 0.0
    with pytest.raises(InvalidParameter):
        inhibition_weight(1.5, 0.0, 1e-3)


def test_inhibit_rotation_eq_28_and_30():
    R_r = rodrigues(np.array([0.0, 0.05, 0.0]))
    e = np.array([0.0, 3e-3, 1e-3])
    R_d = R_r @ rodrigues(e)
    phi = np.array([0.0, 1e-3, 0.0])
    full = inhibit_rotation(R_d, R_r, 1.0, phi, phi, 2e-3)
    assert np.allclose(full, R_r, atol=1e-15)
    half = inhibit_rotation(R_d, R_r, 1.0, phi, phi + [0, 1e-3, 0], 2e-3)
    assert np.allclose(pin.log3(R_r.T @ half), e / 2, atol=1e-15)
    assert np.allclose(inhibit_rotation(R_d, R_r, 0.0, phi, phi, 2e-3), R_d)
    nominal = inhibit_rotation(R_d, R_r, 1.0, phi, phi, 2e-3, nominal=True)
    assert np.allclose(pin.log3(R_r.T @ nominal), -phi, atol=1e-15)               # eq. (30)


def test_inhibit_translation_eq_29():
    R_r = rodrigues(np.array([0.0, 0.0, 0.3]))
    p_r = np.array([1.0, 2.0, 3.0])
    p_d = p_r + R_r @ np.array([4e-3, -2e-3, 1e-3])
    out = inhibit_translation(p_d, p_r, R_r, 1.0, [0.0, 0.0], 2e-5)
    assert np.allclose(R_r.T @ (out - p_r), [0, 0, 1e-3], atol=1e-15)
    out = inhibit_translation(p_d, p_r, R_r, 1.0, [1e-5, 0.0], 2e-5)
    assert np.allclose(R_r.T @ (out - p_r), [2e-3, -1e-3, 1e-3], atol=1e-15)
    assert np.allclose(inhibit_translation(p_d, p_r, R_r, 1.0, [3e-5, 0], 2e-5), p_d)


# ---------------------------------------------------------------- large-scale design (sec. 5)
def test_design_relations_31_36():
    d = design_large_sensor(1200.0, 900.0, 0.25)
    assert d.s_x == pytest.approx(1200.0 / (6 * 2e-3))                            # eq. (31)
    assert d.s_yz == pytest.approx(900.0 / (6 * 2e-3))                            # eq. (32-33)
    K = d.stiffness
    assert K[0, 0] == pytest.approx(6 * d.s_x) and K[1, 1] == pytest.approx(6 * d.s_yz)
    assert K[3, 3] == pytest.approx(6 * 0.25**2 * d.s_yz)                         # eq. (34)
    f35 = 2 + 4 * np.cos(np.deg2rad(60)) ** 2
    f36 = 4 * np.sin(np.deg2rad(60)) ** 2
    assert K[4, 4] == pytest.approx(f35 * 0.25**2 * d.s_x)                         # eq. (35)
    assert K[5, 5] == pytest.approx(f36 * 0.25**2 * d.s_x)                         # eq. (36)
    assert f35 == pytest.approx(f36) and np.allclose(d.moment_factors, [6, 3, 3])
    assert d.yz_isotropic
    assert np.allclose(d.range_ratio, 2.0)                                         # ranges doubled
    assert d.force_range[0] == pytest.approx(1200.0)
    for th in np.linspace(0, np.pi, 7):                 # isotropic about any yz axis
        u = np.array([0.0, np.cos(th), np.sin(th)])
        assert u @ K[3:, 3:] @ u == pytest.approx(K[4, 4])
    s = d.sensor()
    assert np.allclose(s.stiffness, K, rtol=1e-9)


def test_spring_stiffness_is_the_springs_energy(rng):
    """``xi^T K xi`` is twice the energy ``sum u^T S u`` of the springs, ``u = v + omega x p``
    written out here, and ``K xi`` the sum of their wrenches ``[f; p x f]`` about the centre."""
    pos = spring_positions(0.2, (10.0, 130.0, 250.0), per_site=1) + [0.03, 0.0, 0.0]
    S = np.diag([2e5, 7e4, 7e4])
    K = spring_stiffness_matrix(pos, 2e5, 7e4)
    for _ in range(5):
        xi = rng.normal(size=6) * [1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2]
        u = [xi[:3] + np.cross(xi[3:], p) for p in pos]
        assert xi @ K @ xi == pytest.approx(sum(ui @ S @ ui for ui in u), rel=1e-12)
        f = [S @ ui for ui in u]
        w = sum(np.r_[fi, np.cross(p, fi)] for fi, p in zip(f, pos, strict=True))
        np.testing.assert_allclose(K @ xi, w, rtol=1e-12, atol=1e-9)


def test_an_asymmetric_layout_is_not_isotropic():
    pos = spring_positions(0.2, (0.0, 90.0, 180.0))
    K = spring_stiffness_matrix(pos, 1e5, 1e5)
    assert not np.isclose(K[4, 4], K[5, 5])
    d = design_large_sensor(1000, 1000, 0.2, angles_deg=(0.0, 90.0, 180.0))
    assert not d.yz_isotropic


def test_design_rejects_bad_input():
    with pytest.raises(InvalidParameter, match="radius"):
        design_large_sensor(1000, 1000, 0.0)
    with pytest.raises(InvalidParameter, match="units"):
        design_large_sensor(1000, 1000, 0.2, units=0)


def test_detect_point_surface_over_a_series(geom, sensor):
    f = np.array([0, 0, -60.0])
    point = sensor.deflection(np.r_[f, np.cross(D, f)])
    torqued = sensor.deflection(np.r_[f, np.array([3.0, 0, 0]) + np.cross(D, f)])
    xi = np.vstack([np.tile(point, (10, 1)), np.tile(torqued, (10, 1))])
    t = np.arange(20) * 0.01
    out = detect_point_surface(geom, sensor, [pin.SE3.Identity()] * 20, xi, t)
    assert np.all(out["delta"][:10] == 1.0) and np.all(out["delta"][10:] == 0.0)
    assert np.allclose(out["torque"][10:], 3.0)
    assert out["sigma"][-1] < out["sigma"][9]        # the torque made the surface known
    with pytest.raises(InvalidParameter, match="one row per pose"):
        detect_point_surface(geom, sensor, [pin.SE3.Identity()] * 3, xi, t)


def test_a_kalman_prior_is_not_carried_from_one_run_to_the_next(geom, sensor):
    f = np.array([0, 0, -60.0])
    torqued = sensor.deflection(np.r_[f, np.array([3.0, 0, 0]) + np.cross(D, f)])
    xi = np.tile(torqued, (10, 1))
    t = np.arange(10) * 0.01
    prior = SurfaceOrientationKF(sigma0=0.05, torque_min=2.0)
    first = detect_point_surface(geom, sensor, [pin.SE3.Identity()] * 10, xi, t, kalman=prior)
    again = detect_point_surface(geom, sensor, [pin.SE3.Identity()] * 10, xi, t, kalman=prior)
    assert prior.sigma == pytest.approx(0.05)           # the prior itself is left alone
    assert np.array_equal(first["sigma"], again["sigma"])
    with pytest.raises(InvalidParameter, match="must not decrease"):
        detect_point_surface(geom, sensor, [pin.SE3.Identity()] * 10, xi, t[::-1])
    with pytest.raises(InvalidParameter, match="dt"):
        prior.predict(float("nan"))
    with pytest.raises(InvalidParameter, match="process"):
        SurfaceOrientationKF(process=-1e-6)


def _push_on_the_pin(C: np.ndarray, d: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Spring model of the flange, independent of the package: a pure force ``f`` (robot-side
    axes) at the displaced TCP ``p + R(phi) d``; the springs hold ``xi = C [f; r x f]`` about the
    robot-side origin. Fixed-point iteration to machine precision."""
    xi = np.zeros(6)
    for _ in range(200):
        r = xi[:3] + rodrigues(xi[3:]) @ d
        new = C @ np.r_[f, np.cross(r, f)]
        if np.abs(new - xi).max() < 1e-16:
            break
        xi = new
    return xi


def test_a_pure_push_reads_as_point_contact_at_any_force():
    C = np.diag(C_DIAG)
    geom = ToolGeometry(pin.SE3(np.eye(3), D.copy()))
    robot_side = CompliantSensor(C_DIAG)                       # default: calibrated at s
    assert robot_side.frame == "robot"
    torques = {}
    for F in (60.0, 200.0, 600.0):
        xi = _push_on_the_pin(C, D, np.array([0.0, 0.0, -F]))
        d = PointSurfaceDetector(geom, robot_side).step(pin.SE3.Identity(), xi, 0.012)
        assert d.torque < 1e-9 * F and d.delta == pytest.approx(1.0)
        # the paper's undeflected lever d (eq. 18) leaves a torque growing with F^2
        torques[F] = PointSurfaceDetector(geom, CompliantSensor(C_DIAG, frame="tool")).step(
            pin.SE3.Identity(), xi, 0.012).torque
    assert torques[600.0] > 0.5 and torques[600.0] / torques[200.0] == pytest.approx(9, rel=0.05)
    with pytest.raises(InvalidParameter, match="frame"):
        CompliantSensor(C_DIAG, frame="flange")


def test_full_contact_at_zero_torque_is_not_forgotten(geom, sensor):
    f = np.array([0, 0, -80.0])
    m_t = np.array([0.0, 5.0, 0.0])
    loaded = sensor.deflection(np.r_[f, m_t + np.cross(D, f)])
    flush = sensor.deflection(np.r_[f, np.cross(D, f)])          # pure force: zero TCP torque

    def run(det):
        for _ in range(50):                                      # full contact with a torque
            det.step(pin.SE3.Identity(), loaded, 0.012)
        T_goal = pin.SE3(det.kalman.rotation, np.zeros(3)) * displaced_tcp(
            geom.sensor_T_tcp, flush).inverse()                  # the pad flush on the object
        return [det.step(T_goal, flush, 0.012).delta for _ in range(2000)]   # 24 s
    held = run(PointSurfaceDetector(geom, sensor))
    assert max(held) < 0.05
    # the random walk alone (contact not used) forgets the surface within seconds
    forgot = run(PointSurfaceDetector(geom, sensor, contact_force=1e9))
    assert forgot[-1] > 0.5


def test_thresholds_from_the_noise_keep_point_contact_detection():
    from dataclasses import replace

    from forceobs.sensors.flange import detector_thresholds
    from forceobs.sim.rigs import FlangeSimConfig, simulate_flange
    from forceobs.sim.rigs.flange import default_robot, default_sensor

    geom = ToolGeometry.from_robot(default_robot())
    sensor = default_sensor()
    th = detector_thresholds(geom, sensor, (2e-7, 5e-6))
    # by hand: TCP torque = (Ad* K)[3:] xi; its largest standard deviation times the chi(3)
    # 99.9 % quantile 4.0331
    G = (geom.sensor_T_tcp.inverse().toDualActionMatrix() @ sensor.stiffness)[3:]
    cov = G @ np.diag([2e-7] * 3 + [5e-6] * 3) ** 2 @ G.T
    assert th["torque_floor"] == pytest.approx(4.0331 * np.sqrt(np.linalg.eigvalsh(cov)[-1]),
                                               rel=1e-4)
    assert th["torque_threshold"] == pytest.approx(4 * th["torque_floor"])
    cfg = FlangeSimConfig(duration=2.0, noise=(6e-7, 1.5e-5))          # three times the noise
    for det, want in (({}, 0.99), ({"torque_floor": 0.5, "torque_threshold": 2.0}, 0.5)):
        run = simulate_flange(replace(cfg, detector=det), "translation")
        sel = run.contact.copy()
        sel[:run.settle_index()] = False
        acc = np.mean(run.delta[sel] > 0.5)
        assert acc >= want if not det else acc < want
