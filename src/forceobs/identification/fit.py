"""What the friction identifiers find: :class:`FrictionFit` (friction parameters with their
intervals, the friction level over the excited velocities) and :class:`InertiaFit` (rigid-body
base parameters), shared by the linear (:mod:`.friction_id`), acceleration-free
(:mod:`.momentum_id`) and nonlinear (:mod:`.nonlinear`) identifiers."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.friction.law import CoulombViscous, FrictionModel
from forceobs.identification.lsq_stats import t_quantile
from forceobs.io.files import write_text_atomic

if TYPE_CHECKING:
    from forceobs.model.robot import Robot


@dataclass
class InertiaFit:
    """Rigid-body base parameters identified together with friction.

    Attributes:
        names: Names of the base columns (``<joint>.<param>``, see :mod:`.regressor`).
        values: Their coefficients (combinations of masses, first and second moments), SI.
        stderr: Standard errors of ``values``.
        rank: How many base parameters the data excites.
        structural_rank: How many a generic motion would excite.
        n_params: Size of the full parameter vector (10 per body).
        condition: Condition number of the column-normalised base + friction regressor.
        index: Indices of the base columns in the full parameter vector.
        nominal: The base parameters of the model the fit started from (its URDF /
            description), on the same data: ``values - nominal`` is what identification changed.
    """

    names: list[str]
    values: np.ndarray
    stderr: np.ndarray
    rank: int
    structural_rank: int
    n_params: int
    condition: float
    index: np.ndarray | None = None
    nominal: np.ndarray | None = None

    def full_parameters(self, robot: Robot) -> np.ndarray:
        """A full parameter vector (10 per body, then armatures, see :mod:`.regressor`) with
        these base parameters: ``robot``'s own, each base column shifted by ``values -
        nominal``. On the identification data its torques equal the fitted ones exactly;
        parameters the data cannot tell apart keep their nominal share."""
        from forceobs.identification.regressor import inertial_parameters

        if self.index is None or self.nominal is None:
            raise ValueError("this fit carries no base-column index (made by an older version)")
        pi = inertial_parameters(robot)
        if pi.shape != (self.n_params,):
            raise ValueError(f"robot has {pi.size} parameters, the fit {self.n_params}")
        pi[self.index] += self.values - self.nominal
        return pi


@dataclass
class FrictionFit:
    """Identified joint friction with its uncertainty (docs/friction.md).

    Attributes:
        model: The identified friction model (loads into the observer).
        params, stderr, ci_low, ci_high: (nv,) arrays by name (``Fc``, ``Fv``, ``F0`` or the
            model's names): values, standard errors, ``confidence`` interval bounds.
        residual_rms: RMS of the fit residual per joint in N m, (nv,).
        velocity_range: Smallest and largest velocity used per joint in rad/s, (nv, 2).
        samples: Samples used per joint, (nv,).
        inertia: Base parameters when identified together with friction, else ``None``.
        level: ``mean |tau_f(qd) - tau_f(0)|`` over the samples used per joint, N m: pinned down far
            better than Fc and Fv apart, which trade off (:attr:`correlation`).
        level_stderr: Its standard error (NaN for the nonlinear shapes), N m.
        level_velocity: Mean ``|qd|`` of the samples used per joint, rad/s.
        correlation: Correlation of the Fc and Fv estimates per joint (NaN when not linear).
        dof: Degrees of freedom of the t quantile (blocks - 1; None: samples - parameters).
        spread: Half-width in ``t`` standard errors over the t quantile: ``sqrt(2)`` for where
            another identification falls (a difference of two estimates), 1 for a parameter's CI.
    """

    model: FrictionModel
    params: dict[str, np.ndarray]
    stderr: dict[str, np.ndarray]
    ci_low: dict[str, np.ndarray]
    ci_high: dict[str, np.ndarray]
    confidence: float
    residual_rms: np.ndarray
    velocity_range: np.ndarray
    samples: np.ndarray
    inertia: InertiaFit | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    level: np.ndarray | None = None
    level_stderr: np.ndarray | None = None
    level_velocity: np.ndarray | None = None
    correlation: np.ndarray | None = None
    dof: int | None = None
    spread: float = 1.0

    def set_level(self, v: np.ndarray, mask: np.ndarray,
                  covariances: list[np.ndarray] | None = None) -> None:
        """Fill :attr:`level` (and, from the per-joint covariances of a linear Fc, Fv (, F0)
        fit, :attr:`level_stderr` and :attr:`correlation`) from the samples ``v[mask]``."""
        nv = len(self.joint_names)
        rest = self.model.torque(np.zeros(nv))
        tf = self.model.torque(v)
        self.level = np.array([np.mean(np.abs(tf[m, j] - rest[j])) if m.any() else np.nan
                               for j, m in enumerate(mask.T)])
        self.level_velocity = np.array([np.mean(np.abs(v[m, j])) if m.any() else np.nan
                                        for j, m in enumerate(mask.T)])
        self.level_stderr = np.full(nv, np.nan)
        self.correlation = np.full(nv, np.nan)
        if covariances is None or not isinstance(self.model, CoulombViscous):
            return
        for j, cov in enumerate(covariances):
            m = mask[:, j]
            g = np.zeros(len(cov))
            g[0] = np.mean(np.abs(self.model.sign(v[m, j])))
            g[1] = self.level_velocity[j]
            self.level_stderr[j] = float(np.sqrt(max(g @ cov @ g, 0.0)))
            d = np.sqrt(cov[0, 0] * cov[1, 1])
            self.correlation[j] = float(cov[0, 1] / d) if d > 0 else np.nan

    def level_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """``(level, level_stderr, level_velocity, correlation)``, or None before
        :meth:`set_level` (which fills all four together)."""
        if self.level is None or self.level_stderr is None or self.level_velocity is None \
                or self.correlation is None:
            return None
        return self.level, self.level_stderr, self.level_velocity, self.correlation

    def level_half_width(self) -> np.ndarray:
        """Half-width of the level's interval per joint, N m (NaN without its standard error)."""
        if self.level_stderr is None:
            return np.full(len(self.joint_names), np.nan)
        return self.spread * t_quantile(self.confidence, self.dof if self.dof is not None
                                        else int(np.min(self.samples)) - len(self.params)) \
            * self.level_stderr

    def level_table(self) -> str:
        """The friction level per joint beside Fc, Fv and their correlation (plain text)."""
        arrays = self.level_arrays()
        if arrays is None:
            return ""
        level, level_stderr, level_velocity, correlation = arrays
        pct = int(round(100 * self.confidence))
        half = self.level_half_width()
        rows = [f"{'joint':<22}{f'level N m [{pct}% CI]':<30}{'at mean |v| rad/s':>18}"
                f"{'corr(Fc, Fv)':>14}"]
        for j, jn in enumerate(self.joint_names):
            lv, se = level[j], level_stderr[j]
            ci = f"[{lv - half[j]:.4g}, {lv + half[j]:.4g}]" if np.isfinite(se) else ""
            rows.append(f"{jn:<22}{f'{lv:.4g}  {ci}':<30}{level_velocity[j]:>18.3g}"
                        f"{correlation[j]:>14.3f}")
        return "\n".join(rows)

    @property
    def joint_names(self) -> list[str]:
        return list(self.model.joint_names)

    def table(self) -> str:
        """Plain-text table: one row per joint, each parameter with its interval."""
        pct = int(round(100 * self.confidence))
        names = list(self.params)
        cell = 32
        head = f"{'joint':<22}" + "".join(f"{f'{p}  [{pct}% CI]':<{cell}}" for p in names) + \
            f"{'rms N m':>9}  {'v range rad/s':<14}{'n':>6}"
        rows = [head]
        for j, jn in enumerate(self.joint_names):
            texts = [f"{self.params[p][j]:.4g}  [{self.ci_low[p][j]:.3g}, "
                     f"{self.ci_high[p][j]:.3g}]" for p in names]
            cells = "".join(f"{x:<{cell}}" for x in texts)
            lo, hi = self.velocity_range[j]
            rows.append(f"{jn:<22}{cells}{self.residual_rms[j]:>9.3g}  "
                        f"{f'{lo:+.2f}..{hi:+.2f}':<14}{int(self.samples[j]):>6}")
        units = {"Fc": "N m", "Fv": "N m s/rad", "F0": "N m", "Fs": "N m", "vs": "rad/s",
                 "phi1": "N m", "phi2": "s/rad", "phi3": "rad/s"}
        rows.append("units: " + ", ".join(f"{p} {units.get(p, '')}" for p in names))
        if self.level is not None:
            rows.append("friction level over the excited velocities (what the data pin down; "
                        "Fc and Fv trade off):")
            rows.append(self.level_table())
        vs = getattr(self.model, "velocity_scale", None)
        if isinstance(self.model, CoulombViscous) and vs is not None:
            how = {"fit": "fitted"}.get(str(self.settings.get("velocity_scale")), "given")
            if self.settings.get("velocity_scale_source") == "robot":
                how = "the robot's preset"
            rows.append("sign: exact (velocity_scale 0)" if vs == 0 else
                        f"sign: tanh(qd / {vs:.4g} rad/s), {how}")
        v_min, rule = self.settings.get("v_min"), self.settings.get("v_min_rule")
        if v_min is not None and rule not in (None, "given", "none"):
            lo, hi = float(np.min(v_min)), float(np.max(v_min))
            rows.append(f"left out: samples slower than {lo:.3g}" +
                        (f"..{hi:.3g}" if hi > lo else "") + f" rad/s per joint ({rule}: "
                        "where a joint may be stuck), and near velocity sign changes")
        if self.inertia is not None:
            i = self.inertia
            rows.append(f"rigid body: {i.rank} of {i.structural_rank} base parameters excited "
                        f"({i.n_params} in the model), condition number {i.condition:.3g}")
        return "\n".join(rows)

    def to_dict(self) -> dict[str, Any]:
        """The model's friction dictionary plus an ``identification`` section (ignored on load)."""
        out = self.model.to_dict()
        arrays = self.level_arrays()
        ident: dict[str, Any] = {
            "confidence": self.confidence,
            "dof": self.dof,
            "spread": self.spread,
            "joints": {jn: {
                **{f"{p}_stderr": float(self.stderr[p][j]) for p in self.params},
                **{f"{p}_ci": [float(self.ci_low[p][j]), float(self.ci_high[p][j])]
                   for p in self.params},
                "residual_rms": float(self.residual_rms[j]),
                **({} if arrays is None else {
                    "level": float(arrays[0][j]), "level_stderr": float(arrays[1][j]),
                    "level_velocity": float(arrays[2][j]),
                    "corr_Fc_Fv": float(arrays[3][j])}),
                "velocity_range": [float(x) for x in self.velocity_range[j]],
                "samples": int(self.samples[j]),
            } for j, jn in enumerate(self.joint_names)},
            "settings": self.settings,
        }
        if self.inertia is not None:
            i = self.inertia
            ident["inertia"] = {"names": i.names, "values": i.values.tolist(),
                                "stderr": i.stderr.tolist(), "rank": i.rank,
                                "structural_rank": i.structural_rank, "n_params": i.n_params,
                                "condition": i.condition}
        out["identification"] = ident
        return out

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON atomically; loads with ``forceobs.load_friction``."""
        write_text_atomic(Path(path), json.dumps(self.to_dict(), indent=2) + "\n")
        return Path(path)


def excited_velocity_range(v: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per joint, the smallest and largest velocity of the samples used, (nv, 2) in rad/s."""
    return np.array([[v[m, j].min(), v[m, j].max()] for j, m in enumerate(mask.T)])


def assemble_fit(model: FrictionModel, names: list[str], est: np.ndarray, se: np.ndarray,
              confidence: float, dof: int, rms: np.ndarray, vrange: np.ndarray,
              samples: np.ndarray, spread: float = 1.0) -> FrictionFit:
    """The :class:`FrictionFit` of per-joint estimates and standard errors (shared by the
    linear, acceleration-free and nonlinear identifiers); intervals ``+- spread t se``."""
    k = spread * t_quantile(confidence, dof)
    params = {p: est[:, i].copy() for i, p in enumerate(names)}
    stderr = {p: se[:, i].copy() for i, p in enumerate(names)}
    return FrictionFit(model, params, stderr, {p: params[p] - k * stderr[p] for p in names},
                       {p: params[p] + k * stderr[p] for p in names}, confidence, rms, vrange,
                       np.asarray(samples, int), spread=spread)
