"""forceobs: model-based force observers on Pinocchio.

Estimate the forces a robot feels from its own model and joint signals, measure how far the
estimate can be trusted when the model is wrong, and show it in the browser.
"""

from .dynamics import Dynamics
from .errors import (
    ConvergenceError,
    ForceobsError,
    FrameNotFound,
    InvalidParameter,
    LogError,
    RobotModelError,
    UnknownRobot,
)
from .friction import PRESETS, CoulombViscous, FrictionModel, load_friction
from .log import JointLog, load_log
from .robot import Robot, available_robots, load_robot

__version__ = "0.1.0"

__all__ = [
    "PRESETS",
    "ConvergenceError",
    "CoulombViscous",
    "Dynamics",
    "ForceobsError",
    "FrameNotFound",
    "FrictionModel",
    "InvalidParameter",
    "JointLog",
    "LogError",
    "Robot",
    "RobotModelError",
    "UnknownRobot",
    "__version__",
    "available_robots",
    "load_friction",
    "load_log",
    "load_robot",
]
