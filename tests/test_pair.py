"""Cylindrical-pair estimator (paper 000): equations against hand-derived values, round trips."""

from __future__ import annotations

import numpy as np
import pair_truth as truth
import pytest

from forceobs.demos.pair_evaluation import (
    friction_sensitivity,
    grid_accuracy,
    small_angle_deviation,
    state_grid,
)
from forceobs.errors import ForceobsError, InvalidParameter
from forceobs.sensors.pair.bands import PairBands, calibrate_bands
from forceobs.sensors.pair.dynamic import (
    d_value_spatial,
    forces_spatial,
    moments_spatial,
    resultant_spatial,
    sense_spatial,
)
from forceobs.sensors.pair.estimator import PairEstimator, classify_d, controller_actions
from forceobs.sensors.pair.model import PairGeometry, ft_reading, layout, sensor_rotation
from forceobs.sensors.pair.static import (
    d_value_planar,
    forces_planar,
    moments_planar,
    null_ratio,
    sense_planar,
)

GEO = PairGeometry()
LT, LW, MU, R, M, G = 0.287, 0.050, 0.145, 0.015, 9.513, 9.81


def test_geometry_numbers():
    assert GEO.d_critical == (0.287, pytest.approx(0.337))
    assert np.degrees(GEO.theta_max) == pytest.approx(1.15, abs=0.01)  # sec. 2.1


def test_eq3_eq4_hand_values():
    F1, F2 = -120.0, 15.0
    w = np.array([[F1, F2, 0, 0, 0, 0]])
    f_a, f_b = forces_planar(w, GEO, z_acc=0.3)
    assert f_a[0] == pytest.approx(-(F1 + MU * F2 + M * G + M * 0.3) / (2 * MU))
    assert f_b[0] == pytest.approx(-(F1 - MU * F2 + M * G + M * 0.3) / (2 * MU))


def test_the_forward_model_is_the_statics_written_here():
    cases = [(60.0, 20.0, LT, LT + LW, 0.02, 0.0, 0.0, (0, 0, 0), 0.0),
             (0.0, 45.0, LT + 0.01, LT + LW, -0.015, 0.7, -0.3, (0.4, -1.1, 0.6), 1.0),
             (30.0, 30.0, LT + LW, LT, 0.01, -1.2, 0.5, (0, 0, -2.0), -1.0)]
    for fa, fb, da, db, th, al, be, acc, spin in cases:
        np.testing.assert_allclose(
            ft_reading(GEO, fa, fb, da, db, theta=th, alpha=al, beta=be, tool_acceleration=acc,
                       spin=spin)[0],
            truth.reading(fa, fb, da, db, theta=th, alpha=al, beta=be, acc=acc, spin=spin),
            atol=1e-9)


def test_eq1_eq2_exact_with_tilt():
    for fa, fb, th in ((60.0, 20.0, 0.02), (0.0, 40.0, -0.015), (25.0, 80.0, 0.01)):
        w = truth.reading(fa, fb, LT, LT + LW, theta=th)
        # by hand: F1 = (f_b - f_a) s - (mu (f_a + f_b) + m g) c, F2 = (f_b - f_a) c + (...) s
        s, c = np.sin(th), np.cos(th)
        assert w[0] == pytest.approx((fb - fa) * s - (MU * (fa + fb) + M * G) * c)
        assert w[1] == pytest.approx((fb - fa) * c + (MU * (fa + fb) + M * G) * s)
        ea, eb = forces_planar(w, GEO, theta=th)
        assert ea[0] == pytest.approx(fa, abs=1e-9) and eb[0] == pytest.approx(fb, abs=1e-9)


def test_eq5_eq6_hand_values_and_reading():
    plus, minus = moments_planar(60.0, 20.0, GEO)
    assert plus == pytest.approx(60 * 0.287 - 20 * 0.337 - 0.145 * 0.015 * 40)   # 10.393
    assert minus == pytest.approx(60 * 0.337 - 20 * 0.287 - 0.145 * 0.015 * 40)
    # the forward model at theta = 0 with A near / B far reads M3 = eq. (5)
    w = ft_reading(GEO, 60.0, 20.0, LT, LT + LW, theta=0.0)
    assert w[0, 5] == pytest.approx(10.393)


def test_sense_and_failure_condition():
    for sense in (1, -1):
        lay = layout("two_point", sense, 80.0, ratio=0.6)
        w = ft_reading(GEO, **lay, theta=0.0)
        f_a, f_b = forces_planar(w, GEO)
        s, ok = sense_planar(w, f_a, f_b, GEO)
        assert s[0] == sense and ok[0]
    # eq. (8): f_a = -f_b makes both computed moments equal -> reported, not guessed
    w = np.array([[-M * G, 0.0, 0, 0, 0, 1.0]])
    s, ok = sense_planar(w, np.array([30.0]), np.array([-30.0]), GEO)
    assert s[0] == 0 and not ok[0]


def test_d_value_eq12_states():
    single_a = ft_reading(GEO, **layout("single", 1, 50.0, side=-1), theta=0.0)
    single_b = ft_reading(GEO, **layout("single", 1, 50.0, side=1), theta=0.0)
    line = ft_reading(GEO, **layout("line", 1, 50.0, line_position=0.3), theta=0.0)
    two = ft_reading(GEO, **layout("two_point", 1, 50.0, ratio=0.5), theta=0.0)
    d = d_value_planar(np.vstack([single_a, single_b, line, two]), GEO)
    assert d[0] == pytest.approx(LT)
    assert d[1] == pytest.approx(LT + LW)
    assert d[2] == pytest.approx(LT + 0.3 * LW)
    # resultant of 50 N at l_t and 25 N at l_t + l_w on opposite sides: (50 lt - 25 (lt+lw)) / 25
    assert d[3] == pytest.approx((50 * LT - 25 * (LT + LW)) / 25)
    assert not LT <= d[3] <= LT + LW


def test_null_contact_without_division():
    w = ft_reading(GEO, 0.0, 0.0, LT, LT + LW, theta=0.0)
    with np.errstate(all="raise"):
        out = PairEstimator().estimate(w)
    assert out.state[0] == "null" and np.isnan(out.d_value[0]) and out.action[0] == "none"
    # eq. (14): M3 = 0 needs f_a / f_b = (l_t + l_w - mu R) / (l_t - mu R), so F2 != 0
    k = null_ratio(GEO)
    assert k == pytest.approx((LT + LW - MU * R) / (LT - MU * R))
    w = ft_reading(GEO, 80.0 * k, 80.0, LT, LT + LW, theta=0.0)
    assert abs(w[0, 5]) < 1e-9 and abs(w[0, 1]) > 10
    assert PairEstimator().estimate(w).state[0] == "two_point"


def test_paper_sensitivities():
    fs = friction_sensitivity(GEO, assumed_mu=np.array([0.1, 0.2]), f_a=120.0)
    np.testing.assert_allclose(fs["d_value"], [0.28633, 0.28783], atol=1e-5)   # sec. 4
    # hand: eq. (3) with a wrong mu: error = f (mu_true / mu - 1) / 2
    np.testing.assert_allclose(fs["f_a_error"], [120 * (1.45 - 1) / 2, 120 * (0.725 - 1) / 2])
    sa = small_angle_deviation(GEO)   # fig. 3: about +-8 N at 1.15 deg
    worst = max(np.abs(sa["da"]).max(), np.abs(sa["db"]).max())
    assert 7.0 < worst < 9.0


def test_spatial_moments_match_eq20_to_26():
    fa, fb, b = 70.0, 30.0, 0.3
    sb, cb = np.sin(b), np.cos(b)
    lf, muR = LT + LW, MU * R
    plus, minus = moments_spatial(fa, fb, GEO, beta=b, spin=1.0)
    exp_plus = [-(fa + fb) * muR,                                                   # eq. (20)
                fa * (LT * sb + MU * LT * cb - muR * sb) + fb * (muR * sb - lf * sb - lf * MU * cb),
                fa * (LT * cb - muR * cb - MU * LT * sb) + fb * (muR * cb - lf * cb + lf * MU * sb)]
    exp_minus = [-(fa + fb) * muR,                                                  # eq. (24)
                 fa * (MU * lf * cb + (lf - muR) * sb) + fb * (muR * sb - MU * LT * cb - LT * sb),
                 fa * ((lf - muR) * cb - MU * lf * sb) + fb * (MU * LT * sb + muR * cb - LT * cb)]
    np.testing.assert_allclose(plus[0], exp_plus, atol=1e-12)
    np.testing.assert_allclose(minus[0], exp_minus, atol=1e-12)


def test_spatial_roundtrip_with_stage_accelerations():
    from forceobs.sim.rigs.pair_rig import load_stage

    stage = load_stage()
    n = 5
    t = np.linspace(0, 1, n)
    w_ = 2 * np.pi
    Q = np.stack([0.01 * np.sin(w_ * t), 0.005 * np.cos(w_ * t), 0.002 * np.sin(2 * w_ * t)], 1)
    V = np.stack([0.01 * w_ * np.cos(w_ * t), -0.005 * w_ * np.sin(w_ * t),
                  0.004 * w_ * np.cos(2 * w_ * t)], 1)
    A = np.stack([-0.01 * w_**2 * np.sin(w_ * t), -0.005 * w_**2 * np.cos(w_ * t),
                  -0.008 * w_**2 * np.sin(2 * w_ * t)], 1)
    plat = stage.dynamics.frame_acceleration_batch(Q, V, A, "platform")[:, :3]
    np.testing.assert_allclose(plat, A, atol=1e-12)        # a Cartesian stage: q'' itself
    ze = np.full(n, 0.05)
    tool = plat + np.c_[np.zeros((n, 2)), ze]
    al, be = 0.6, -0.25
    for sense in (1, -1):
        # two-point contact: A at the near edge and B at the far one for a positive sense
        d_a, d_b = (LT, LT + LW) if sense > 0 else (LT + LW, LT)
        w = np.array([truth.reading(36.0, 90.0, d_a, d_b, alpha=al, beta=be, acc=tool[k], spin=1.0)
                      for k in range(n)])
        fa, fb = forces_spatial(w, GEO, alpha=al, beta=be, platform_acc=plat, ee_z_acc=ze)
        np.testing.assert_allclose(fa, 36.0, atol=1e-9)       # eq. (17)
        np.testing.assert_allclose(fb, 90.0, atol=1e-9)       # eq. (18)
        s, ok = sense_spatial(w, fa, fb, GEO, alpha=al, beta=be, platform_acc=plat)
        assert (s == sense).all() and ok.all()
    single = np.array([truth.reading(0.0, 60.0, LT, LT + LW, alpha=al, beta=be, acc=tool[k])
                       for k in range(n)])                 # 60 N at B, the far edge
    F_R, M_R = resultant_spatial(single, GEO, alpha=al, beta=be, platform_acc=plat)
    np.testing.assert_allclose(F_R, 60.0, atol=1e-9)                   # eq. (35), fixed
    np.testing.assert_allclose(d_value_spatial(F_R, M_R, GEO), LT + LW, atol=1e-12)  # eq. (34)


def test_grid_accuracy_table():
    rows = {r["mu"]: r for r in grid_accuracy(GEO, true_mu=(0.145, 0.10, 0.20))}
    assert rows[0.145]["d_value"] >= 0.99
    for r in rows.values():
        assert r["sense"] == 1.0        # f_a != -f_b everywhere on the grid
        assert r["d_value"] >= 0.99
    # the paper's conclusion: the force-based classification suffers under friction error
    assert rows[0.20]["force_based"] < rows[0.145]["force_based"] - 0.1
    assert rows[0.20]["force_based"] < rows[0.20]["d_value"] - 0.2


def test_update_with_a_window_and_a_changed_angle():
    """The causal moving average by hand: after a switch of contact the window of 2 holds one old
    and one new reading, so F_R is the mean of the two cases' F_R; once the window is full of the
    new case the sample is that case's truth. A sensor turn set between updates is used."""
    tilt = 0.6 * GEO.theta_max
    cases = [("single", 50.0, 0.0, LT, LT + LW, tilt), ("line", 50.0, 0.0, LT + 0.3 * LW, LT, 0.0),
             ("two_point", 60.0, 25.0, LT, LT + LW, tilt),
             ("two_point", 30.0, 70.0, LT + LW, LT, -tilt), ("null", 0.0, 0.0, LT, LT, tilt)]
    est = PairEstimator(window=2)
    prev = None
    for state, fa, fb, da, db, th in cases:
        w, rot = truth.reading(fa, fb, da, db, theta=th), truth.axes(th)
        # F_R: the levelled F2, the lateral forces and the friction the tilt turns into it
        F_R = (fb - fa) * np.cos(th) + MU * (fa + fb) * np.sin(th)
        first = est.update(w, sensor_rotation=rot)
        if prev is not None:
            assert first["F_R"] == pytest.approx((prev + F_R) / 2, abs=1e-9)
        for _ in range(2):
            s = est.update(w, sensor_rotation=rot)
            assert s["state"] == state and s["F_R"] == pytest.approx(F_R, abs=1e-9)
            if state != "null":
                assert s["f_a"] == pytest.approx(fa, abs=1e-9)
                assert s["f_b"] == pytest.approx(fb, abs=1e-9)
            if state == "two_point":
                assert s["sense"] == np.sign(th)
        prev = F_R
    # dynamic: the sensor turned by -0.3 rad after the estimator was built
    est = PairEstimator(environment="dynamic", beta=0.2)
    w = truth.reading(60.0, 25.0, LT, LT + LW, beta=-0.3)
    assert abs(est.update(w)["f_a"] - 60.0) > 1.0          # read with the wrong turn
    est.reset()
    est.beta = -0.3
    s = est.update(w)
    assert s["state"] == "two_point" and s["f_a"] == pytest.approx(60.0, abs=1e-9)
    assert s["f_a_eq"] == pytest.approx(60.0, abs=1e-9) and s["sense"] == 1


def test_classify_d_every_branch():
    b = PairBands.default(GEO)          # null +-3 N / +-0.3 N m, windows +-4 mm, guard 1 mm
    F = np.array([1.0, 1.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0])
    M = np.array([0.1, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    d = np.array([np.nan, np.nan, LT + 0.003, LT + LW - 0.003, LT + 0.02, LT - 0.0045,
                  LT - 0.02, LT + LW + 0.02, np.nan])
    assert list(classify_d(F, M, d, b)) == [
        "null",        # both inside the null bands, d not needed (eq. 13-14)
        "two_point",   # a couple without a net force: f_a = f_b
        "single", "single", "line",
        "ambiguous",   # 0.5 mm into the guard below d1
        "two_point", "two_point", "two_point"]   # outside the guards; d undefined (F_R -> 0)


def test_actions_table1():
    state = np.array(["null", "single", "line", "two_point", "ambiguous", "two_point"])
    F_R = np.array([0.0, -50.0, 40.0, -20.0, 7.0, 5.0])
    fa = np.array([0.0, 50.0, 0.0, 60.0, 0.0, 30.0])
    fb = np.array([0.0, 0.0, 40.0, 40.0, 7.0, 35.0])
    d = np.array([np.nan, 0.287, 0.31, 0.25, 0.2, 0.5])
    sense = np.array([0, 1, 1, 1, 0, 0])
    action, tr, rot = controller_actions(state, F_R, fa, fb, d, sense)
    assert list(action) == ["none", "translate", "translate", "translate_rotate",
                            "translate_resultant", "translate_resultant"]
    np.testing.assert_allclose(tr, [0.0, -50.0, 40.0, -40.0, 7.0, 5.0])   # min(f_a, f_b) = 40
    np.testing.assert_allclose(rot, [0, 0, 0, -20.0 * 0.25, 0, 0])       # -sense |fa-fb| d


def test_calibrate_bands(rng):
    grid = state_grid(GEO)
    w = ft_reading(GEO, grid["f_a"], grid["f_b"], grid["d_a"], grid["d_b"], theta=grid["theta"])
    reps = 20
    W = np.repeat(w, reps, axis=0) + np.hstack([rng.normal(0, 0.2, (len(w) * reps, 3)),
                                                rng.normal(0, 0.01, (len(w) * reps, 3))])
    rot = np.repeat(sensor_rotation(grid["theta"]), reps, axis=0)
    labels = np.repeat(grid["state"], reps)
    raw = PairEstimator().estimate(W, sensor_rotation=rot)
    bands = calibrate_bands(labels, raw.F_R, raw.M_R, raw.d_value, GEO)
    assert bands.d1 < LT < bands.d2 < bands.d3 < LT + LW < bands.d4
    assert bands.a1 < 0 < bands.a2
    out = PairEstimator(bands=bands).estimate(W, sensor_rotation=rot)
    # 0.2 N of noise on 10 N contacts blurs d by ~6 mm: the calibrated bands must beat the defaults
    assert np.mean(out.state == labels) >= max(np.mean(raw.state == labels), 0.96)


@pytest.mark.parametrize("call", [
    lambda: PairEstimator().estimate(np.zeros((4, 5))),
    lambda: PairEstimator().estimate(np.array([[np.nan, 0, 0, 0, 0, 0]])),
    lambda: PairEstimator().update(np.zeros((2, 6))),
    lambda: PairGeometry(l_t=-0.1),
    lambda: PairGeometry(mu=0.0),
    lambda: PairGeometry(r_inner=0.02),
    lambda: ft_reading(GEO, -1.0, 0.0, LT, LT + LW, theta=0.0),
    lambda: ft_reading(GEO, 1.0, 0.0, -LT, LT + LW, theta=0.0),
    lambda: layout("wedged", 1, 10.0),
    lambda: PairBands(-1, 1, -1, 1, 0.3, 0.29, 0.33, 0.34),
    lambda: PairEstimator(environment="space"),
    lambda: PairEstimator(window=0),
    lambda: PairEstimator(environment="dynamic").estimate(np.zeros((3, 6)),
                                                          platform_acc=np.zeros((2, 3))),
])
def test_bad_input_raises(call):
    with pytest.raises(ForceobsError) as info:
        call()
    assert isinstance(info.value, InvalidParameter)
    assert "=" in str(info.value)
