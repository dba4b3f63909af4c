"""What a :class:`~forceobs.viz.view.View` keeps, declared once for the mixins that read it
(:class:`~forceobs.viz.overlays.Overlays`, :class:`~forceobs.viz.keyframes.Keyframes`), and the
interface of the scene overlays a view draws on top of a run (contact particles, pushes)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from forceobs.io.log import JointLog
from forceobs.model.robot import Robot
from forceobs.viz import shapes


class Overlay(Protocol):
    """Arrows and markers drawn per log sample on top of a run (e.g. viz.contact)."""

    def force_peak(self) -> float:
        """Largest force in N the overlay draws (sets the common arrow scale)."""
        ...

    def arrows(self, k: int, m_per_n: float) -> dict[str, shapes.ArrowPose]:
        """Arrow poses at sample ``k`` by scene path."""
        ...

    def markers(self, k: int) -> dict[str, np.ndarray | None]:
        """Marker positions at sample ``k`` by scene path (``None``: hidden)."""
        ...


class ViewState:
    """The scene state a View sets in ``__init__``, ``show_log`` and ``show_estimate``."""

    vis: Any
    recorder: Any
    robot: Robot | None
    log: JointLog | None
    frame: str | None
    title: str
    overlays: list[Overlay]
    _viz: Any
    _est_force: np.ndarray | None
    _est_residual: np.ndarray | None
    _est_origin: np.ndarray | None
    _tool: np.ndarray | None
    _chunks: list[int]
    _extra_rows: list[tuple[int | None, str]]
    _contact: np.ndarray
