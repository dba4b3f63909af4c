"""A load at a frame of a known robot: its mass, centre of mass and (where excited) inertia.

Linear in ``phi = [m, m c, I about the frame origin]`` (frame axes, Pinocchio's order):
``tau - (M qdd + C qd + g) - tau_f = J^T Y_b(v_f, a_f) phi``, by weighted least squares with a
friction correction while moving, block intervals (docs/robots.md, "payload"). At rest the mass
and first moment need two poses turning the frame about two axes; an unexcited inertia is zero.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter, LogError
from forceobs.friction.law import coulomb_viscous_columns
from forceobs.identification.lsq_stats import block_covariance, t_quantile
from forceobs.model.description import rigid_body_inertia

if TYPE_CHECKING:
    from forceobs.identification.differentiate import Differentiator
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot

#: A joint faster than this (rad/s) makes a sample moving; slower everywhere is a held pose.
STILL_SPEED = 0.01
#: Share of moving samples, and the largest condition of the scaled 10-column regressor, for
#: the inertia to count as excited.
MIN_MOVING_SHARE = 0.2
MAX_CONDITION = 1e3
#: Largest condition of the scaled (m, m c) columns for the mass and COM to count as excited.
MAX_CONDITION_STATIC = 1e3
#: A joint slower than this on a moving sample is left out of that sample, rad/s.
SLOW_SPEED = 0.05
#: Block length of the intervals while moving, s.
BLOCK_SECONDS = 1.0


def payload_regressor(robot: Robot, frame: str, q: np.ndarray, v: np.ndarray,
                      a: np.ndarray) -> np.ndarray:
    """Joint torques of a unit of each payload parameter at ``frame``, shape (N, nv, 10)
    (``[m, m c, Ixx Ixy Iyy Ixz Iyz Izz about the frame origin]``, frame axes, SI)."""
    model = robot.model
    data = model.createData()
    fid = robot.frame_id(frame)
    q, v, a = (np.atleast_2d(np.asarray(x, float)) for x in (q, v, a))
    out = np.empty((len(q), model.nv, 10))
    for i in range(len(q)):
        pin.rnea(model, data, q[i], v[i], a[i])
        Yb = pin.frameBodyRegressor(model, data, fid)
        J = pin.computeFrameJacobian(model, data, q[i], fid, pin.LOCAL)
        out[i] = J.T @ Yb
    return out


@dataclass
class PayloadFit:
    """An identified payload with its intervals.

    Attributes:
        frame: The frame it is fixed to.
        mass: kg; com: centre of mass in the frame, m; inertia: about the COM, frame axes,
            ``[xx, xy, xz, yy, yz, zz]`` kg m^2 (zero when not excited).
        mass_ci, com_ci: ``confidence`` intervals, kg and m ((2,) and (3, 2)).
        inertia_excited: Whether the log excited the inertia (else it is left at zero).
        confidence: Level of the intervals.
        moving: Moving samples used; poses: held poses (stretches at rest) in the log.
        blocks: Clusters of the intervals.
        residual_rms: RMS of the fit residual per joint, N m.
        torque_rms: RMS of the load's torque per joint, N m (how much it shows).
    """

    frame: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    mass_ci: np.ndarray
    com_ci: np.ndarray
    inertia_excited: bool
    confidence: float
    moving: int
    poses: int
    blocks: int
    residual_rms: np.ndarray
    torque_rms: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)

    def table(self) -> str:
        """Plain text: mass, COM and inertia with their intervals, and what the log excited."""
        pct = int(round(100 * self.confidence))
        lo, hi = self.mass_ci
        rows = [f"payload at {self.frame}: from {self.moving} moving samples and {self.poses} "
                f"held pose(s), {self.blocks} blocks",
                f"  mass  {self.mass:.4g} kg  [{pct}% CI {lo:.4g}, {hi:.4g}]"]
        for k, ax in enumerate("xyz"):
            lo, hi = self.com_ci[k]
            rows.append(f"  com {ax} {self.com[k]:+.4f} m  [{lo:+.4f}, {hi:+.4f}]")
        if self.inertia_excited:
            rows.append("  inertia about the COM (xx xy xz yy yz zz) kg m^2: "
                        + " ".join(f"{x:.3g}" for x in self.inertia))
        else:
            rows.append("  inertia: not excited by this log (left at 0, a point mass); a "
                        "moving run that turns the tool fast excites it")
        return "\n".join(rows)


def identify_payload(robot: Robot, log: JointLog, frame: str | None = None, *,
                     differentiator: Differentiator | None = None, friction: Any = "robot",
                     confidence: float = 0.95) -> PayloadFit:
    """Identify a rigid load at ``frame`` (default: the tool frame) from a contact-free log of
    ``robot`` carrying it (module docstring): a moving run, held poses, or both.

    Raises:
        LogError: Too short a log, or poses that do not excite the mass and COM (which to add).
    """
    from forceobs.friction import load_friction
    from forceobs.identification.differentiate import Differentiator, clock_summary

    log.validate(robot)
    frame = frame or robot.tool_frame
    if frame is None:
        raise InvalidParameter("frame", None, f"robot {robot.name!r} has no tool frame; name "
                               "the frame the load is fixed to")
    robot.frame_id(frame)
    diff = differentiator or Differentiator()
    n = len(log.t)
    clock = clock_summary(log.t)
    dt = clock["median_dt"]
    w = diff.samples(dt)
    if n < 3 * w:
        raise LogError(f"{n} samples is too short for the {w}-sample differentiator window; "
                       "record a longer log (a few seconds, or each pose held 1 s)", column="t")
    ck = dt if clock["even"] else log.t
    vs = diff.smooth(log.v, ck)
    a = diff.derivative(log.v, ck)
    tau = diff.smooth(log.tau, ck)
    q = diff.smooth(log.q, ck) if robot.nq == robot.nv else log.q
    half = w // 2 + 1
    use = np.zeros(n, bool)
    use[half:n - half] = True
    still = np.abs(log.v).max(axis=1) <= STILL_SPEED
    # a held pose: at rest, and not just passing through zero speed
    if still.any():
        a[still] = 0.0
        vs[still] = 0.0
    # stretches at rest; a jump of q between two samples at rest starts another pose
    jump = np.abs(np.diff(log.q, axis=0)).max(axis=1) > 10 * STILL_SPEED * np.diff(log.t) + 1e-4
    edges = np.flatnonzero((np.diff(still.astype(int)) != 0) | jump) + 1
    pose_id = np.full(n, -1)
    poses = 0
    for s in np.split(np.arange(n), edges):
        if still[s[0]] and log.t[s[-1]] - log.t[s[0]] >= 0.2:
            keep = s[half:len(s) - half]          # the smoothing window within the pose
            if keep.size:
                pose_id[keep] = poses
                poses += 1
        use[s[:half]] &= ~still[s[0]]
        use[s[len(s) - half:]] &= ~still[s[0]]
    use &= ~still | (pose_id >= 0)
    if not use.any():
        raise LogError("no usable sample (moving or held 0.2 s or longer)", column="v")
    fr = load_friction(friction, robot)
    y = tau - robot.dynamics.rnea_batch(q, vs, a)
    if fr is not None:
        y = y - np.where(still[:, None], 0.0, fr.torque(vs))
    Y = payload_regressor(robot, frame, q[use], vs[use], a[use])        # (n, nv, 10)
    y = y[use]
    moving = int((~still[use]).sum())
    # blocks: each held pose, and 1 s stretches of motion
    t = log.t[use] - log.t[0]
    pid = pose_id[use]
    block = np.where(pid >= 0, pid, poses + (t // BLOCK_SECONDS).astype(int))
    _, block = np.unique(block, return_inverse=True)
    scale = np.linalg.norm(Y.reshape(-1, 10), axis=0)
    cols = np.arange(10)
    share = moving / max(len(y), 1)
    inertia = share >= MIN_MOVING_SHARE and _condition(Y, scale, cols) < MAX_CONDITION
    if not inertia:
        cols = np.arange(4)
        cond = _condition(Y, scale, cols)
        if not cond < MAX_CONDITION_STATIC:
            raise LogError(
                f"the log does not tell the load's mass and centre of mass apart (condition "
                f"{cond:.3g} of their regressor over {poses} held pose(s) and {moving} moving "
                "samples): hold at least two poses whose tool axes point in directions some "
                "tens of degrees apart (three or more for intervals), or record a moving run",
                column="q")
    A = Y[:, :, cols]
    p = len(cols)
    live = np.ones(y.shape, bool)
    if inertia:
        # while moving: a correction of each joint's Coulomb and viscous friction is fitted with
        # the load (what the model's friction misses would otherwise go into it); a joint
        # slower than SLOW_SPEED on a moving sample says nothing (its friction is undefined)
        vu = vs[use]
        slow = (np.abs(vu) < SLOW_SPEED) & ~still[use][:, None]
        live &= ~slow
        A = np.concatenate([A, coulomb_viscous_columns(vu, 0.0, offset=False)], axis=2)
    A = np.where(live[:, :, None], A, 0.0)
    y = np.where(live, y, 0.0)
    # weights: each joint's rows by its residual spread (first an unweighted pass)
    x = _lsq(A, y, np.ones(robot.nv))
    e = np.where(live, y - A @ x, 0.0)
    sigma = np.sqrt(np.sum(e ** 2, axis=0) / np.maximum(live.sum(axis=0), 1))
    wts = 1.0 / np.maximum(sigma, 1e-6 * max(float(sigma.max()), 1e-12))
    x = _lsq(A, y, wts)
    e = np.where(live, y - A @ x, 0.0)
    Aw = (A * wts[None, :, None]).reshape(-1, A.shape[2])
    ew = (e * wts).reshape(-1)
    bw = np.repeat(block, robot.nv)
    cov, nblocks = block_covariance([(Aw, ew, bw)])
    cov = cov[:p, :p]
    phi = x[:p]
    A = A[:, :, :p]
    k = t_quantile(confidence, nblocks - 1) if nblocks >= 2 else np.nan   # no spread to see
    m, h = float(phi[0]), phi[1:4]
    if not m > 0:
        raise LogError(f"the fitted load mass is {m:.3g} kg: the log shows no load at {frame} "
                       "(or the robot's model is not the one without it)", column="tau")
    com = h / m
    G = np.zeros((3, p))
    G[:, 0] = -h / m ** 2
    G[:, 1:4] = np.eye(3) / m
    com_se = np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))
    m_se = float(np.sqrt(max(cov[0, 0], 0.0)))
    inertia_com = np.zeros(6)
    if inertia:
        # Pinocchio order xx xy yy xz yz zz about the origin -> about the COM, xx xy xz yy yz zz
        Io = np.array([[phi[4], phi[5], phi[7]], [phi[5], phi[6], phi[8]],
                       [phi[7], phi[8], phi[9]]])
        Ic = Io - (h @ h * np.eye(3) - np.outer(h, h)) / m
        if rigid_body_inertia(Ic):
            inertia_com = np.array([Ic[0, 0], Ic[0, 1], Ic[0, 2], Ic[1, 1], Ic[1, 2], Ic[2, 2]])
        else:
            inertia = False                       # no body has it: what the log tells is noise
    load = (A @ phi)
    return PayloadFit(frame, m, com, inertia_com, np.array([m - k * m_se, m + k * m_se]),
                      np.stack([com - k * com_se, com + k * com_se], axis=1), bool(inertia),
                      confidence, moving, poses, nblocks, np.sqrt(np.mean(e ** 2, axis=0)),
                      np.sqrt(np.mean(load ** 2, axis=0)),
                      settings={"differentiator": {"method": diff.method, "window": diff.window,
                                                   "order": diff.order},
                                "still_speed": STILL_SPEED})


def _condition(Y: np.ndarray, scale: np.ndarray, cols: np.ndarray) -> float:
    s = scale[cols]
    if not (s > 0).all():
        return float("inf")
    A = Y.reshape(-1, 10)[:, cols] / s
    sv = np.linalg.svd(A, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


def _lsq(A: np.ndarray, y: np.ndarray, wts: np.ndarray) -> np.ndarray:
    p = A.shape[2]
    Aw = (A * wts[None, :, None]).reshape(-1, p)
    s = np.linalg.norm(Aw, axis=0)
    s[s == 0] = 1.0
    sol = np.linalg.lstsq(Aw / s, (y * wts).reshape(-1), rcond=None)[0]
    return sol / s

