"""Stewart platform kinematics from a robot model (paper 003, sec. II and IV).

The platform is a :class:`~forceobs.Robot` whose plate hangs on a chain with ``h = [x, y, z, phi,
theta, psi]`` (m, rad; ``R = Rz(phi) Ry(theta) Rx(psi)``) and frames at the base and plate
attachment points. Piston displacements ``l`` (m), the leg Jacobian (eq. 9), forward kinematics
by Newton-Raphson and the twist Jacobian ``J_c`` at a plate frame (eq. 8), all from Pinocchio.
Frames, singular poses: docs/stewart.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from forceobs.errors import ConvergenceError, ForceobsError, InvalidParameter
from forceobs.model.robot import Robot, load_robot
from forceobs.model.snapshot import KinematicsSnapshot

LEG_NAMES = ("a", "b", "c", "d", "e", "f")
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class SingularPose(ForceobsError):
    """A pose where the legs cannot hold the plate (the leg Jacobian loses rank).

    Attributes:
        h: The pose (m, rad).
        measure: The singularity measure (smallest over largest scaled singular value).
    """

    def __init__(self, h: np.ndarray, measure: float, tol: float, *,
                 home_singular: bool = False, robot: str = "") -> None:
        self.h = np.asarray(h, float)
        self.measure = float(measure)
        if home_singular:
            hint = (f"the platform {robot!r} is singular at its home pose h = 0 itself: its legs "
                    "cannot resist every wrench (e.g. all legs parallel cannot hold a sideways "
                    "push); check the base_* and plate_* attachment frames of the model")
        else:
            hint = "the legs cannot resist every wrench there; move the plate back towards h = 0"
        shown = np.array2string(self.h, precision=4, max_line_width=10_000)
        super().__init__(f"pose h={shown} is singular (measure {measure:.3g} < {tol:.3g}): "
                         f"{hint}")


@dataclass(frozen=True)
class LegState:
    """Legs at one pose.

    Attributes:
        base: Base attachment points, world, shape (6, 3), m.
        plate: Plate attachment points, world, shape (6, 3), m.
        length: Joint-to-joint leg lengths, shape (6,), m.
        unit: Unit leg vectors base -> plate, world, shape (6, 3).
    """

    base: np.ndarray
    plate: np.ndarray
    length: np.ndarray
    unit: np.ndarray


@dataclass(frozen=True)
class PlatformPose:
    """The platform at one pose, from one kinematics pass (:meth:`StewartPlatform.at`).

    Attributes:
        h: The pose (m, rad), (6,).
        frame: The plate frame of ``twist_jacobian`` and ``placement``.
        legs: Attachment points and leg vectors.
        leg_jacobian: ``J = dl/dh`` (eq. (9)), (6, 6).
        twist_jacobian: ``J_c`` with ``dl/dt = J_c [v; omega]`` at the frame origin (world axes),
            (6, 6); ``J_c^T`` maps leg forces to the wrench there (eq. (8)).
        measure: Singularity measure (:meth:`StewartPlatform.singularity_measure`).
        placement: World placement of the frame.
    """

    h: np.ndarray
    frame: str
    legs: LegState
    leg_jacobian: np.ndarray
    twist_jacobian: np.ndarray
    measure: float
    placement: pin.SE3


class StewartPlatform:
    """A 6-6 Stewart platform described by a robot model.

    Args:
        robot: A :class:`~forceobs.Robot`, a registry name (``"stewart6"``) or a URDF path.
        stroke: Piston stroke in m (paper: 35 mm).
        retracted_length: Leg length (joint to joint) at zero piston displacement, m; default
            home length minus half the stroke.
        platform_frame, shell_frame: Origin of ``h`` on the plate; the shell's centre.
        singular_tol: Singular below this ``sigma_min / sigma_max`` of the scaled leg Jacobian.

    Raises:
        FrameNotFound: The model lacks one of the attachment frames.
        InvalidParameter: The model is not a 6-DoF chain, or the home pose is outside the stroke.
    """

    def __init__(self, robot: Robot | str | Path = "stewart6", *, stroke: float = 0.035,
                 retracted_length: float | None = None, platform_frame: str = "platform",
                 shell_frame: str = "shell", singular_tol: float = 1e-3) -> None:
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot)
        if self.robot.nq != 6 or self.robot.nv != 6:
            raise InvalidParameter("robot", self.robot.name,
                                   f"needs a 6-DoF chain h = [x, y, z, phi, theta, psi], it has "
                                   f"nq={self.robot.nq}; use robots/stewart6 as a template")
        if not stroke > 0:
            raise InvalidParameter("stroke", stroke, "must be a positive length in m")
        self.model = self.robot.model
        self.base_ids = [self.robot.frame_id(f"base_{n}") for n in LEG_NAMES]
        self.plate_ids = [self.robot.frame_id(f"plate_{n}") for n in LEG_NAMES]
        self._leg_ids = self.base_ids + self.plate_ids
        self._moving_bases = [i for i, b in enumerate(self.base_ids)
                              if self.model.frames[b].parentJoint != 0]
        # the platform's own snapshot, moved to each pose it is asked about
        self._kin = self.robot.dynamics.at(np.zeros(6))
        self._fids: dict[str, int] = {}
        self.platform_frame = platform_frame
        self.platform_id = self.robot.frame_id(platform_frame)
        self.shell_frame = shell_frame if shell_frame in self.robot.frame_names else None
        self.stroke = float(stroke)
        self.singular_tol = float(singular_tol)
        home_legs = self.legs(np.zeros(6))
        home = home_legs.length
        self.retracted_length = (home - stroke / 2 if retracted_length is None
                                 else np.broadcast_to(np.asarray(retracted_length, float),
                                                      (6,)).copy())
        plate = home_legs.plate
        centre = self._kin.translation(self.platform_id)
        #: Characteristic length (m) that scales rotations in the singularity measure.
        self.scale = float(np.mean(np.linalg.norm(plate - centre, axis=1)))
        home_l = home - self.retracted_length
        if not (np.isfinite(singular_tol) and 0 < singular_tol < 1):
            raise InvalidParameter("singular_tol", singular_tol, "give a ratio in (0, 1)")
        measure = self.singularity_measure(np.zeros(6))
        if not measure >= self.singular_tol:
            raise SingularPose(np.zeros(6), measure, self.singular_tol, home_singular=True,
                               robot=self.robot.name)
        if np.any(home_l < 0) or np.any(home_l > stroke):
            raise InvalidParameter("retracted_length", retracted_length,
                                   f"puts the home pose at l = {np.round(home_l * 1e3, 2)} mm, "
                                   f"outside the stroke 0..{stroke * 1e3:g} mm")

    def __repr__(self) -> str:
        return f"StewartPlatform({self.robot.name!r}, stroke={self.stroke * 1e3:g} mm)"

    # ------------------------------------------------------------------ kinematics
    def _pose(self, h: np.ndarray) -> np.ndarray:
        h = np.asarray(h, float)
        if h.shape != (6,) or not np.isfinite(h).all():
            raise InvalidParameter("h", h, "must be 6 finite numbers [x, y, z, phi, theta, psi] "
                                           "in m and rad")
        return h

    def _kinematics(self, h: np.ndarray, jacobians: bool) -> KinematicsSnapshot:
        """The platform's snapshot moved to pose ``h``: one Pinocchio pass for every frame."""
        return self._kin.update(self._pose(h), jacobians=jacobians)

    def _legs_of(self, kin: KinematicsSnapshot) -> LegState:
        points = kin.translations(self._leg_ids)
        b, p = points[:6], points[6:]
        d = p - b
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        return LegState(b, p, length, d / length[:, None])

    def _leg_jacobian_of(self, kin: KinematicsSnapshot, legs: LegState) -> np.ndarray:
        Jd = kin.jacobians(self.plate_ids, LWA)[:, :3]
        if self._moving_bases:  # a base frame on the universe does not move
            Jd[self._moving_bases] -= kin.jacobians(
                [self.base_ids[i] for i in self._moving_bases], LWA)[:, :3]
        return np.einsum("ki,kij->kj", legs.unit, Jd)

    def _point_jacobian_of(self, kin: KinematicsSnapshot, fid: int,
                           offset: np.ndarray | None) -> np.ndarray:
        J = kin.jacobian(fid, LWA)
        if offset is not None:
            # the point c = o + R offset moves with v_c = v_o + omega x (c - o)
            J = pin.SE3(np.eye(3), -kin.rotation(fid) @ np.asarray(offset, float)
                        ).toActionMatrix() @ J
        return J

    def _measure_of(self, leg_jacobian: np.ndarray, kin: KinematicsSnapshot) -> float:
        Jc = leg_jacobian @ np.linalg.inv(self._point_jacobian_of(kin, self.platform_id, None))
        s = np.linalg.svd(Jc * np.array([1, 1, 1, 1 / self.scale, 1 / self.scale,
                                         1 / self.scale]), compute_uv=False)
        return float(s[-1] / s[0]) if s[0] > 0 else 0.0

    def legs(self, h: np.ndarray) -> LegState:
        """Attachment points and leg vectors at pose ``h`` (Pinocchio frame placements)."""
        return self._legs_of(self._kinematics(h, False))

    def inverse_kinematics(self, h: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Piston displacements ``l`` (m, shape (6,)) that put the plate at ``h``.

        Raises:
            InvalidParameter: ``check`` and a leg would leave its stroke.
        """
        l = self.legs(h).length - self.retracted_length
        if check:
            self.check_stroke(l, name="h", value=h)
        return l

    def check_stroke(self, l: np.ndarray, *, name: str = "l", value: object = None,
                     tol: float = 1e-12) -> None:
        """Raise :class:`InvalidParameter` if a displacement is outside ``[0, stroke]``."""
        l = np.asarray(l, float)
        bad = (l < -tol) | (l > self.stroke + tol)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InvalidParameter(
                name, np.round(np.asarray(l if value is None else value, float), 6).tolist(),
                f"leg {LEG_NAMES[i]} would need l = {l[i] * 1e3:.2f} mm, beyond the stroke "
                f"0..{self.stroke * 1e3:g} mm; keep the plate closer to h = 0")

    def _fid(self, frame: str | None) -> int:
        name = frame or self.shell_frame or self.platform_frame
        fid = self._fids.get(name)
        if fid is None:
            fid = self._fids[name] = self.robot.frame_id(name)
        return fid

    def leg_jacobian(self, h: np.ndarray) -> np.ndarray:
        """``J = dl/dh`` (eq. (9)), shape (6, 6); rows legs a..f, columns x, y, z, phi, theta, psi.

        Row i is ``u_i^T (J_p_i - J_b_i)``, the linear rows of the attachment-point frames'
        LOCAL_WORLD_ALIGNED Jacobians projected on the unit leg vector.
        """
        kin = self._kinematics(h, True)
        return self._leg_jacobian_of(kin, self._legs_of(kin))

    def point_jacobian(self, h: np.ndarray, frame: str | None = None,
                       offset: np.ndarray | None = None) -> np.ndarray:
        """Jacobian (6, 6) of the twist ``[v; omega]`` (world axes) of a plate point w.r.t. ``h``.

        Args:
            h: Pose (m, rad).
            frame: Plate frame (default: the shell frame if the model has one, else the plate).
            offset: Point in that frame's axes relative to its origin, m (default: the origin).
        """
        fid = self._fid(frame)
        return self._point_jacobian_of(self._kinematics(h, True), fid, offset)

    def twist_jacobian(self, h: np.ndarray, frame: str | None = None,
                       offset: np.ndarray | None = None) -> np.ndarray:
        """``J_c`` with ``dl/dt = J_c [v_c; omega]`` at a plate point (world axes), shape (6, 6).

        ``J_c^T`` maps leg forces (N, along each leg, positive pulling it out) to the wrench at
        that point (eq. (8)). Arguments as in :meth:`point_jacobian`.
        """
        fid = self._fid(frame)
        kin = self._kinematics(h, True)
        return (self._leg_jacobian_of(kin, self._legs_of(kin))
                @ np.linalg.inv(self._point_jacobian_of(kin, fid, offset)))

    def singularity_measure(self, h: np.ndarray) -> float:
        """``sigma_min / sigma_max`` of the twist Jacobian at the plate, rotations scaled by
        :attr:`scale` (1: isotropic, 0: singular)."""
        kin = self._kinematics(h, True)
        return self._measure_of(self._leg_jacobian_of(kin, self._legs_of(kin)), kin)

    def at(self, h: np.ndarray, frame: str | None = None) -> PlatformPose:
        """Everything the statics need at pose ``h``, from one Pinocchio kinematics pass.

        Args:
            h: Pose (m, rad).
            frame: Plate frame of :attr:`PlatformPose.twist_jacobian` and
                :attr:`PlatformPose.placement` (default: the shell frame, else the plate).
        """
        fid = self._fid(frame)
        kin = self._kinematics(h, True)
        legs = self._legs_of(kin)
        J = self._leg_jacobian_of(kin, legs)
        return PlatformPose(h=kin.q, frame=self.model.frames[fid].name, legs=legs,
                            leg_jacobian=J,
                            twist_jacobian=J @ np.linalg.inv(self._point_jacobian_of(kin, fid,
                                                                                     None)),
                            measure=self._measure_of(J, kin), placement=kin.placement(fid))

    def check_singular(self, h: np.ndarray) -> None:
        """Raise :class:`SingularPose` if the pose is (near) singular."""
        m = self.singularity_measure(h)
        if not m >= self.singular_tol:
            raise SingularPose(h, m, self.singular_tol)

    def forward_kinematics(self, l: np.ndarray, h0: np.ndarray | None = None, *,
                           tol: float = 1e-13, max_iter: int = 30) -> np.ndarray:
        """Pose ``h`` (m, rad) from piston displacements ``l`` (m) by Newton-Raphson (sec. IV).

        Args:
            l: Piston displacements of legs a..f, m, shape (6,).
            h0: Initial guess (default ``h = 0``); warm-start with the previous sample's pose.
            tol: Stop when the largest leg-length residual is below this, m.
            max_iter: Iterations before giving up.

        Raises:
            InvalidParameter: ``l`` is not 6 finite numbers within the stroke.
            SingularPose: An iterate reaches a singular pose.
            ConvergenceError: No convergence within ``max_iter`` iterations.
        """
        l = np.asarray(l, float)
        if l.shape != (6,) or not np.all(np.isfinite(l)):
            raise InvalidParameter("l", l, "must be 6 finite piston displacements in m")
        self.check_stroke(l)
        h = np.zeros(6) if h0 is None else self._pose(h0).copy()
        target = l + self.retracted_length
        res = np.inf
        for it in range(1, max_iter + 1):
            kin = self._kinematics(h, True)     # one pass: leg lengths and their Jacobian
            legs = self._legs_of(kin)
            err = legs.length - target
            res = float(np.max(np.abs(err)))
            if res < tol:
                return h
            J = self._leg_jacobian_of(kin, legs)
            step = np.linalg.lstsq(J, err, rcond=None)[0]
            h = h - step
            if not np.all(np.isfinite(h)) or np.max(np.abs(h[3:])) > 1.2:
                raise ConvergenceError("Stewart forward kinematics", res, it,
                                       "the legs admit no nearby pose; check l and h0")
            if it % 5 == 0:
                self.check_singular(h)
        err = self.legs(h).length - target
        res = float(np.max(np.abs(err)))
        if res < max(tol, 1e-10):
            return h
        raise ConvergenceError("Stewart forward kinematics", res, max_iter,
                               "start closer (h0 = previous pose) or raise max_iter")

    # ------------------------------------------------------------------ statics
    def wrench_from_leg_forces(self, h: np.ndarray, leg_force: np.ndarray,
                               frame: str | None = None) -> np.ndarray:
        """Wrench ``[f; m]`` (N, N m; world axes, moment about the frame origin) that leg forces
        balance, eq. (8): ``w = J_c^T f_leg``; ``leg_force`` positive pulls a leg out."""
        return self.twist_jacobian(h, frame).T @ np.asarray(leg_force, float)

    def leg_forces_from_wrench(self, h: np.ndarray, wrench: np.ndarray,
                               frame: str | None = None, *, check: bool = True) -> np.ndarray:
        """Leg forces (N, positive pulling out) that an applied wrench puts on the legs.

        Solves ``J_c^T f_leg = w`` (the platform is statically determinate).

        Raises:
            SingularPose: The pose is singular.
        """
        w = np.asarray(wrench, float)
        if w.shape != (6,) or not np.isfinite(w).all():
            raise InvalidParameter("wrench", np.round(w, 6).tolist() if w.size <= 6 else w.shape,
                                   "must be 6 finite numbers [fx, fy, fz, mx, my, mz] (N, N m)")
        if check:
            self.check_singular(h)
        return np.linalg.solve(self.twist_jacobian(h, frame).T, w)
