"""Robot models: URDFs shipped here, in example-robot-data, or anywhere on disk.

``load_robot("panda")`` gives a :class:`Robot`: the Pinocchio model with its frames, the default
tool frame, the default friction and the batched dynamics (:attr:`Robot.dynamics`).
"""

from __future__ import annotations

import functools
import importlib.metadata
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .errors import FrameNotFound, RobotModelError, UnknownRobot

if TYPE_CHECKING:
    from .dynamics import Dynamics
    from .friction import FrictionModel


@dataclass(frozen=True)
class RobotSpec:
    """Where a named robot's URDF is and how to use it.

    Attributes:
        urdf: Path relative to the robots folder of its source.
        source: ``"shipped"`` (this project's ``robots/``) or ``"erd"`` (example-robot-data).
        tool_frame: Default contact / end-effector frame.
        locked: Joints held at their neutral value (grippers), removed from the model.
        friction: Name of the default friction preset, or ``None`` for no friction.
        armature: Reflected rotor inertia per joint in kg m^2 (Pinocchio ``model.armature``),
            or ``None`` to keep the URDF's (none). URDF has no field for it.
    """

    urdf: str
    source: str
    tool_frame: str
    locked: tuple[str, ...] = ()
    friction: str | None = None
    armature: tuple[float, ...] | None = None


#: Reflected rotor inertia of the ulna7's harmonic drives in kg m^2 (robots/ulna7/README.md).
ULNA7_ARMATURE = (0.4, 0.4, 0.25, 0.25, 0.1, 0.05, 0.05)

ROBOTS: dict[str, RobotSpec] = {
    # harmonic-drive arm: reflected rotor inertia (see robots/ulna7/README.md)
    "ulna7": RobotSpec("ulna7/ulna7.urdf", "shipped", "tool", friction="ulna7",
                       armature=ULNA7_ARMATURE),
    "panda": RobotSpec("panda_description/urdf/panda.urdf", "erd", "panda_hand_tcp",
                       ("panda_finger_joint1", "panda_finger_joint2"), friction="panda"),
    "ur5": RobotSpec("ur_description/urdf/ur5_robot.urdf", "erd", "tool0"),
    "ur10": RobotSpec("ur_description/urdf/ur10_robot.urdf", "erd", "tool0"),
    "kinova": RobotSpec("kinova_description/robots/kinova.urdf", "erd", "j2s6s200_end_effector"),
    "z1": RobotSpec("z1_description/urdf/z1.urdf", "erd", "gripperStator", ("jointGripper",)),
    "xarm7": RobotSpec("xarm_description/urdf/xarm7.urdf", "erd", "link_eef"),
    "so101": RobotSpec("so_arm_description/urdf/so101.urdf", "erd", "gripper_frame_link",
                       ("gripper",)),
    "double_pendulum": RobotSpec("double_pendulum_description/urdf/double_pendulum.urdf", "erd",
                                 "link2"),
    "stewart6": RobotSpec("stewart6/stewart6.urdf", "shipped", "shell"),
    # the compliant-sensor tool of paper 002, on a Cartesian carrier and on ulna7
    "flange_tool": RobotSpec("flange_tool/flange_tool.urdf", "shipped", "tcp"),
    "ulna7_flange": RobotSpec("flange_tool/ulna7_flange.urdf", "shipped", "tcp", friction="ulna7",
                              armature=ULNA7_ARMATURE),
    # the 3-axis stage carrying the inner link of the cylindrical pair (paper 000)
    "pair_stage": RobotSpec("cylindrical_pair/pair_stage.urdf", "shipped", "platform"),
}


def shipped_robots_dir() -> Path:
    """The folder of the URDFs this project ships (in the wheel, or the checkout's ``robots/``)."""
    here = Path(__file__).resolve().parent
    inside = here / "robots"
    if inside.is_dir():
        return inside
    return here.parents[1] / "robots"


@functools.cache
def erd_share_dir() -> Path | None:
    """The ``share/example-robot-data`` folder of the installed example-robot-data, if any."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    share = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    return share if share.is_dir() else None


def available_robots() -> list[str]:
    """Names :func:`load_robot` accepts besides URDF paths."""
    return sorted(ROBOTS)


def _resolve_package_uris(urdf: Path, package_dirs: list[Path]) -> None:
    """Check that every mesh of ``urdf`` exists; raise naming the first missing one."""
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(urdf, f"not valid XML ({exc}); fix the file") from None
    if root.tag != "robot":
        raise RobotModelError(urdf, f"root element is <{root.tag}>, a URDF needs <robot>")
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if resolve_mesh_path(name, urdf, package_dirs) is None:
            raise RobotModelError(
                urdf, f"mesh {name!r} not found; pass package_dirs= with the folder that holds it")


def resolve_mesh_path(uri: str, urdf: Path, package_dirs: list[Path]) -> Path | None:
    """File a URDF mesh URI points at, or ``None`` when it cannot be found.

    Args:
        uri: ``package://pkg/rel``, ``file://abs`` or a path relative to the URDF.
        urdf: The URDF file the URI appears in.
        package_dirs: Folders that contain packages (``pkg/...``).
    """
    if uri.startswith("package://"):
        rel = uri[len("package://"):]
        for base in package_dirs:
            for cand in (base / rel, base / rel.split("/", 1)[-1]):
                if cand.is_file():
                    return cand
        return None
    if uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = Path(uri)
        if not path.is_absolute():
            path = urdf.parent / path
    return path if path.is_file() else None


def _urdf_package_dirs(urdf: Path, extra: list[Path]) -> list[Path]:
    dirs = list(extra)
    share = erd_share_dir()
    if share is not None:
        dirs += [share.parent, share / "robots"]
    # a URDF inside <pkg>/urdf/x.urdf: the parent of <pkg> resolves package://<pkg>/...
    dirs += [urdf.parent.parent.parent, urdf.parent.parent, shipped_robots_dir()]
    return dirs


class Robot:
    """A Pinocchio model with its frames, default tool frame, friction and dynamics.

    Attributes:
        name: Robot name (registry name, or the URDF's file stem).
        model: The Pinocchio model (locked joints removed).
        data: A Pinocchio data for single-sample calls.
        urdf_path: The URDF the model came from.
        package_dirs: Folders used to resolve ``package://`` URIs.
        tool_frame: Default contact frame name.
        friction: Default joint friction (the robot's preset) or ``None``.
    """

    def __init__(self, model: pin.Model, *, name: str, urdf_path: Path,
                 package_dirs: list[Path], tool_frame: str | None,
                 friction: FrictionModel | None = None,
                 locked: tuple[str, ...] = ()) -> None:
        self.model = model
        self.data = model.createData()
        self.name = name
        self.urdf_path = Path(urdf_path)
        self.package_dirs = list(package_dirs)
        self.locked = tuple(locked)
        self.tool_frame = tool_frame
        self.friction = friction
        self._dynamics: Dynamics | None = None

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, tool_frame={self.tool_frame!r})"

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
            from .dynamics import Dynamics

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
        """The URDF's visual geometry (meshes resolved through :attr:`package_dirs`)."""
        return self._geometry(pin.GeometryType.VISUAL)

    def collision_model(self) -> pin.GeometryModel:
        """The URDF's collision geometry (coal primitives and meshes), on this model's joints."""
        return self._geometry(pin.GeometryType.COLLISION)

    def _geometry(self, kind: pin.GeometryType) -> pin.GeometryModel:
        full = pin.buildModelFromUrdf(str(self.urdf_path))
        geom = pin.buildGeomFromUrdf(full, str(self.urdf_path), kind,
                                     package_dirs=[str(p) for p in self.package_dirs])
        if self.locked:
            ids = [full.getJointId(n) for n in self.locked]
            _, geom = pin.buildReducedModel(full, geom, ids, pin.neutral(full))
        return geom

    def copy(self) -> Robot:
        """An independent copy (its own model and data), e.g. to perturb parameters."""
        return Robot(self.model.copy(), name=self.name, urdf_path=self.urdf_path,
                     package_dirs=self.package_dirs, tool_frame=self.tool_frame,
                     friction=self.friction, locked=self.locked)


def _build_model(urdf: Path, locked: tuple[str, ...]) -> pin.Model:
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(urdf, f"Pinocchio cannot parse it ({exc})") from None
    if locked:
        missing = [n for n in locked if not model.existJointName(n)]
        if missing:
            raise RobotModelError(urdf, f"joints to lock not in the model: {missing}")
        ids = [model.getJointId(n) for n in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def _guess_tool_frame(model: pin.Model) -> str | None:
    """Last frame of the kinematic chain: the deepest body frame of the last joint."""
    last_joint = model.njoints - 1
    best = None
    for f in model.frames:
        kinds = (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT)
        if f.parentJoint == last_joint and f.type in kinds:
            best = f.name
    return best


def load_robot(name_or_path: str | Path, *, package_dirs: list[str | Path] | None = None,
               tool_frame: str | None = None, locked: tuple[str, ...] | None = None) -> Robot:
    """Load a robot by registry name or URDF path.

    Args:
        name_or_path: A name from :func:`available_robots` (``ulna7``, ``panda``, ``ur5``, ...)
            or the path of a URDF file.
        package_dirs: Extra folders to resolve ``package://`` mesh URIs.
        tool_frame: Override the default tool (contact) frame.
        locked: Joints to remove (held at neutral); default: the registry's choice (grippers).

    Returns:
        The loaded :class:`Robot`.

    Raises:
        UnknownRobot: ``name_or_path`` is neither a known name nor an existing file.
        RobotModelError: The URDF is broken or references a missing mesh.
        FrameNotFound: ``tool_frame`` is not a frame of the model.
    """
    from .friction import load_friction

    extra = [Path(p) for p in (package_dirs or [])]
    key = str(name_or_path)
    spec = ROBOTS.get(key.lower())
    friction = None
    if spec is not None:
        if spec.source == "shipped":
            urdf = shipped_robots_dir() / spec.urdf
        else:
            share = erd_share_dir()
            if share is None:
                raise UnknownRobot(key, [n for n, s in ROBOTS.items() if s.source == "shipped"])
            urdf = share / "robots" / spec.urdf
        name = key.lower()
        lock = spec.locked if locked is None else tuple(locked)
        tool = tool_frame or spec.tool_frame
    else:
        urdf = Path(key).expanduser()
        if not (urdf.suffix.lower() in (".urdf", ".xml") or urdf.exists()):
            raise UnknownRobot(key, ROBOTS)
        if not urdf.is_file():
            raise RobotModelError(urdf, "no such file; give an existing URDF path or a robot name "
                                        f"({', '.join(available_robots())})")
        name = re.sub(r"\W+", "_", urdf.stem)
        lock = tuple(locked or ())
        tool = tool_frame
    dirs = _urdf_package_dirs(urdf, extra)
    _resolve_package_uris(urdf, dirs)
    model = _build_model(urdf, lock)
    if spec is not None and spec.armature is not None:
        model.armature = np.array(spec.armature, dtype=float)
    if tool is None:
        tool = _guess_tool_frame(model)
    robot = Robot(model, name=name, urdf_path=urdf, package_dirs=dirs, tool_frame=tool,
                  locked=lock)
    if tool is not None:
        robot.frame_id(tool)  # raises FrameNotFound with close names
    if spec is not None and spec.friction is not None:
        friction = load_friction(spec.friction, robot)
    robot.friction = friction
    return robot
