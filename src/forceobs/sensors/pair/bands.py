"""Tolerance bands of the hybrid classifier: ``a1-a2`` (N) and ``b1-b2`` (N m) for null contact,
``d1-d4`` (m) and ``guard`` for the d_value windows (fig. 10 of paper 000, not in its text: ours).
The rules: docs/pair.md; :func:`calibrate_bands` sets them from labelled samples.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import InvalidParameter
from forceobs.sensors.pair.model import PairGeometry


@dataclass(frozen=True)
class PairBands:
    """Tolerances of the classifier, SI units.

    Attributes:
        a1, a2: Band of the resultant lateral force ``F_R`` (``F2`` in the planar case) for null
            contact, N (defaults -3, 3).
        b1, b2: Band of the resultant moment ``M_R`` (``M3``) for null contact, N m (-0.3, 0.3).
        d1, d2: Single-point window around ``l_t``, m (``l_t -+ 4 mm``).
        d3, d4: Single-point window around ``l_t + l_w``, m (``l_t + l_w -+ 4 mm``).
        guard: Width outside ``[d1, d4]`` that is still *ambiguous*, m (1 mm).
        min_force: Force-based approach: a contact force below this is "no contact", N (5).
    """

    a1: float
    a2: float
    b1: float
    b2: float
    d1: float
    d2: float
    d3: float
    d4: float
    guard: float = 0.001
    min_force: float = 5.0

    def __post_init__(self) -> None:
        vals = asdict(self)
        for k, v in vals.items():
            if not np.isfinite(v):
                raise InvalidParameter(k, v, "bands must be finite numbers")
        if not self.a1 < self.a2:
            raise InvalidParameter("a1", (self.a1, self.a2), "need a1 < a2 (N)")
        if not self.b1 < self.b2:
            raise InvalidParameter("b1", (self.b1, self.b2), "need b1 < b2 (N m)")
        if not self.d1 < self.d2 < self.d3 < self.d4:
            raise InvalidParameter("d1..d4", (self.d1, self.d2, self.d3, self.d4),
                                   "need d1 < d2 < d3 < d4 (m)")
        if self.guard < 0 or self.min_force < 0:
            raise InvalidParameter("guard/min_force", (self.guard, self.min_force), "must be >= 0")

    @classmethod
    def default(cls, geometry: PairGeometry | None = None, *, window: float = 0.004,
                force: float = 3.0, moment: float = 0.3) -> PairBands:
        """Bands centred on the critical d_values ``l_t`` and ``l_t + l_w`` of ``geometry``."""
        geo = geometry or PairGeometry()
        if not 0 < window < geo.l_w / 2:
            raise InvalidParameter("window", window, f"must be in (0, l_w/2 = {geo.l_w / 2}) m")
        lo, hi = geo.d_critical
        return cls(-force, force, -moment, moment, lo - window, lo + window, hi - window,
                   hi + window)

    def as_dict(self) -> dict[str, float]:
        """Plain dict (for settings / JSON)."""
        return asdict(self)


def _span(x: np.ndarray, coverage: float) -> tuple[float, float]:
    q = (1.0 - coverage) / 2.0
    return float(np.quantile(x, q)), float(np.quantile(x, 1.0 - q))


def _threshold(below: np.ndarray, above: np.ndarray) -> float:
    """Threshold ``t`` with the fewest ``below >= t`` plus ``above < t`` (ties: the middle)."""
    x = np.concatenate([below, above])
    is_above = np.concatenate([np.zeros(len(below), bool), np.ones(len(above), bool)])
    order = np.argsort(x, kind="stable")
    x, is_above = x[order], is_above[order]
    # threshold between x[i-1] and x[i]: errors = below at >= i + above at < i
    below_right = np.concatenate([[len(below)], len(below) - np.cumsum(~is_above)])
    above_left = np.concatenate([[0], np.cumsum(is_above)])
    err = below_right + above_left
    best = np.flatnonzero(err == err.min())
    i = int(best[len(best) // 2])
    if i == 0:
        return float(x[0])
    if i == len(x):
        return float(x[-1])
    return float((x[i - 1] + x[i]) / 2)


def calibrate_bands(labels: ArrayLike, F_R: ArrayLike, M_R: ArrayLike, d_value: ArrayLike,
                    geometry: PairGeometry | None = None, *, coverage: float = 0.995,
                    margin: float = 1.5) -> PairBands:
    """Tolerance bands from labelled samples (e.g. a run with known contact phases).

    The null band is the ``coverage`` span of ``F_R``, ``M_R`` over null samples widened by
    ``margin``; each d window edge is the threshold with the fewest misclassified samples (else
    ``margin`` times the single span's half-width beyond it).

    Args:
        labels: (N,) true states (``null``, ``single``, ``line``, ``two_point``).
        F_R, M_R, d_value: (N,) resultant force (N), moment (N m) and d_value (m).
        coverage: Fraction of the null (and lone single) samples kept inside their span.
        margin: Widening factor (>= 1).

    Returns:
        The :class:`PairBands` (defaults for classes with fewer than 10 samples).
    """
    geo = geometry or PairGeometry()
    lab = np.asarray(labels, dtype=str)
    F, M, d = (np.asarray(x, float) for x in (F_R, M_R, d_value))
    if not (lab.shape == F.shape == M.shape == d.shape) or lab.ndim != 1:
        raise InvalidParameter("labels", lab.shape, "labels, F_R, M_R, d_value must be (N,) each")
    if not 0.5 < coverage <= 1.0 or margin < 1.0:
        raise InvalidParameter("coverage/margin", (coverage, margin),
                               "coverage in (0.5, 1], margin >= 1")
    out = PairBands.default(geo).as_dict()
    null = lab == "null"
    if null.sum() >= 10:
        for key, x in (("a", F[null]), ("b", M[null])):
            lo, hi = _span(x, coverage)
            mid, half = (lo + hi) / 2, max((hi - lo) / 2, 1e-9) * margin
            out[f"{key}1"], out[f"{key}2"] = mid - half, mid + half
    mid_edge = geo.l_t + geo.l_w / 2
    ok = np.isfinite(d) & ~null
    single, line, two = (lab == "single") & ok, (lab == "line") & ok, (lab == "two_point") & ok
    for near, k_out, k_in in ((True, "d1", "d2"), (False, "d4", "d3")):
        side = (d < mid_edge) if near else (d >= mid_edge)
        sel = single & side
        if sel.sum() < 10:
            continue
        lo, hi = _span(d[sel], coverage)
        half = max((hi - lo) / 2, 1e-5) * margin
        inner = line & side
        outer = two & ((d < geo.l_t) if near else (d > geo.l_t + geo.l_w))
        if inner.sum() >= 10:
            out[k_in] = (_threshold(d[sel], d[inner]) if near
                         else _threshold(d[inner], d[sel]))
        else:
            out[k_in] = hi + half if near else lo - half
        if outer.sum() >= 10:
            out[k_out] = (_threshold(d[outer], d[sel]) if near
                          else _threshold(d[sel], d[outer]))
        else:
            out[k_out] = lo - half if near else hi + half
    return PairBands(**{**out, "guard": 0.0 if (two.sum() >= 10) else out["guard"]})
