"""Pushes anywhere on the arm: point forces on any link while the arm moves or holds a pose.

A :class:`Push` is a force at a point of a link (the point in the link's frame, e.g. a point of
its collision surface from :func:`forceobs.observers.contact.surface_from_robot`) with a time
profile: zero before ``start``, a smoothstep ramp over ``rise`` up to the peak force, held, and
the same ramp down to zero at ``start + duration``. The force is fixed in the link frame
(``frame="link"``, a hand pressing on the moving link) or in the world (``frame="world"``).

In the plant each active push adds ``J_point(q)^T f`` to the joint torques: the point force is
moved to its parent joint as a spatial force in that joint's frame and passed to ABA with the
table's contact force (:class:`~forceobs.sim.integrate.Plant` ``fext``). The push is evaluated at
each control instant ``t_k`` and held over the control interval (exact for ``frame="link"``: the
joint-frame force does not change while the link moves). The controller does not know the
pushes (no feed-forward: the arm yields as a real one would). The log carries the truth:
``settings["pushes"]`` (link, point, force, window, profile), ``tau_ext`` (table + pushes) and
``contact`` (any push or the table active); :func:`push_truth` gives the per-sample point and
force in world axes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

FRAMES = ("link", "world")


@dataclass
class Push:
    """One push: a point force on a link with a smooth on/off profile.

    Attributes:
        link: Link (URDF link = Pinocchio body frame) name.
        point: Point of application in m in the link's frame, shape (3,).
        force: Peak force in N, shape (3,), in the link frame or the world (``frame``).
        start: Time the push begins in s.
        duration: Length of the contact window in s (force zero outside ``[start, start +
            duration]``).
        rise: Ramp time in s at each end (smoothstep), ``0 <= rise <= duration / 2``.
        frame: ``"link"`` or ``"world"``: the axes ``force`` is given in.
    """

    link: str
    point: np.ndarray
    force: np.ndarray
    start: float
    duration: float
    rise: float = 0.05
    frame: str = "link"

    def __post_init__(self) -> None:
        self.link = str(self.link)
        for name in ("point", "force"):
            val = np.asarray(getattr(self, name), float)
            if val.shape != (3,) or not np.isfinite(val).all():
                raise InvalidParameter(name, getattr(self, name), "needs 3 finite numbers "
                                       "(m for point, N for force)")
            setattr(self, name, val)
        for name in ("start", "duration", "rise"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float, np.floating)) and math.isfinite(val)):
                raise InvalidParameter(name, val, "must be a finite time in s")
            setattr(self, name, float(val))
        if self.duration <= 0:
            raise InvalidParameter("duration", self.duration, "the contact window must be > 0 s")
        if not 0 <= self.rise <= 0.5 * self.duration:
            raise InvalidParameter("rise", self.rise, f"must be in [0, duration/2 = "
                                   f"{0.5 * self.duration:g}] s")
        if self.frame not in FRAMES:
            raise InvalidParameter("frame", self.frame, "use 'link' or 'world'")

    @property
    def end(self) -> float:
        """End of the contact window in s."""
        return self.start + self.duration

    def scale(self, t: np.ndarray | float) -> np.ndarray:
        """Profile in [0, 1] at time(s) ``t``: smoothstep up, hold, smoothstep down."""
        t = np.asarray(t, float)
        if self.rise == 0:
            return ((t >= self.start) & (t < self.end)).astype(float)
        up = np.clip((t - self.start) / self.rise, 0.0, 1.0)
        down = np.clip((self.end - t) / self.rise, 0.0, 1.0)
        u = np.minimum(up, down)
        return u * u * (3.0 - 2.0 * u)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (what the log's settings carry)."""
        return {"link": self.link, "point": self.point.tolist(), "force": self.force.tolist(),
                "start": self.start, "duration": self.duration, "rise": self.rise,
                "frame": self.frame}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Push:
        """Inverse of :meth:`to_dict`.

        Raises:
            InvalidParameter: Missing or unknown keys.
        """
        if not isinstance(d, dict):
            raise InvalidParameter("push", d, "a push is an object with link, point, force, "
                                   "start, duration (rise, frame optional)")
        keys = {"link", "point", "force", "start", "duration", "rise", "frame"}
        missing = sorted({"link", "point", "force", "start", "duration"} - set(d))
        unknown = sorted(set(d) - keys)
        if missing or unknown:
            raise InvalidParameter("push", d, f"missing keys {missing}, unknown keys {unknown}; "
                                   f"use {sorted(keys)}")
        return cls(**d)


class PushLoad:
    """The pushes of one run, applied to a :class:`~forceobs.sim.integrate.Plant`.

    Args:
        robot: The simulated robot.
        pushes: The pushes (several may overlap in time).
        table_joint: Joint of the table contact when there is a table (pushes may not share it).
    """

    def __init__(self, robot: Robot, pushes: Sequence[Push], table_joint: int | None = None
                 ) -> None:
        self.model = model = robot.model
        self.data = model.createData()
        self.pushes = [p if isinstance(p, Push) else Push.from_dict(p) for p in pushes]
        self.joints, self.points, self.rot = [], [], []
        for p in self.pushes:
            fid = _link_frame(robot, p.link)
            frame = model.frames[fid]
            j = int(frame.parentJoint)
            if j == 0:
                raise InvalidParameter("link", p.link, "is fixed to the world; a push there "
                                       "reaches no joint")
            if table_joint is not None and j == table_joint:
                raise InvalidParameter("link", p.link, "moves with the table contact's joint; "
                                       "push another link or simulate without the table")
            self.joints.append(j)
            self.points.append(frame.placement.act(p.point))      # in the joint frame
            self.rot.append(frame.placement.rotation.copy())
        self._joints = sorted(set(self.joints))

    def apply(self, fext: pin.StdVec_Force, t: float, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """Write the pushes at time ``t`` into ``fext``; returns ``tau_ext`` (nv,) and whether a
        push is active."""
        model, data = self.model, self.data
        acc = {j: np.zeros(6) for j in self._joints}
        active = False
        world = any(p.frame == "world" for p in self.pushes)
        if world:
            pin.forwardKinematics(model, data, q)
        for p, j, pj, R in zip(self.pushes, self.joints, self.points, self.rot, strict=True):
            s = float(p.scale(t))
            if s <= 0.0:
                continue
            active = True
            f = s * (R @ p.force if p.frame == "link" else data.oMi[j].rotation.T @ p.force)
            acc[j][:3] += f
            acc[j][3:] += np.cross(pj, f)
        tau = np.zeros(model.nv)
        if active:
            pin.computeJointJacobians(model, data, q)
        for j, w in acc.items():
            fext[j] = pin.Force(w)
            if active and w.any():
                J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL)
                tau += J.T @ w
        return tau, active


def _link_frame(robot: Robot, link: str) -> int:
    """Body frame id of a link, with the closest names when it does not exist."""
    from forceobs.errors import FrameNotFound

    ids = [i for i, f in enumerate(robot.model.frames)
           if f.name == link and f.type == pin.FrameType.BODY]
    if not ids:
        bodies = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]
        raise FrameNotFound(link, bodies, robot.name)
    return ids[0]


def parse_pushes(spec: Any) -> list[Push]:
    """Pushes from a list of :class:`Push` or dicts (a JSON file's content)."""
    if isinstance(spec, Push):
        return [spec]
    if not isinstance(spec, (list, tuple)):
        raise InvalidParameter("pushes", spec, "give a list of pushes")
    return [p if isinstance(p, Push) else Push.from_dict(p) for p in spec]


@dataclass
class PushTruth:
    """Ground truth of a log's pushes, per sample (world axes).

    Attributes:
        pushes: The pushes.
        force: Force in N, shape (N, n_push, 3), world axes (zero outside the window).
        point: Point in m, shape (N, n_push, 3), world.
        active: Push in contact (force > 0), shape (N, n_push).
    """

    pushes: list[Push]
    force: np.ndarray
    point: np.ndarray
    active: np.ndarray


def push_truth(robot: Robot, log) -> PushTruth | None:
    """Per-sample truth of the pushes recorded in ``log.settings["pushes"]`` (``None``: none)."""
    spec = (log.settings or {}).get("pushes")
    if not spec:
        return None
    pushes = parse_pushes(spec)
    n, m = len(log.t), len(pushes)
    F, P = np.zeros((n, m, 3)), np.zeros((n, m, 3))
    S = np.stack([p.scale(log.t) for p in pushes], axis=1)
    for i, p in enumerate(pushes):        # placements of the link frame over the log, batched
        pos, rot = robot.dynamics.frame_placement_batch(log.q, _link_frame(robot, p.link))
        P[:, i] = pos + rot @ np.asarray(p.point, float)
        f = rot @ np.asarray(p.force, float) if p.frame == "link" else np.asarray(p.force, float)
        F[:, i] = S[:, i, None] * f
    return PushTruth(pushes, F, P, S > 0)


def sinusoid_reference(q0: np.ndarray, amplitude: np.ndarray, frequency: np.ndarray,
                       duration: float, control_dt: float, phase: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A joint motion ``q0 + a sin(2 pi f t + phi) - a sin(phi)`` (starts at ``q0``) with its
    exact velocity and acceleration; ``amplitude = 0`` holds the pose.

    Returns:
        ``t (N,)``, ``q (N, n)``, ``v (N, n)``, ``a (N, n)``.
    """
    q0 = np.asarray(q0, float)
    a = np.broadcast_to(np.asarray(amplitude, float), q0.shape)
    w = 2 * np.pi * np.broadcast_to(np.asarray(frequency, float), q0.shape)
    ph = np.zeros_like(q0) if phase is None else np.asarray(phase, float)
    if not (duration > 0 and control_dt > 0):
        raise InvalidParameter("duration", duration, "duration and control_dt must be > 0 s")
    t = np.arange(int(round(duration / control_dt)) + 1) * control_dt
    arg = np.outer(t, w) + ph
    # start at rest: a velocity envelope (1 - cos) over the first 0.2 s would change the
    # spectrum; instead the reference starts moving and the controller starts on it
    q = q0 + a * (np.sin(arg) - np.sin(ph))
    v = a * w * np.cos(arg)
    acc = -a * w * w * np.sin(arg)
    return t, q, v, acc


def simulate_pushes(robot: Robot, pushes: Sequence[Push | dict], *, q0: np.ndarray,
                    duration: float, amplitude: Any = 0.0, frequency: Any = 0.25,
                    phase: np.ndarray | None = None, control_dt: float = 1e-3,
                    dt: float = 1e-4, **kw: Any):
    """Simulate pushes while the arm holds ``q0`` (``amplitude = 0``) or moves sinusoidally.

    Args:
        robot: The simulated robot.
        pushes: The pushes.
        q0: Start posture (nq,).
        duration: Length of the run in s.
        amplitude: Joint amplitude(s) in rad of the motion about ``q0``.
        frequency: Joint frequency(ies) in Hz.
        phase: Joint phases in rad (default 0).
        control_dt: Control and log period in s.
        dt: Plant step in s.
        **kw: Passed to :func:`~forceobs.sim.simulate.simulate_reference` (friction, noise,
            seed, integrator, bandwidth, ...).

    Returns:
        The :class:`~forceobs.JointLog`; ``settings["pushes"]`` holds the truth.
    """
    from forceobs.sim.simulate import simulate_reference

    t, q, v, a = sinusoid_reference(q0, amplitude, frequency, duration, control_dt, phase)
    return simulate_reference(robot, t, q, v, a, dt=dt, pushes=list(pushes), **kw)
