"""Checks of user-given numbers: one value or one per joint, finite, within a bound.

Every "scalar or per-joint array" argument of forceobs goes through :func:`per_joint`, every
positive scalar through :func:`positive`; a bad value raises
:class:`~forceobs.errors.InvalidParameter` naming the argument and what to give instead.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from forceobs.errors import InvalidParameter

#: The bounds :func:`per_joint` knows, by their spelling in the message.
BOUNDS = ("", ">= 0", "> 0")


def per_joint(name: str, value: Any, n: int, *, bound: str = "", unit: str = "",
              hint: str | None = None) -> np.ndarray:
    """``value`` (one number, or ``n`` of them) as a new float array of shape ``(n,)``.

    Args:
        name, unit: For the message (``"N m"``); ``hint``: its advice instead of the default.
        bound: ``""`` (any finite number), ``">= 0"`` or ``"> 0"``.

    Raises:
        InvalidParameter: Wrong length, not finite, or outside the bound.
    """
    if bound not in BOUNDS:
        raise ValueError(f"bound {bound!r}: use one of {BOUNDS}")
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):
        a = np.full(n + 1, np.nan)       # reported below as a value of the wrong kind
    a = np.full(n, float(a)) if a.ndim == 0 else a.copy()
    ok = a.shape == (n,) and bool(np.isfinite(a).all())
    if ok and bound == ">= 0":
        ok = not (a < 0).any()
    elif ok and bound == "> 0":
        ok = not (a <= 0).any()
    if not ok:
        if hint is None:
            hint = f"give one number {bound}".rstrip() + f" or {n} of them" + \
                (f" ({unit})" if unit else "")
        raise InvalidParameter(name, value, hint)
    return a


def positive(name: str, value: Any, hint: str) -> float:
    """``value`` as a float if it is a finite real number > 0, else ``InvalidParameter(hint)``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise InvalidParameter(name, value, hint)
    return float(value)
