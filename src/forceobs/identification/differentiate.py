"""Zero-phase smoothing and differentiation of logged joint signals, on even or uneven clocks.

Savitzky-Golay (or central differences for clean data); the same window smooths ``v`` and
``tau``. On an uneven clock the polynomial is fitted in time (no resampling; ends one-sided as
scipy's ``mode="interp"``); on an even one it equals scipy's filter to round-off.
docs/friction.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from forceobs.errors import InvalidParameter, LogError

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

    def smooth(self, x: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
        """Zero-phase smoothed copy of ``x`` (N, n) (unchanged for ``central``).

        Args:
            x: Samples, (N,) or (N, n).
            dt: The sample interval in s, or the time stamps (N,) of a possibly uneven clock.
        """
        x = np.asarray(x, float)
        if self.method == "central":
            return x.copy()
        step, t = _clock(dt, len(x))
        if t is None:
            return savgol_filter(x, self._checked(len(x), step), self.order, axis=0,
                                 mode="interp")
        return local_polynomial(x, t, self._checked(len(x), step), self.order, deriv=0)

    def derivative(self, x: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
        """Time derivative of ``x`` (N, n), same shape.

        Args:
            x: Samples, (N,) or (N, n).
            dt: The sample interval in s, or the time stamps (N,) of a possibly uneven clock.
        """
        x = np.asarray(x, float)
        step, t = _clock(dt, len(x))
        if self.method == "central":
            return np.gradient(x, step if t is None else t, axis=0)
        if t is None:
            return savgol_filter(x, self._checked(len(x), step), self.order, deriv=1,
                                 delta=step, axis=0, mode="interp")
        return local_polynomial(x, t, self._checked(len(x), step), self.order, deriv=1)

    def _checked(self, n: int, dt: float) -> int:
        w = self.samples(dt)
        if w > n:
            raise LogError(f"{n} samples are fewer than the {w}-sample differentiator window "
                           f"({self.window} s); log longer or pass a shorter window", column="t")
        return w


#: Relative spread of the sample intervals below which a clock counts as even.
EVEN_TOLERANCE = 1e-3


def _clock(dt: float | np.ndarray, n: int) -> tuple[float, np.ndarray | None]:
    """(step, None) for an even clock or a scalar step; (median step, t) for an uneven one."""
    arr = np.asarray(dt, float)
    if arr.ndim == 0:
        return float(arr), None
    if arr.shape != (n,):
        raise InvalidParameter("t", f"shape {arr.shape}", f"needs one time stamp per sample ({n})")
    h = np.diff(arr)
    bad = np.flatnonzero(~(h > 0))
    if bad.size or not np.isfinite(arr).all():
        raise LogError("time must be finite and strictly increasing", column="t",
                       row=int(bad[0]) + 1 if bad.size else None)
    step = float(np.median(h))
    even = bool(np.all(np.abs(h - step) <= EVEN_TOLERANCE * step))
    return step, None if even else arr


def clock_summary(t: np.ndarray) -> dict[str, float | bool]:
    """Median, smallest and largest step of a clock in s, and whether it counts as even."""
    h = np.diff(np.asarray(t, float))
    step = float(np.median(h))
    return {"even": bool(np.all(np.abs(h - step) <= EVEN_TOLERANCE * step)), "median_dt": step,
            "min_dt": float(h.min()), "max_dt": float(h.max())}


def local_polynomial(x: np.ndarray, t: np.ndarray, window: int, order: int, *,
                     deriv: int = 0, chunk: int = 1024) -> np.ndarray:
    """Savitzky-Golay on an uneven clock: per sample, a least-squares polynomial in time.

    The degree-``order`` fit over the ``window`` samples centred on ``k`` (shifted inwards at the
    ends) gives its value (``deriv=0``) or first derivative (``deriv=1``) at ``t_k``.

    Args:
        x: Samples, (N,) or (N, n); ``t``: time stamps in s, (N,), strictly increasing.
        window: Samples per fit (``order + 1 <= window <= N``).
        chunk: Samples per vectorised block (memory ~ chunk x window x (order + 1)).

    Returns:
        Array of the shape of ``x``.
    """
    x = np.asarray(x, float)
    t = np.asarray(t, float)
    flat = x.reshape(len(x), -1)
    n = len(t)
    if not order + 1 <= window <= n:
        raise InvalidParameter("window", window, f"needs {order + 1} <= window <= {n} samples")
    if deriv not in (0, 1):
        raise InvalidParameter("deriv", deriv, "use 0 (value) or 1 (first derivative)")
    start, weights = _weights(t, window, order, deriv, chunk)
    # sum over the window's offsets: away from the log's ends sample k's window starts at
    # k - window // 2, so offset j reads the signal shifted by j (one multiply-add over the
    # whole log per offset, no (N, window, n) gather); the few end samples, whose windows are
    # shifted inwards, by their own gather
    out = np.zeros_like(flat)
    half = window // 2
    lo, hi = half, n - (window - 1 - half)              # samples with a centred window
    if hi > lo:
        for j in range(window):
            out[lo:hi] += weights[lo:hi, j, None] * flat[lo - half + j:hi - half + j]
    ends = np.r_[0:min(lo, n), max(hi, lo):n]
    if ends.size:
        idx = start[ends, None] + np.arange(window)
        out[ends] = np.einsum("bw,bwn->bn", weights[ends], flat[idx])
    return out.reshape(x.shape)


#: The last few weight sets (one log's v, tau and q share them); key: clock bytes and filter.
_WEIGHTS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _weights(t: np.ndarray, window: int, order: int, deriv: int,
             chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """First sample (N,) and weights (N, window) of each sample's local polynomial fit."""
    key = (t.tobytes(), window, order, deriv)  # the bytes themselves: no false hit
    if key in _WEIGHTS:
        return _WEIGHTS[key]
    n = len(t)
    start = np.clip(np.arange(n) - window // 2, 0, n - window)
    unit = np.zeros(order + 1)
    unit[deriv] = 1.0
    weights = np.empty((n, window))
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        tw = t[start[a:b, None] + np.arange(window)]              # (B, w)
        scale = 0.5 * (tw[:, -1] - tw[:, 0])                     # conditioning: u in ~[-1, 1]
        u = (tw - t[a:b, None]) / scale[:, None]
        V = np.empty(u.shape + (order + 1,))                     # (B, w, p + 1): u^0..u^p
        V[..., 0] = 1.0
        for i in range(1, order + 1):
            V[..., i] = V[..., i - 1] * u
        G = np.einsum("bwi,bwj->bij", V, V)
        sol = np.linalg.solve(G, np.broadcast_to(unit, (b - a, order + 1))[..., None])[..., 0]
        weights[a:b] = np.einsum("bwi,bi->bw", V, sol)           # coefficient ``deriv``
        if deriv:
            weights[a:b] /= scale[:, None]
    if len(_WEIGHTS) >= 4:
        _WEIGHTS.pop(next(iter(_WEIGHTS)))
    _WEIGHTS[key] = (start, weights)
    return start, weights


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
