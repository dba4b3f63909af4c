"""Tolerance bands of the hybrid classifier (the a1-a2, b1-b2, d1-d4 of fig. 10, paper 000).

The paper's flowchart is not in the text; the bands are ours:

* null contact when ``a1 <= F_R <= a2`` **and** ``b1 <= M_R <= b2`` (eq. 13-14: no division);
* single-point contact when ``d1 <= d <= d2`` (near edge, ``l_t``) or ``d3 <= d <= d4`` (far edge,
  ``l_t + l_w``);
* line contact when ``d2 < d < d3``;
* two-point contact when ``d < d1 - guard`` or ``d > d4 + guard`` (also ``F_R ~ 0`` with a moment:
  equal opposite forces, ``d -> infinity``);
* otherwise (inside a guard zone) the state is *ambiguous*.

:func:`calibrate_bands` sets them from labelled samples.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import InvalidParameter
from .pair_model import PairGeometry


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


def calibrate_bands(labels: object, F_R: object, M_R: object, d_value: object,
                    geometry: PairGeometry | None = None, *, coverage: float = 0.995,
                    margin: float = 1.5) -> PairBands:
    """Tolerance bands from labelled samples (e.g. a run with known contact phases).

    The null band is the ``coverage`` span of ``F_R``, ``M_R`` in null samples widened by
    ``margin``; each d window edge lies half-way between the single-point span and the span of the
    neighbouring class (line inside, two-point outside), or ``margin`` times the single span's
    half-width beyond it when that class has no samples.

    Args:
        labels: (N,) true states (``null``, ``single``, ``line``, ``two_point``).
        F_R, M_R, d_value: (N,) resultant force (N), moment (N m) and d_value (m).
        geometry: The pair (to split near and far single-point samples).
        coverage: Fraction of each class kept inside its span.
        margin: Widening factor (>= 1).

    Returns:
        The calibrated :class:`PairBands` (falls back to the defaults for classes without data).
    """
    geo = geometry or PairGeometry()
    lab = np.asarray(labels, dtype=str)
    F, M, d = (np.asarray(x, float) for x in (F_R, M_R, d_value))
    if not (lab.shape == F.shape == M.shape == d.shape) or lab.ndim != 1:
        raise InvalidParameter("labels", lab.shape, "labels, F_R, M_R, d_value must be (N,) each")
    if not 0.5 < coverage <= 1.0 or margin < 1.0:
        raise InvalidParameter("coverage/margin", (coverage, margin),
                               "coverage in (0.5, 1], margin >= 1")
    base = PairBands.default(geo)
    out = base.as_dict()
    null = lab == "null"
    if null.sum() >= 10:
        for key, x in (("a", F[null]), ("b", M[null])):
            lo, hi = _span(x, coverage)
            mid, half = (lo + hi) / 2, max((hi - lo) / 2, 1e-9) * margin
            out[f"{key}1"], out[f"{key}2"] = mid - half, mid + half
    mid_edge = geo.l_t + geo.l_w / 2
    ok = np.isfinite(d)
    single, line, two = (lab == "single") & ok, (lab == "line") & ok, (lab == "two_point") & ok
    for near, (k_out, k_in) in ((True, ("d1", "d2")), (False, ("d4", "d3"))):
        sel = single & ((d < mid_edge) if near else (d >= mid_edge))
        if sel.sum() < 10:
            continue
        lo, hi = _span(d[sel], coverage)
        half = max((hi - lo) / 2, 1e-5) * margin
        inner = line & ((d < mid_edge) if near else (d >= mid_edge))
        outer = two & ((d < lo) if near else (d > hi))
        s_in, s_out = (hi, lo) if near else (lo, hi)
        if inner.sum() >= 10:
            l_lo, l_hi = _span(d[inner], coverage)
            out[k_in] = (s_in + (l_lo if near else l_hi)) / 2
        else:
            out[k_in] = s_in + (half if near else -half)
        if outer.sum() >= 10:
            t_lo, t_hi = _span(d[outer], coverage)
            out[k_out] = (s_out + (t_hi if near else t_lo)) / 2
        else:
            out[k_out] = s_out + (-half if near else half)
    return PairBands(**out)
