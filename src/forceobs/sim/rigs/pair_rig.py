"""The cylindrical-pair rig as Pinocchio models: tool on an arm's flange, inner link on a stage.

``robots/cylindrical_pair/pair_tool.urdf`` (F/T sensor frame ``ft_sensor``, outer link, frames at
its edges and at the tool's centre of mass) mounts on any arm with :func:`mount_tool`;
``robots/cylindrical_pair/pair_stage.urdf`` is the dynamic environment (3-axis Cartesian stage).
The accelerations of eq. (15)-(18), (35)-(36) come from these models through
``robot.dynamics.frame_acceleration_batch`` (:func:`rig_accelerations`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from forceobs.errors import InvalidParameter
from forceobs.model.robot import Robot, load_robot
from forceobs.model.sources import shipped_robots_dir

SENSOR_FRAME = "ft_sensor"
COM_FRAME = "tool_com"
PLATFORM_FRAME = "platform"


def tool_urdf() -> Path:
    """Path of the shipped tool URDF (``pair_tool.urdf``)."""
    return shipped_robots_dir() / "cylindrical_pair" / "pair_tool.urdf"


def stage_urdf() -> Path:
    """Path of the shipped stage URDF (``pair_stage.urdf``)."""
    return shipped_robots_dir() / "cylindrical_pair" / "pair_stage.urdf"


def load_stage() -> Robot:
    """The 3-axis Cartesian stage with the inner link (tool frame ``platform``)."""
    return load_robot(stage_urdf(), tool_frame=PLATFORM_FRAME)


def mount_tool(arm: Robot, tool: Robot | None = None, flange: str | None = None) -> Robot:
    """A new Robot: ``arm`` with the (joint-less) ``tool`` fixed on its ``flange`` frame.

    ``pinocchio.appendModel`` adds the tool's inertia to the flange joint's body; tool frames whose
    names the arm has become ``tool_<name>``; the arm's armature is kept.

    Args:
        tool: A robot without joints, root link the mounting face (default: the shipped pair tool).
        flange: Frame of ``arm`` to mount on (default: the arm's tool frame).

    Returns:
        The combined robot, tool frame ``ft_sensor`` when the tool has one.
    """
    tool = tool or load_robot(tool_urdf())
    if tool.nq != 0:
        raise InvalidParameter("tool", tool.name, "the tool must have no joints (fixed links only)")
    fid = arm.frame_id(flange)
    # pin.appendModel refuses frame names both models have (always ``universe``, here also the
    # tool's root ``flange``): rename the tool's clashing frames to ``tool_<name>`` first
    names = set(arm.frame_names)
    tool_model = tool.model.copy()
    for frame in tool_model.frames:
        while frame.name in names:
            frame.name = f"tool_{frame.name}"
        names.add(frame.name)
    model = pin.appendModel(arm.model, tool_model, fid, pin.SE3.Identity())
    model.name = arm.model.name
    model.armature = arm.model.armature.copy()     # appendModel resets the rotor inertias
    frames = [f.name for f in model.frames]
    tool_frame = SENSOR_FRAME if SENSOR_FRAME in frames else arm.tool_frame
    return Robot(model, name=f"{arm.name}+{tool.name}", urdf_path=arm.urdf_path,
                 package_dirs=arm.package_dirs, tool_frame=tool_frame,
                 friction=arm.friction, locked=arm.locked)


def rig_accelerations(arm: Robot, Q: np.ndarray, V: np.ndarray, A: np.ndarray,
                      stage: Robot | None = None, Qs: np.ndarray | None = None,
                      Vs: np.ndarray | None = None, As: np.ndarray | None = None
                      ) -> dict[str, np.ndarray]:
    """Accelerations the estimator needs, from the models (classical, world axes, m/s^2).

    Returns:
        ``tool`` (N, 3): the tool's centre of mass; ``platform`` (N, 3): the stage top (zeros
        without a stage); ``ee_z`` (N,): ``Z_e''``, the tool's vertical acceleration relative to
        the platform; ``sensor_rotation`` (N, 3, 3): world axes of the F/T sensor.
    """
    frame = COM_FRAME if COM_FRAME in arm.frame_names else None
    tool = arm.dynamics.frame_acceleration_batch(Q, V, A, frame, "local_world_aligned")[:, :3]
    if stage is not None:
        if Qs is None or Vs is None or As is None:
            raise InvalidParameter("Qs/Vs/As", None, "give the stage's positions, velocities "
                                   "and accelerations with stage=")
        plat = stage.dynamics.frame_acceleration_batch(Qs, Vs, As, PLATFORM_FRAME,
                                                       "local_world_aligned")[:, :3]
    else:
        plat = np.zeros_like(tool)
    sensor = SENSOR_FRAME if SENSOR_FRAME in arm.frame_names else None
    _, rot = arm.dynamics.frame_placement_batch(Q, sensor)
    return {"tool": tool, "platform": plat, "ee_z": tool[:, 2] - plat[:, 2],
            "sensor_rotation": rot}
