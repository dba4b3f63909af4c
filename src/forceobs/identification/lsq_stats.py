"""Standard errors and confidence intervals of least-squares parameters from time series.

Regression rows of a smoothed, densely sampled log are not independent: the smoothing window and
any unmodelled dynamics correlate neighbouring residuals, and the textbook covariance
``sigma^2 (A^T A)^-1`` is then far too optimistic. :func:`hac_covariance` gives the
heteroscedasticity and autocorrelation consistent (Newey-West, Bartlett weights) covariance

    cov = (A^T A)^-1  S  (A^T A)^-1,   S = sum_{|l| <= L} (1 - |l| / (L + 1)) sum_k u_k u_{k-l}^T,

with ``u_k = a_k e_k`` the score of row ``k`` (rows ordered in time, one group per series).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats


def hac_covariance(groups: Sequence[tuple[np.ndarray, np.ndarray]], lags: int) -> np.ndarray:
    """Newey-West covariance of LS parameters from time-ordered groups of rows.

    Args:
        groups: ``(A_g, e_g)`` per time series: regressor rows (n_g, p) in time order with masked
            samples set to zero, and their residuals (n_g,) (zero where masked).
        lags: Largest lag ``L`` in samples (0 gives White's heteroscedastic covariance).

    Returns:
        Covariance (p, p) of the parameter estimate.
    """
    p = groups[0][0].shape[1]
    AtA = np.zeros((p, p))
    S = np.zeros((p, p))
    for A, e in groups:
        AtA += A.T @ A
        S += long_run_scores(A * e[:, None], lags)
    inv = np.linalg.pinv(AtA)
    return inv @ S @ inv


def long_run_scores(U: np.ndarray, lags: int) -> np.ndarray:
    """Bartlett-weighted long-run covariance ``S`` of time-ordered scores ``U`` (n, p).

    When several equations share parameters (all joints of a rigid-body fit), sum their scores
    per time sample first, so that the correlation between joints at the same time counts too.
    """
    S = U.T @ U
    for lag in range(1, min(lags, len(U) - 1) + 1):
        w = 1.0 - lag / (lags + 1.0)
        G = U[lag:].T @ U[:-lag]
        S += w * (G + G.T)
    return S


def t_quantile(confidence: float, dof: int) -> float:
    """Two-sided Student-t quantile for a ``confidence`` interval with ``dof`` degrees of
    freedom."""
    return float(stats.t.ppf(0.5 * (1.0 + confidence), max(dof, 1)))
