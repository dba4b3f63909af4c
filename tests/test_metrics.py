"""Error metrics of the sweeps (thesis 001, eq. 4.3-4.5) against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from forceobs.errors import InvalidParameter
from forceobs.sensitivity import metrics


def test_mae_rmse_by_hand() -> None:
    e = np.array([[1.0, -2.0], [-3.0, 0.0], [2.0, 2.0], [0.0, 4.0]])
    # column 0: |1|+|3|+|2|+0 = 6 -> 1.5 ; squares 1+9+4+0 = 14 -> sqrt(3.5)
    # column 1: 2+0+2+4 = 8 -> 2.0     ; squares 4+0+4+16 = 24 -> sqrt(6)
    np.testing.assert_allclose(metrics.mae(e), [1.5, 2.0])
    np.testing.assert_allclose(metrics.rmse(e), [np.sqrt(3.5), np.sqrt(6.0)])


def test_metrics_reduce_a_stack_of_levels() -> None:
    e = np.zeros((3, 4, 2))
    e[1] = 1.0
    e[2, :, 1] = [-2.0, 2.0, -2.0, 2.0]
    np.testing.assert_allclose(metrics.mae(e), [[0, 0], [1, 1], [0, 2]])
    np.testing.assert_allclose(metrics.rmse(e), [[0, 0], [1, 1], [0, 2]])


def test_mape_by_hand_and_window() -> None:
    truth = np.array([[10.0], [10.0], [5.0], [-4.0], [8.0]])
    est = np.array([[11.0], [9.0], [5.5], [-5.0], [0.0]])
    # ratios 0.1, 0.1, 0.1, 0.25, 1.0
    np.testing.assert_allclose(metrics.mape(est, truth), [100 * 1.55 / 5])
    win = np.array([True, True, True, True, False])
    np.testing.assert_allclose(metrics.mape(est, truth, win), [100 * 0.55 / 4])


def test_mape_leaves_out_near_zero_truth() -> None:
    truth = np.array([[10.0, 0.0], [10.0, 0.0], [0.5, 0.0]])
    est = np.array([[12.0, 1.0], [10.0, 1.0], [3.0, 1.0]])
    out = metrics.mape(est, truth)            # 0.5 < 10 % of 10 N: left out
    np.testing.assert_allclose(out[0], 100 * (0.2 + 0.0) / 2)
    assert np.isnan(out[1])                   # no usable sample on an all-zero axis
    out = metrics.mape(est, truth, rel_floor=0.01)
    np.testing.assert_allclose(out[0], 100 * (0.2 + 0.0 + 5.0) / 3)
    # an axis whose true force is tiny next to the others has no meaningful MAPE
    side = np.column_stack([truth[:, 0], [0.02, -0.01, 0.03]])
    out = metrics.mape(side + 0.5, side)
    assert np.isfinite(out[0]) and np.isnan(out[1])


def test_mape_rejects_a_window_of_the_wrong_size() -> None:
    with pytest.raises(InvalidParameter, match="window"):
        metrics.mape(np.ones((3, 1)), np.ones((3, 1)), np.ones(2, bool))


def test_contact_window_from_the_flag_is_the_thesis_window() -> None:
    t = np.round(np.arange(0, 5.0001, 0.001), 6)
    flag = (t >= 1.0) & (t <= 4.0)
    w = metrics.contact_window(t, flag, "contact", margin=0.5)
    assert t[w][0] == pytest.approx(1.5) and t[w][-1] == pytest.approx(3.5)
    w = metrics.contact_window(t, flag, (0.0, 2.0))          # explicit, in contact only
    assert t[w][0] == pytest.approx(1.0) and t[w][-1] == pytest.approx(2.0)
    w = metrics.contact_window(t, None, None)                # the thesis' 1.5-3.5 s
    assert w.sum() == 2001


@pytest.mark.parametrize("window,flag", [("contact", None), ((6.0, 7.0), None),
                                         ("bogus", None), ((2.0, 1.0), None)])
def test_contact_window_errors(window, flag) -> None:
    t = np.linspace(0, 5, 501)
    with pytest.raises(InvalidParameter):
        metrics.contact_window(t, flag, window)


def test_parse_window() -> None:
    assert metrics.parse_window("contact") == "contact"
    assert metrics.parse_window("1.5:3.5") == (1.5, 3.5)
    for bad in ("1.5", "a:b", "3:1"):
        with pytest.raises(InvalidParameter, match="--window"):
            metrics.parse_window(bad)


def test_sensitivity_of_a_v_shape() -> None:
    u = np.arange(-10.0, 11.0)
    e = 0.3 * np.abs(u) + 0.05                        # the thesis' S ~ 0.3 N/%
    fit = metrics.sensitivity(u, e)
    assert fit["S"] == pytest.approx(0.3) and fit["E0"] == pytest.approx(0.05)
    assert fit["r2"] == pytest.approx(1.0)
    assert fit["S_neg"] == pytest.approx(0.3) and fit["S_pos"] == pytest.approx(0.3)
    skew = np.where(u < 0, 0.1, 0.5) * np.abs(u)
    fit = metrics.sensitivity(u, skew)
    assert fit["S_neg"] == pytest.approx(0.1) and fit["S_pos"] == pytest.approx(0.5)
    assert fit["S"] == pytest.approx(0.3) and fit["r2"] < 1.0


def test_linear_fit_r2_by_hand() -> None:
    # y = x plus residuals (+1, -1, -1, +1) around the line y = x + 0 (slope 1 exactly)
    x = np.array([0.0, 1.0, 2.0, 3.0])
    y = x + np.array([1.0, -1.0, -1.0, 1.0])
    s, b, r2 = metrics.linear_fit(x, y)
    assert s == pytest.approx(1.0) and b == pytest.approx(0.0)
    ss_tot = np.sum((y - y.mean()) ** 2)
    assert r2 == pytest.approx(1 - 4.0 / ss_tot)


def test_flat_errors_have_no_slope() -> None:
    u = np.arange(-3.0, 4.0)
    s, b, r2 = metrics.linear_fit(np.abs(u), 0.5 + 1e-18 * u)
    assert s == 0.0 and b == pytest.approx(0.5) and np.isnan(r2)


def test_threshold_interpolates_between_levels() -> None:
    u = np.array([-4.0, -2.0, 0.0, 2.0, 4.0])
    m = np.array([20.0, 8.0, 1.0, 6.0, 14.0])
    th = metrics.threshold_level(u, m, 10.0)
    assert th["neg"] == pytest.approx(2 + 2 * (10 - 8) / (20 - 8))
    assert th["pos"] == pytest.approx(2 + 2 * (10 - 6) / (14 - 6))
    assert th["min"] == pytest.approx(2 + 2 * 2 / 12)       # the nearer of the two: 2.33 %
    never = metrics.threshold_level(u, np.ones(5), 10.0)
    assert np.isnan(never["min"])


def test_moving_error_is_the_coulomb_offset() -> None:
    t = np.linspace(0, 1, 1001)
    v = np.column_stack([np.sin(2 * np.pi * t), np.zeros_like(t)])
    e = 0.3 * np.sign(v) + 0.001 * np.cos(40 * t)[:, None]
    out = metrics.moving_error(e, v, t, settle=0.005)
    assert out[0] == pytest.approx(0.3, abs=2e-3)
    assert np.isnan(out[1])                 # joint 2 never moves
