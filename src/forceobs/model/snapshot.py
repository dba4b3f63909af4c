"""Kinematics of one configuration computed once: ``kin = robot.dynamics.at(q, jacobians=True)``.

One forward-kinematics pass on its own ``pinocchio.Data``; placements (m) and frame Jacobians
(``kin.jacobian("tcp", "local")``, any reference) are then copies read from it.
:meth:`KinematicsSnapshot.update` redoes the pass at another ``q`` (cheaper than a new ``Data``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.model.spatial import reference_frame

if TYPE_CHECKING:
    from forceobs.model.robot import Robot

Frame = str | int | None


class KinematicsSnapshot:
    """Frame placements and Jacobians of one robot at one configuration ``q``.

    Args:
        robot: The :class:`~forceobs.Robot`.
        q: Configuration, shape (nq,).
        jacobians: Also compute the joint Jacobians now (otherwise on the first Jacobian read).

    Raises:
        InvalidParameter: ``q`` has the wrong size or is not finite.
    """

    def __init__(self, robot: Robot, q: np.ndarray, *, jacobians: bool = False) -> None:
        self.robot = robot
        self.model = robot.model
        #: The snapshot's own Pinocchio data (read only; :meth:`update` rewrites it).
        self.data = self.model.createData()
        self._shape = (self.model.nq,)
        self._q = np.zeros(self._shape)
        self._jacobians = False
        self.update(q, jacobians=jacobians)

    def __repr__(self) -> str:
        q = np.array2string(self._q, precision=4, max_line_width=10_000)
        return f"KinematicsSnapshot({self.robot.name!r}, q={q}, jacobians={self._jacobians})"

    # ------------------------------------------------------------------ the pass
    def update(self, q: np.ndarray, *, jacobians: bool = False) -> KinematicsSnapshot:
        """Redo the kinematics for another configuration on the same data; returns ``self``.

        Args:
            q: Configuration, shape (nq,).
            jacobians: Compute the joint Jacobians in the same pass.

        Raises:
            InvalidParameter: ``q`` has the wrong size or is not finite.
        """
        q = np.array(q, dtype=float)             # the snapshot's own copy
        if q.shape != self._shape or not np.isfinite(q).all():
            shown = q.tolist() if q.size <= 32 else f"array of shape {q.shape}"
            raise InvalidParameter("q", shown, f"give {self._shape[0]} finite joint positions "
                                               f"of robot {self.robot.name!r}")
        model, data = self.model, self.data
        if jacobians:
            pin.computeJointJacobians(model, data, q)
        else:
            pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        self._q = q
        self._jacobians = bool(jacobians)
        return self

    @property
    def q(self) -> np.ndarray:
        """The configuration of the snapshot (a copy), shape (nq,)."""
        return self._q.copy()

    @property
    def has_jacobians(self) -> bool:
        """Whether the joint Jacobians of this configuration are computed already."""
        return self._jacobians

    def _need_jacobians(self) -> None:
        if not self._jacobians:
            # same configuration: the joint placements it recomputes are the ones already there
            pin.computeJointJacobians(self.model, self.data, self._q)
            self._jacobians = True

    # ------------------------------------------------------------------ placements
    def placement(self, frame: Frame = None) -> pin.SE3:
        """World placement ``oMf`` of a frame (default: the tool frame), a copy."""
        return self.data.oMf[self.robot.frame_id(frame)].copy()

    def translation(self, frame: Frame = None) -> np.ndarray:
        """World position of a frame's origin in m, shape (3,)."""
        return np.array(self.data.oMf[self.robot.frame_id(frame)].translation)

    def rotation(self, frame: Frame = None) -> np.ndarray:
        """World rotation of a frame's axes (columns), shape (3, 3)."""
        return np.array(self.data.oMf[self.robot.frame_id(frame)].rotation)

    def _ids(self, frames: Sequence[str | int]) -> list[int]:
        """Frame indices of names or indices (a list of valid indices passes as it is)."""
        ids = [f for f in frames if isinstance(f, int)]
        if len(ids) == len(frames) and (not ids or (min(ids) >= 0
                                                    and max(ids) < self.model.nframes)):
            return ids
        return [self.robot.frame_id(f) for f in frames]

    def translations(self, frames: Sequence[str | int]) -> np.ndarray:
        """World positions of several frames' origins in m, shape (k, 3)."""
        oMf = self.data.oMf
        return np.array([oMf[i].translation for i in self._ids(frames)], float).reshape(-1, 3)

    def rotations(self, frames: Sequence[str | int]) -> np.ndarray:
        """World rotations of several frames, shape (k, 3, 3)."""
        oMf = self.data.oMf
        return np.array([oMf[i].rotation for i in self._ids(frames)], float).reshape(-1, 3, 3)

    def relative_placement(self, frame: Frame, relative_to: Frame) -> pin.SE3:
        """Placement ``aMb`` of ``frame`` (b) in the axes and origin of ``relative_to`` (a)."""
        oMf, fid = self.data.oMf, self.robot.frame_id
        return oMf[fid(relative_to)].actInv(oMf[fid(frame)])

    # ------------------------------------------------------------------ Jacobians
    def jacobian(self, frame: Frame = None,
                 reference: str | pin.ReferenceFrame = "local_world_aligned") -> np.ndarray:
        """Frame Jacobian (rows ``[v; omega]``) in ``world``, ``local`` or
        ``local_world_aligned`` axes, shape (6, nv)."""
        ref = reference_frame(reference)
        fid = self.robot.frame_id(frame)
        self._need_jacobians()
        return pin.getFrameJacobian(self.model, self.data, fid, ref).reshape(6, -1)

    def jacobians(self, frames: Sequence[str | int],
                  reference: str | pin.ReferenceFrame = "local_world_aligned") -> np.ndarray:
        """Jacobians of several frames in one reference, shape (k, 6, nv)."""
        ref = reference_frame(reference)
        ids = self._ids(frames)
        self._need_jacobians()
        model, data = self.model, self.data
        out = np.empty((len(ids), 6, model.nv))
        for i, fid in enumerate(ids):
            out[i] = pin.getFrameJacobian(model, data, fid, ref).reshape(6, -1)
        return out
