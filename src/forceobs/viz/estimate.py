"""Estimates as the view needs them: time, force in world axes (or local), residual, frame.

Accepts an ``observe`` output file (``EST.npz``: ``t``, ``residual``, ``force`` or ``wrench``,
``condition``, ``settings`` JSON; or the same as ``EST.csv``), a
:class:`~forceobs.observers.WrenchEstimate`-like object (``values``, ``frame``, ``reference``),
or a bare array.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeAlias, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from forceobs.errors import LogError
from forceobs.viz.errors import ViewerError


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
    """Read an ``observe`` output file (``.npz`` or ``.csv``, as ``forceobs observe`` writes).

    Raises:
        LogError: Missing file, unreadable, or no ``force``/``wrench``/``residual`` data.
    """
    path = Path(path)
    if not path.is_file():
        raise LogError("no such estimate file; give the --out file of `forceobs observe`",
                       path=path)
    if path.suffix.lower() == ".csv":
        arrays, settings = _read_csv_estimate(path)
    else:
        arrays, settings = _read_npz_estimate(path)
    if arrays.pop("_joint_log", None) is not None:
        # a simulated log's 'wrench' is the true force: drawn as the estimate it would be wrong
        raise LogError("is a joint log (it has q and tau), not an estimate: give it as the "
                       "view's LOG, and as --estimate the --out file of `forceobs observe` "
                       "or `forceobs localize` run on it", path=path)
    force = None
    if "force" in arrays:
        force = _columns(arrays["force"], (3,), "force", path)
    elif "wrench" in arrays:
        force = _columns(arrays["wrench"], (6,), "wrench", path)[:, :3]
    residual = (_columns(arrays["residual"], None, "residual", path) if "residual" in arrays
                else None)
    if force is None and residual is None:
        raise LogError("needs a 'force', 'wrench' or 'residual' array", path=path,
                       column="force")
    t = np.asarray(arrays["t"], float) if "t" in arrays else None
    return EstimateTrack(t, force, residual, str(settings.get("frame", "") or ""),
                         str(settings.get("reference", "local_world_aligned")))


def _read_npz_estimate(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    from forceobs.io.log import open_npz

    with open_npz(path) as npz:
        arrays = {k: npz[k] for k in ("t", "force", "wrench", "residual") if k in npz}
        if "q" in npz and "tau" in npz:
            arrays["_joint_log"] = np.zeros(0)
        settings: dict[str, Any] = {}
        if "settings" in npz:
            try:
                got = json.loads(str(npz["settings"]))
                settings = got if isinstance(got, dict) else {}
            except json.JSONDecodeError:
                settings = {}
    return arrays, settings


def _read_csv_estimate(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Columns ``t, residual_*, force_fx.. | wrench_fx.., condition`` of an observe CSV."""
    from forceobs.io.log import WRENCH_AXES, read_csv_table

    header, data, settings = read_csv_table(
        path, "an estimate CSV needs a header t,residual_*,force_fx,force_fy,force_fz")
    col = {h: i for i, h in enumerate(header)}
    arrays: dict[str, np.ndarray] = {}
    if "t" in col:
        arrays["t"] = data[:, col["t"]]
    for key, width in (("force", 3), ("wrench", 6)):
        names = [f"{key}_{a}" for a in WRENCH_AXES[:width]]
        if all(n in col for n in names):
            arrays[key] = data[:, [col[n] for n in names]]
    res = [i for i, h in enumerate(header) if h.startswith("residual_")]
    if res:
        arrays["residual"] = data[:, res]
    if any(h.startswith("q_") for h in header) and any(h.startswith("tau_") for h in header):
        arrays["_joint_log"] = np.zeros(0)
    return arrays, settings


def _columns(a: np.ndarray, widths: tuple[int, ...] | None, name: str, path: Path) -> np.ndarray:
    """``a`` as a float (N, k) array, ``k`` in ``widths`` (any k for ``None``), else LogError."""
    a = np.asarray(a, float)
    if a.ndim != 2 or (widths is not None and a.shape[1] not in widths):
        want = f"(N, {' or '.join(map(str, widths))})" if widths else "(N, nv)"
        raise LogError(f"has shape {a.shape}, needs {want}", path=path, column=name)
    return a


@runtime_checkable
class EstimateLike(Protocol):
    """What :func:`as_estimate` reads of an estimate object (a ``WrenchEstimate``): its
    ``values`` (N, 3 or 6) and ``reference`` (and ``frame`` when it has one)."""

    values: np.ndarray
    reference: str


#: Anything :func:`as_estimate` takes: a track, an estimate object, a file, an array or nothing.
EstimateInput: TypeAlias = "EstimateTrack | EstimateLike | str | Path | ArrayLike | None"


def as_estimate(estimate: EstimateInput, t: np.ndarray | None = None,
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
    elif isinstance(estimate, EstimateLike):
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
    t_dst = np.asarray(t_dst, float)
    if len(t_src) and len(t_dst):
        # an estimate of another run (or of part of this one) must not be drawn as this run's
        # (a decimated estimate may end up to one of its own steps before the log)
        step = max(float(np.median(np.diff(t))) if len(t) > 1 else 0.0 for t in (t_src, t_dst))
        if t_src[0] > t_dst[0] + step or t_src[-1] < t_dst[-1] - step:
            raise ViewerError(f"the estimate covers {t_src[0]:.4g}..{t_src[-1]:.4g} s, the log "
                              f"{t_dst[0]:.4g}..{t_dst[-1]:.4g} s: give the estimate of this log")
    return np.column_stack([np.interp(t_dst, t_src, values[:, j]) for j in range(values.shape[1])])
