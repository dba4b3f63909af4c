"""One push: a point force on a link (point in the link frame, force in N) with a time profile
(smoothstep ramp over ``rise`` s, held, ramped down), fixed in the link frame or in the world,
and :class:`PushLoad`, its joint torques ``J_point(q)^T f`` in the plant. Placing and checking
pushes, and simulating them, is :mod:`.pushes`; docs/simulator.md.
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
            try:
                val = np.asarray(getattr(self, name), float)
            except (TypeError, ValueError):
                val = np.full(1, np.nan)
            if val.shape != (3,) or not np.isfinite(val).all():
                raise InvalidParameter(name, getattr(self, name), "needs 3 finite numbers "
                                       "(m for point, N for force)")
            setattr(self, name, val)
        if not np.linalg.norm(self.force) > 0:
            raise InvalidParameter("force", self.force.tolist(), "a push needs a non-zero force "
                                   "(N); give a force vector or a magnitude > 0 and a direction")
        for name in ("start", "duration", "rise"):
            val = getattr(self, name)
            if isinstance(val, bool) or not (isinstance(val, (int, float, np.integer,
                                                              np.floating))
                                             and math.isfinite(val)):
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
            raise InvalidParameter("push", d, "a push is an object with link, point, force (or "
                                   "magnitude and direction), start, duration (rise, frame "
                                   "optional)")
        d = dict(d)
        keys = {"link", "point", "force", "start", "duration", "rise", "frame"}
        by_size = {"magnitude", "direction"} & set(d)
        if by_size:
            if "force" in d or len(by_size) < 2:
                raise InvalidParameter("push", d, "give either force [fx, fy, fz] in N or both "
                                       "magnitude (N) and direction [x, y, z]")
            d["force"] = _force_from(d.pop("magnitude"), d.pop("direction"))
        missing = sorted({"link", "point", "force", "start", "duration"} - set(d))
        unknown = sorted(set(d) - keys)
        if missing or unknown:
            raise InvalidParameter("push", d, f"missing keys {missing}, unknown keys {unknown}; "
                                   f"use {sorted(keys | {'magnitude', 'direction'})} (force, or "
                                   "magnitude and direction)")
        return cls(**d)


def _force_from(magnitude: Any, direction: Any) -> np.ndarray:
    """``magnitude * direction / |direction|`` with the two checked."""
    try:
        mag = float(magnitude)
        u = np.asarray(direction, float)
    except (TypeError, ValueError):
        raise InvalidParameter("magnitude, direction", (magnitude, direction),
                               "a number in N and 3 numbers") from None
    if not (math.isfinite(mag) and mag > 0):
        raise InvalidParameter("magnitude", magnitude, "must be a finite force > 0 N")
    norm = float(np.linalg.norm(u)) if u.shape == (3,) and np.isfinite(u).all() else 0.0
    if not norm > 0:
        raise InvalidParameter("direction", direction, "needs 3 finite numbers, not all zero")
    return mag * u / norm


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
            fid = link_frame(robot, p.link)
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


def link_frame(robot: Robot, link: str) -> int:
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
