"""The MuJoCo model of a forceobs robot: its URDF compiled by MuJoCo, with the robot's stated
parameters (link inertias, rotor inertias, friction) written into MuJoCo's own terms.

What the plant shares with the observer are the robot's *numbers* (what a user is given: the
URDF, the description's inertias, the friction preset); everything that turns them into motion is
MuJoCo's: its kinematic tree, composite-rigid-body mass matrix, RNE bias, integrator, joint
friction as a constraint (``frictionloss``, made stiff: static friction holds a joint at rest
up to Fc, the full Fc opposes a slipping joint, no smoothing of the sign), joint ``damping``
(viscous, integrated implicitly), ``armature``. The friction offset F0 of the law is a
constant joint torque -F0 the plant adds.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import trimesh
from scipy.spatial import ConvexHull

import forceobs
from forceobs.model.sources import resolve_mesh_path, urdf_package_dirs

#: MuJoCo's integration step in s (the log rate is a multiple of it).
TIMESTEP = 2.5e-4


@dataclass
class Plant:
    """A compiled MuJoCo arm and what the benchmark needs to drive and read it.

    Attributes:
        name: forceobs robot name.
        model: The MjModel (contacts disabled: pushes are applied forces).
        joint_names: The robot's joints, in the order of MuJoCo's dofs (= the robot's).
        fc, fv, f0: Friction per joint: Coulomb (``frictionloss``) N m, viscous (``damping``)
            N m s/rad, offset N m (applied as -F0).
        bodies: Names of the moving links with collision geometry (MuJoCo body names = URDF
            link names).
        rigid: For each body name, the name of the body that carries its joint (links welded by
            fixed joints move as one rigid body).
        surfaces: Per body name, its collision surface as a triangle mesh in the link frame.
    """

    name: str
    model: mujoco.MjModel
    joint_names: list[str]
    fc: np.ndarray
    fv: np.ndarray
    f0: np.ndarray
    bodies: list[str] = field(default_factory=list)
    rigid: dict[str, str] = field(default_factory=dict)
    surfaces: dict[str, trimesh.Trimesh] = field(default_factory=dict)
    _exposure: Exposure | None = field(default=None, repr=False)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    def exposure(self) -> Exposure:
        """The test of which surface points a probe can reach (built once)."""
        if self._exposure is None:
            self._exposure = Exposure.of(self.model)
        return self._exposure

    def body_id(self, name: str) -> int:
        return int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name))


def _urdf_for_mujoco(urdf: Path, dirs: list[Path]) -> str:
    """The URDF text with visuals dropped, mesh URIs made absolute paths, MuJoCo's compiler set."""
    text = urdf.read_text()
    text = re.sub(r"<visual\b.*?</visual>", "", text, flags=re.S)

    def absolute(match: re.Match) -> str:
        path = resolve_mesh_path(match.group(2), urdf, dirs)
        if path is None:
            raise FileNotFoundError(f"{urdf}: mesh {match.group(2)} not found")
        if path.suffix.lower() != ".stl":
            raise ValueError(f"{path}: MuJoCo reads STL meshes only")
        return f'{match.group(1)}filename="{path}"'

    text = re.sub(r"<gazebo\b.*?</gazebo>", "", text, flags=re.S)
    text = re.sub(r'(<mesh\b[^>]*?)filename="([^"]+)"', absolute, text)
    compiler = ('<mujoco><compiler strippath="false" discardvisual="true" '
                'balanceinertia="false" fusestatic="false" angle="radian"/></mujoco>')
    return re.sub(r"(<robot\b[^>]*>)", r"\1" + compiler, text, count=1)


def _primitive_mesh(gtype: int, size: np.ndarray) -> trimesh.Trimesh:
    """A geom's surface in its own frame (MuJoCo's sizes: half-lengths, radii)."""
    g = mujoco.mjtGeom
    if gtype == g.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=64)
    if gtype == g.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(radius=size[0], height=2 * size[1], count=[32, 32])
    if gtype == g.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=3, radius=size[0])
    if gtype == g.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * np.asarray(size[:3]))
    raise ValueError(f"geom type {gtype} has no surface here")


def _geom_surface(m: mujoco.MjModel, gid: int) -> trimesh.Trimesh:
    """Geom ``gid``'s surface in its body's frame."""
    if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[gid]
        va, vn = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        fa, fn = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        mesh = trimesh.Trimesh(m.mesh_vert[va:va + vn].copy(), m.mesh_face[fa:fa + fn].copy(),
                               process=False)
    else:
        mesh = _primitive_mesh(int(m.geom_type[gid]), m.geom_size[gid])
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[gid])
    tf = np.eye(4)
    tf[:3, :3] = rot.reshape(3, 3)
    tf[:3, 3] = m.geom_pos[gid]
    mesh.apply_transform(tf)
    return mesh


def tangent_pair(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to the unit ``normal`` and to each other (right-handed with
    it)."""
    n = np.asarray(normal, float)
    t1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


@dataclass
class Exposure:
    """Which points of the arm's collision surface a probe can touch: a point is hidden when it
    lies inside or on another link's geom (within 0.2 mm), or when moved ``probe`` m out along
    its normal it lies inside any geom by more than 0.2 mm (a face another body covers, caps
    meeting at a joint). Every geom is taken as MuJoCo's collision takes it, its convex
    hull (primitives: their sampled surfaces), as half-spaces in its body's frame."""

    body: np.ndarray                  # (G,) body id of each geom
    planes: list[np.ndarray]          # per geom (F, 4): n . x + c <= 0 inside, body frame

    @classmethod
    def of(cls, m: mujoco.MjModel) -> Exposure:
        body, planes = [], []
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == 0:
                continue
            hull = ConvexHull(np.asarray(_geom_surface(m, g).vertices))
            body.append(int(m.geom_bodyid[g]))
            planes.append(np.asarray(hull.equations))
        return cls(np.array(body, int), planes)

    def hidden(self, d: mujoco.MjData, body: int, points: np.ndarray, normals: np.ndarray,
               probe: float = 0.002, depth: float = 2e-4) -> np.ndarray:
        """(n,) True where the points (n, 3) of ``body`` (link frame, outward ``normals``)
        cannot be touched at ``d``'s posture (its kinematics computed)."""
        rot, pos = d.xmat[body].reshape(3, 3), d.xpos[body]
        pts = np.asarray(points, float)
        out = np.zeros(len(pts), bool)
        for offset in (0.0, probe):
            world = pos + (pts + offset * np.asarray(normals, float)) @ rot.T
            for b, eq in zip(self.body, self.planes, strict=True):
                local = (world - d.xpos[b]) @ d.xmat[b].reshape(3, 3)
                # on the surface itself: inside, or on another body's surface too (a face
                # that meets another's: touching it touches both)
                lim = depth if offset == 0 and b != body else -depth
                out |= (local @ eq[:, :3].T + eq[:, 3]).max(axis=1) < lim
        return out


def set_joint_terms(m: mujoco.MjModel, fc: np.ndarray, fv: np.ndarray,
                    armature: np.ndarray) -> None:
    """Coulomb friction ``fc`` N m (``frictionloss``), viscous ``fv`` N m s/rad (``damping``)
    and rotor inertia ``armature`` kg m^2 on every dof of ``m``, integrated with ``m``'s step."""
    m.dof_frictionloss[:] = fc
    # MuJoCo's friction is a soft constraint; its default softness (time constant 20 ms,
    # impedance 0.9) lets a slipping joint feel a few % of Fc. The stiffest stable setting makes
    # it Coulomb's: the full Fc once the joint slips, up to Fc while it sticks.
    m.dof_solref[:] = [2 * m.opt.timestep, 1.0]
    m.dof_solimp[:] = [0.999, 0.999, 0.001, 0.5, 2.0]
    m.dof_damping[:] = fv
    m.dof_armature[:] = armature


def build_plant(robot_name: str, *, timestep: float = TIMESTEP,
                package_dirs: list[Path] | None = None) -> Plant:
    """Compile robot ``robot_name``'s URDF with MuJoCo and set its stated parameters.

    Link inertias are the robot's (URDF with the description's identified values; links welded
    by fixed joints lumped into the moving link, as the robot states them per joint), rotor
    inertias its armature, friction its preset (Coulomb, viscous, offset).
    """
    robot = forceobs.load_robot(robot_name, package_dirs=package_dirs or [])
    urdf = Path(robot.urdf_path)
    dirs = urdf_package_dirs(urdf, list(package_dirs or [])) + list(robot.package_dirs)
    spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(urdf, dirs))
    pm = robot.model
    names = robot.joint_names
    for j in range(1, pm.njoints):
        child = None
        for f in pm.frames:
            if f.parentJoint == j and f.type == pin.FrameType.BODY and f.parentFrame == \
                    pm.getFrameId(pm.names[j]):
                child = f.name
                break
        if child is None:
            raise ValueError(f"{robot_name}: no body frame after joint {pm.names[j]}")
        body = spec.body(child)
        inert = pm.inertias[j]
        c = np.asarray(inert.inertia)
        body.explicitinertial = True
        body.mass = float(inert.mass)
        body.ipos = np.asarray(inert.lever)
        body.fullinertia = [c[0, 0], c[1, 1], c[2, 2], c[0, 1], c[0, 2], c[1, 2]]
        body.iquat = [1, 0, 0, 0]
    m0 = spec.compile()
    # bodies welded to a moving one: their inertia is in the moving body's (as the robot states)
    for b in range(1, m0.nbody):
        if m0.body_jntnum[b] == 0 and m0.body_weldid[b] != 0:
            sb = spec.body(m0.body(b).name)
            sb.explicitinertial = True
            sb.mass = 1e-9      # MuJoCo wants an inertia; this one is negligible
            sb.fullinertia = [1e-12, 1e-12, 1e-12, 0, 0, 0]
    m = spec.compile()
    m.opt.timestep = timestep
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    m.opt.gravity[:] = np.asarray(pm.gravity.linear)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    mj_names = [m.joint(i).name for i in range(m.njnt)]
    if mj_names != list(names):
        raise ValueError(f"{robot_name}: MuJoCo's joints {mj_names} are not the robot's {names}")
    fr = robot.friction
    fc = np.asarray(fr.Fc, float) if fr is not None else np.zeros(m.nv)
    fv = np.asarray(fr.Fv, float) if fr is not None else np.zeros(m.nv)
    f0 = np.asarray(fr.F0, float) if fr is not None else np.zeros(m.nv)
    set_joint_terms(m, fc, fv, np.asarray(pm.armature, float))
    m.jnt_limited[:] = 0          # the benchmark's motions stay inside the limits
    plant = Plant(robot_name, m, list(names), fc, fv, f0)
    for b in range(1, m.nbody):
        root = b
        while m.body_jntnum[root] == 0 and root != 0:
            root = m.body_parentid[root]
        if root == 0:
            continue
        name = m.body(b).name
        plant.rigid[name] = m.body(root).name
        gids = np.flatnonzero(m.geom_bodyid == b)
        if len(gids):
            plant.bodies.append(name)
            plant.surfaces[name] = trimesh.util.concatenate([_geom_surface(m, g) for g in gids])
    return plant
