"""Robot models: shipped descriptions, your own, any URDF on disk, or a ``pin.Model`` you have.

``load_robot("panda")`` gives a :class:`Robot` (model, frames, tool frame, friction, batched
:attr:`Robot.dynamics`); a shipped URDF's path uses its description; :meth:`Robot.from_model`
wraps a model built elsewhere. docs/robots.md.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import tomllib
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from forceobs.errors import (
    DescriptionError,
    ForceobsError,
    ForceobsWarning,
    FrameNotFound,
    InvalidParameter,
    RobotModelError,
    UnknownRobot,
)
from forceobs.model.description import (
    LinkInertia,
    RobotDescription,
    close_names,
    rigid_body_inertia,
    sym,
    transform_parameters,
)
from forceobs.model.sources import (
    check_inertials,
    erd_package_dirs,
    erd_share_dir,
    link_inertias,
    missing_meshes,
    resolve_mesh_path,
    shipped_robots_dir,
    urdf_package_dirs,
    urdf_without_missing_meshes,
)

if TYPE_CHECKING:
    from forceobs.friction.law import FrictionModel
    from forceobs.model.dynamics import Dynamics

#: The joints a URDF gives Pinocchio (revolute, continuous, prismatic about an axis; floating;
#: planar): what ``load_robot`` builds and every part of forceobs handles. ``from_model`` takes
#: the same kinds.
URDF_JOINTS = frozenset(
    [f"JointModel{k}{a}" for k in ("R", "RUB", "P") for a in "XYZ"]
    + ["JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned",
       "JointModelPrismaticUnaligned", "JointModelFreeFlyer", "JointModelPlanar"])


def _is_description(path: Path) -> bool:
    """A TOML file with a top-level ``urdf`` key (a robot description, not a column map)."""
    try:
        return "urdf" in tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError):
        return True          # let the loader name the broken file


def _shipped_descriptions() -> dict[str, RobotDescription]:
    """Every description file under the shipped robots folder, by robot name.

    A description is a TOML file with a top-level ``urdf`` key; other TOML files there (column
    maps such as ``robots/ur10e/ur10e_csv.toml``) are not robots.
    """
    out: dict[str, RobotDescription] = {}
    root = shipped_robots_dir()
    for path in sorted(root.rglob("*.toml")):
        if not _is_description(path):
            continue
        desc = RobotDescription.load(path)
        if desc.name in out:
            raise DescriptionError(path, "name", desc.name, f"also used by {out[desc.name].path}")
        out[desc.name] = desc
    return out


#: The robots known by name: their description files in ``robots/`` (name -> description).
ROBOTS: dict[str, RobotDescription] = _shipped_descriptions()


def available_robots() -> list[str]:
    """Names :func:`load_robot` accepts besides description and URDF paths."""
    return sorted(ROBOTS)


class Robot:
    """A Pinocchio model with its frames, default tool frame, friction and dynamics.

    Attributes:
        name: Robot name (the description's, or the URDF's file stem).
        model: The Pinocchio model (locked joints removed, the description's inertias,
            payload and armature applied).
        data: A Pinocchio data for single-sample calls.
        urdf_path: The URDF the model came from (``None`` for :meth:`from_model`).
        package_dirs: Folders used to resolve ``package://`` URIs.
        tool_frame: Default contact frame name.
        friction: Default joint friction (the robot's preset) or ``None``.
        locked: Names of the joints removed from the model; ``locked_values`` their values.
        description: The description it was built from (``None`` for a bare URDF).
    """

    def __init__(self, model: pin.Model, *, name: str, urdf_path: Path | None,
                 package_dirs: list[Path], tool_frame: str | None,
                 friction: FrictionModel | None = None,
                 locked: tuple[str, ...] | Mapping[str, float | None] = (),
                 description: RobotDescription | None = None,
                 collision: pin.GeometryModel | None = None,
                 visual: pin.GeometryModel | None = None) -> None:
        self.model = model
        self.data = model.createData()
        self.name = name
        self.urdf_path = None if urdf_path is None else Path(urdf_path)
        # geometry given with the model (from_model); None: read from the URDF when asked
        self._given: dict[pin.GeometryType, pin.GeometryModel | None] = {
            pin.GeometryType.COLLISION: collision, pin.GeometryType.VISUAL: visual}
        self.package_dirs = list(package_dirs)
        values: dict[str, float | None] = (dict(locked) if isinstance(locked, Mapping)
                                           else {n: None for n in locked})
        self.locked = tuple(values)
        self.locked_values: dict[str, float | None] = values
        self.description = description
        self.tool_frame = tool_frame
        self.friction = friction
        self._dynamics: Dynamics | None = None

    @classmethod
    def from_model(cls, model: pin.Model, collision_model: pin.GeometryModel | None = None,
                   visual_model: pin.GeometryModel | None = None, *, name: str | None = None,
                   tool_frame: str | None = None,
                   frames: Mapping[str, tuple[str, pin.SE3]] | None = None,
                   friction: str | Path | dict | FrictionModel | None = None,
                   package_dirs: Sequence[str | Path] = ()) -> Robot:
        """A Robot from a Pinocchio model you already have, with its geometry if you have it.

        E.g. ``Robot.from_model(r.model, r.collision_model, r.visual_model)`` (example-robot-data).
        Model and geometry are copied and checked as :func:`load_robot` checks a URDF (rigid
        bodies, rotor inertias >= 0, only :data:`URDF_JOINTS`).

        Args:
            model: The Pinocchio model (fixed joints already merged).
            collision_model, visual_model: Geometry (contact localization, the view), or None.
            name: Robot name (default: ``model.name``, else ``"robot"``).
            tool_frame: Default contact frame (default: the deepest frame of the last joint).
            frames: Extra frames ``{name: (parent frame, placement in it)}`` (SE3 or 4x4, m).
            friction: A ``FrictionModel``, a preset name, a JSON path, a dictionary, or None.
            package_dirs: Folders meshes are resolved from, kept for the view.

        Raises:
            RobotModelError: A body, rotor inertia or joint forceobs cannot take (named), or
                geometry on joints or frames the model does not have.
            FrameNotFound: ``tool_frame`` or a parent in ``frames`` is not a frame of the model.
        """
        if not isinstance(model, pin.Model):
            raise InvalidParameter("model", type(model).__name__, "needs a pinocchio.Model "
                                   "(example-robot-data's loaders: pass their .model, "
                                   ".collision_model and .visual_model)")
        label = name or str(model.name) or "robot"
        model = model.copy()
        check_model(model, label)
        for fname, (parent, placement) in (frames or {}).items():
            if model.existFrame(fname):
                raise InvalidParameter("frames", fname, "the model already has a frame of "
                                       "this name")
            if not model.existFrame(parent):
                raise FrameNotFound(parent, [f.name for f in model.frames], label)
            pid = model.getFrameId(parent)
            X = placement if isinstance(placement, pin.SE3) else pin.SE3(
                np.asarray(placement, float))
            if not np.isfinite(X.homogeneous).all():
                raise InvalidParameter("frames", fname, "needs a finite placement")
            pf = model.frames[pid]
            model.addFrame(pin.Frame(fname, pf.parentJoint, pid, pf.placement * X,
                                     pin.FrameType.OP_FRAME))
        geoms = {}
        for key, geom in (("collision_model", collision_model), ("visual_model", visual_model)):
            if geom is not None:
                geoms[key] = geom.copy()
                check_geometry(geoms[key], model, label, key)
        tool = tool_frame or _guess_tool_frame(model)
        robot = cls(model, name=label, urdf_path=None,
                    package_dirs=[Path(p).expanduser() for p in package_dirs], tool_frame=tool,
                    collision=geoms.get("collision_model"), visual=geoms.get("visual_model"))
        if tool is not None:
            robot.frame_id(tool)          # raises FrameNotFound with close names
        if friction is not None:
            from forceobs.friction.presets import load_friction

            robot.friction = load_friction(friction, robot)
        return robot

    def __repr__(self) -> str:
        src = (self.description.path if self.description is not None
               and self.description.path is not None
               else self.urdf_path if self.urdf_path is not None else "pin.Model")
        return (f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, tool_frame={self.tool_frame!r}"
                f", from={str(src)!r})")

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of velocity coordinates (joints' degrees of freedom)."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints in velocity order (one name per joint, not per DoF)."""
        return list(self.model.names)[1:]

    @property
    def dof_names(self) -> list[str]:
        """One name per velocity coordinate (the joint's name; multi-DoF joints get ``_k``)."""
        names: list[str] = []
        for jid in range(1, self.model.njoints):
            nv = self.model.joints[jid].nv
            jn = self.model.names[jid]
            names += [jn] if nv == 1 else [f"{jn}_{k}" for k in range(nv)]
        return names

    @property
    def frame_names(self) -> list[str]:
        """Every frame of the model."""
        return [f.name for f in self.model.frames]

    @property
    def dynamics(self) -> Dynamics:
        """Batched and single-sample dynamics and kinematics (:class:`forceobs.Dynamics`)."""
        if self._dynamics is None:
            from forceobs.model.dynamics import Dynamics

            self._dynamics = Dynamics(self)
        return self._dynamics

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint position limits in rad (or m), shape (nq,)."""
        return np.asarray(self.model.lowerPositionLimit, dtype=float).copy()

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint position limits, shape (nq,)."""
        return np.asarray(self.model.upperPositionLimit, dtype=float).copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """Joint velocity limits in rad/s, shape (nv,)."""
        return np.asarray(self.model.velocityLimit, dtype=float).copy()

    def neutral(self) -> np.ndarray:
        """The neutral configuration, shape (nq,)."""
        return np.asarray(pin.neutral(self.model), dtype=float)

    def configuration(self, values: Sequence[float] | Mapping[str, float],
                      base: np.ndarray | None = None) -> np.ndarray:
        """Configuration ``q`` (nq,) from one value per joint (rad or m, velocity order) or a
        ``{joint: value}`` table on top of ``base`` (default neutral); a continuous joint's angle
        becomes its ``(cos, sin)`` pair.

        Raises:
            InvalidParameter: Wrong count, an unknown joint (close names listed), a joint with
                more than one DoF.
        """
        q = self.neutral() if base is None else np.array(base, float)
        if isinstance(values, Mapping):
            table = dict(values)
        else:
            vals = np.asarray(values, float).ravel()
            singles = [jid for jid in range(1, self.model.njoints)
                       if self.model.joints[jid].nv == 1]
            if vals.shape != (len(singles),):
                raise InvalidParameter("posture", vals.tolist(), f"needs one value per joint "
                                       f"({', '.join(self.model.names[j] for j in singles)})")
            table = {self.model.names[j]: float(v) for j, v in zip(singles, vals, strict=True)}
        for name, val in table.items():
            if not self.model.existJointName(name):
                close = close_names(name, self.joint_names)
                raise InvalidParameter("posture", f"{name}={val}", "no such joint" + (
                    f"; did you mean {', '.join(close)}?" if close
                    else f"; joints: {', '.join(self.joint_names)}"))
            j = self.model.joints[self.model.getJointId(name)]
            if j.nq == 1:
                q[j.idx_q] = val
            elif j.nq == 2 and j.nv == 1:
                q[j.idx_q:j.idx_q + 2] = np.cos(val), np.sin(val)
            else:
                raise InvalidParameter("posture", name, "only 1-DoF joints take a value")
        return q

    def frame_id(self, frame: str | int | None = None) -> int:
        """Index of a frame by name (default: the tool frame).

        Raises:
            FrameNotFound: The model has no such frame; the message lists the closest names.
        """
        if frame is None:
            frame = self.tool_frame
        if frame is None:
            raise FrameNotFound("<tool frame>", self.frame_names, self.name)
        if isinstance(frame, (int, np.integer)):
            if not 0 <= int(frame) < self.model.nframes:
                raise FrameNotFound(str(frame), self.frame_names, self.name)
            return int(frame)
        matches = [i for i, f in enumerate(self.model.frames) if f.name == frame]
        if not matches:
            raise FrameNotFound(frame, self.frame_names, self.name)
        bodies = [i for i in matches if self.model.frames[i].type == pin.FrameType.BODY]
        return (bodies or matches)[0]

    def visual_model(self) -> pin.GeometryModel:
        """The URDF's visual geometry (meshes resolved through :attr:`package_dirs`), or a copy
        of the one given to :meth:`from_model` (empty if none was).

        Visuals whose mesh file cannot be found are left out (``load_robot`` warned about them);
        the view draws the rest.
        """
        return self._geometry(pin.GeometryType.VISUAL)

    def collision_model(self) -> pin.GeometryModel:
        """The URDF's collision geometry (coal primitives and meshes), on this model's joints,
        or a copy of the one given to :meth:`from_model` (empty if none was).

        Collision meshes whose file cannot be found are left out, as for the visuals.
        """
        return self._geometry(pin.GeometryType.COLLISION)

    def _geometry(self, kind: pin.GeometryType) -> pin.GeometryModel:
        given = self._given[kind]
        if given is not None:
            return given.copy()
        if self.urdf_path is None:
            return pin.GeometryModel()
        full = pin.buildModelFromUrdf(str(self.urdf_path))
        xml = urdf_without_missing_meshes(self.urdf_path, self.package_dirs)
        geom = pin.buildGeomFromUrdfString(full, xml, kind,
                                           package_dirs=[str(p) for p in self.package_dirs])
        if self.locked:
            ids = [full.getJointId(n) for n in self.locked]
            _, geom = pin.buildReducedModel(full, geom, ids, _lock_configuration(
                full, self.locked_values))
        return geom

    def fingerprint(self) -> str:
        """Short hash of what the dynamics depend on (joint placements and types, inertias,
        frame placements, armature, limits, friction), e.g. to key caches: editing a URDF or
        a description changes it."""
        import hashlib
        import json

        m = self.model
        parts = [list(m.names), [m.joints[j].shortname() for j in range(1, m.njoints)],
                 [m.jointPlacements[j].homogeneous.round(15).tolist() for j in range(m.njoints)],
                 [m.inertias[j].toDynamicParameters().round(15).tolist()
                  for j in range(m.njoints)],
                 [[f.name, f.parentJoint, f.placement.homogeneous.round(15).tolist()]
                  for f in m.frames],              # the tool and payload frames' offsets
                 np.asarray(m.armature).round(15).tolist(), self.lower_limits.tolist(),
                 self.upper_limits.tolist(), self.tool_frame,
                 None if self.friction is None else self.friction.to_dict()]
        text = json.dumps(parts, default=str, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def copy(self) -> Robot:
        """An independent copy (its own model and data), e.g. to perturb parameters."""
        return Robot(self.model.copy(), name=self.name, urdf_path=self.urdf_path,
                     package_dirs=self.package_dirs, tool_frame=self.tool_frame,
                     friction=self.friction, locked=dict(self.locked_values),
                     description=self.description,
                     collision=self._given[pin.GeometryType.COLLISION],
                     visual=self._given[pin.GeometryType.VISUAL])


# ------------------------------------------------------------------ checking a model
def check_model(model: pin.Model, name: str) -> None:
    """Refuse a model the rest of forceobs cannot take, as :func:`load_robot` refuses a URDF.

    Per joint: its kind one of :data:`URDF_JOINTS`. Per body moved by a joint: the mass finite
    and >= 0, the centre of mass finite, the inertia about it finite and a rigid body's
    (:func:`~forceobs.model.description.rigid_body_inertia`). Rotor inertias finite, >= 0.

    Raises:
        RobotModelError: Names the joint and what is wrong with it or its body.
    """
    src = Path(f"<pin.Model {name}>")
    for jid in range(1, model.njoints):
        jn = model.names[jid]
        kind = model.joints[jid].shortname()
        if kind not in URDF_JOINTS:
            raise RobotModelError(src, f"joint {jn!r} is a {kind}; forceobs takes the joints a "
                                       "URDF gives (revolute, continuous, prismatic, floating, "
                                       "planar): lock it (pin.buildReducedModel) or model it "
                                       "as a series of those")
        body = model.inertias[jid]
        mass, com, ic = float(body.mass), np.asarray(body.lever, float), np.asarray(
            body.inertia, float)
        where = f"the body moved by joint {jn!r}"
        if not (np.isfinite(mass) and mass >= 0):
            raise RobotModelError(src, f"{where} has mass {mass!r}; a mass is a finite number "
                                       ">= 0 kg")
        if not np.isfinite(com).all():
            raise RobotModelError(src, f"{where} has its centre of mass at {com.tolist()}; "
                                       "give finite coordinates in m")
        if not np.isfinite(ic).all() or not rigid_body_inertia(ic):
            lam = np.linalg.eigvalsh(ic) if np.isfinite(ic).all() else ic.diagonal()
            raise RobotModelError(src, f"{where} has an inertia no rigid body has (principal "
                                       f"moments {', '.join(f'{x:.4g}' for x in lam)} kg m^2: "
                                       "each must be >= 0 and at most the sum of the other "
                                       "two)")
    arm = np.asarray(model.armature, float)
    bad = np.flatnonzero(~(np.isfinite(arm) & (arm >= 0)))
    if bad.size:
        raise RobotModelError(src, f"rotor inertia (armature) {arm[bad[0]]!r} at DoF "
                                   f"{int(bad[0])}; a rotor inertia is finite and >= 0 kg m^2")


def check_geometry(geom: pin.GeometryModel, model: pin.Model, name: str, what: str) -> None:
    """Every geometry object attached to a joint of ``model`` (Pinocchio places geometry by its
    parent joint).

    Raises:
        RobotModelError: Names the object and its joint index.
    """
    src = Path(f"<pin.Model {name}>")
    for obj in geom.geometryObjects:
        j = int(obj.parentJoint)
        if not 0 <= j < model.njoints:
            raise RobotModelError(src, f"{what}: {obj.name!r} hangs on joint {j}, the model has "
                                       f"{model.njoints} (with the universe); build the "
                                       "geometry on this model")


# ------------------------------------------------------------------ building a robot
@contextlib.contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Collect what C++ code (urdfdom) writes to file descriptor 2 inside the block.

    The text is appended to the yielded list when the block ends, so that a parse error becomes
    one line of forceobs instead of urdfdom's multi-line print followed by ours.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        out: list[str] = []
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode(errors="replace"))


def _urdfdom_reason(text: str) -> str:
    """The first ``Error:`` line of urdfdom's output, without its source location."""
    for line in text.splitlines():
        if line.strip().startswith("Error:"):
            return line.split("Error:", 1)[1].strip()
    return ""


def _lock_configuration(model: pin.Model, values: Mapping[str, float | None]) -> np.ndarray:
    """Neutral configuration with the locked joints at their values."""
    q = pin.neutral(model)
    for name, val in values.items():
        if val is None:
            continue
        j = model.joints[model.getJointId(name)]
        if j.nq == 1:
            q[j.idx_q] = val
        elif j.nq == 2:                       # continuous joint: (cos, sin)
            q[j.idx_q:j.idx_q + 2] = np.cos(val), np.sin(val)
    return q


def _joint_error(desc: RobotDescription | None, key: str, name: str, value: object,
                 names: Sequence[str], what: str) -> ForceobsError:
    close = close_names(name, names)
    hint = f"no joint {name!r} in the URDF" + (
        f"; did you mean {', '.join(repr(c) for c in close)}?" if close
        else f"; its joints: {', '.join(names)}")
    if desc is not None and desc.path is not None:
        return DescriptionError(desc.path, f"{key}.{name}", value, hint)
    return InvalidParameter(key, f"{name}={value}", hint + f" ({what})")


def _build_model(urdf: Path, desc: RobotDescription | None, locked: Mapping[str, float | None]
                 ) -> pin.Model:
    # urdfdom drops a bad <inertial> with only a printed line; identified links replace theirs
    check_inertials(urdf, () if desc is None else tuple(desc.links))
    with _stderr_captured() as said:
        try:
            model = pin.buildModelFromUrdf(str(urdf))
            exc = None
        except (RuntimeError, ValueError) as err:
            model, exc = None, err
    if exc is not None:
        reason = _urdfdom_reason(said[0]) if said else ""
        raise RobotModelError(urdf, f"Pinocchio cannot parse it ({reason or exc}); fix the "
                                    "file") from None
    reason = _urdfdom_reason(said[0]) if said else ""
    if reason:                                    # loaded, but urdfdom dropped something
        raise RobotModelError(urdf, f"urdfdom skipped part of it ({reason}); fix the file")
    if said and said[0].strip():                  # warnings of a file that loaded: keep them
        sys.stderr.write(said[0])
    if not locked:
        return model
    names = list(model.names)[1:]
    for n, val in locked.items():
        if not model.existJointName(n):
            raise _joint_error(desc if desc is not None and n in desc.locked else None,
                               "locked", n, val, names, "joints to lock")
        j = model.joints[model.getJointId(n)]
        if val is not None and j.nq == 1:
            lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
            if not lo - 1e-9 <= val <= hi + 1e-9:
                hint = f"outside the joint's limits [{lo:g}, {hi:g}]"
                if desc is not None and desc.path is not None and n in desc.locked:
                    raise DescriptionError(desc.path, f"locked.{n}", val, hint)
                raise InvalidParameter("locked", f"{n}={val}", hint)
    ids = [model.getJointId(n) for n in locked]
    return pin.buildReducedModel(model, ids, _lock_configuration(model, locked))


def _body_frame(model: pin.Model, name: str) -> pin.Frame | None:
    for f in model.frames:
        if f.name == name and f.type == pin.FrameType.BODY:
            return f
    return None


def _apply_inertias(model: pin.Model, urdf: Path, desc: RobotDescription) -> None:
    """Replace the URDF's inertial parameters of the description's links (and add its payload).

    A link's inertia sits in the body of the joint that moves it (fixed links merged): the body
    gets ``- X old + X new`` with ``X`` the link's placement in that joint's frame.
    """
    if desc.links:
        urdf_links = link_inertias(urdf)
        for name, new in desc.links.items():
            frame = _body_frame(model, name)
            if frame is None:
                close = close_names(name, list(urdf_links))
                raise DescriptionError(desc.path, f"inertia.links.{name}", None,
                                       f"no link {name!r} in the URDF" + (
                                           f"; did you mean {', '.join(map(repr, close))}?"
                                           if close else ""))
            jid = frame.parentJoint
            if jid == 0:
                raise DescriptionError(desc.path, f"inertia.links.{name}", None,
                                       "this link is fixed to the base: no joint moves it, its "
                                       "inertia has no effect; leave it out")
            X = frame.placement
            delta = new.dynamic_parameters() - urdf_links[name].dynamic_parameters()
            p = model.inertias[jid].toDynamicParameters() + transform_parameters(
                delta, X.rotation, X.translation)
            if not abs(p[0]) > 1e-12:      # identified sets may be unphysical, not massless
                raise DescriptionError(desc.path, f"inertia.links.{name}.mass", new.mass,
                                       f"leaves the body moved by {model.names[jid]!r} without "
                                       "mass; Pinocchio needs a non-zero body mass")
            model.inertias[jid] = pin.Inertia.FromDynamicParameters(p)
    if desc.payload is not None:
        pl = desc.payload
        matches = [f for f in model.frames if f.name == pl.frame]
        if not matches:
            close = close_names(pl.frame, [f.name for f in model.frames])
            raise DescriptionError(desc.path, "payload.frame", pl.frame, "no such frame" + (
                f"; did you mean {', '.join(map(repr, close))}?" if close else ""))
        f = matches[0]
        if f.parentJoint == 0:
            raise DescriptionError(desc.path, "payload.frame", pl.frame,
                                   "is fixed to the base; put the payload on a moving link")
        inertia = pin.Inertia(pl.mass, np.asarray(pl.com, float), sym(pl.inertia))
        model.inertias[f.parentJoint] = model.inertias[f.parentJoint] + f.placement.act(inertia)


def _apply_armature(model: pin.Model, desc: RobotDescription | None,
                    armature: Mapping[str, float], from_description: bool) -> None:
    names = list(model.names)[1:]
    arm = np.array(model.armature, dtype=float)
    for n, val in armature.items():
        if not model.existJointName(n):
            raise _joint_error(desc if from_description else None, "armature", n, val, names,
                               "rotor inertias")
        if not (np.isfinite(val) and val >= 0):
            raise InvalidParameter("armature", f"{n}={val}", "a rotor inertia is >= 0 kg m^2")
        j = model.joints[model.getJointId(n)]
        arm[j.idx_v:j.idx_v + j.nv] = val
    model.armature = arm


def _guess_tool_frame(model: pin.Model) -> str | None:
    """Last frame of the kinematic chain: the deepest body frame of the last joint."""
    last_joint = model.njoints - 1
    best = None
    for f in model.frames:
        kinds = (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT)
        if f.parentJoint == last_joint and f.type in kinds:
            best = f.name
    return best


def shipped_description_for(urdf: Path) -> RobotDescription | None:
    """The shipped description whose URDF is this very file, if any.

    ``robots/ulna7/ulna7.urdf`` is ``ulna7``, example-robot-data's ``panda.urdf`` is ``panda``.
    Only the shipped descriptions count: other TOML files in the URDF's folder (a user's, or one
    a command wrote there) never change what a URDF path means; name them with ``--robot``.
    """
    urdf = urdf.resolve()
    dirs: list[Path] | None = None
    for desc in ROBOTS.values():
        if not desc.urdf.startswith("package://"):
            if Path(desc.urdf).resolve() == urdf:
                return desc
            continue
        if dirs is None:
            dirs = erd_package_dirs()
        found = resolve_mesh_path(desc.urdf, urdf, dirs)
        if found is not None and found.resolve() == urdf:
            return desc
    return None


def _resolve_urdf(desc: RobotDescription, dirs: list[Path]) -> Path:
    if not desc.urdf.startswith("package://"):
        urdf = Path(desc.urdf)
        if not urdf.is_file():
            if desc.path is not None:
                raise DescriptionError(desc.path, "urdf", desc.urdf, "no such file")
            raise RobotModelError(urdf, "no such file; give an existing URDF path or a robot "
                                        f"name ({', '.join(available_robots())})")
        return urdf
    found = resolve_mesh_path(desc.urdf, Path(desc.path or "."), dirs)
    if found is not None:
        return found
    if erd_share_dir() is None and desc.path is not None and \
            desc.path.is_relative_to(shipped_robots_dir()):
        raise UnknownRobot(desc.name, [n for n, d in ROBOTS.items()
                                       if not d.urdf.startswith("package://")])
    raise DescriptionError(desc.path or "<description>", "urdf", desc.urdf,
                           "not found in the package folders; add the folder holding the "
                           "package to package_dirs (CLI: --package-dir DIR)")


def _as_lock_table(locked: Sequence[str] | Mapping[str, float] | None
                   ) -> dict[str, float | None] | None:
    if locked is None:
        return None
    if isinstance(locked, Mapping):
        return {str(k): float(v) for k, v in locked.items()}
    return {str(n): None for n in locked}


def load_robot(name_or_path: str | Path | RobotDescription, *,
               package_dirs: Sequence[str | Path] | None = None,
               tool_frame: str | None = None,
               locked: Sequence[str] | Mapping[str, float] | None = None,
               armature: Mapping[str, float] | Sequence[float] | None = None,
               extra_locked: Mapping[str, float] | None = None,
               description: bool = True) -> Robot:
    """Load a robot by name, description file (``.toml``) or URDF path (docs/robots.md).

    Args:
        name_or_path: A name from :func:`available_robots`, a description file, a URDF path, or a
            :class:`~forceobs.model.description.RobotDescription`.
        package_dirs: Extra folders to resolve ``package://`` URIs.
        locked: Joints to remove instead of the description's: names (at neutral) or
            ``{name: value}``; ``extra_locked``: in addition to them.
        armature: Rotor inertias in kg m^2 on top of the description's: ``{joint: value}`` or one
            value per DoF.
        description: For a shipped URDF path, use its shipped description (``False``: bare URDF).

    Returns:
        The :class:`Robot`; missing meshes give one :class:`~forceobs.errors.ForceobsWarning`.

    Raises:
        UnknownRobot: ``name_or_path`` is neither a known name nor an existing file.
        RobotModelError: The URDF is broken or missing.
        DescriptionError: The description file has a bad key or value (named in the message).
        FrameNotFound: ``tool_frame`` is not a frame of the model.
    """
    extra = [Path(p).expanduser() for p in (package_dirs or [])]
    for d in extra:
        if not d.is_dir():
            raise InvalidParameter("package_dirs", str(d), "not a folder; give the folder that "
                                   "holds the package (the parent of <package>/meshes)")
    desc: RobotDescription | None
    if isinstance(name_or_path, RobotDescription):
        desc = name_or_path
    else:
        key = str(name_or_path)
        path = Path(key).expanduser()
        if path.suffix.lower() == ".toml":
            desc = RobotDescription.load(path)
        elif key in ROBOTS or key.lower() in ROBOTS:
            desc = ROBOTS[key] if key in ROBOTS else ROBOTS[key.lower()]
        else:
            if not (path.suffix.lower() in (".urdf", ".xml") or path.exists()):
                raise UnknownRobot(key, ROBOTS)
            if not path.is_file():
                raise RobotModelError(path, "no such file; give an existing URDF path or a robot "
                                            f"name ({', '.join(available_robots())})")
            desc = shipped_description_for(path) if description else None
            if desc is None:
                desc = RobotDescription(name=re.sub(r"\W+", "_", path.stem),
                                        urdf=str(path.resolve()))
                bare = True
            else:
                bare = False
            return _build(desc, extra, tool_frame, locked, armature, extra_locked, bare=bare)
    return _build(desc, extra, tool_frame, locked, armature, extra_locked, bare=False)


def _build(desc: RobotDescription, extra: list[Path], tool_frame: str | None,
           locked: Sequence[str] | Mapping[str, float] | None,
           armature: Mapping[str, float] | Sequence[float] | None,
           extra_locked: Mapping[str, float] | None, *, bare: bool) -> Robot:
    from forceobs.friction.presets import load_friction

    dirs0 = list(desc.package_dirs) + extra + erd_package_dirs()
    urdf = _resolve_urdf(desc, dirs0 + [shipped_robots_dir()])
    dirs = urdf_package_dirs(urdf, list(desc.package_dirs) + extra)
    missing = missing_meshes(urdf, dirs)
    if missing and desc.missing_meshes == "warn":
        warnings.warn(
            f"{urdf.name}: {len(missing)} mesh file(s) not found (first: {missing[0]}); the "
            "dynamics do not need them, the view draws the rest. Pass the folder holding the "
            "package with --package-dir DIR (package_dirs=)", ForceobsWarning, stacklevel=3)
    lock = _as_lock_table(locked)
    if lock is None:
        lock = dict(desc.locked)
    lock.update({str(k): float(v) for k, v in (extra_locked or {}).items()})
    model = _build_model(urdf, desc, lock)
    _apply_inertias(model, urdf, desc)
    # a joint locked here has no rotor inertia left to set
    _apply_armature(model, desc, {k: v for k, v in desc.armature.items() if k not in lock}, True)
    if armature is not None:
        if isinstance(armature, Mapping):
            table = {str(k): float(v) for k, v in armature.items()}
        else:
            vals = np.asarray(armature, float).ravel()
            if vals.shape != (model.nv,):
                raise InvalidParameter("armature", list(vals), f"needs one value per DoF "
                                       f"({model.nv}) or joint=value pairs")
            table = {}
            for jid in range(1, model.njoints):
                j = model.joints[jid]
                if j.nv == 1:
                    table[model.names[jid]] = float(vals[j.idx_v])
        _apply_armature(model, desc, table, False)
    tool = tool_frame or desc.tool_frame
    if tool is None:
        tool = _guess_tool_frame(model)
    robot = Robot(model, name=desc.name, urdf_path=urdf, package_dirs=dirs, tool_frame=tool,
                  locked=lock, description=None if bare else desc)
    if tool is not None:
        try:
            robot.frame_id(tool)  # raises FrameNotFound with close names
        except FrameNotFound as exc:
            if tool_frame is None and desc.path is not None:
                raise DescriptionError(desc.path, "tool_frame", tool, str(exc)) from None
            raise
    if desc.friction is not None:
        try:
            robot.friction = load_friction(desc.friction, robot, check_robot=False)
        except ForceobsError as exc:
            if desc.path is None:
                raise
            raise DescriptionError(desc.path, "friction", desc.friction, str(exc)) from None
    return robot


def description_from_parameters(robot: Robot, parameters: np.ndarray, *,
                                friction: str | Path | None = None, name: str | None = None,
                                source: str = "") -> RobotDescription:
    """A description of ``robot`` whose model has these inertial parameters.

    Args:
        parameters: 10 per body (Pinocchio order, about each joint frame's origin), then one
            armature per DoF (:func:`forceobs.identification.regressor.inertial_parameters`).
        friction: The friction to pair them with (a preset or a JSON path), or ``None``.
        name: Default ``robot.name`` + ``-identified``; ``source``: free text saved in the file.

    Each body's change goes to its joint's own link (URDF value plus the whole body's change), so
    loading rebuilds exactly these bodies; a payload of ``robot``'s description is folded in.
    """
    model = robot.model
    nb = 10 * (model.njoints - 1)
    p = np.asarray(parameters, float)
    if p.shape != (nb + model.nv,):
        raise InvalidParameter("parameters", p.shape, f"needs {nb + model.nv} values (10 per "
                               "body, then one armature per DoF)")
    if robot.urdf_path is None:
        raise InvalidParameter("robot", robot.name, "a description names a URDF; this robot "
                               "came from a pin.Model (Robot.from_model) and has none")
    bare = _build_model(robot.urdf_path, None, dict(robot.locked_values))
    urdf_links = link_inertias(robot.urdf_path)
    old = robot.description
    links: dict[str, LinkInertia] = {}
    for jid in range(1, model.njoints):
        frame = next((f for f in model.frames
                      if f.parentJoint == jid and f.type == pin.FrameType.BODY), None)
        if frame is None:
            raise RobotModelError(robot.urdf_path, f"joint {model.names[jid]!r} moves no link")
        delta = p[10 * (jid - 1):10 * jid] - bare.inertias[jid].toDynamicParameters()
        X = frame.placement
        back = transform_parameters(delta, X.rotation.T, -X.rotation.T @ X.translation)
        links[frame.name] = LinkInertia.from_dynamic_parameters(
            urdf_links[frame.name].dynamic_parameters() + back)
    armature = {}
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        if j.nv == 1:
            armature[model.names[jid]] = float(p[nb + j.idx_v])
    locked = {n: (0.0 if v is None else float(v)) for n, v in robot.locked_values.items()}
    return RobotDescription(
        name=name or f"{robot.name}-identified",
        urdf=old.urdf if old is not None and old.urdf.startswith("package://")
        else str(robot.urdf_path), path=None,
        tool_frame=robot.tool_frame, friction=None if friction is None else str(friction),
        package_dirs=list(old.package_dirs) if old is not None else [],
        locked=locked, armature=armature, links=links, payload=None,
        missing_meshes=old.missing_meshes if old is not None else "warn", source=source)
