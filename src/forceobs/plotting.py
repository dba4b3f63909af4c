"""Matplotlib for the figures forceobs writes: the file-only Agg backend, and a clear error when
the ``plots`` extra (matplotlib) is not installed."""

from __future__ import annotations

import importlib.util
from types import ModuleType

from forceobs.errors import ForceobsError


def plots_available() -> bool:
    """Whether matplotlib (the ``plots`` extra) is installed, without importing it."""
    return importlib.util.find_spec("matplotlib") is not None


def _missing(skip: str | None) -> ForceobsError:
    also = f", or pass {skip} to skip them" if skip else ""
    return ForceobsError(f"plots need matplotlib: pip install 'forceobs[plots]'{also}")


def require_plots(skip: str | None = None) -> None:
    """Check before any work that matplotlib is there (:class:`ForceobsError` naming ``skip``)."""
    if not plots_available():
        raise _missing(skip)


def pyplot(skip: str | None = None) -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend (PNG files, no display needed).

    Args:
        skip: The option that skips the figures, named in the error (see :func:`require_plots`).

    Raises:
        ForceobsError: matplotlib is missing; says how to install it.
    """
    try:
        import matplotlib
    except ImportError:
        raise _missing(skip) from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
