"""Options of the contact localizers, a frozen dataclass each (docs/contact.md, two-contacts.md).

``ContactLocalizer(robot, mu=0.3)`` is ``ContactLocalizer(robot, LocalizerSettings(mu=0.3))``;
values are checked where they are used, with errors that name the option.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, TypeVar

from forceobs.observers.contact.surface import DEFAULT_SPACING

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from forceobs.observers.momentum import FrictionSpec

_T = TypeVar("_T", "LocalizerSettings", "TwoContactSettings")


def with_options(settings: _T, options: dict[str, Any]) -> _T:
    """``settings`` with the keyword ``options`` replaced (TypeError on an unknown name)."""
    return replace(settings, **options) if options else settings


@dataclass(frozen=True)
class LocalizerSettings:
    """Options of the single-contact localizer (SI units, torques in N m; docs/contact.md).

    Attributes:
        spacing: Surface sampling in m (when no surface is given).
        mu, n_facets: Friction coefficient and edges of the cone (pushes only).
        noise_std: Residual noise per joint in N m (scalar or (nv,)) normalising the cost;
            ``None``: estimated from the residual while no contact is detected.
        threshold: ``step`` detection without flag or detector: ``max_j |r_j| > threshold`` (N m).
        gain, friction, method, torque_hold: The momentum observer.
        n_corr: Residual samples per independent measurement (default ``1 / (K h)``, >= 1).
        ambiguity_radius: Particle spread in m above which the contact is called ambiguous.
        ambiguity_cost: Cost margin under which a point on the line of action is as good.
        n_init, grid_chunk: Coarse-grid points scored at an onset; re-scored per sample after.
        onset_chunk: Grid points scored per update at the onset; until the grid is done the
            estimate is provisional (``ambiguous``, no alternatives searched).
        memory: Decay time constant of the particles' and the grid's evidence, s.
        refine: Score each sample by the best point of its cell (a shift of <= 0.6 ``spacing``).
        seed: Seed of the surface sampling, the particle moves and resampling.
        score_every: Score the particles every this many samples (default ``n_corr``).
        model_noise: Widen the residual's uncertainty per sample by its model-error bound.
    """

    spacing: float = DEFAULT_SPACING
    mu: float = 0.5
    n_facets: int = 8
    n_particles: int = 100
    noise_std: ArrayLike | None = None
    threshold: ArrayLike = 2.0
    gain: Any = 200.0
    friction: FrictionSpec = "robot"
    method: str = "exact"
    torque_hold: str = "zoh"
    n_corr: float | None = None
    ambiguity_radius: float = 0.02
    ambiguity_cost: float = 4.0
    n_init: int = 2000
    memory: float | None = 1.0
    grid_chunk: int = 40
    onset_chunk: int = 200
    refine: bool = True
    seed: int = 0
    score_every: int | None = None
    model_noise: bool = True


@dataclass(frozen=True)
class TwoContactSettings:
    """Options of the two-contact search (docs/two-contacts.md; SI units, torques in N m).

    Attributes:
        threshold: ``detection="constant"``: ``max_j |r_j| > threshold`` (N m).
        noise_std: Residual noise per joint in N m; default the thresholds' (``"model"``) or
            measured on the residual.
        gain, friction, method, torque_hold: The momentum observer.
        mu, spacing: Friction coefficient of the cones; surface sampling in m.
        window: Length in s of the windows of the one-or-two test.
        alpha: Probability of a false "two" per window with the noise alone.
        misfit_floor: Misfit one contact leaves beyond the noise, in chi-square quantiles.
        min_windows: Consecutive "two" windows that make a two-contact segment.
        stride: Every ``stride``-th sample enters the searches (scaled back).
        n_coarse, radius: Surface points of the global searches; local search radius in m.
        ambiguity_radius: Evidence spreading (RMS) over more than half of this (m) is ambiguous.
        ambiguity_chi2: -2 log-likelihood margin under which another explanation is as good.
        force_sd_max: Flag a force whose standard deviation exceeds this fraction of it.
        block: Forces held in their body's frame over blocks of ``block`` s (0: free each sample).
        force_smoothing: Zero-phase moving average of the forces in s (0: none).
        seed: Seed of the surface sampling and the coarse sample.
    """

    threshold: Any = 2.0
    noise_std: Any = None
    gain: float = 200.0
    friction: Any = "robot"
    method: str = "exact"
    torque_hold: str = "zoh"
    mu: float = 0.5
    spacing: float = DEFAULT_SPACING
    window: float = 0.05
    alpha: float = 1e-4
    misfit_floor: float = 1.5
    min_windows: int = 2
    stride: int = 5
    n_coarse: int = 2000
    radius: float = 0.03
    ambiguity_radius: float = 0.02
    ambiguity_chi2: float = 9.0
    force_sd_max: float = 0.5
    block: float = 0.0
    force_smoothing: float = 0.02
    seed: int = 0
