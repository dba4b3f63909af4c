"""F/T-sensor utilities (thesis 001, sec. 3.2): sensor matrix, contact point, bias, calibration
tables, tool gravity compensation, comparison with an observer estimate.

Ground truth: loads applied by hand (``tau = r x f`` with numpy), a tool weight written out here,
Gaussian statistics, and the thesis' tables.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceobs.errors import InvalidParameter, LogError
from forceobs.model.robot import load_robot
from forceobs.model.sources import shipped_robots_dir
from forceobs.sensors import ft

G = 9.81


@pytest.fixture(scope="module")
def arm():
    return load_robot(shipped_robots_dir() / "flange_tool" / "ulna7_flange.urdf", tool_frame="tcp")


def test_sensor_matrix_maps_a_hand_load_back_and_thesis_sign_slip(rng):
    r = np.array([0.1, -0.05, 0.02])
    f = np.array([1.0, -2.0, -20.0])
    s_w = np.r_[f, np.cross(r, f)]                       # eq. (3.9): s_tau = r x c_f
    A = ft.sensor_matrix(r)
    assert np.allclose(A @ s_w, np.r_[f, 0, 0, 0], atol=1e-14)
    R = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])   # eq. (3.11)
    A_printed = np.block([[np.eye(3), np.zeros((3, 3))], [R, np.eye(3)]])  # eq. (3.8) as printed
    assert np.allclose((A_printed @ s_w)[3:], 2 * np.cross(r, f))           # the sign slip
    c_w = np.r_[f, rng.normal(0, 0.1, 3)]
    assert np.allclose(ft.sensor_to_contact(ft.contact_to_sensor(c_w, r), r), c_w)


def test_contact_point_within_1mm_for_20N_with_noise_and_bias(rng):
    plate = ft.ForcePlate()
    n = 400
    xy = rng.uniform(-0.15, 0.15, (n, 2))
    f = np.column_stack([rng.normal(0, 3, n), rng.normal(0, 3, n), np.full(n, -20.0)])
    tz = rng.normal(0, 0.05, n)                          # wiping pad torque about the normal
    p = np.column_stack([xy, np.full(n, plate.surface_height)])
    clean = np.column_stack([f, np.cross(p, f) + np.outer(tz, [0, 0, 1])])
    bias = ft.calibration.THESIS_BIAS
    noise = np.array([0.0125, 0.0125, 0.025, 7.5e-4, 7.5e-4, 7.5e-4])   # Table 3.1 resolution
    t_quiet = np.arange(800) / 100.0                     # 8 s at 100 Hz (sec. 3.2.5)
    quiet = bias + rng.standard_normal((800, 6)) * noise
    b = ft.estimate_bias(t_quiet, quiet)
    loaded = clean + bias + rng.standard_normal((n, 6)) * noise
    cp = plate.locate(b.remove(loaded))
    assert cp.valid.all()
    err = np.linalg.norm(cp.points - p, axis=1)
    assert err.max() < 1e-3
    assert np.allclose(cp.torque, tz, atol=0.01)
    # a pure force (eq. 3.12): the line of action meets the plate at the contact point
    pure = np.column_stack([f, np.cross(p, f)]) + bias + rng.standard_normal((n, 6)) * noise
    cp2 = ft.contact_point_on_plane(b.remove(pure), [0, 0, plate.surface_height], [0, 0, 1],
                                    free_torque=False)
    assert np.linalg.norm(cp2.points - p, axis=1).max() < 1e-3


def test_line_of_action_and_pitch():
    r = np.array([0.05, 0.02, 0.0])
    f = np.array([0.0, 3.0, -4.0])
    w = np.r_[f, np.cross(r, f)]
    point, direction, pitch = ft.line_of_action(w)
    assert np.allclose(np.cross(point - r, direction), 0, atol=1e-15)   # r lies on the line
    assert point @ direction == pytest.approx(0, abs=1e-15)
    assert pitch == pytest.approx(0, abs=1e-15)
    _, _, pitch2 = ft.line_of_action(w + np.r_[0, 0, 0, 0.5 * f / 5])
    assert pitch2 == pytest.approx(0.5 / 5)


def test_unlocatable_forces_raise():
    plate = ft.ForcePlate()
    with pytest.raises(InvalidParameter, match="min_force"):
        ft.line_of_action([0, 0, 0.1, 0, 0, 0])
    with pytest.raises(InvalidParameter, match="parallel to the plane"):
        ft.contact_point_on_plane([5.0, 0, 0, 0, 0, 0.1], [0, 0, 0], [0, 0, 1])
    assert not plate.locate([0, 0, np.nan, 0, 0, 0]).valid[0]      # marked, not raised
    with pytest.raises(InvalidParameter, match="NaN"):
        plate.locate([0, 0, np.nan, 0, 0, 0], strict=True)
    cp = plate.locate(np.array([[0, 0, -0.1, 0, 0, 0], [0, 0, -10, 0.5, 0.5, 0]]))
    assert list(cp.valid) == [False, True]
    off = plate.locate(plate.contact_wrench_to_sensor([0, 0, -10.0], [0.3, 0.0]))
    assert not off.valid[0]                               # off the 300 mm plate


def test_bias_window_and_drift(rng):
    t = np.arange(0, 30, 0.01)
    w = np.array([0.1, -1.2, -28.3, -0.3, 0.0, 0.1]) + rng.normal(0, 0.02, (len(t), 6))
    b = ft.estimate_bias(t, w, 0.0, 8.0)
    assert b.samples == 800 and b.rate == pytest.approx(100.0)
    assert np.all(np.abs(b.mean - w[:800].mean(axis=0)) < 1e-12)
    assert np.all(np.abs(b.mean - [0.1, -1.2, -28.3, -0.3, 0.0, 0.1]) < 4 * 0.02 / np.sqrt(800))
    assert ft.bias_drift(t, w)["ok"].all()
    drifting = w + np.outer(t, [0, 0, 0.01, 0, 0, 0])
    d = ft.bias_drift(t, drifting)
    assert not d["ok"][2] and d["ok"][[0, 1, 3, 4, 5]].all()
    assert d["rate"][2] == pytest.approx(0.01, rel=0.1)
    with pytest.raises(InvalidParameter, match="samples"):
        ft.estimate_bias(t, w, 40.0, 1.0)
    bad = w.copy()
    bad[123, 2] = np.nan
    with pytest.raises(LogError, match="row 124"):
        ft.estimate_bias(t, bad)


def test_calibration_tables_like_tables_3_3_to_3_5(rng):
    plate = ft.ForcePlate()
    sigma = 0.015
    recs = ft.simulate_calibration(plate, rng, noise=(sigma, sigma, sigma, 5e-4, 5e-4, 5e-4))
    tabs = ft.calibration_tables(recs)
    assert sorted(tabs) == sorted(ft.THESIS_MASSES)
    for tab in tabs.values():
        assert tab.shape == (3, 9)
        # MAE of pure Gaussian noise is sigma sqrt(2/pi) (bias removed, 801 samples)
        assert np.allclose(tab, sigma * np.sqrt(2 / np.pi), rtol=0.2)
    # a sensor due for recalibration: f_z leaks 1.5 % into f_x, so cf_x errors grow with load
    X = np.eye(6)
    X[0, 2] = 0.015
    tabs2 = ft.calibration_tables(ft.simulate_calibration(plate, rng, crosstalk=X))
    ex = [tabs2[m][0].mean() for m in ft.THESIS_MASSES]
    assert ex[0] < ex[1] < ex[2]
    assert ex[2] == pytest.approx(0.015 * 2.005 * G, rel=0.1)
    assert ft.THESIS_TABLES[2.005][0, 8] == 0.4543 and ft.THESIS_TABLES[0.0135][2, 0] == 0.0167
    md = ft.format_calibration_table(tabs[2.005], 2.005, ft.THESIS_TABLES[2.005])
    assert "cf_z thesis" in md and md.count("\n") > 6


def _tool_readings(arm, Q, m, c, bias, rng, noise=(0.02, 1e-3)):
    """Sensor readings of a tool weight written out by hand: f = m R^T g, tau = c x f."""
    out = []
    for q in Q:
        R = arm.dynamics.frame_placement(q, "ft_sensor").rotation
        f = m * R.T @ np.array([0, 0, -G])
        out.append(np.r_[f, np.cross(c, f)] + bias
                   + np.r_[rng.normal(0, noise[0], 3), rng.normal(0, noise[1], 3)])
    return np.array(out)


def test_tool_wrench_is_the_weight_at_the_com(arm, rng):
    m, c = 1.3, np.array([-0.12, 0.04, 0.15])
    bias = np.array([0.3, -0.2, 1.0, 0.02, -0.01, 0.03])
    Q = rng.uniform(arm.lower_limits, arm.upper_limits, (6, arm.nq))
    load = ft.ToolLoad(m, c, bias[:3], bias[3:])
    W = _tool_readings(arm, Q, m, c, bias, rng, noise=(0, 0))
    np.testing.assert_allclose(ft.tool_wrench(arm, Q, load, "ft_sensor"), W, atol=1e-12)
    np.testing.assert_allclose(ft.tool_wrench(arm, Q, load, "ft_sensor", with_offsets=False),
                               W - bias, atol=1e-12)


def test_tool_gravity_identification_within_1_percent(arm, rng):
    m, c = 1.0, np.array([-0.15, 0.0, 0.15])        # robots/flange_tool ULNA7_TOOL_MASS, TOOL_COM
    bias = np.array([0.3, -0.2, 1.0, 0.02, -0.01, 0.03])
    Q = rng.uniform(arm.lower_limits, arm.upper_limits, (25, arm.nq))
    W = _tool_readings(arm, Q, m, c, bias, rng)
    load = ft.identify_tool_load(arm, Q, W, "ft_sensor")
    assert load.mass == pytest.approx(m, rel=0.01)
    assert np.linalg.norm(load.com - c) < 0.01 * np.linalg.norm(c)
    assert np.allclose(load.force_offset, bias[:3], atol=0.02)
    # compensation while moving: a contact force at the TCP is what is left
    Q2 = rng.uniform(arm.lower_limits, arm.upper_limits, (10, arm.nq))
    W2 = _tool_readings(arm, Q2, m, c, bias, rng, noise=(0, 0))
    comp = ft.compensate_tool_load(arm, Q2, W2, load, "ft_sensor")
    assert np.abs(comp).max() < 0.05
    with pytest.raises(InvalidParameter, match="span"):
        ft.identify_tool_load(arm, np.repeat(Q[:1], 5, axis=0), np.repeat(W[:1], 5, axis=0),
                              "ft_sensor")
    Qbad = Q.copy()
    Qbad[3, 2] = np.nan
    with pytest.raises(InvalidParameter, match="NaN"):
        ft.identify_tool_load(arm, Qbad, W, "ft_sensor")


def test_compare_with_sensor_on_the_same_run(arm, rng):
    N = 30
    Q = rng.uniform(arm.lower_limits, arm.upper_limits, (N, arm.nq))
    f_world = rng.normal(0, 10, (N, 3))                  # contact force on the robot at the TCP
    S = []
    for q, f in zip(Q, f_world, strict=True):
        Ms = arm.dynamics.frame_placement(q, "ft_sensor")
        Ma = arm.dynamics.frame_placement(q, "tcp")
        r = Ma.translation - Ms.translation
        S.append(np.r_[Ms.rotation.T @ f, Ms.rotation.T @ np.cross(r, f)])
    S = np.array(S)
    est = f_world + [0.5, 0.0, -0.2]
    cmp_ = ft.compare_with_sensor(arm, Q, est, S, frame="tcp", sensor_frame="ft_sensor")
    assert np.allclose(cmp_.error, [0.5, 0.0, -0.2], atol=1e-9)
    assert np.allclose(cmp_.mae, [0.5, 0.0, 0.2], atol=1e-9)
    wr = ft.sensor_wrench_at_frame(arm, Q, S, frame="tcp", sensor_frame="ft_sensor")
    assert np.abs(wr[:, 3:]).max() < 1e-9                # pure force at the TCP
    # a force plate under the tool measures the reaction, at a fixed world placement
    plate_M = pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.1]))
    P = []
    for q, f in zip(Q, f_world, strict=True):
        r = arm.dynamics.frame_placement(q, "tcp").translation - plate_M.translation
        P.append(np.r_[-f, np.cross(r, -f)])
    cmp2 = ft.compare_with_sensor(arm, Q, f_world, np.array(P), frame="tcp",
                                  sensor_placement=plate_M, sign=-1.0)
    assert np.abs(cmp2.error).max() < 1e-9
    # the sensor at twice the rate is resampled on the estimate's time axis
    t = np.arange(N) * 0.01
    ts = np.arange(2 * N) * 0.005
    S2 = np.repeat(S, 2, axis=0)
    S2[1::2] = 0.5 * (S + np.vstack([S[1:], S[-1:]]))
    cmp3 = ft.compare_with_sensor(arm, Q, f_world, S2, t=t, t_sensor=ts, frame="tcp",
                                  sensor_frame="ft_sensor")
    assert np.abs(cmp3.error).max() < 1e-9
    with pytest.raises(InvalidParameter, match="exactly one"):
        ft.compare_with_sensor(arm, Q, f_world, S)


def test_observer_against_a_force_plate_on_a_simulated_wipe(ulna7, rng):
    """The thesis' verification use: momentum observer vs the force plate on one run."""
    from forceobs.observers import estimate_residual, estimate_wrench
    from forceobs.sim.simulate import simulate

    log = simulate(ulna7, "wipe1", dt=5e-4, control_dt=1e-3)
    tab = log.settings["table"]
    plate_M = pin.SE3(np.asarray(tab["rotation"], float), np.asarray(tab["origin"], float))
    noise = np.array([0.0125, 0.0125, 0.025, 7.5e-4, 7.5e-4, 7.5e-4])
    bias = ft.calibration.THESIS_BIAS
    readings = ft.plate_readings(ulna7, log.q, log.wrench, plate_M, frame=log.frame, rng=rng,
                                 noise=noise, bias=bias)
    quiet = ~log.contact
    b = ft.estimate_bias(log.t[quiet], readings[quiet], duration=0.2)
    readings = b.remove(readings)
    # the plate locates the tool tip where the forward kinematics puts it
    on = log.contact & (np.linalg.norm(log.wrench[:, :3], axis=1) > 5.0)
    cp = ft.contact_point_on_plane(readings[on], [0, 0, 0], [0, 0, 1])
    p_tool, _ = ulna7.dynamics.frame_placement_batch(log.q[on], log.frame)
    p_plate = (p_tool - plate_M.translation) @ plate_M.rotation
    assert np.median(np.linalg.norm(cp.points[:, :2] - p_plate[:, :2], axis=1)) < 1e-3
    r = estimate_residual(ulna7, log, gain=1000.0)
    est = estimate_wrench(ulna7, log.q, r, frame=log.frame)
    cmp_ = ft.compare_with_sensor(ulna7, log.q, est.values, readings, t=log.t, frame=log.frame,
                                  sensor_placement=plate_M, sign=-1.0)
    truth_err = est.values - log.wrench[:, :3]
    assert np.abs(cmp_.error - truth_err)[on].max() < 0.2     # plate noise and bias only
    assert cmp_.frame == log.frame and cmp_.reference == "local_world_aligned"


def test_contact_wrench_in_world_axes_on_a_turned_plate():
    th = np.deg2rad(30.0)
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    plate = ft.ForcePlate(sensor_placement=pin.SE3(R, np.array([0.5, 0.1, 0.7])))
    f, xy, tz = np.array([2.0, -1.0, -15.0]), np.array([0.05, -0.08]), 0.03
    p = np.r_[xy, plate.surface_height]
    reading = np.r_[f, np.cross(p, f) + [0, 0, tz]]            # s_tau = r x f + T_z (by hand)
    expect = np.r_[R @ f, R @ [0, 0, tz]]
    np.testing.assert_allclose(plate.contact_wrench_world(reading, xy)[0], expect, atol=1e-12)
    np.testing.assert_allclose(plate.contact_wrench_world(reading, p)[0], expect, atol=1e-12)
    with pytest.raises(InvalidParameter, match="point"):
        plate.contact_wrench_world(reading, [0.1])


def test_compare_rejects_a_sensor_clock_that_does_not_increase(arm, rng):
    Q = rng.uniform(arm.lower_limits, arm.upper_limits, (4, arm.nq))
    S = np.zeros((4, 6))
    t = np.arange(4) * 0.01
    with pytest.raises(LogError, match="row 3"):
        ft.compare_with_sensor(arm, Q, np.zeros((4, 3)), S, t=t, t_sensor=[0.0, 0.01, 0.01, 0.03],
                               sensor_frame="ft_sensor")
    with pytest.raises(LogError, match="3 times for 4"):
        ft.compare_with_sensor(arm, Q, np.zeros((4, 3)), S, t=t[:3], t_sensor=t,
                               sensor_frame="ft_sensor")


def test_tool_load_reports_its_uncertainty_and_refuses_near_identical_poses(arm, rng):
    m, c = 1.8, np.array([0.01, -0.02, 0.06])
    bias = np.array([0.3, -0.2, 1.0, 0.02, -0.01, 0.03])
    Q = rng.uniform(arm.lower_limits, arm.upper_limits, (25, arm.nq))
    W = _tool_readings(arm, Q, m, c, bias, rng)
    load = ft.identify_tool_load(arm, Q, W, "ft_sensor")
    # the true values lie within 4 standard errors; the errors are small but not zero
    assert abs(load.mass - m) < 4 * load.mass_std and 0 < load.mass_std < 0.01
    assert np.all(np.abs(load.com - c) < 4 * load.com_std + 1e-6)
    assert load.spread_deg > 60 and max(load.condition) < 100
    # poses within 0.5 deg of each other: the CoM cannot be told from the offsets
    near = Q[:1] + rng.uniform(-np.radians(0.25), np.radians(0.25), (8, arm.nq))
    Wn = _tool_readings(arm, near, m, c, bias, rng)
    with pytest.raises(InvalidParameter, match="too similar") as exc:
        ft.identify_tool_load(arm, near, Wn, "ft_sensor")
    assert "condition number" in str(exc.value)
    with pytest.raises(InvalidParameter, match=r"\(K, 6\)"):
        ft.identify_tool_load(arm, Q, W[:, :3], "ft_sensor")


def test_shapes_and_bad_values_get_clear_errors_not_tracebacks():
    from forceobs.sensors.flange import CompliantSensor, PointSurfaceDetector, ToolGeometry

    g = ToolGeometry(np.eye(4))                      # a 4x4 matrix is a placement too
    assert isinstance(g.sensor_T_tcp, pin.SE3)
    sensor = CompliantSensor.schunk_unit()
    det = PointSurfaceDetector(g, sensor)
    assert det.step(np.eye(4), np.zeros(6), 0.01).torque == 0.0
    for call in (lambda: ToolGeometry(np.zeros((4, 4))),
                 lambda: det.step(np.ones((4, 4)), np.zeros(6), 0.01),
                 lambda: det.step(pin.SE3.Identity(), np.zeros(5), 0.01),
                 lambda: sensor.wrench(np.zeros(5)),
                 lambda: ft.ForcePlate().locate(np.zeros((3, 5))),
                 lambda: ft.ForcePlate(size=(-0.3, 0.3))):
        with pytest.raises(InvalidParameter):
            call()


def test_force_plate_marks_a_nan_row_instead_of_failing_the_series():
    plate = ft.ForcePlate()
    f = np.array([[1.0, 2.0, -20.0]] * 3)
    pts = np.array([[0.05, 0.02], [0.0, 0.0], [-0.1, 0.07]])
    w = plate.contact_wrench_to_sensor(f, pts)
    w[1, 2] = np.nan
    cp = plate.locate(w)
    assert cp.valid.tolist() == [True, False, True]
    np.testing.assert_allclose(cp.points[[0, 2], :2], pts[[0, 2]], atol=1e-12)
    with pytest.raises(InvalidParameter, match="NaN"):
        plate.locate(w, strict=True)
