"""Interval rules of identification/lsq_stats.py against simulated data with known parameters."""

from __future__ import annotations

import numpy as np
from scipy import stats

from forceobs.identification.lsq_stats import block_covariance, jackknife_block_covariance


def test_block_jackknife_matches_explicit_refits() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, 120)
    A = np.column_stack([np.sign(x), x, np.ones_like(x)])
    y = A @ [2.0, 1.0, 0.1] + rng.normal(0, 0.3, 120)
    block = np.repeat(np.arange(6), 20)
    b = np.linalg.lstsq(A, y, rcond=None)[0]
    cov, used = jackknife_block_covariance(A, y - A @ b, block)
    # the definition, by refitting without each block
    d = np.array([np.linalg.lstsq(A[block != g], y[block != g], rcond=None)[0] - b
                  for g in range(6)])
    np.testing.assert_allclose(cov, 5 / 6 * d.T @ d, rtol=1e-9, atol=1e-14)
    assert used == 6


def test_block_jackknife_intervals_hold_when_one_block_pins_the_slope() -> None:
    """Eight blocks with a random level each (correlated error, larger at large x); one block
    alone holds the large x that pin the slope. The 95 % t(7) interval of the slope covers the
    true 2.0 in 94 % of 400 draws with the jackknife, 25 % with the cluster-robust CV1 one."""
    rng = np.random.default_rng(0)
    k = stats.t.ppf(0.975, 7)
    hits = {"cv1": 0, "jackknife": 0}
    block = np.repeat(np.arange(8), 50)
    for _ in range(400):
        x = np.concatenate([rng.uniform(0, 1, 50) if g < 7 else rng.uniform(2, 4, 50)
                            for g in range(8)])
        y = 1.0 + 2.0 * x + rng.normal(0, 1, 8)[block] * (1 + x) + rng.normal(0, 0.5, 400)
        A = np.column_stack([np.ones_like(x), x])
        b = np.linalg.lstsq(A, y, rcond=None)[0]
        e = y - A @ b
        for name, (cov, _) in (("cv1", block_covariance([(A, e, block)])),
                               ("jackknife", jackknife_block_covariance(A, e, block))):
            hits[name] += abs(b[1] - 2.0) <= k * np.sqrt(cov[1, 1])
    assert hits["jackknife"] / 400 >= 0.9, hits
    assert hits["cv1"] / 400 < 0.5, hits
