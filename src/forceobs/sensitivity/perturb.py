"""Model errors the sweeps inject into the observer's model (never the simulator's), as
``(parameter, target, level)``: ``coulomb``, ``viscous``, ``mass``, ``payload`` scaled by ``1 +
level/100`` (level in %), ``offset`` moving the contact frame by ``level`` mm. The table of what
each means is in docs/sweep.md (thesis 001, ch. 4).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.friction.law import CoulombViscous, FrictionModel
from forceobs.model.robot import Robot
from forceobs.observers.parts import InertialPart, dynamic_parameters, link_parts, payload_part

PARAMETERS = ("coulomb", "viscous", "mass", "payload", "offset")
#: Parameters whose effect on the observer is linear (evaluated by superposition).
LINEAR = ("coulomb", "viscous", "mass", "payload")
UNITS = {"coulomb": "%", "viscous": "%", "mass": "%", "payload": "%", "offset": "mm"}
OFFSET_AXES = ("x", "y", "z")


def check_parameter(name: str) -> str:
    """The parameter name, or :class:`InvalidParameter` listing the choices."""
    if name not in PARAMETERS:
        raise InvalidParameter("parameter", name, f"use one of {', '.join(PARAMETERS)}")
    return name


def targets(robot: Robot, parameter: str) -> list[str]:
    """What a parameter is perturbed on one at a time: joints, links, the payload or axes."""
    check_parameter(parameter)
    if parameter in ("coulomb", "viscous"):
        return list(robot.dof_names)
    if parameter == "mass":
        return list(robot.joint_names)
    if parameter == "payload":
        return ["payload"]
    return list(OFFSET_AXES)


def coulomb_viscous(friction: FrictionModel | None, parameter: str) -> CoulombViscous:
    """The observer's friction as :class:`CoulombViscous`, needed to perturb Fc or Fv."""
    if not isinstance(friction, CoulombViscous):
        kind = "none" if friction is None else friction.kind
        raise InvalidParameter("friction", kind, f"perturbing {parameter} needs a coulomb-viscous "
                               "friction model in the observer (e.g. --friction robot on ulna7)")
    return friction


def _inertia(pi: np.ndarray) -> pin.Inertia:
    return pin.Inertia.FromDynamicParameters(np.asarray(pi, float))


def with_inertia_changes(robot: Robot, changes: list[tuple[InertialPart, float]]) -> Robot:
    """A copy of ``robot`` whose bodies get ``factor * part`` added, for each ``(part, factor)``."""
    r = robot.copy()
    model = r.model
    for part, factor in changes:
        pi = dynamic_parameters(model.inertias[part.joint]) + factor * part.params
        model.inertias[part.joint] = _inertia(pi)
    r.data = model.createData()
    r._dynamics = None
    return r


def only_part(robot: Robot, part: InertialPart) -> Robot:
    """A copy of ``robot`` with every inertia zero except ``part`` (for superposition bases)."""
    r = robot.copy()
    model = r.model
    for jid in range(model.njoints):
        model.inertias[jid] = pin.Inertia.Zero()
    model.inertias[part.joint] = _inertia(part.params)
    model.armature = np.zeros(model.nv)        # rotor inertias belong to no body part
    model.rotorInertia = np.zeros(model.nv)
    r.data = model.createData()
    r._dynamics = None
    return r


def with_frame_offset(robot: Robot, frame: str | None, offset_m: np.ndarray) -> Robot:
    """A copy of ``robot`` whose ``frame`` is moved by ``offset_m`` (m, in the frame's own axes)."""
    r = robot.copy()
    fid = r.frame_id(frame)
    f = r.model.frames[fid]
    f.placement = f.placement * pin.SE3(np.eye(3), np.asarray(offset_m, float))
    r.model.frames[fid] = f
    r.data = r.model.createData()
    r._dynamics = None
    return r


def offset_vector(target: str, level_mm: float) -> np.ndarray:
    """Offset in m in the frame's axes for a target axis (``x``, ``y``, ``z`` or ``all``)."""
    if target == "all":
        return np.full(3, level_mm * 1e-3)
    if target not in OFFSET_AXES:
        raise InvalidParameter("target", target, "use x, y, z or all")
    o = np.zeros(3)
    o[OFFSET_AXES.index(target)] = level_mm * 1e-3
    return o


def perturbed_observer(robot: Robot, friction: FrictionModel | None, parameter: str,
                       target: str, level: float, *, frame: str | None = None,
                       payload_mass: float = 1.0) -> tuple[Robot, FrictionModel | None, str]:
    """The observer's model for one perturbation: ``(robot, friction, contact frame)``.

    For the brute-force path (``--exact-rerun``, ``offset``) and the tests. ``robot`` and
    ``friction`` are the nominal ones; ``parameter`` of :data:`PARAMETERS`, ``target`` of
    :func:`targets` or ``"all"``, ``level`` in % (mm for ``offset``), ``payload_mass`` in kg for a
    robot without a ``payload`` frame.
    """
    check_parameter(parameter)
    frame = robot.model.frames[robot.frame_id(frame)].name
    names = targets(robot, parameter)
    if target != "all" and target not in names:
        raise InvalidParameter("target", target, f"use all or one of {', '.join(names)}")
    u = float(level) / 100.0
    if parameter in ("coulomb", "viscous"):
        fr = coulomb_viscous(friction, parameter)
        factor = np.ones(robot.nv)
        if target == "all":
            factor[:] += u
        else:
            factor[names.index(target)] += u
        scaled = fr.scaled(fc=factor) if parameter == "coulomb" else fr.scaled(fv=factor)
        return robot, scaled, frame
    if parameter == "mass":
        parts = link_parts(robot, payload_mass)
        chosen = parts if target == "all" else [parts[names.index(target)]]
        return with_inertia_changes(robot, [(p, u) for p in chosen]), friction, frame
    if parameter == "payload":
        part = payload_part(robot, payload_mass)
        return with_inertia_changes(robot, [(part, u)]), friction, frame
    return with_frame_offset(robot, frame, offset_vector(target, level)), friction, frame
