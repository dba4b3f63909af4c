"""Bias of an F/T sensor from a quiet window, and a bias-drift check (thesis 001, sec. 3.2.5).

The thesis captures the unloaded sensor for 8 s at 100 Hz and averages it; the bias "slightly
changes over time", so it is estimated shortly before each measurement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceobs.errors import InvalidParameter, LogError, require_finite


@dataclass(frozen=True)
class BiasEstimate:
    """Mean of a quiet window.

    Attributes:
        mean: Bias (6,), N and N m (subtract it from the readings).
        std: Standard deviation in the window (6,) (the sensor noise).
        samples: Samples averaged.
        rate: Sensor rate in Hz measured in the window.
        window: ``(start, stop)`` in s.
    """

    mean: np.ndarray
    std: np.ndarray
    samples: int
    rate: float
    window: tuple[float, float]

    @property
    def standard_error(self) -> np.ndarray:
        """Standard error of the mean (6,)."""
        return self.std / np.sqrt(self.samples)

    def remove(self, wrench: np.ndarray) -> np.ndarray:
        """Readings minus the bias, (N, 6)."""
        return np.asarray(wrench, float) - self.mean


def check_wrench_series(t: np.ndarray, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Time (N,) and readings (N, k) as float arrays, one reading per time sample.

    Raises:
        LogError: The readings do not match the time samples, or a NaN/inf in ``t`` or
            ``wrench`` (:func:`~forceobs.errors.require_finite` names the row).
    """
    t = np.asarray(t, float)
    w = np.atleast_2d(np.asarray(wrench, float))
    if t.ndim != 1 or len(t) != len(w):
        raise LogError(f"shape {w.shape} does not match {t.shape} time samples", column="wrench")
    require_finite("t", t)
    require_finite("wrench", w)
    return t, w


def estimate_bias(t: np.ndarray, wrench: np.ndarray, start: float | None = None,
                  duration: float = 8.0, min_samples: int = 10) -> BiasEstimate:
    """Bias as the mean over ``[start, start + duration)`` (thesis: 8 s at 100 Hz).

    Args:
        t: Time in s (N,).
        wrench: Readings (N, 6) or (N, k).
        start: Window start in s (default: the first sample).
        duration: Window length in s.
        min_samples: Fewest samples accepted.

    Raises:
        InvalidParameter: The window holds fewer than ``min_samples`` samples.
        LogError: NaN in the readings (names the row).
    """
    t, w = check_wrench_series(t, wrench)
    t0 = float(t[0]) if start is None else float(start)
    if not np.isfinite(duration) or duration <= 0:
        raise InvalidParameter("duration", duration, "must be a positive number of seconds")
    sel = (t >= t0) & (t < t0 + duration)
    n = int(sel.sum())
    if n < min_samples:
        raise InvalidParameter("duration", duration,
                               f"window [{t0:g}, {t0 + duration:g}) s holds {n} samples, needs "
                               f"{min_samples}; lengthen it or check the time axis")
    tw = t[sel]
    rate = (n - 1) / (tw[-1] - tw[0]) if n > 1 and tw[-1] > tw[0] else float("nan")
    return BiasEstimate(w[sel].mean(axis=0), w[sel].std(axis=0, ddof=1), n, float(rate),
                        (t0, t0 + duration))


def bias_drift(t: np.ndarray, wrench: np.ndarray, window: float = 8.0,
               tolerance: np.ndarray | float | None = None) -> dict[str, np.ndarray]:
    """Drift of the bias between the first and the last quiet window of an unloaded record.

    Args:
        t: Time (N,) in s.
        wrench: Unloaded readings (N, 6).
        window: Length of each window in s.
        tolerance: Allowed change per component (N, N m); default 3 standard errors of the
            difference.

    Returns:
        ``change`` (6,), ``rate`` (6,) per s, ``tolerance`` (6,) and ``ok`` (6,) bool.
    """
    t, w = check_wrench_series(t, wrench)
    if t[-1] - t[0] < 2 * window:
        raise InvalidParameter("window", window,
                               f"the record lasts {t[-1] - t[0]:g} s, needs two windows; "
                               "shorten the window")
    a = estimate_bias(t, w, float(t[0]), window)
    b = estimate_bias(t, w, float(t[-1]) - window + 1e-12, window)
    change = b.mean - a.mean
    dt = (b.window[0] + b.window[1] - a.window[0] - a.window[1]) / 2
    tol = (3 * np.hypot(a.standard_error, b.standard_error) if tolerance is None
           else np.broadcast_to(np.asarray(tolerance, float), change.shape))
    return {"change": change, "rate": change / dt, "tolerance": np.asarray(tol, float),
            "ok": np.abs(change) <= tol}
