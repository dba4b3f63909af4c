"""Matplotlib for the figures forceobs writes: the file-only Agg backend, and a clear error when
the ``plots`` extra (matplotlib) is not installed."""

from __future__ import annotations

import importlib.util
from types import ModuleType

from .errors import ForceobsError


def plots_available() -> bool:
    """Whether matplotlib (the ``plots`` extra) is installed, without importing it."""
    return importlib.util.find_spec("matplotlib") is not None


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend (PNG files, no display needed).

    Raises:
        ForceobsError: matplotlib is missing; says how to install it.
    """
    try:
        import matplotlib
    except ImportError:
        raise ForceobsError("plots need matplotlib: pip install 'forceobs[plots]' "
                            "(or pass the command's option that skips plots)") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
