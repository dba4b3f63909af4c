"""What an identification buys on a run it has not seen: the ghost force of a contact-free log.

:func:`validation_ghost` runs the momentum observer on a contact-free log with a given model and
friction and returns :func:`forceobs.observers.uncertainty.ghost_figure` of the force at the
tool frame while moving, over the samples after the observer settled (``3 / min K``), the
definition ``forceobs check`` uses. The same gain serves every model compared, so the figures
differ by the model alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from forceobs.io.log import JointLog
    from forceobs.model.robot import Robot
    from forceobs.observers.uncertainty import GhostFigure


def validation_gain(robot: Robot, log: JointLog, friction: Any = "robot",
                    torque_hold: str = "zoh") -> np.ndarray:
    """The gain ``check`` suggests for ``log`` (noise of its first seconds, 10 Hz), 1/s."""
    from forceobs.observers.gain import DEFAULT_BANDWIDTH, choose_gain

    return np.atleast_1d(choose_gain(robot, log, bandwidth=DEFAULT_BANDWIDTH, friction=friction,
                                     torque_hold=torque_hold).gain).astype(float)


def validation_ghost(robot: Robot, log: JointLog, friction: Any, gain: float | np.ndarray, *,
                     frame: str | None = None, torque_hold: str = "zoh",
                     deadband: float | np.ndarray = 0.0) -> GhostFigure:
    """Ghost force (N, RMS ``|f|`` while moving) at ``frame`` (the tool frame) on ``log``.

    Args:
        robot: The observer's model (its link and rotor inertias).
        log: A contact-free log, joints in the robot's order.
        friction: What the observer compensates (``"robot"``, a model, a preset, a JSON path).
        gain: Observer gain in 1/s (one or one per joint).
        deadband: Standstill deadband of the friction compensation, rad/s.
    """
    from forceobs.friction import load_friction
    from forceobs.friction.law import with_deadband
    from forceobs.observers.momentum import estimate_residual, gains_vector
    from forceobs.observers.uncertainty import ghost_figure, settled_samples
    from forceobs.observers.wrench import estimate_wrench

    K = gains_vector(gain, robot.nv)
    fr = with_deadband(load_friction(friction, robot), deadband)
    r = estimate_residual(robot, log, gain=K, friction=fr, torque_hold=torque_hold)
    t = log.t
    use = settled_samples(t, K, log.contact)
    est = estimate_wrench(robot, log.q, r, frame)
    return ghost_figure(est, log.v, "moving", use)
