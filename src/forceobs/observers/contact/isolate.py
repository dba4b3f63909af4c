"""Contact isolation: which link is touched, from the residual's support along the chain.

The answer is the most proximal link ``k`` whose bound-weighted wrench ``J_k^T w`` explains the
residual (``m_k <= 1``), confidence ``1 - 1 / m_parent``; docs/detection.md gives the test and
its limit (a force with no torque on the joints beyond ``k`` is named ``k``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.observers.contact.detect import Detection, Thresholds, runs
from forceobs.observers.contact.kernel import wrench_misfits

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.contact.detect import Uncertainty
    from forceobs.observers.momentum import FrictionSpec


@dataclass
class Isolation:
    """The touched link per sample.

    Attributes:
        link: Pinocchio joint index whose body is touched (1..njoints-1, the index
            ``frame.parentJoint`` gives), -1 where no contact is detected (N,).
        confidence: In [0, 1] (N,), 0 where no contact is detected.
        misfit: Misfit ``m_k`` of every link hypothesis (N, njoints) (column 0: no contact) as
            the decision used it (with ``hold``: the worst over the event so far), NaN where no
            contact is detected.
        names: Link (body) name of each joint index; ``names[0]`` is the base.
    """

    link: np.ndarray
    confidence: np.ndarray
    misfit: np.ndarray
    names: list[str]

    def candidates(self, k: int) -> list[int]:
        """Links (joint indices) that explain sample ``k``'s residual within its bounds: the
        isolated link and the deeper ones a force could touch without loading their own joints
        beyond the bounds (a localizer can search them all). Empty when none is detected."""
        if self.link[k] < 0:
            return []
        return [int(j) for j in np.flatnonzero(self.misfit[k, 1:] <= 1.0) + 1]

    def link_name(self, k: int) -> str:
        """Name of sample ``k``'s link, or ``""`` when none."""
        i = int(self.link[k])
        return self.names[i] if i >= 0 else ""


def link_names(robot: Robot) -> list[str]:
    """Body name carried by each joint index (the first body frame of that joint)."""
    model = robot.model
    names = [str(model.names[0])] * model.njoints
    found = [False] * model.njoints
    for f in model.frames:
        j = int(f.parentJoint)
        if f.type == pin.FrameType.BODY and not found[j]:
            names[j], found[j] = f.name, True
    for j in range(1, model.njoints):
        if not found[j]:
            names[j] = str(model.names[j])
    return names


def joint_frame(robot: Robot, j: int) -> int:
    """Index of the JOINT frame of joint ``j`` (its origin and axes)."""
    model = robot.model
    for i, f in enumerate(model.frames):
        if f.type == pin.FrameType.JOINT and int(f.parentJoint) == j:
            return i
    raise InvalidParameter("robot", robot.name, f"joint {model.names[j]!r} has no joint frame")


def _joint_frames(robot: Robot) -> list[int]:
    """:func:`joint_frame` of every joint 1..njoints-1: Pinocchio's frame named as the joint
    when it is one (a lookup; the scan over ``model.frames`` costs ~20 us a joint in Python)."""
    model = robot.model
    out = []
    for j in range(1, model.njoints):
        name = model.names[j]
        fid = model.getFrameId(name, pin.FrameType.JOINT) \
            if model.existFrame(name, pin.FrameType.JOINT) else -1
        out.append(fid if fid >= 0 and int(model.frames[fid].parentJoint) == j
                   else joint_frame(robot, j))
    return out


#: Samples per batch of link Jacobians in :func:`link_misfits` (bounds its memory).
_CHUNK = 2048


def _misfit(J: np.ndarray, r: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``max_j |r - J^T w|_j / B_j`` for the bound-weighted least-squares ``w``; (n,)
    (compiled: :func:`.kernel.wrench_misfits`, a pivoted QR that drops the wrench directions
    under ``1e-10`` of the largest, as a pseudo-inverse with that ``rcond``)."""
    return wrench_misfits(np.ascontiguousarray(J, float), np.ascontiguousarray(r, float),
                          np.ascontiguousarray(B, float), 1e-10)


def link_misfits(robot: Robot, Q: np.ndarray, r: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Misfit ``m_k`` of every link hypothesis, (n, njoints); column 0 is "no contact".

    Args:
        Q: Joint positions (n, nq).
        r: Residuals (n, nv) in N m.
        B: Their bounds (n, nv) in N m.
    """
    nj = robot.model.njoints
    Bd = np.maximum(B, 1e-12)
    m = np.empty((len(r), nj))
    m[:, 0] = (np.abs(r) / Bd).max(axis=1)                   # no contact: w = 0
    frames = _joint_frames(robot)
    L = len(frames)
    for a in range(0, len(r), _CHUNK):
        b = min(a + _CHUNK, len(r))
        J = np.stack([robot.dynamics.frame_jacobian_batch(Q[a:b], f, "local_world_aligned")
                      for f in frames], axis=1).reshape((b - a) * L, 6, -1)
        # every link hypothesis of every sample in one batch of least squares
        m[a:b, 1:] = _misfit(J, np.repeat(r[a:b], L, axis=0),
                             np.repeat(Bd[a:b], L, axis=0)).reshape(b - a, L)
    return m


def decide(robot: Robot, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The most proximal link that fits (``m_k <= 1``) and its confidence, per row of ``m``."""
    return _decide(*_chain_order(robot), m)


def _chain_order(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The links most proximal first, and each joint's parent."""
    model = robot.model
    nj = model.njoints
    depth = np.array([len(model.supports[j]) for j in range(nj)])
    order = np.lexsort((np.arange(nj), depth))[1:]
    parent = np.array([int(model.parents[j]) for j in range(nj)])
    return order, parent


def _decide(order: np.ndarray, parent: np.ndarray, m: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    fits = m[:, order] <= 1.0
    first = np.where(fits.any(axis=1), np.argmax(fits, axis=1), -1)
    best = np.where(first >= 0, order[np.maximum(first, 0)], order[np.argmin(m[:, order], axis=1)])
    rows = np.arange(len(m))
    mk = m[rows, best]
    mp = m[rows, parent[best]]
    c = np.clip(1.0 - 1.0 / np.maximum(mp, 1e-12), 0.0, 1.0)
    c[(first < 0) | (mk > 1.0)] = 0.0                        # no single link explains it
    return best, c


class SampleIsolation:
    """:func:`link_misfits` and :func:`decide` for one sample at a time (the streaming
    detector): the robot's frames, chain order and a kinematics snapshot kept between
    samples."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._frames = _joint_frames(robot)
        self._snap = robot.dynamics.at(robot.neutral(), jacobians=True)
        self._order, self._parent = _chain_order(robot)
        z = np.zeros(robot.nv)                     # the compiled misfit loaded now
        self.misfits(robot.neutral(), z, np.ones_like(z))

    def misfits(self, q: np.ndarray, r: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Misfit of every link hypothesis at one sample, (njoints,); 0 is "no contact"."""
        J = self._snap.update(q, jacobians=True).jacobians(self._frames, "local_world_aligned")
        Bd = np.maximum(B, 1e-12)
        out = np.empty(len(self._frames) + 1)
        out[0] = float(np.max(np.abs(r) / Bd))
        out[1:] = _misfit(J, np.broadcast_to(r, (len(J), len(r))),
                          np.broadcast_to(Bd, (len(J), len(r))))
        return out

    def decide(self, m: np.ndarray) -> tuple[int, float]:
        """Link and confidence of one row of misfits (:func:`decide`)."""
        best, c = _decide(self._order, self._parent, m[None])
        return int(best[0]), float(c[0])


def isolate(robot: Robot, q: np.ndarray, residual: np.ndarray,
            detected: Detection | np.ndarray, thresholds: Thresholds | None = None, *,
            hold: bool = True) -> Isolation:
    """Which link is touched, per sample where contact is detected.

    Args:
        q, residual: Joint positions (N, nq) and residual (N, nv) in N m.
        detected: A :class:`Detection`, or a contact flag (N,) with ``thresholds``.
        hold: Test each link against every sample of the event so far (causal); ``False``
            decides each sample alone.

    Raises:
        InvalidParameter: Shapes do not match, or a flag is given without thresholds.
    """
    r = np.asarray(residual, float)
    Q = np.asarray(q, float)
    N, nv = r.shape if r.ndim == 2 else (len(r), -1)
    if r.ndim != 2 or nv != robot.nv:
        raise InvalidParameter("residual", r.shape, f"needs shape (N, {robot.nv})")
    if Q.shape != (N, robot.nq):
        raise InvalidParameter("q", Q.shape, f"needs shape ({N}, {robot.nq}) like the residual")
    if thresholds is None:
        if not isinstance(detected, Detection):
            raise InvalidParameter("thresholds", None, "pass the Thresholds with a contact flag "
                                   "(or pass the Detection from detect_in_residual())")
        B = detected.bound
        if B.shape != r.shape:
            raise InvalidParameter("detected", B.shape, f"needs the residual's shape {r.shape}")
    else:
        B = thresholds.bound
        if B.shape != r.shape:
            raise InvalidParameter("thresholds", B.shape, f"needs the residual's shape {r.shape}")
    flag = np.asarray(detected.detected if isinstance(detected, Detection) else detected, bool)
    if flag.shape != (N,):
        raise InvalidParameter("detected", flag.shape, f"needs shape ({N},)")

    model = robot.model
    nj = model.njoints
    names = link_names(robot)
    link = np.full(N, -1)
    conf = np.zeros(N)
    misfit = np.full((N, nj), np.nan)
    idx = np.flatnonzero(flag)
    if idx.size == 0:
        return Isolation(link, conf, misfit, names)
    m = link_misfits(robot, Q[idx], r[idx], B[idx])
    if hold:          # evidence accumulates over an event: the worst misfit so far per link
        starts, ends = runs(flag)
        for a, b in zip(starts, ends, strict=True):
            sel = slice(np.searchsorted(idx, a), np.searchsorted(idx, b))
            m[sel] = np.maximum.accumulate(m[sel], axis=0)
    misfit[idx] = m
    link[idx], conf[idx] = decide(robot, m)
    return Isolation(link, conf, misfit, names)


@dataclass
class ContactRun:
    """The whole pipeline over one log: residual, bounds, alarms, links (:func:`detect_contact`)."""

    residual: np.ndarray
    thresholds: Thresholds
    detection: Detection
    isolation: Isolation


def detect_contact(robot: Robot, log: JointLog, *, gain: float | np.ndarray = 1000.0,
                   friction: FrictionSpec = "robot", method: str = "exact",
                   torque_hold: str = "zoh",
                   uncertainty: Uncertainty | None = None,
                   noise: JointLog | np.ndarray | None = None, n_sigma: float = 4.0,
                   payload_mass: float = 1.0, min_samples: int = 2, merge: float = 0.2
                   ) -> ContactRun:
    """Residual, thresholds, detection and isolation over ``log`` with one set of settings.

    The observer settings (``gain``, ``friction``, ``method``, ``torque_hold``) are used for the
    residual and for its bounds alike; the rest as :func:`~.detect.thresholds` and
    :func:`~.detect.detect_in_residual`.
    """
    from forceobs.friction import load_friction
    from forceobs.observers.contact.detect import detect_in_residual, thresholds
    from forceobs.observers.momentum import estimate_residual

    fr = load_friction(friction, robot)
    r = estimate_residual(robot, log, gain=gain, friction=fr, method=method,
                          torque_hold=torque_hold)
    th = thresholds(robot, log, r, uncertainty=uncertainty, gain=gain, friction=fr,
                    method=method, torque_hold=torque_hold, noise=noise, n_sigma=n_sigma,
                    payload_mass=payload_mass)
    det = detect_in_residual(r, th, min_samples=min_samples, merge=merge)
    return ContactRun(r, th, det, isolate(robot, log.q, r, det))
