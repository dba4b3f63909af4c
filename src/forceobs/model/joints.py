"""Which joint coordinates have position limits: the one predicate every range user asks.

A URDF joint without limits comes out of Pinocchio with ``+-1.8e308`` (or, for a continuous
joint, the ``cos, sin`` coordinates' ``+-1.01``): neither is a range the joint is kept in.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: Limits farther apart than this (rad or m) are a parser's "no limit", not a range.
NO_LIMIT = 1e6


def limited_coordinates(model: pin.Model) -> np.ndarray:
    """Mask (nq,) of the coordinates of 1-DoF joints whose lower and upper position limits are
    finite and less than :data:`NO_LIMIT` apart (a closed range ``lower = upper`` included)."""
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    with np.errstate(over="ignore", invalid="ignore"):
        mask = np.isfinite(lo) & np.isfinite(hi) & (np.abs(hi - lo) < NO_LIMIT)
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nq != 1:
            mask[j.idx_q:j.idx_q + j.nq] = False
    return mask
