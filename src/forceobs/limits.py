"""Size limits checked before work: a request is estimated first and refused with the figure.

The memory limit is half the machine's physical memory, or ``FORCEOBS_MEMORY_LIMIT`` (bytes, or
with a suffix ``K``, ``M``, ``G``, ``T``: ``FORCEOBS_MEMORY_LIMIT=2G``). Standard library only
(and :mod:`forceobs.errors`).
"""

from __future__ import annotations

import os

from forceobs.errors import ForceobsError, InvalidParameter

#: Bytes per float64 sample value.
FLOAT = 8
#: Most columns one signal of a column map may take (far above any robot's joints).
MAX_COLUMNS = 10_000
_SUFFIX = {"": 1, "K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30, "T": 2 ** 40}


class TooLarge(InvalidParameter):
    """A request whose estimated size exceeds the limit (the figure and the limit named)."""


def memory_limit() -> int:
    """The most bytes one array (or one request's arrays together) may take."""
    text = os.environ.get("FORCEOBS_MEMORY_LIMIT", "").strip().upper().removesuffix("B")
    if text:
        unit = text[-1] if text[-1] in _SUFFIX else ""
        try:
            value = float(text[:len(text) - len(unit)]) * _SUFFIX[unit]
        except ValueError:
            raise ForceobsError(f"FORCEOBS_MEMORY_LIMIT={text!r}: give bytes, e.g. 2G or "
                                "500M") from None
        if value > 0:
            return int(value)
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")) // 2
    except (ValueError, OSError, AttributeError):
        return 4 * 2 ** 30


def human(nbytes: float) -> str:
    """``1.5 GB``, ``320 MB``, ``12 kB`` (powers of 1024)."""
    for unit, size in (("TB", 2 ** 40), ("GB", 2 ** 30), ("MB", 2 ** 20), ("kB", 2 ** 10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{int(nbytes)} B"


def check_bytes(name: str, value: object, nbytes: float, what: str, hint: str) -> None:
    """Refuse ``nbytes`` (for ``what``: ``"2e9 samples x 7 joints"``) above :func:`memory_limit`.

    Raises:
        TooLarge: Naming the option ``name`` = ``value``, the estimate, the limit and ``hint``.
    """
    limit = memory_limit()
    if not nbytes <= limit:                               # also NaN
        raise TooLarge(name, value, f"needs {what} = {human(nbytes)}, more than the limit of "
                       f"{human(limit)} (half the memory; FORCEOBS_MEMORY_LIMIT sets it); "
                       f"{hint}")


def check_count(name: str, value: object, count: float, limit: float, what: str,
                hint: str) -> None:
    """Refuse a count (runs, grid points, levels) above ``limit``.

    Raises:
        TooLarge: Naming the count, the limit and ``hint``.
    """
    if not count <= limit:
        raise TooLarge(name, value, f"gives {count:.6g} {what}, more than the limit of "
                       f"{limit:.4g}; {hint}")


def samples(name: str, value: object, duration: float, dt: float, width: int,
            hint: str) -> int:
    """Sample count ``duration / dt + 1``; refused when ``count x width`` floats exceed the limit.

    ``width``: floats per sample over the result's arrays (e.g. 4 x joints for t, q, v, tau);
    ``name``, ``value``, ``hint`` for the message.
    """
    count = duration / dt + 1.0
    check_bytes(name, value, count * max(width, 1) * FLOAT,
                f"{count:.3g} samples x {width} values x {FLOAT} B", hint)
    return int(count)
