"""The one ghost-force definition: RMS |f| over moving, observable samples (hand values)."""

from __future__ import annotations

import numpy as np
import pytest

from forceobs.errors import InvalidParameter
from forceobs.observers.uncertainty import ghost_figure
from forceobs.observers.wrench import WrenchEstimate


def estimate():
    f = np.array([[3.0, 4.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0], [6.0, 8.0, 0.0],
                  [0.0, 1.0, 0.0]])
    cond = np.array([2.0, 5.0, 3.0, 50.0, 4.0])
    return WrenchEstimate(f, cond, "tool", "local_world_aligned", "force")


V = np.array([[0.02, 0.0], [0.0, -0.5], [0.005, 0.009], [1.0, 0.0], [0.0, 0.0]])


def test_moving_and_standstill_figures():
    g = ghost_figure(estimate(), V)
    # moving and observable: rows 0 and 1 (|f| 5 and 1); row 3 moves but cond 50 >= 20
    assert g.value == pytest.approx(np.sqrt((25 + 1) / 2)) and g.samples == 2
    assert g.singular == 1 and g.worst_condition == 50.0
    assert "a joint faster than 0.01 rad/s" in g.text() and "2 of 5" in g.text()
    s = ghost_figure(estimate(), V, "standstill")
    assert s.value == pytest.approx(np.sqrt((4 + 1) / 2)) and s.samples == 2
    m = ghost_figure(estimate(), V, mask=np.array([False, True, True, True, True]))
    assert m.value == pytest.approx(1.0)


def test_no_sample_says_why():
    e = estimate()
    e.condition[:] = 1e4
    g = ghost_figure(e, V)
    assert np.isnan(g.value) and "singular" in g.text() and "1e+04" in g.text()
    with pytest.raises(InvalidParameter, match="phase"):
        ghost_figure(e, V, "resting")
    with pytest.raises(InvalidParameter, match="samples"):
        ghost_figure(e, V[:3])


def test_force_band_covers_gaussian_model_error_at_its_level(ulna7):
    """Residuals drawn N(0, sigma_j) independently per joint and mapped by the estimator:
    each axis inside its band on 95 % of the draws (normal quantile 1.96, sampled here)."""
    from forceobs.observers.uncertainty import force_band
    from forceobs.observers.wrench import WrenchEstimator

    rng = np.random.default_rng(11)
    est = WrenchEstimator(ulna7, "tool")
    q = np.tile(ulna7.neutral() + 0.3, (1, 1))
    sigma = np.linspace(0.2, 1.4, 7)
    R = sigma * rng.standard_normal((40000, 7))
    f = est.batch(np.repeat(q, len(R), axis=0), R).values
    band = force_band(est, q, None, sigma)[0]
    assert np.allclose((np.abs(f) <= band).mean(axis=0), 0.95, atol=0.005)
    # a bound adds its worst case: a residual of +-b on joint 3 alone shifts by |P e_3| b
    b = np.zeros((1, 7))
    b[0, 3] = 2.0
    unit = np.zeros((1, 7))
    unit[0, 3] = 1.0
    shift = np.abs(est.batch(q, unit).values[0]) * 2.0
    assert np.allclose(force_band(est, q, b, sigma)[0], band + shift)
    with pytest.raises(InvalidParameter, match="sigma"):
        force_band(est, q, None, sigma[:3])
