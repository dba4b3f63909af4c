"""Zero-phase smoothing and differentiation of logged joint signals.

Joint accelerations are not logged; the identifier takes them from the velocities with a
Savitzky-Golay differentiator (a local least-squares polynomial, symmetric, hence zero phase) or,
for clean data, central differences. The same window smooths ``v`` and ``tau`` so that every
column of the regression sees the same filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from ..errors import InvalidParameter, LogError

METHODS = ("savgol", "central")


@dataclass(frozen=True)
class Differentiator:
    """How accelerations are obtained from logged velocities.

    Attributes:
        method: ``"savgol"`` (Savitzky-Golay, zero phase) or ``"central"`` (central differences,
            no smoothing).
        window: Savitzky-Golay window length in s (rounded to an odd number of samples).
        order: Polynomial order of the Savitzky-Golay fit (>= 2 for a derivative).
    """

    method: str = "savgol"
    window: float = 0.05
    order: int = 3

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InvalidParameter("method", self.method, f"use one of {', '.join(METHODS)}")
        if not (np.isfinite(self.window) and self.window > 0):
            raise InvalidParameter("window", self.window, "must be a positive duration in s")
        if self.order < 1:
            raise InvalidParameter("order", self.order, "must be >= 1 (3 is a good default)")

    def samples(self, dt: float) -> int:
        """Window length in samples (odd, larger than the order)."""
        n = int(round(self.window / dt))
        n += 1 - n % 2
        return max(n, self.order + 2 + (self.order + 1) % 2)

    def smooth(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Zero-phase smoothed copy of ``x`` (N, n) (unchanged for ``central``)."""
        x = np.asarray(x, float)
        if self.method == "central":
            return x.copy()
        return savgol_filter(x, self._checked(len(x), dt), self.order, axis=0, mode="interp")

    def derivative(self, x: np.ndarray, dt: float) -> np.ndarray:
        """Time derivative of ``x`` (N, n) sampled every ``dt`` s, same shape."""
        x = np.asarray(x, float)
        if self.method == "central":
            return np.gradient(x, dt, axis=0)
        return savgol_filter(x, self._checked(len(x), dt), self.order, deriv=1, delta=dt,
                             axis=0, mode="interp")

    def _checked(self, n: int, dt: float) -> int:
        w = self.samples(dt)
        if w > n:
            raise LogError(f"{n} samples are fewer than the {w}-sample differentiator window "
                           f"({self.window} s); log longer or pass a shorter window", column="t")
        return w


def uniform_step(t: np.ndarray, tolerance: float = 1e-3) -> float:
    """The sample interval of a uniformly sampled time vector, in s.

    Raises:
        LogError: The intervals vary by more than ``tolerance`` (relative); resample first.
    """
    h = np.diff(np.asarray(t, float))
    dt = float(np.median(h))
    bad = np.flatnonzero(np.abs(h - dt) > tolerance * dt)
    if bad.size:
        raise LogError(f"sampling is not uniform (interval {h[bad[0]]:.6g} s vs median {dt:.6g} s);"
                       " resample the log to a constant step", column="t", row=int(bad[0]) + 1)
    return dt
