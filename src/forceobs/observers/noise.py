"""The residual's noise: robust spreads, the two kinds of innovation noise (white torque noise,
differenced velocity noise) and their variance through the observer's filter, in N m
(docs/detection.md). Below detection and the gain choice, which both read it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.observers.residual import METHODS, filter_coefficients, gains_vector

#: Normal-distribution factor turning a median absolute deviation into a standard deviation.
MAD_TO_SIGMA = 1.4826


#: Clip of the robust spread (in its own standard deviations) of :func:`clipped_sigma`.
CLIP = 4.0
#: Share of a normal variance within +-CLIP sigma (the clipped variance's correction).
_CLIP_SHARE = 0.998866


def clipped_sigma(x: np.ndarray, iterations: int = 5) -> float:
    """Standard deviation of the bulk of ``x`` (1-D): the spread within ``CLIP`` of its own
    standard deviation about the median, started from the median absolute deviation and
    iterated. Blind to sparse large values (contact transients) like the MAD, but unbiased for
    noise that is not normal (a quantisation step, occasional counts) as long as its tails stay
    within the clip."""
    x = np.asarray(x, float)
    x = x - np.median(x)
    s = MAD_TO_SIGMA * float(np.median(np.abs(x)))
    if s == 0.0:
        s = float(np.sqrt(np.mean(x * x)))
    for _ in range(iterations):
        keep = np.abs(x) <= CLIP * s
        if not keep.any():
            break
        x = x - x[keep].mean()
        s_new = float(np.sqrt(np.mean(x[keep] ** 2) / _CLIP_SHARE))
        if abs(s_new - s) <= 1e-9 * s_new:
            return s_new
        s = s_new
    return s


#: Order of the differences of block means in :func:`innovation_noise`.
ORDER = 3


def _block_differences(c: np.ndarray, m: int, order: int) -> np.ndarray:
    """``order``-th differences of the overlapping means of ``m`` samples, from cumulative
    sums ``c`` (the sums' ``order + 1``-th differences at spacing ``m``)."""
    from math import comb

    n = len(c) - 1
    k = np.arange(n - (order + 1) * m + 1)
    out = np.zeros(len(k))
    for i in range(order + 2):
        out += (-1) ** (order + 1 - i) * comb(order + 1, i) * c[k + i * m]
    return out / m


def innovation_noise(e: np.ndarray, h: float, gain: float | np.ndarray, method: str = "exact"
                     ) -> np.ndarray:
    """Standard deviation (nv,) in N m of the residual's noise, from its innovations.

    ``e (N - 1, nv)`` is the per-interval torque mismatch the observer filters
    (``r+ = a r + (1 - a) e``), ``h`` the median sample step in s. Torque noise (variance ``A``)
    and velocity noise (``var d = B``, entering as ``d+ - d``) give residual variances
    ``A (1 - a) / (1 + a)`` and ``2 B (1 - a)^2 / (1 + a)``; third differences of means of
    ``m = 1.75 / (1 - a)`` samples (variance ``20 A / m + 70 B / m^2``) read both as the residual's
    variance times ``20 (1 + a) / 1.75``, by :func:`clipped_sigma` at the two whole ``m`` around it,
    interpolated in ``1/m``. Noise correlated over more than ``m`` samples is not separated.

    Raises:
        InvalidParameter: Fewer than ``4 m + 20`` samples at the needed block length.
    """
    e = np.asarray(e, float)
    nv = e.shape[1]
    K = gains_vector(gain, nv)
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    a = np.exp(-K * h) if method == "exact" else 1.0 - K * h
    c = np.concatenate([np.zeros((1, nv)), np.cumsum(e, axis=0)])
    sigma = np.empty(nv)
    from math import comb

    P, Q = comb(2 * ORDER, ORDER), comb(2 * ORDER + 2, ORDER + 1)   # 20, 70 for ORDER 3
    for j in range(nv):
        cA = (1.0 - a[j]) / (1.0 + a[j])                 # residual variance per unit A
        m1 = max(1, int(np.floor(Q / P / (2.0 * (1.0 - a[j])))))
        m2 = m1 + 1
        if len(e) < (ORDER + 1) * m2 + 20:
            raise InvalidParameter("residual", e.shape, f"needs at least "
                                   f"{(ORDER + 1) * m2 + 21} samples "
                                   f"to measure its noise at gain {K[j]:g}; give a longer log "
                                   "or the noise levels instead")
        # read at m as if m were the right length: cA A + 3.5 cA B / m, linear in 1/m; the
        # residual's variance is its value at 1/m* (a convex mix of the two: no amplification)
        est = [clipped_sigma(_block_differences(c[:, j], m, ORDER)) ** 2 * cA * m / P
               for m in (m1, m2)]
        lam = (2.0 * (1.0 - a[j]) * P / Q - 1.0 / m2) / (1.0 / m1 - 1.0 / m2)
        sigma[j] = np.sqrt(max(lam * est[0] + (1.0 - lam) * est[1], 0.0))
    return sigma


def _variance_factors(gain: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Residual variance per unit white (``A``) and per unit differenced (``B``) innovation
    noise at gains ``gain`` (exact discretisation, step ``h``)."""
    a = np.exp(-np.asarray(gain, float) * h)
    return (1.0 - a) / (1.0 + a), 2.0 * (1.0 - a) ** 2 / (1.0 + a)


@dataclass
class InnovationNoise:
    """The two kinds of noise in the observer's innovations ``e = dy / h``, per joint.

    Attributes:
        white: Variance ``A`` (nv,) in N^2 m^2 of the part that is white (torque noise).
        differenced: Variance ``B`` (nv,) in N^2 m^2 of ``d`` in the part ``d+ - d``
            (velocity noise through ``p = M v``).
        dt: Sample step in s.
    """

    white: np.ndarray
    differenced: np.ndarray
    dt: float

    @classmethod
    def measure(cls, e: np.ndarray, h: float, gain: float) -> InnovationNoise:
        """``A`` and ``B`` from the residual's noise measured (:func:`innovation_noise`) at
        ``gain`` and at an eighth of it (or the lowest gain the samples allow), where the two
        kinds weigh differently (``A`` as ``K h``, ``B`` as ``(K h)^2``)."""
        e = np.asarray(e, float)
        k1 = float(gain)
        # the lowest gain whose block length the samples hold: m2 = 1.75 / (1 - a) + 1
        room = max((len(e) - 20) / 4.0 - 1.0, 1.75)
        k_low = -np.log(max(1.0 - 1.75 / room, 1e-12)) / h
        k2 = min(k1, max(k1 / 8.0, 1.001 * k_low))
        v1 = innovation_noise(e, h, k1) ** 2
        cA1, cB1 = _variance_factors(np.array([k1]), h)
        if k2 >= k1 * 0.999:              # too few samples for a second gain: all white
            return cls(v1 / cA1[0], np.zeros_like(v1), float(h))
        v2 = innovation_noise(e, h, k2) ** 2
        cA2, cB2 = _variance_factors(np.array([k2]), h)
        det = cA1[0] * cB2[0] - cA2[0] * cB1[0]
        A = (v1 * cB2[0] - v2 * cB1[0]) / det
        B = (cA1[0] * v2 - cA2[0] * v1) / det
        # the variances are positive: a negative part is none, the other one explains gain's
        A, B = np.where(B < 0, v1 / cA1[0], np.maximum(A, 0.0)), np.where(
            A < 0, v1 / cB1[0], np.maximum(B, 0.0))
        return cls(A, B, float(h))

    def sigma(self, gain: float | np.ndarray) -> np.ndarray:
        """The residual's noise (nv,) in N m at gains ``gain`` (one, or one per joint)."""
        cA, cB = _variance_factors(np.broadcast_to(np.asarray(gain, float),
                                                   self.white.shape), self.dt)
        return np.sqrt(cA * self.white + cB * self.differenced)


def noise_sigma(residual: np.ndarray, t: np.ndarray, gain: float | np.ndarray,
                method: str = "exact") -> np.ndarray:
    """Standard deviation (nv,) in N m of the residual's noise, robust to contact and slow model
    error, right for torque, velocity and position noise alike (docs/detection.md).

    The residual is inverted to the per-interval torque mismatch ``e_k`` it filters
    (``r_k+1 = a r_k + (1 - a) e_k``, ``method`` as the observer's), whose noise
    :func:`innovation_noise` measures and maps back through the filter.
    """
    r = np.asarray(residual, float)
    h = np.diff(np.asarray(t, float))
    K = gains_vector(gain, r.shape[1])
    if method not in METHODS:
        raise InvalidParameter("method", method, f"use one of {', '.join(METHODS)}")
    a, b = filter_coefficients(h, K, method)      # r_k+1 = a r_k + b h e_k
    e = (r[1:] - a * r[:-1]) / (b * h[:, None])
    return innovation_noise(e, float(np.median(h)), K, method)


def runs(flag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in ``flag``."""
    d = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)
