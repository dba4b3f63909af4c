"""Standard errors and confidence intervals of least-squares parameters from time series.

Rows of a smoothed log are correlated, so ``sigma^2 (A^T A)^-1`` is too optimistic:
:func:`hac_covariance` (Newey-West, Bartlett weights, scores ``u_k = a_k e_k`` in time order)
and the block covariances over contiguous blocks. docs/friction.md.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from forceobs.friction.models import bounded_lstsq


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


def bounded_fit(A: np.ndarray, b: np.ndarray, used: np.ndarray, *, n_nonneg: int = 2,
                lags: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Bounded fit ``min |A x - b|`` over the ``used`` rows, ``x[:n_nonneg] >= 0`` (``Fc, Fv``).

    Args:
        A, b: Rows (n, p) in time order; targets (n,).
        used: Rows in the fit (n,) bool; the others count as zero rows (keeping the lags' order).
        lags: Newey-West lags in rows; ``None``: no covariance.

    Returns:
        ``x (p,)``, the residual ``e (n,)`` (0 on unused rows) and the covariance (p, p) scaled
        by ``n / (n - p)`` over the used rows, or ``None``.
    """
    x = bounded_lstsq(A[used], b[used], n_nonneg)
    e = np.where(used, b - A @ x, 0.0)
    if lags is None:
        return x, e, None
    m = int(used.sum())
    cov = hac_covariance([(np.where(used[:, None], A, 0.0), e)], lags)
    return x, e, cov * m / max(m - A.shape[1], 1)


def block_covariance(groups: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]
                     ) -> tuple[np.ndarray, int]:
    """Cluster-robust covariance (CV1) of LS parameters, contiguous blocks of samples as clusters.

    ``cov = B / (B - 1) (A^T A)^-1 (sum_b U_b U_b^T) (A^T A)^-1``, ``U_b`` the sum of the scores
    ``a_k e_k`` over block ``b``: model error stays correlated over seconds, block sums do not.

    Args:
        groups: ``(A_g, e_g, block_g)`` per series: rows (n_g, p), residuals (n_g,) (both zero
            where masked) and the block index of each row (n_g,), ints from 0.

    Returns:
        The covariance (p, p) and the number of blocks with a usable row (``B - 1`` dof).
    """
    p = groups[0][0].shape[1]
    AtA = np.zeros((p, p))
    S = np.zeros((p, p))
    total = 0
    for A, e, block in groups:
        AtA += A.T @ A
        used = np.abs(A).sum(axis=1) > 0
        ids = np.unique(block[used])
        U = np.zeros((int(block.max()) + 1, p))
        np.add.at(U, block, A * e[:, None])
        U = U[ids]
        S += U.T @ U
        total += len(ids)
    inv = np.linalg.pinv(AtA)
    return inv @ S @ inv * total / max(total - 1, 1), total


def jackknife_block_covariance(A: np.ndarray, e: np.ndarray, block: np.ndarray
                               ) -> tuple[np.ndarray, int]:
    """Delete-a-block jackknife covariance of LS parameters (CV3; MacKinnon, Nielsen & Webb 2023).

    ``cov = (B - 1) / B sum_b d_b d_b^T`` with ``d_b = -(A^T A - A_b^T A_b)^-1 A_b^T e_b``. Unlike
    :func:`block_covariance` it accounts for each block's leverage (docs/friction.md).

    Args:
        A, e: Rows (n, p) and residuals (n,), zero where masked.
        block: Block index of each row (n,), ints from 0.

    Returns:
        The covariance (p, p) and the number of blocks with a usable row.
    """
    p = A.shape[1]
    AtA = A.T @ A
    used = np.abs(A).sum(axis=1) > 0
    ids = np.unique(block[used])
    S = np.zeros((p, p))
    for b in ids:
        m = used & (block == b)
        Ab = A[m]
        d = -np.linalg.pinv(AtA - Ab.T @ Ab) @ (Ab.T @ e[m])
        S += np.outer(d, d)
    g = len(ids)
    return S * (g - 1) / max(g, 1), g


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
    from scipy import stats

    return float(stats.t.ppf(0.5 * (1.0 + confidence), max(dof, 1)))
