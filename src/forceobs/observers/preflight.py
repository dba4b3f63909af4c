"""Pre-flight check of a joint log before trusting a force estimate (``forceobs check``): joints,
clock, repeats, velocity against the derivative of q, saturation, frozen channels, the ghost force
(N) on the contact-free stretch and at standstill, and the gain ``--gain auto`` would pick; each a
:class:`Finding` (``ok``, ``warning`` or ``problem``) naming its numbers. The checks and their
limits: docs/observer.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.observers.noise import runs

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

LEVELS = ("ok", "warning", "problem")
#: Default limit of the ghost force on the contact-free stretch, N.
MAX_GHOST = 5.0
#: A run of identical samples this long (and 5 % of the log) is a frozen channel.
FROZEN_RUN = 50
#: A run at a channel's extreme this long is saturation.
SATURATED_RUN = 5
#: Distinct values a channel needs before a run at its extreme can be told from quantisation.
MIN_LEVELS = 20
#: RMS joint speed (rad/s) below which v and dq/dt are not compared.
MIN_MOTION = 0.01


@dataclass
class Finding:
    """One line of the report: ``level`` is ``ok``, ``warning`` or ``problem``."""

    check: str
    level: str
    message: str

    def line(self) -> str:
        return f"{self.level:<8}{self.check:<11}{self.message}"


@dataclass
class Report:
    """All findings on one log, and the gain suggested for it."""

    findings: list[Finding] = field(default_factory=list)
    suggested_gain: np.ndarray | None = None
    ghost: float | None = None

    @property
    def ok(self) -> bool:
        return not any(f.level == "problem" for f in self.findings)

    def add(self, check: str, level: str, message: str) -> None:
        self.findings.append(Finding(check, level, message))

    def text(self) -> str:
        return "\n".join(f.line() for f in self.findings)

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "findings": [vars(f) for f in self.findings],
                "suggested_gain": None if self.suggested_gain is None
                else self.suggested_gain.tolist(), "ghost": self.ghost}


def _runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a 1-D boolean array."""
    starts, ends = runs(mask)
    return ends - starts


def _names(robot: Robot, js: list[int]) -> str:
    return ", ".join(robot.dof_names[j] for j in js)


def check_clock(report: Report, log: JointLog) -> None:
    h = np.diff(log.t)
    med = float(np.median(h))
    jitter = float(np.std(h) / med)
    text = (f"{1 / med:.4g} Hz (median step {med * 1e3:.3g} ms, steps {h.min() * 1e3:.3g}.."
            f"{h.max() * 1e3:.3g} ms, jitter {100 * jitter:.2g} %), {len(log)} samples over "
            f"{log.t[-1] - log.t[0]:.4g} s")
    gaps = np.flatnonzero(h > 2 * med)
    if gaps.size:
        k = gaps[np.argmax(h[gaps])]
        report.add("clock", "problem", f"{gaps.size} gaps over twice the median step, the longest "
                   f"{h[k] * 1e3:.4g} ms at t = {log.t[k]:.4g} s (row {k + 2}): the observer "
                   f"integrates across it; cut the log there. {text}")
    else:
        report.add("clock", "warning" if jitter > 0.1 else "ok", text)


def check_repeats(report: Report, log: JointLog) -> None:
    n = log.repeats_dropped
    if not n:
        report.add("repeats", "ok", "no repeated time stamps")
        return
    m = int(log.source.get("repeats_differing", 0))
    report.add("repeats", "warning" if m else "ok",
               f"{n} repeated time stamps dropped ({100 * n / (n + len(log)):.2g} % of the "
               f"samples; {m} with other values than the sample kept)")


def check_velocity(report: Report, robot: Robot, log: JointLog, sigma_v: np.ndarray) -> None:
    dq = np.gradient(log.q, log.t, axis=0) if robot.nq == robot.nv else None
    noise = ", ".join(f"{s:.2g}" for s in sigma_v)
    if dq is None:
        report.add("velocity", "ok", f"white noise {noise} rad/s (q and v not compared: "
                   "nq != nv)")
        return
    bad = []
    for j in range(robot.nv):
        x, y = dq[:, j], log.v[:, j]
        if np.sqrt(np.mean(x ** 2)) < MIN_MOTION and np.sqrt(np.mean(y ** 2)) < MIN_MOTION:
            continue            # the joint barely moves: encoder steps, nothing to compare
        if np.std(y) == 0 or np.std(x) == 0:
            bad.append(f"{robot.dof_names[j]} (v constant while q moves)" if np.std(y) == 0
                       else f"{robot.dof_names[j]} (v moves, q does not)")
            continue
        slope = float(x @ y / (x @ x))
        corr = float(np.corrcoef(x, y)[0, 1])
        if abs(slope - 1) > 0.1 or corr < 0.9:
            hint = " (degrees?)" if abs(slope - 180 / np.pi) < 0.1 * 180 / np.pi else \
                " (radians where degrees were expected?)" if abs(slope * 180 / np.pi - 1) < 0.1 \
                else " (sign?)" if slope < -0.9 else ""
            bad.append(f"{robot.dof_names[j]} (v = {slope:.3g} dq/dt, correlation {corr:.2f})"
                       f"{hint}")
    if bad:
        report.add("velocity", "problem", "v does not match the time derivative of q on "
                   + "; ".join(bad) + ": check the column map and units")
    else:
        report.add("velocity", "ok", f"v matches dq/dt; white noise {noise} rad/s")


def check_saturation(report: Report, robot: Robot, log: JointLog) -> None:
    found = []
    effort = np.asarray(robot.model.effortLimit, float)[: robot.nv]
    vlim = np.asarray(robot.velocity_limits, float)
    for name, x, lim in (("tau", log.tau, effort), ("v", log.v, vlim)):
        for j in range(robot.nv):
            c = x[:, j]
            span = float(c.max() - c.min())
            if span == 0 or len(np.unique(c)) < MIN_LEVELS:
                continue        # constant, or a few quantisation steps at rest
            for ext, label in ((c.max(), "max"), (c.min(), "min")):
                at = np.abs(c - ext) <= 1e-9 * span
                runs = _runs(at)
                if runs.size and runs.max() >= SATURATED_RUN and ext != 0:
                    found.append(f"{name} {robot.dof_names[j]} at its {label} {ext:.4g} for "
                                 f"{int(at.sum())} samples (runs up to {int(runs.max())})")
            if np.isfinite(lim[j]) and lim[j] > 0 and np.abs(c).max() >= 0.999 * lim[j]:
                found.append(f"{name} {robot.dof_names[j]} reaches the robot's limit "
                             f"{lim[j]:.4g}")
    if found:
        report.add("saturation", "problem", "; ".join(found))
    else:
        report.add("saturation", "ok", "no torque or velocity channel clipped")


def check_frozen(report: Report, robot: Robot, log: JointLog) -> None:
    moving = np.abs(log.v).max(axis=1) > 1e-2
    found = []
    n = len(log)
    need = max(FROZEN_RUN, int(0.05 * n))
    for name, x in (("q", log.q), ("v", log.v), ("tau", log.tau)):
        for j in range(x.shape[1]):
            c = x[:, j]
            same = np.r_[False, np.diff(c) == 0]
            if name == "tau":
                # a run at the channel's extreme is saturation (check_saturation), not frozen
                same &= (c != c.max()) & (c != c.min())
                # identical torque samples over a long run: a real sensor always moves a bit
                longest = int(_runs(same).max()) if same.any() else 0
                if longest >= need:
                    found.append(f"tau {robot.dof_names[j]} unchanged over {longest + 1} samples")
            elif np.ptp(x[:, j]) == 0 and moving.any():
                found.append(f"{name} {robot.dof_names[j] if j < robot.nv else j} constant over "
                             "the whole log while the arm moves")
    if found:
        report.add("frozen", "problem", "; ".join(found))
    else:
        report.add("frozen", "ok", "every channel changes")


def preflight(robot: Robot, log: JointLog, *, gain: float | np.ndarray | str = "auto",
              bandwidth: float | None = None, free: tuple[float, float] | None = None,
              friction: Any = "robot", deadband: float | np.ndarray = 0.0,
              frame: str | None = None, torque_hold: str = "zoh",
              max_ghost: float = MAX_GHOST) -> Report:
    """Check ``log`` (matched by ``JointLog.for_robot``) and return the :class:`Report`.

    Args:
        gain: The gain the estimate will use (``auto``: the suggested one).
        bandwidth: Bandwidth for the suggested gain, Hz (default of :mod:`.gain`).
        free: Contact-free stretch ``(t0, t1)`` s from the first sample (default: first seconds).
        deadband: Standstill deadband of the observer, rad/s.
        frame: Frame of the ghost force (default: the tool frame).
        max_ghost: Ghost force above this (N) is a problem.
    """
    from forceobs.friction import load_friction
    from forceobs.friction.law import Deadband, with_deadband
    from forceobs.observers.gain import DEFAULT_BANDWIDTH, choose_gain, stretch_indices
    from forceobs.observers.momentum import estimate_residual, gains_vector
    from forceobs.observers.uncertainty import ghost_figure, ghost_mask, settled_samples
    from forceobs.observers.wrench import estimate_wrench

    report = Report()
    names = log.source.get("joints", "")
    report.add("joints", "warning" if names.startswith("column order") else "ok",
               f"{robot.nv} joints {names or 'in the robot order'}"
               + ("; the log names no joints, so a swapped column cannot be seen"
                  if names.startswith("column order") else ""))
    if log.source.get("ignored_joints"):
        report.add("joints", "ok", f"left out the locked joints {log.source['ignored_joints']}")
    check_clock(report, log)
    check_repeats(report, log)
    fr = with_deadband(load_friction(friction, robot), deadband)
    try:
        choice = choose_gain(robot, log, bandwidth=bandwidth or DEFAULT_BANDWIDTH, free=free,
                             friction=fr, frame=frame, torque_hold=torque_hold)
    except InvalidParameter as exc:
        if exc.name != "free":
            raise                                      # a usage error (bandwidth, ...)
        report.add("gain", "problem", f"no contact-free stretch to measure on: {exc}")
        choice = None
    sigma_v = choice.noise.sigma_v if choice is not None else np.full(robot.nv, np.nan)
    check_velocity(report, robot, log, sigma_v)
    check_saturation(report, robot, log)
    check_frozen(report, robot, log)
    if choice is None:
        return report
    report.suggested_gain = choice.gain
    K = choice.gain if isinstance(gain, str) and gain == "auto" else gains_vector(gain, robot.nv)
    sl = stretch_indices(log, free)
    part = log.slice(sl.start, sl.stop)
    r = estimate_residual(robot, part, gain=K, friction=fr, torque_hold=torque_hold)
    t = part.t
    use = settled_samples(t, K, part.contact)
    est = estimate_wrench(robot, part.q, r, frame)
    moving = ghost_figure(est, part.v, "moving", use)
    resting = ghost_figure(est, part.v, "standstill", use)
    where = f"{t[0] - log.t[0]:.4g}..{t[-1] - log.t[0]:.4g} s from the start"
    k_text = ("the suggested gain" if isinstance(gain, str)
              else f"K = {', '.join(f'{k:.3g}' for k in np.atleast_1d(K))}")
    if moving.samples:
        report.ghost = moving.value
        noise = ("" if not np.isfinite(choice.ghost_noise) else
                 f"; predicted from noise alone {choice.ghost_noise:.3g} N")
        report.add("ghost", "problem" if moving.value > max_ghost else "ok",
                   f"{moving.text()} on the contact-free stretch {where} at {k_text} (limit "
                   f"{max_ghost:g} N{noise})")
    elif moving.singular:
        report.add("ghost", "problem", f"{moving.text()} on {where}; pick another --free "
                   "stretch")
    elif resting.samples:
        report.add("ghost", "warning", f"the stretch {where} is all at standstill: no ghost "
                   "force while moving to measure (see the standstill line); give a --free "
                   "stretch where the arm moves")
    else:
        report.add("ghost", "problem", f"{resting.text()} on {where}; pick another --free "
                   "stretch")
    if resting.samples:
        message = f"{resting.text()}"
        level = "ok"
        still = ghost_mask(part.v, est.condition, "standstill") & use
        if isinstance(fr, Deadband):   # a deadband reports the static friction it cannot know
            from forceobs.observers.uncertainty import force_bound
            from forceobs.observers.wrench import WrenchEstimator

            band = fr.uncertainty(part.v)
            bound = force_bound(WrenchEstimator(robot, frame), part.q, band)
            f = est.values[still]
            inside = (np.abs(f) <= bound[still] + 1e-9).all(axis=1).mean()
            stuck = band > 0
            joints_in = np.all((np.abs(r) <= band + 1e-9) | ~stuck, axis=1)[still].mean()
            level = "ok" if joints_in >= 0.9 else "warning"
            message += (f"; the slow joints' residuals are inside their +-Fc band on "
                        f"{joints_in:.0%} of those samples, the force inside its band "
                        f"(reported per sample by observe) on {inside:.0%}")
        report.add("standstill", level, message)
    slow = (np.abs(choice.gain - 2 * np.pi * choice.requested_hz) > 1e-9)
    report.add("gain", "ok", "suggested --gain " + ",".join(f"{k:.4g}" for k in choice.gain)
               + f" ({choice.requested_hz:g} Hz asked"
               + (f"; lowered for noise on {_names(robot, list(np.flatnonzero(slow)))}"
                  if slow.any() else "") + ")")
    return report
