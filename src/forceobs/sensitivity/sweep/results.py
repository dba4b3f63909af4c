"""A sweep's results: the ideal case, per-parameter metrics and fits, per trajectory, saved
per part (``part-*.npz``) for ``--resume``."""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.io.files import atomic_path
from forceobs.io.log import JointLog
from forceobs.model.robot import Robot
from forceobs.sensitivity import metrics
from forceobs.sensitivity.sweep.settings import AXES, SweepSettings


@dataclass
class IdealCase:
    """Errors of the observer with the exact model (thesis Tables 4.1, 4.2).

    Attributes:
        residual_mae / residual_rmse: Per joint, N m, (nv,), of ``r - tau_ext``.
        force_mae / force_rmse: Per axis, N, (3,), whole run.
        force_mape: Per axis, %, (3,), in the contact window.
        window: ``(t0, t1)`` of the MAPE window in s.
    """

    residual_mae: np.ndarray
    residual_rmse: np.ndarray
    force_mae: np.ndarray
    force_rmse: np.ndarray
    force_mape: np.ndarray
    window: tuple[float, float]


@dataclass
class ParameterResult:
    """Metrics of one parameter on one trajectory, for every target and level.

    Attributes:
        unit: ``%`` or ``mm``; ``levels``: (L,).
        targets: Joint/link/axis names, then ``all``.
        force_mae, force_rmse, force_mape: (T, L, 3) in N, N and %.
        residual_mae, residual_rmse: (T, L, nv) in N m.
        residual_moving: (T, L, nv) median ``|r - tau_ext|`` while each joint moves, N m.
        series: Downsampled plot series: ``t``; force estimates (n, 3) ``all_lo/all_hi`` and
            ``one_lo/one_hi`` at the extreme levels; residual errors (n, nv) ``res_lo/res_hi``.
        featured: The target of the one-joint figures.
        how: ``superposition`` or ``brute-force``.
        rerun_deviation: Largest relative deviation superposition vs brute force (exact_rerun).
        seconds: Wall time spent.
    """

    trajectory: str
    parameter: str
    unit: str
    targets: list[str]
    levels: np.ndarray
    force_mae: np.ndarray
    force_rmse: np.ndarray
    force_mape: np.ndarray
    residual_mae: np.ndarray
    residual_rmse: np.ndarray
    residual_moving: np.ndarray
    series: dict[str, np.ndarray]
    featured: str
    how: str
    rerun_deviation: float | None = None
    seconds: float = 0.0

    _ARRAYS = ("levels", "force_mae", "force_rmse", "force_mape", "residual_mae",
               "residual_rmse", "residual_moving")

    def save(self, path: Path, key: str) -> None:
        """Write as one ``.npz`` (atomic), with its cache key."""
        meta = {"trajectory": self.trajectory, "parameter": self.parameter, "unit": self.unit,
                "targets": self.targets, "featured": self.featured, "how": self.how,
                "rerun_deviation": self.rerun_deviation, "seconds": self.seconds, "key": key}
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update({f"series_{k}": v for k, v in self.series.items()})
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)

    @classmethod
    def load(cls, path: Path, key: str) -> ParameterResult | None:
        """Read a saved part; ``None`` when missing, unreadable or made with other settings."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if meta.pop("key") != key:
                    return None
                arrays = {k: z[k] for k in cls._ARRAYS}
                series = {k[7:]: z[k] for k in z.files if k.startswith("series_")}
        except (OSError, EOFError, ValueError, KeyError, RecursionError,
                zipfile.BadZipFile):        # a damaged part is computed again
            return None
        return cls(series=series, **meta, **arrays)


@dataclass
class TrajectoryResult:
    """One trajectory: its ground truth (downsampled for plots), ideal case and parameters."""

    name: str
    t: np.ndarray
    truth: np.ndarray
    nominal: np.ndarray
    ideal: IdealCase
    parameters: dict[str, ParameterResult] = field(default_factory=dict)
    sim_settings: dict[str, Any] = field(default_factory=dict)
    samples: int = 0


@dataclass
class SweepResult:
    """A whole sweep: settings, per trajectory results and wall times."""

    settings: SweepSettings
    robot: Robot
    trajectories: dict[str, TrajectoryResult]
    timings: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    nominal_log: JointLog | None = None
    nominal_estimate: np.ndarray | None = None

    def sensitivities(self) -> list[dict[str, Any]]:
        """S per trajectory, parameter, target, axis and metric (MAE, RMSE), with fit quality."""
        rows = []
        for tr in self.trajectories.values():
            for pr in tr.parameters.values():
                for i, target in enumerate(pr.targets):
                    for a, axis in enumerate(AXES):
                        for name, arr, ideal in (
                                ("mae", pr.force_mae, tr.ideal.force_mae),
                                ("rmse", pr.force_rmse, tr.ideal.force_rmse)):
                            fit = metrics.sensitivity(pr.levels, arr[i, :, a], ideal[a])
                            row = {"trajectory": tr.name, "parameter": pr.parameter,
                                   "target": target, "axis": axis, "metric": name,
                                   "unit": f"N/{pr.unit}", **fit}
                            why = undefined_fit(fit, pr.levels)
                            if why:
                                row["undefined"] = why
                            rows.append(row)
        return rows

    def thresholds(self) -> list[dict[str, Any]]:
        """All-target uncertainty at which MAPE reaches the limit, per axis (Fig. 4.23/4.24)."""
        rows = []
        lim = self.settings.mape_limit
        for tr in self.trajectories.values():
            for pr in tr.parameters.values():
                i = pr.targets.index("all")
                for a, axis in enumerate(AXES):
                    th = metrics.threshold_level(pr.levels, pr.force_mape[i, :, a], lim,
                                                 tr.ideal.force_mape[a])
                    rows.append({"trajectory": tr.name, "parameter": pr.parameter,
                                 "axis": axis, "limit_pct": lim, "unit": pr.unit,
                                 "level": th["min"], "level_neg": th["neg"],
                                 "level_pos": th["pos"],
                                 "mape_defined": bool(np.isfinite(pr.force_mape[i, :, a]).any())})
        return rows

    def residual_check(self) -> list[dict[str, Any]]:
        """Injected Coulomb error vs the residual error it causes (thesis sec. 4.2.2).

        For ``coulomb`` on all joints at the largest level ``u``: the injected error ``|u| Fc_j``
        per joint next to the median ``|r_j - tau_ext_j|`` while that joint moves.
        """
        rows: list[dict[str, Any]] = []
        friction = observer_friction(self.robot, self.settings)
        if not hasattr(friction, "Fc"):
            return rows
        for tr in self.trajectories.values():
            pr = tr.parameters.get("coulomb")
            if pr is None:
                continue
            i = pr.targets.index("all")
            k = int(np.argmax(np.abs(pr.levels)))
            u = pr.levels[k] / 100.0
            for j, name in enumerate(self.robot.dof_names):
                rows.append({"trajectory": tr.name, "joint": name, "level_pct": float(pr.levels[k]),
                             "injected": float(abs(u) * friction.Fc[j]),
                             "residual_error": float(pr.residual_moving[i, k, j])})
        return rows


def undefined_fit(fit: dict[str, float], levels: np.ndarray) -> dict[str, str]:
    """Why each value of a :func:`~forceobs.sensitivity.metrics.sensitivity` fit that is NaN
    has none, in words (the summary's ``null`` values)."""
    out = {}
    if not np.isfinite(fit["S"]):
        out["S"] = out["E0"] = "the error is not finite at two levels (a diverged observer)"
    elif not np.isfinite(fit["r2"]):
        out["r2"] = "the error does not change with the level: a flat line has no fit quality"
    for key, side, has in (("S_neg", "below", np.any(np.asarray(levels) < 0)),
                           ("S_pos", "above", np.any(np.asarray(levels) > 0))):
        if not np.isfinite(fit[key]):
            out[key] = (f"no level {side} 0" if not has else
                        f"the error is not finite at two levels {side} or at 0")
    return out


def coulomb_presets_for(robot: Robot) -> list[str]:
    """Coulomb-viscous presets with non-zero friction that build for ``robot``'s joints."""
    from forceobs.errors import ForceobsError
    from forceobs.friction.law import CoulombViscous
    from forceobs.friction.presets import PRESETS

    names = []
    for name, make in sorted(PRESETS.items()):
        try:
            model = make(robot)
        except (ForceobsError, KeyError, ValueError):
            continue
        if isinstance(model, CoulombViscous) and model.Fc.any():
            names.append(name)
    return names


def observer_friction(robot: Robot, settings: SweepSettings):
    from forceobs.friction import load_friction

    return load_friction(settings.friction, robot)
