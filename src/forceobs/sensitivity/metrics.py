"""Error metrics against ground truth (thesis 001, eq. 4.3-4.5): MAE, RMSE (units of the signal, N
or N m) and MAPE in % inside the contact window (samples with a near-zero truth left out per
axis), reduced over the time axis ``-2`` of ``(..., N, m)`` arrays. docs/sweep.md.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from forceobs.errors import InvalidParameter

#: The thesis' MAPE window in s (sec. 4.2.2): the wiping phase, surely in contact.
THESIS_WINDOW = (1.5, 3.5)


def mae(error: np.ndarray) -> np.ndarray:
    """Mean absolute error over time (eq. 4.3); ``(..., N, m) -> (..., m)``."""
    return np.mean(np.abs(error), axis=-2)


def rmse(error: np.ndarray) -> np.ndarray:
    """Root mean square error over time (eq. 4.4); ``(..., N, m) -> (..., m)``."""
    return np.sqrt(np.mean(np.square(error), axis=-2))


def mape(estimate: np.ndarray, truth: np.ndarray, window: np.ndarray | None = None, *,
         rel_floor: float = 0.1) -> np.ndarray:
    """Mean absolute percentage error in % inside a window (eq. 4.5); ``(..., N, m) -> (..., m)``.

    Args:
        estimate: Estimated values, (..., N, m).
        truth: True values, (N, m).
        window: Boolean mask (N,) of the samples to use (default: all).
        rel_floor: Samples of an axis whose ``|truth|`` is below ``rel_floor`` times that axis'
            largest ``|truth|`` in the window are left out (the ratio is undefined at zero force),
            and so is a whole axis whose largest ``|truth|`` is below ``rel_floor`` times that of
            the strongest axis (e.g. the sideways force of a wipe along x).

    Returns:
        MAPE per axis in %; NaN for an axis with no usable sample.
    """
    truth = np.asarray(truth, float)
    est = np.asarray(estimate, float)
    n = truth.shape[0]
    mask = np.ones(n, bool) if window is None else np.asarray(window, bool)
    if mask.shape != (n,):
        raise InvalidParameter("window", mask.shape, f"needs one flag per sample ({n})")
    T = truth[mask]                                           # (n_w, m)
    E = est[..., mask, :]
    big = np.abs(T).max(axis=0, initial=0.0)                  # (m,)
    use = (np.abs(T) > rel_floor * big) & (np.abs(T) > 0)     # (n_w, m)
    use &= big >= rel_floor * big.max(initial=0.0)             # an axis with (almost) no force
    count = use.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(use, np.abs((E - T) / np.where(use, T, 1.0)), 0.0)
        out = 100.0 * ratio.sum(axis=-2) / count
    return np.where(count > 0, out, np.nan)


def contact_window(t: np.ndarray, contact: np.ndarray | None = None,
                   window: Sequence[float] | str | None = "contact", *,
                   margin: float = 0.5) -> np.ndarray:
    """Samples over which MAPE is taken, boolean (N,).

    Args:
        window: ``"contact"``: the contact flag's span shrunk by ``margin`` s at both ends (the
            thesis' 1.5-3.5 s of its 1-4 s contact, without the press-in and lift-off ramps);
            ``(t0, t1)`` in s: that interval (in contact only, with a flag); ``None``: 1.5-3.5 s.

    Raises:
        InvalidParameter: The window holds no sample, or ``"contact"`` without a contact flag.
    """
    t = np.asarray(t, float)
    flag = None if contact is None else np.asarray(contact, bool)
    if isinstance(window, str):
        if window != "contact":
            raise InvalidParameter("window", window, "use 'contact' or two times 'T0:T1' in s")
        if flag is None or not flag.any():
            raise InvalidParameter("window", window, "the log has no contact flag (or never "
                                   "touches); give the window in seconds, e.g. 1.5:3.5")
        on = t[flag]
        t0, t1 = on[0] + margin, on[-1] - margin
        mask = (t >= t0) & (t <= t1) & flag
    else:
        t0, t1 = THESIS_WINDOW if window is None else (float(window[0]), float(window[1]))
        if not t1 > t0:
            raise InvalidParameter("window", window, "needs T0 < T1 (s)")
        mask = (t >= t0) & (t <= t1)
        if flag is not None:
            mask &= flag
    if not mask.any():
        raise InvalidParameter("window", window, f"holds no sample in contact (log spans "
                               f"{t[0]:g}-{t[-1]:g} s); widen it or reduce the margin")
    return mask


def parse_window(text: str) -> str | tuple[float, float]:
    """``"contact"`` or ``"T0:T1"`` (s) from the command line."""
    if text == "contact":
        return text
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise InvalidParameter("--window", text, "use 'contact' or 'T0:T1' in s, e.g. 1.5:3.5") \
            from None
    if not b > a:
        raise InvalidParameter("--window", text, "needs T0 < T1 (s)")
    return (a, b)


def moving_error(error: np.ndarray, v: np.ndarray, t: np.ndarray, *, settle: float = 0.0,
                 v_min: float = 1e-2) -> np.ndarray:
    """Typical residual error per joint while the joint moves: median ``|e|`` in N m, (nv,).

    A Coulomb error ``dFc`` on a moving joint shows in the residual as ``dFc sign(qd)``, so this
    is the injected error (0.3 N m for 10 % of 3 N m, thesis sec. 4.2.2). Samples with
    ``|qd| < v_min`` or ``t < t0 + settle`` (the observer's time constant) are left out.
    """
    e = np.abs(np.asarray(error, float))
    use = (np.abs(v) >= v_min) & (np.asarray(t)[:, None] >= t[0] + settle)
    return np.array([float(np.median(e[use[:, j], j])) if use[:, j].any() else float("nan")
                     for j in range(e.shape[1])])


def linear_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line ``y = slope x + intercept``; returns ``(slope, intercept, r2)``.

    ``r2`` is the coefficient of determination (1 for a perfect line). A flat ``y`` (constant to
    rounding, e.g. a joint whose error cannot reach the contact force) gives slope 0 and ``r2``
    NaN.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2 or np.ptp(x) == 0:
        return float("nan"), float("nan"), float("nan")
    if np.ptp(y) <= 1e-12 * max(1.0, float(np.abs(y).max())):
        return 0.0, float(y.mean()), float("nan")         # flat: no slope, no fit quality
    A = np.column_stack([x, np.ones_like(x)])
    (slope, icpt), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - (slope * x + icpt)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    ss_res = float(np.sum(res ** 2))
    r2 = 1.0 - ss_res / ss_tot
    return float(slope), float(icpt), float(r2)


def sensitivity(levels_pct: np.ndarray, errors: np.ndarray, nominal: float | None = None
                ) -> dict[str, float]:
    """Sensitivity S: slope of the error against the size of the uncertainty (thesis sec. 4.2.2).

    Fit ``E = S |u| + E0`` over both signs (``u`` in %: S per percent, N/% for a force), with the
    one-sided ``S_neg``, ``S_pos`` and ``r2``. ``nominal``: the error at level 0, a point of the fit
    when the levels lack 0 (so ``-5,5`` give a slope).
    """
    u = np.asarray(levels_pct, float)
    e = np.asarray(errors, float)
    if nominal is not None and not np.any(u == 0):
        u, e = np.append(u, 0.0), np.append(e, float(nominal))
    s, e0, r2 = linear_fit(np.abs(u), e)
    neg, pos = u <= 0, u >= 0
    s_neg = linear_fit(np.abs(u[neg]), e[neg])[0] if neg.sum() >= 2 else float("nan")
    s_pos = linear_fit(u[pos], e[pos])[0] if pos.sum() >= 2 else float("nan")
    return {"S": s, "E0": e0, "r2": r2, "S_neg": s_neg, "S_pos": s_pos}


def threshold_level(levels_pct: np.ndarray, values: np.ndarray, limit: float = 10.0,
                    nominal: float | None = None) -> dict[str, float]:
    """Smallest uncertainty (in %) at which ``values`` reaches ``limit``, on each side of zero.

    Walks outwards from the level nearest 0 and interpolates linearly between the last level
    below the limit and the first at or above it (thesis Fig. 4.23/4.24: the all-joint Coulomb
    uncertainty at which MAPE reaches 10 %).

    ``nominal``, the value with the exact model (level 0, the ideal case), is the innermost
    point when the levels leave out 0, so the first level at or above the limit is
    interpolated from it too.

    Returns:
        ``{"neg": |u|, "pos": u, "min": the smaller}``; NaN on a side that never reaches it (or
        is already above it at the innermost level, then that level's size is returned).
    """
    u = np.asarray(levels_pct, float)
    y = np.asarray(values, float)
    if nominal is not None and not np.any(u == 0):
        u, y = np.append(u, 0.0), np.append(y, float(nominal))
    out: dict[str, float] = {}
    for side, sel in (("neg", u <= 0), ("pos", u >= 0)):
        uu, yy = np.abs(u[sel]), y[sel]
        order = np.argsort(uu)
        uu, yy = uu[order], yy[order]
        hit = float("nan")
        for k in range(len(uu)):
            if np.isfinite(yy[k]) and yy[k] >= limit:
                if k == 0 or not np.isfinite(yy[k - 1]):
                    hit = float(uu[k])
                else:
                    f = (limit - yy[k - 1]) / (yy[k] - yy[k - 1])
                    hit = float(uu[k - 1] + f * (uu[k] - uu[k - 1]))
                break
        out[side] = hit
    vals = [v for v in out.values() if np.isfinite(v)]
    out["min"] = min(vals) if vals else float("nan")
    return out
