"""Estimates as the view needs them: time, force in world axes (or local), residual, frame.

Accepts an ``observe`` output file (``EST.npz``: ``t``, ``residual``, ``force`` or ``wrench``,
``condition``, ``settings`` JSON), a :class:`~forceobs.observers.WrenchEstimate`-like object
(``values``, ``frame``, ``reference``), or a bare array.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LogError
from .errors import ViewerError


@dataclass
class EstimateTrack:
    """One estimate to draw.

    Attributes:
        t: Time in s, (N,), or ``None`` (same samples as the log).
        force: Force in N, (N, 3), expressed in :attr:`reference` at the frame origin.
        residual: Momentum residual in N m, (N, nv), or ``None``.
        frame: Contact frame name, or ``""`` (the log's / robot's tool frame).
        reference: ``local_world_aligned``, ``world`` or ``local``.
    """

    t: np.ndarray | None
    force: np.ndarray | None
    residual: np.ndarray | None = None
    frame: str = ""
    reference: str = "local_world_aligned"


def load_estimate(path: str | Path) -> EstimateTrack:
    """Read an ``observe`` output file.

    Raises:
        LogError: Missing file, not an npz, or no ``force``/``wrench``/``residual`` array.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError("no such estimate file; give the --out file of `forceobs observe`",
                       path=path)
    try:
        npz = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise LogError(f"not a readable .npz file ({exc})", path=path) from None
    with npz:
        files = set(npz.files)
        force = None
        if "force" in files:
            force = _columns(npz["force"], (3,), "force", path)
        elif "wrench" in files:
            force = _columns(npz["wrench"], (6,), "wrench", path)[:, :3]
        residual = (_columns(npz["residual"], None, "residual", path) if "residual" in files
                    else None)
        if force is None and residual is None:
            raise LogError("needs a 'force', 'wrench' or 'residual' array", path=path,
                           column="force")
        t = np.asarray(npz["t"], float) if "t" in files else None
        settings: dict[str, Any] = {}
        if "settings" in files:
            try:
                settings = json.loads(str(npz["settings"]))
            except json.JSONDecodeError:
                settings = {}
    return EstimateTrack(t, force, residual, str(settings.get("frame", "") or ""),
                         str(settings.get("reference", "local_world_aligned")))


def _columns(a: np.ndarray, widths: tuple[int, ...] | None, name: str, path: Path) -> np.ndarray:
    """``a`` as a float (N, k) array, ``k`` in ``widths`` (any k for ``None``), else LogError."""
    a = np.asarray(a, float)
    if a.ndim != 2 or (widths is not None and a.shape[1] not in widths):
        want = f"(N, {' or '.join(map(str, widths))})" if widths else "(N, nv)"
        raise LogError(f"has shape {a.shape}, needs {want}", path=path, column=name)
    return a


def as_estimate(estimate: Any, t: np.ndarray | None = None,
                residual: np.ndarray | None = None) -> EstimateTrack:
    """Coerce a path, an estimate object, an :class:`EstimateTrack` or an array.

    Args:
        estimate: What to draw (see the module docstring).
        t: Times of its samples in s (default: the file's, else the log's samples).
        residual: Residual (N, nv) in N m to draw as joint-axis arrows.
    """
    if isinstance(estimate, EstimateTrack):
        track = estimate
    elif isinstance(estimate, (str, Path)):
        track = load_estimate(estimate)
    elif hasattr(estimate, "values") and hasattr(estimate, "reference"):
        track = EstimateTrack(None, np.asarray(estimate.values, float)[:, :3], None,
                              str(getattr(estimate, "frame", "") or ""), str(estimate.reference))
    elif estimate is None:
        track = EstimateTrack(None, None)
    else:
        arr = np.asarray(estimate, float)
        if arr.ndim != 2 or arr.shape[1] not in (3, 6):
            raise ViewerError(f"estimate has shape {arr.shape}; give (N, 3) force or (N, 6) wrench")
        track = EstimateTrack(None, arr[:, :3])
    if t is not None:
        track.t = np.asarray(t, float)
    if residual is not None:
        track.residual = np.asarray(residual, float)
    if track.force is None and track.residual is None:
        raise ViewerError("nothing to show: the estimate has neither a force nor a residual")
    return track


def resample(values: np.ndarray, t_src: np.ndarray | None, t_dst: np.ndarray) -> np.ndarray:
    """Values (N, k) at times ``t_dst`` by linear interpolation (held at both ends).

    Without ``t_src`` the values must already have one row per ``t_dst`` sample.
    """
    values = np.asarray(values, float)
    if t_src is None:
        if len(values) != len(t_dst):
            raise ViewerError(f"estimate has {len(values)} samples, the log {len(t_dst)}; pass t=")
        return values
    t_src = np.asarray(t_src, float)
    if len(t_src) != len(values):
        raise ViewerError(f"estimate has {len(values)} values but {len(t_src)} times")
    if not (np.diff(t_src) > 0).all():
        raise ViewerError("estimate times must increase (they are interpolated on the log's); "
                          "sort the samples or drop repeated ones")
    return np.column_stack([np.interp(t_dst, t_src, values[:, j]) for j in range(values.shape[1])])
