"""Cylindrical pair beyond the paper: friction direction, near-null two-point contact, saturation,
rotation checks, per-sample angles and the mu-free split of f_a, f_b.

Ground truth: rigid-body statics of the sleeve written here (planar, alpha = beta = 0), not the
package's forward model.
"""

from __future__ import annotations

import numpy as np
import pytest

from forceobs.errors import InvalidParameter
from forceobs.sensors.pair.estimator import PairEstimator
from forceobs.sensors.pair.model import PairGeometry, ft_reading

GEO = PairGeometry()
LT, LW, MU, R, M, G, LG = 0.287, 0.050, 0.145, 0.015, 9.513, 9.81, 0.10


def sleeve_reading(f_a, f_b, d_a, d_b, theta, *, mu=MU, motion=1.0, l_g=LG, mass=M):
    """What the sensor reads (sensor axes, moment about its origin) for normal forces ``f_a``
    (pushing +x... on the -x wall: the shaft pushes the sleeve towards -x) and ``f_b`` (towards
    +x) at depths ``d_a, d_b`` on the sleeve tilted by ``theta`` about world y; sliding friction
    ``mu f`` against the motion (+1 up: friction down); weight at ``l_g``. Planar: x lateral,
    z up, the sensor's F1 along the sleeve axis (up), F2 the tilted lateral, F3 = y."""
    c, s = np.cos(theta), np.sin(theta)
    e1 = np.array([s, 0.0, c])          # sleeve axis, rotated from z towards +x
    e2 = np.array([c, 0.0, -s])
    e3 = np.cross(e1, e2)
    f_tot, m_tot = np.zeros(3), np.zeros(3)
    for f, d, side in ((f_a, d_a, -1.0), (f_b, d_b, 1.0)):
        point = -d * e1 + side * R * e2
        force = np.array([side * f, 0.0, -motion * mu * f])
        f_tot += force
        m_tot += np.cross(point, force)
    weight = np.array([0.0, 0.0, -mass * G])
    f_tot += weight
    m_tot += np.cross(-l_g * e1, weight)
    Rs = np.column_stack([e1, e2, e3])
    return np.r_[Rs.T @ f_tot, Rs.T @ m_tot], Rs


def _cases(motion: float):
    """(true state, f_a, f_b, d_a, d_b, theta) over single, line and two-point contacts."""
    tm = GEO.theta_max
    rows = []
    for f in (10.0, 30.0, 80.0):
        for tilt in (0.3, 0.9):
            rows.append(("single", f, 0.0, LT, LT + LW, tilt * tm))
            rows.append(("single", 0.0, f, LT, LT + LW, -tilt * tm))
            for k in (0.3, 2.5):
                rows.append(("two_point", f, k * f, LT, LT + LW, tilt * tm))
                rows.append(("two_point", f, k * f, LT + LW, LT, -tilt * tm))
        rows.append(("line", f, 0.0, LT + 0.4 * LW, LT, 0.0))
        rows.append(("null", 0.0, 0.0, LT, LT, 0.3 * tm))
    out = []
    for st, fa, fb, da, db, th in rows:
        w, Rs = sleeve_reading(fa, fb, da, db, th, motion=motion)
        out.append((st, fa, fb, w, Rs))
    return out


def test_independent_statics_agree_with_the_forward_model():
    w, _ = sleeve_reading(40.0, 25.0, LT, LT + LW, 0.01, motion=-1.0)
    ref = ft_reading(GEO, 40.0, 25.0, LT, LT + LW, theta=0.01, motion=-1.0)[0]
    np.testing.assert_allclose(w, ref, atol=1e-9)


def test_lowering_the_sleeve_takes_the_friction_direction_from_the_motion():
    cases = _cases(-1.0)
    W = np.array([c[3] for c in cases])
    rot = np.array([c[4] for c in cases])
    truth = np.array([c[0] for c in cases])
    fa, fb = np.array([c[1] for c in cases]), np.array([c[2] for c in cases])
    est = PairEstimator()
    fixed = est.estimate(W, sensor_rotation=rot, motion=-1.0)
    by_vel = est.estimate(W, sensor_rotation=rot, ee_z_vel=np.full(len(W), -0.0025))
    np.testing.assert_array_equal(fixed.state, by_vel.state)
    assert np.mean(fixed.state == truth) == 1.0
    touching = truth != "null"
    assert np.max(np.abs(fixed.f_a - fa)[touching]) < 2.0
    assert np.max(np.abs(fixed.f_b - fb)[touching]) < 2.0
    # the paper's fixed (upward) friction gets lowering wrong
    up = est.estimate(W, sensor_rotation=rot)
    assert np.mean(up.state == truth) < 0.9
    assert np.max(np.abs(up.f_a_eq - fa)[touching]) > 50.0
    # standstill holds the last direction
    v = np.array([-0.002, 0.0, 0.0, 0.002])
    out = est.estimate(W[:4], sensor_rotation=rot[:4], ee_z_vel=v)
    np.testing.assert_array_equal(out.motion, [-1, -1, -1, 1])
    np.testing.assert_array_equal(out.moving, [True, False, False, True])


def test_mu_free_split_with_the_sensor_rotation_when_mu_is_wrong():
    tm = GEO.theta_max
    for true_mu in (0.145, 0.20, 0.10):
        for fa, fb, da, db, th in ((60.0, 25.0, LT, LT + LW, tm), (20.0, 70.0, LT + LW, LT, -tm),
                                   (45.0, 0.0, LT, LT + LW, 0.8 * tm)):
            w, Rs = sleeve_reading(fa, fb, da, db, th, mu=true_mu)
            out = PairEstimator().estimate(w[None], sensor_rotation=Rs)
            assert abs(out.f_a[0] - fa) < 2.0 and abs(out.f_b[0] - fb) < 2.0, (true_mu, fa, fb)
            assert abs(out.theta[0] - th) < 1e-9
    # the paper's eq. 3-4 at the nominal mu miss by tens of newtons when the true mu is 0.2
    w, Rs = sleeve_reading(60.0, 25.0, LT, LT + LW, tm, mu=0.20)
    out = PairEstimator().estimate(w[None], sensor_rotation=Rs)
    assert abs(out.f_a_eq[0] - 60.0) > 10.0


def test_small_two_point_contact_near_eq14_ratio_is_not_null():
    ratio = (LT + LW - MU * R) / (LT - MU * R)         # eq. 14: M3 = 0 for f_a / f_b = ratio
    f_b = 10.0
    w, Rs = sleeve_reading(ratio * f_b, f_b, LT, LT + LW, 0.0)
    assert abs(w[1]) < 3.0 and abs(w[5]) < 1e-9          # inside the null bands
    out = PairEstimator().estimate(w[None], sensor_rotation=Rs)
    assert out.state[0] == "two_point" and out.action[0] == "translate_rotate"
    assert out.sense[0] == 1
    assert abs(out.f_a[0] - ratio * f_b) < 1.0 and abs(out.f_b[0] - f_b) < 1.0
    # a real null contact with sensor noise stays null
    rng = np.random.default_rng(3)
    null, Rn = sleeve_reading(0.0, 0.0, LT, LT, 0.004)
    noisy = null + np.hstack([rng.normal(0, 0.1, (200, 3)), rng.normal(0, 0.005, (200, 3))])
    assert np.all(PairEstimator().estimate(noisy, sensor_rotation=Rn).state == "null")


def test_saturation_from_the_sensor_range_is_flagged():
    # a Mini45 (SI-580-20) saturates at 20 N m: an 80 N single-point contact at l_t makes 23 N m
    w, Rs = sleeve_reading(80.0, 0.0, LT, LT + LW, 0.5 * GEO.theta_max)
    assert abs(w[5]) > 20.0
    clipped = np.clip(w, -np.array([1160, 580, 580, 20, 20, 20.0]),
                      np.array([1160, 580, 580, 20, 20, 20.0]))
    out = PairEstimator(ranges="mini45").estimate(np.array([clipped, w * 0.1]),
                                                  sensor_rotation=Rs)
    assert out.saturated.tolist() == [True, False]
    assert out.state[0] == "saturated" and out.action[0] == "translate_resultant"
    assert out.state[1] != "saturated"
    # unflagged, the clipped sample is classified as if it were measured
    assert PairEstimator().estimate(clipped[None], sensor_rotation=Rs).state[0] != "saturated"
    with pytest.raises(InvalidParameter, match="ranges"):
        PairEstimator(ranges=(1, 2, 3))
    with pytest.raises(InvalidParameter, match="ranges"):
        PairEstimator(ranges="mini99")


def test_rotations_are_checked_and_angles_vary_per_sample():
    w, Rs = sleeve_reading(30.0, 0.0, LT, LT + LW, 0.01)
    with pytest.raises(InvalidParameter, match="not a rotation"):
        PairEstimator().estimate(w[None], sensor_rotation=np.zeros((3, 3)))
    with pytest.raises(InvalidParameter, match="not a rotation"):
        PairEstimator().estimate(w[None], sensor_rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidParameter, match="per-sample"):
        PairEstimator(alpha=np.array([0.1, 0.2]))
    import pair_truth as truth

    # 40 N at A's near edge, the sleeve tilted by 0.01 rad, another contact plane and sensor turn
    # per sample (readings from the statics in tests/pair_truth.py)
    al, be = np.array([0.1, 0.4, -0.3]), np.array([0.2, -0.1, 0.3])
    W = np.array([truth.reading(40.0, 0.0, LT, LT + LW, theta=0.01, alpha=a, beta=b)
                  for a, b in zip(al, be, strict=True)])
    rot = np.array([truth.axes(0.01, a, b) for a, b in zip(al, be, strict=True)])
    est = PairEstimator(environment="dynamic")
    both = est.estimate(W, sensor_rotation=rot, alpha=al, beta=be)
    assert both.state.tolist() == ["single"] * 3
    np.testing.assert_allclose(both.f_a, 40.0, atol=1e-9)
    fixed = PairEstimator(environment="dynamic", alpha=al[0], beta=be[0]).estimate(
        W, sensor_rotation=rot)                        # the first angles for all: wrong after
    assert abs(fixed.f_a[0] - 40.0) < 1e-9 and np.abs(fixed.f_a[1:] - 40.0).min() > 0.1
    for k in range(3):
        s = est.update(W[k], sensor_rotation=rot[k], alpha=al[k], beta=be[k])
        assert s["state"] == "single" and abs(s["f_a"] - 40.0) < 1e-9


def test_update_and_estimate_on_every_branch_against_the_statics(rng):
    """Every state, both senses, a friction direction held through standstills, saturation, per
    sample angles and stage accelerations: each sample's state, sense, direction and forces are
    the truth of the case (readings from tests/pair_truth.py), by update and by estimate."""
    import pair_truth as truth

    from forceobs.demos.pair_evaluation import state_grid

    grid = state_grid(GEO)
    n = len(grid["state"])
    vel = rng.choice([-0.002, 0.0, 0.002], n, p=[0.4, 0.2, 0.4])
    held = np.maximum.accumulate(np.where(vel != 0, np.arange(n), -1))
    motion = np.where(held >= 0, np.sign(vel[np.maximum(held, 0)]), 1.0)   # standstill: the last
    ranges = np.array([120.0, 100.0, 400.0, 25.0, 25.0, 25.0])
    for env in ("static", "dynamic"):
        dyn = env == "dynamic"
        al = rng.uniform(-0.5, 0.5, n) if dyn else np.zeros(n)
        be = rng.uniform(-0.4, 0.4, n) if dyn else np.zeros(n)
        plat = rng.normal(0, 0.5, (n, 3)) if dyn else np.zeros((n, 3))
        ze = rng.normal(0, 0.2, n) if dyn else np.zeros(n)
        # the planar case is tilted and levelled; the spatial equations assume theta ~ 0
        th = np.zeros(n) if dyn else grid["theta"]
        tool = plat + np.c_[np.zeros((n, 2)), ze]
        w = np.array([truth.reading(grid["f_a"][k], grid["f_b"][k], grid["d_a"][k],
                                    grid["d_b"][k], theta=th[k], alpha=al[k], beta=be[k],
                                    acc=tool[k], motion=motion[k]) for k in range(n)])
        rot = np.array([truth.axes(th[k], al[k], be[k]) for k in range(n)])
        sat = (np.abs(w) >= 0.98 * ranges).any(axis=1)
        assert 0 < sat.sum() < n / 4
        est = PairEstimator(environment=env, spin=0.0, ranges=ranges)
        stream = [est.update(w[k], sensor_rotation=rot[k], ee_z_vel=vel[k], alpha=al[k],
                             beta=be[k], ee_z_acc=ze[k], platform_acc=plat[k] if dyn else None)
                  for k in range(n)]
        batch = est.estimate(w, sensor_rotation=rot, ee_z_vel=vel, alpha=al, beta=be,
                             ee_z_acc=ze, platform_acc=plat if dyn else None)
        state = np.where(sat, "saturated", grid["state"])
        action = np.select([state == "null", state == "two_point", state == "saturated"],
                           ["none", "translate_rotate", "translate_resultant"], "translate")
        two = grid["state"] == "two_point"
        for out in ({k: np.array([s[k] for s in stream]) for k in stream[0]}, batch.arrays()):
            assert out["state"].tolist() == state.tolist()
            assert out["action"].tolist() == action.tolist()
            np.testing.assert_array_equal(out["sense"][two], grid["sense"][two])
            np.testing.assert_array_equal(out["motion"], motion)
            np.testing.assert_array_equal(out["moving"], vel != 0)
            np.testing.assert_array_equal(out["saturated"], sat)
            ok = ~sat & (grid["state"] != "null")
            np.testing.assert_allclose(out["f_a"][ok], grid["f_a"][ok], atol=1e-9)
            np.testing.assert_allclose(out["f_b"][ok], grid["f_b"][ok], atol=1e-9)
            np.testing.assert_allclose(out["theta"], th, atol=1e-12)
            if dyn:                       # eq. (17)-(18) hold exactly at theta = 0
                np.testing.assert_allclose(out["f_a_eq"][ok], grid["f_a"][ok], atol=1e-9)
            # the resultant on the contact plane, by hand: the lateral forces and the friction
            # the tilt turns into the sensor's F2 (levelled: no weight)
            fa, fb = grid["f_a"], grid["f_b"]
            F_R = (fb - fa) * np.cos(th) + motion * MU * (fa + fb) * np.sin(th)
            np.testing.assert_allclose(out["F_R"][~sat], F_R[~sat], atol=1e-9)
            # Table 1: translate by the smaller force along the resultant, rotate by
            # |f_a - f_b| d against the sense
            k2 = two & ~sat & (np.abs(F_R) > 1e-6)
            np.testing.assert_allclose(out["translation"][k2],
                                       (np.sign(F_R) * np.minimum(fa, fb))[k2], atol=1e-9)
            np.testing.assert_allclose(
                out["rotation"][k2], -grid["sense"][k2] * np.abs(grid["f_a"] - grid["f_b"])[k2]
                * np.abs(out["d_value"][k2]), atol=1e-9)
    with pytest.raises(InvalidParameter, match="not a rotation"):
        PairEstimator().update(w[0], sensor_rotation=np.zeros((3, 3)))
    with pytest.raises(InvalidParameter, match="reading"):
        PairEstimator().update(np.zeros(5))
    with pytest.raises(InvalidParameter, match="reading"):
        PairEstimator().update(np.zeros((2, 6)))


def test_cli_estimate_takes_the_tool_the_bands_the_sensor_and_the_motion(tmp_path):
    from forceobs.cli import main

    tm = GEO.theta_max
    rows = [(12.0, 0.0, LT, LT + LW, tm), (0.0, 12.0, LT, LT + LW, -tm),
            (15.0, 0.0, LT + LW, LT, -tm), (0.0, 15.0, LT + LW, LT, tm)]
    truth = ["single"] * 4
    W, Rs = zip(*(sleeve_reading(*r, l_g=0.25, mass=6.0, motion=-1.0) for r in rows),
                strict=True)
    log = tmp_path / "ft.npz"
    np.savez(log, reading=np.array(W), sensor_rotation=np.array(Rs),
             ee_z_vel=np.full(4, -0.002))
    out = tmp_path / "est.npz"
    assert main(["pair", "estimate", str(log), "--out", str(out), "--mass", "6", "--l-g",
                 "0.25"]) == 0
    with np.load(out) as z:
        assert z["state"].tolist() == truth
        np.testing.assert_allclose(z["f_a"] + z["f_b"], [12, 12, 15, 15], atol=0.5)
        assert z["motion"].tolist() == [-1.0] * 4
    # the default tool (9.513 kg, l_g 0.10 m) levels the wrong weight: the states go wrong
    assert main(["pair", "estimate", str(log), "--out", str(out)]) == 0
    with np.load(out) as z:
        assert z["state"].tolist() != truth
    # a sensor range and narrower bands
    assert main(["pair", "estimate", str(log), "--out", str(out), "--mass", "6", "--l-g",
                 "0.25", "--sensor", "mini45-si-290-10", "--band-force", "1",
                 "--d-window", "0.002", "--min-force", "2"]) == 0
    with np.load(out) as z:
        assert z["saturated"].tolist() == [False] * 4
    for bad in (["--l-g", "-1"], ["--mass", "0"], ["--band-force", "nan"],
                ["--d-window", "0.1"], ["--sensor", "mini99"]):
        assert main(["pair", "estimate", str(log), "--out", str(tmp_path / "x.npz"), *bad]) == 2
    assert not (tmp_path / "x.npz").exists()

