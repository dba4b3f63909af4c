"""Observer gain from the measured noise of a log (``--gain auto``).

Each joint's gain ``K`` in 1/s is the largest ``K <= 2 pi f`` (``f`` the force bandwidth in Hz)
at which the residual's predicted noise (:class:`~forceobs.observers.noise.InnovationNoise`,
measured on the log's own innovations) stays below ``noise_share`` of the joint's model floor
(the residual's RMS at a low gain on a contact-free stretch), in N m. The signals' white noise is
the residual of a local cubic fit (Savitzky-Golay, 11 samples). Derivation in docs/observer.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter, LogError
from forceobs.observers.noise import InnovationNoise
from forceobs.observers.residual import MomentumTerms, filter_residual, momentum_increments

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.uncertainty import GhostFigure

#: Default force bandwidth of ``--gain auto`` in Hz (K = 62.8 1/s).
DEFAULT_BANDWIDTH = 10.0
#: Default contact-free stretch: the first seconds of the log.
FIRST_SECONDS = 3.0
#: Share of the model floor (or of the torque noise) the residual noise may take.
NOISE_SHARE = 0.5
#: Samples of the local cubic fit of the noise estimate.
NOISE_WINDOW = 11
MIN_STRETCH = 3 * NOISE_WINDOW
#: Poses of the log (evenly spaced) the predicted ghost is taken over.
PREDICT_SAMPLES = 2000
#: Contiguous blocks of the stretch whose spread gives the predicted ghost's range.
PREDICT_BLOCKS = 8


@dataclass
class NoiseEstimate:
    """White noise of the measured signals on a stretch of a log.

    Attributes:
        sigma_v: Velocity noise per joint, rad/s, (nv,).
        sigma_tau: Torque noise per joint, N m, (nv,).
        dt: Median sample step in s.
        span: First and last time of the stretch, s from the log's first sample.
        samples: Samples of the stretch.
    """

    sigma_v: np.ndarray
    sigma_tau: np.ndarray
    dt: float
    span: tuple[float, float]
    samples: int


def stretch_indices(log: JointLog, free: tuple[float, float] | None = None) -> slice:
    """The contact-free stretch ``[t0, t1]`` of ``log`` as a slice of samples; times in s from
    the log's first sample (default: the first :data:`FIRST_SECONDS`).

    Raises:
        InvalidParameter: ``free`` is not ``t0 < t1`` inside the log, or holds too few samples.
    """
    t = log.t - log.t[0]
    if free is None:
        t0, t1 = 0.0, FIRST_SECONDS
    else:
        t0, t1 = (float(x) for x in free)
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            raise InvalidParameter("free", free, "give START:END in s with START < END")
    i0, i1 = int(np.searchsorted(t, t0, "left")), int(np.searchsorted(t, t1, "right"))
    if i1 - i0 < MIN_STRETCH:
        raise InvalidParameter(
            "free", f"{t0:g}:{t1:g}",
            f"holds {i1 - i0} samples of the log (0..{t[-1]:.4g} s from its first sample); the "
            f"noise estimate needs at least {MIN_STRETCH}: give a longer contact-free stretch")
    return slice(i0, i1)


def estimate_noise(log: JointLog, free: tuple[float, float] | None = None) -> NoiseEstimate:
    """Velocity and torque white noise per joint on the stretch ``free`` (s) of ``log``."""
    from scipy.signal import savgol_coeffs, savgol_filter

    sl = stretch_indices(log, free)
    t = log.t[sl]
    leverage = float(savgol_coeffs(NOISE_WINDOW, 3)[NOISE_WINDOW // 2])
    inner = slice(NOISE_WINDOW // 2, len(t) - NOISE_WINDOW // 2)

    def sigma(x: np.ndarray) -> np.ndarray:
        e = (x - savgol_filter(x, NOISE_WINDOW, 3, axis=0, mode="interp"))[inner]
        return np.sqrt(np.mean(e ** 2, axis=0) / (1.0 - leverage))

    return NoiseEstimate(sigma(log.v[sl]), sigma(log.tau[sl]), float(np.median(np.diff(t))),
                         (float(t[0] - log.t[0]), float(t[-1] - log.t[0])), len(t))


def predicted_noise(noise: NoiseEstimate, m2: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """Predicted residual noise (nv,) in N m at gains ``gain`` (nv,) (module docstring).

    ``m2`` is the mean of ``M_jk^2`` over the stretch, (nv, nv).
    """
    K = np.asarray(gain, float)
    h = noise.dt
    a = np.exp(-K * h)
    var_v = ((1 - a) / h) ** 2 * 2 / (1 + a) * (m2 @ noise.sigma_v ** 2)
    var_tau = (1 - a) / (1 + a) * noise.sigma_tau ** 2
    return np.sqrt(var_v + var_tau)


@dataclass
class GainChoice:
    """The gains ``--gain auto`` picked, and why (docs/observer.md).

    Attributes:
        gain: K per joint, 1/s, (nv,); ``requested_hz``: the bandwidth asked, Hz.
        noise: The measured noise.
        floor: Residual RMS per joint at a tenth of the asked gain (the model floor), N m.
        predicted: Predicted residual noise per joint at :attr:`gain`, N m.
        ghost: Ghost force on the stretch at :attr:`gain`, N
            (:func:`~.uncertainty.ghost_figure`; NaN when the stretch is singular).
        ghost_requested: The same at ``2 pi requested_hz`` on every joint, N.
        ghost_noise: RMS force of the predicted residual noise over the same samples, N.
        frame, joint_names: Frame of the ghost figures; joint names.
        ghost_detail: The ghost figure with its mask.
        model_error: ``E[r r^T]`` (nv, nv) of the residual at :attr:`gain` over the ghost's samples,
            N^2 m^2 (model error and noise, with the correlation between joints).
        ghost_predicted: Ghost force the whole log should show while it moves, N
            (:func:`predicted_ghost`); NaN without moving samples.
        ghost_predicted_range: 95 % range of the ghost of another moving stretch as long as this
            one, N, from :data:`PREDICT_BLOCKS` blocks (:func:`predicted_ghost_range`).
    """

    gain: np.ndarray
    requested_hz: float
    noise: NoiseEstimate
    floor: np.ndarray
    predicted: np.ndarray
    ghost: float
    ghost_requested: float
    ghost_noise: float
    frame: str
    joint_names: list[str] = field(default_factory=list)
    ghost_detail: GhostFigure | None = None
    model_error: np.ndarray | None = None
    ghost_predicted: float = float("nan")
    ghost_predicted_range: tuple[float, float] = (float("nan"), float("nan"))

    @property
    def bandwidth_hz(self) -> np.ndarray:
        """Residual bandwidth per joint, Hz."""
        return self.gain / (2 * np.pi)

    def summary(self) -> str:
        """Plain-text report: one row per joint and the expected ghost force."""
        n = self.noise
        k_req = 2 * np.pi * self.requested_hz
        rows = [f"gain auto on {n.span[0]:.4g}..{n.span[1]:.4g} s ({n.samples} samples, step "
                f"{n.dt * 1e3:.3g} ms), asked {self.requested_hz:.3g} Hz (K = {k_req:.3g} 1/s)",
                f"{'joint':<22}{'sigma_v rad/s':>14}{'sigma_tau N m':>15}{'floor N m':>11}"
                f"{'K 1/s':>9}{'f Hz':>7}{'noise N m':>11}"]
        for j, name in enumerate(self.joint_names):
            rows.append(f"{name:<22}{n.sigma_v[j]:>14.3g}{n.sigma_tau[j]:>15.3g}"
                        f"{self.floor[j]:>11.3g}{self.gain[j]:>9.3g}{self.bandwidth_hz[j]:>7.3g}"
                        f"{self.predicted[j]:>11.3g}")
        g = self.ghost_detail
        if g is not None and g.samples == 0:
            rows.append(f"expected ghost force: {g.text()} on the stretch; pick a --free "
                        "stretch away from it to measure the ghost")
        else:
            over = f" ({g.mask_text}, {g.samples} samples)" if g is not None else ""
            rows.append(f"expected ghost force at {self.frame}: {self.ghost:.3g} N RMS on the "
                        f"stretch{over} (noise {self.ghost_noise:.3g} N); "
                        f"{self.ghost_requested:.3g} N at K = {k_req:.3g} on every joint")
            if np.isfinite(self.ghost_predicted):
                lo, hi = self.ghost_predicted_range
                rng = f", 95 % {lo:.3g}..{hi:.3g} N" if np.isfinite(hi) else ""
                rows.append(f"predicted ghost force while the log moves: "
                            f"{self.ghost_predicted:.3g} N RMS{rng} (the stretch's residual, "
                            "model error included, on the log's moving poses)")
        return "\n".join(rows)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (for the settings of an estimate)."""
        return {"gain": self.gain.tolist(), "requested_hz": self.requested_hz,
                "span": list(self.noise.span), "sigma_v": self.noise.sigma_v.tolist(),
                "sigma_tau": self.noise.sigma_tau.tolist(), "floor": self.floor.tolist(),
                "predicted_noise": self.predicted.tolist(), "ghost": self.ghost,
                "ghost_requested": self.ghost_requested, "ghost_noise": self.ghost_noise,
                "ghost_mask": None if self.ghost_detail is None else self.ghost_detail.mask_text,
                "model_error": None if self.model_error is None else self.model_error.tolist(),
                "ghost_predicted": self.ghost_predicted,
                "ghost_predicted_range": list(self.ghost_predicted_range),
                "ghost_samples": None if self.ghost_detail is None else self.ghost_detail.samples,
                "frame": self.frame}


def _largest_gain(predict, budget: np.ndarray, k_max: float) -> np.ndarray:
    """Per joint, the largest K <= k_max whose predicted noise ``predict(K)`` is within
    ``budget``."""
    grid = np.geomspace(k_max * 1e-3, k_max, 301)
    pred = np.array([predict(np.full(len(budget), k)) for k in grid])
    out = np.empty(len(budget))
    for j in range(len(budget)):
        ok = np.flatnonzero(pred[:, j] <= budget[j])
        out[j] = grid[ok[-1]] if ok.size else grid[0]
    return out


def choose_gain(robot: Robot, log: JointLog, *, bandwidth: float = DEFAULT_BANDWIDTH,
                free: tuple[float, float] | None = None, friction: Any = "robot",
                frame: str | None = None, torque_hold: str = "zoh",
                noise_share: float = NOISE_SHARE) -> GainChoice:
    """Pick the observer gain per joint from the noise of a contact-free stretch of ``log``.

    Args:
        log: Samples flagged in ``log.contact`` are left out of the floor and ghost figures.
        bandwidth: Force bandwidth asked, Hz (the largest gain is ``2 pi bandwidth``).
        free: Contact-free stretch ``(t0, t1)`` in s from the first sample; default the first
            :data:`FIRST_SECONDS`.
        frame: Frame of the ghost force (default: the tool frame).
        noise_share: Share of ``max(floor, sigma_tau)`` the residual noise may take.

    Raises:
        InvalidParameter: Bandwidth not positive or above a quarter of the sample rate, or a
            stretch too short.
    """
    from forceobs.friction import load_friction
    from forceobs.observers.uncertainty import (
        force_noise_rms,
        ghost_figure,
        ghost_force,
        ghost_mask,
    )
    from forceobs.observers.wrench import WrenchEstimator

    log.validate(robot)
    noise = estimate_noise(log, free)
    h_max = 0.25 / noise.dt
    if not (math.isfinite(bandwidth) and 0 < bandwidth < h_max):
        raise InvalidParameter("bandwidth", bandwidth,
                               f"give a bandwidth in Hz between 0 and {h_max:.3g} (a quarter of "
                               f"the {1 / noise.dt:.3g} Hz sample rate)")
    if not (math.isfinite(noise_share) and noise_share > 0):
        raise InvalidParameter("noise_share", noise_share, "must be > 0 (0.5 by default)")
    if not (np.isfinite(noise.sigma_v).all() and np.isfinite(noise.sigma_tau).all()):
        raise LogError("the noise estimate is not finite on the stretch", column="v")
    sl = stretch_indices(log, free)
    t, q, v, tau = log.t[sl], log.q[sl], log.v[sl], log.tau[sl]
    fr = load_friction(friction, robot)
    terms = MomentumTerms.compute(robot, q, v)
    dy = momentum_increments(terms, t, v, tau, fr, torque_hold)
    h = np.diff(t)
    k_max = 2 * np.pi * bandwidth
    k_low = 0.1 * k_max
    # skip the start-up of the low-gain residual (seeded at zero): 3 time constants, or half
    settle = min(3.0 / k_low, 0.5 * (t[-1] - t[0]))
    use = t >= t[0] + settle
    if log.contact is not None:
        use &= ~log.contact[sl]
    if use.sum() < 2:
        raise InvalidParameter("free", free, "the stretch has no contact-free samples")
    r_low = filter_residual(dy, h, np.full(robot.nv, k_low))
    floor = np.sqrt(np.mean(r_low[use] ** 2, axis=0))
    budget = noise_share * np.maximum(floor, noise.sigma_tau)
    # the residual's noise predicted from the innovations' own (velocity noise as a difference,
    # torque noise white: forceobs.observers.noise.InnovationNoise)
    measured = InnovationNoise.measure(dy / h[:, None], float(np.median(h)), k_max)
    K = _largest_gain(measured.sigma, budget, k_max)
    est = WrenchEstimator(robot, frame)
    r = filter_residual(dy, h, K)
    e = est.batch(q, r)
    ghost = ghost_figure(e, v, "moving", use)
    if ghost.samples == 0 and not ghost.singular:
        ghost = ghost_figure(e, v, "standstill", use)      # the arm rests all along the stretch
    on = ghost_mask(v, e.condition, ghost.phase) & use
    r_req = filter_residual(dy, h, np.full(robot.nv, k_max))
    ghost_req = ghost_force(est.batch(q, r_req), on) if on.any() else float("nan")
    pred = measured.sigma(K)
    noise_f = force_noise_rms(est, q[on], pred) if on.any() else np.full(1, np.nan)
    model_error = None
    ghost_pred = float("nan")
    ghost_range = (float("nan"), float("nan"))
    if ghost.phase == "moving" and ghost.samples:
        model_error = r[on].T @ r[on] / int(on.sum())
        sub = np.linspace(0, len(log) - 1, min(len(log), PREDICT_SAMPLES)).astype(int)
        ghost_pred = predicted_ghost(est, log.q[sub], log.v[sub], model_error)
        ghost_range = predicted_ghost_range(est, log.q[sub], log.v[sub], r[on])
    return GainChoice(K, float(bandwidth), noise, floor, pred, ghost.value, ghost_req,
                      float(np.sqrt(np.mean(noise_f ** 2))), est.frame, list(robot.dof_names),
                      ghost, model_error, ghost_pred, ghost_range)


def predicted_ghost_range(estimator: Any, q: np.ndarray, v: np.ndarray, residual: np.ndarray,
                          confidence: float = 0.95, blocks: int = PREDICT_BLOCKS
                          ) -> tuple[float, float]:
    """Where the ghost force (N) over the moving, observable poses ``q, v`` of another stretch
    as long as the one of ``residual`` (N, nv, time order, N m) should fall.

    The squared predicted ghost is linear in ``E[r r^T]``, so it is the mean of the predictions
    ``g_b^2`` of ``blocks`` contiguous blocks of the residual. Another stretch of the same
    length is another such mean; their difference has the standard deviation
    ``sqrt(2 / B) sd(g_b^2)``, with a t quantile of ``B - 1`` degrees of freedom. (NaN, NaN)
    with fewer than ``blocks`` samples per block or no pose that qualifies.
    """
    from scipy import stats

    r = np.asarray(residual, float)
    if len(r) < 2 * blocks:
        return float("nan"), float("nan")
    parts = np.array_split(r, blocks)
    g2 = np.array([predicted_ghost(estimator, q, v, p.T @ p / len(p)) ** 2 for p in parts])
    if not np.isfinite(g2).all():
        return float("nan"), float("nan")
    mean = float(np.sum([len(p) * g for p, g in zip(parts, g2, strict=True)]) / len(r))
    k = float(stats.t.ppf(0.5 * (1 + confidence), blocks - 1))
    half = k * np.sqrt(2.0 / blocks) * float(np.std(g2, ddof=1))
    return float(np.sqrt(max(mean - half, 0.0))), float(np.sqrt(mean + half))


def predicted_ghost(estimator: Any, q: np.ndarray, v: np.ndarray, model_error: np.ndarray
                    ) -> float:
    """Ghost force in N over the moving, observable samples of ``q, v``
    (:func:`~forceobs.observers.uncertainty.ghost_mask`) of a residual with second moments
    ``model_error``: ``(nv, nv)`` ``E[r r^T]`` in N^2 m^2 (joints correlated as measured), or
    ``(nv,)`` RMS in N m (joints independent). NaN when no sample qualifies."""
    from forceobs.observers.uncertainty import ghost_mask

    q, v = np.asarray(q, float), np.asarray(v, float)
    S = np.asarray(model_error, float)
    if S.ndim == 1:
        S = np.diag(S ** 2)
    nv = estimator.robot.nv
    cond = estimator.batch(q, np.zeros((len(q), nv))).condition
    on = ghost_mask(v, cond)
    if not on.any():
        return float("nan")
    qs = q[on]
    # columns of the (linear) estimator: the estimate of a unit residual on each joint
    maps = np.stack([estimator.batch(qs, np.tile(np.eye(nv)[j], (len(qs), 1))).values[:, :3]
                     for j in range(nv)])                            # (nv, N, 3)
    f2 = np.einsum("jnm,jk,knm->n", maps, S, maps)
    return float(np.sqrt(np.mean(np.clip(f2, 0.0, None))))
