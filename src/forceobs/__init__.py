"""forceobs: model-based force observers on Pinocchio.

Estimate the forces a robot feels from its own model and joint signals, measure how far the
estimate can be trusted when the model is wrong, and show it in the browser.
"""

from forceobs.errors import (
    ConvergenceError,
    DescriptionError,
    ForceobsError,
    ForceobsWarning,
    FrameNotFound,
    InvalidParameter,
    LogError,
    RobotModelError,
    UnknownRobot,
)
from forceobs.friction.law import CoulombViscous, FrictionModel
from forceobs.friction.presets import PRESETS, load_friction
from forceobs.io.log import JointLog, load_log
from forceobs.model.description import RobotDescription
from forceobs.model.dynamics import Dynamics
from forceobs.model.robot import Robot, available_robots, load_robot
from forceobs.observers import (
    MomentumObserver,
    WrenchEstimate,
    WrenchEstimator,
    estimate_wrench,
    momentum_residual,
)
from forceobs.version import __version__

#: Public names of the heavier parts, imported on first use (``forceobs.simulate`` loads the
#: simulator, ``forceobs.View`` loads Meshcat) so that ``import forceobs`` stays light.
_LAZY = {
    "simulate": "sim", "simulate_reference": "sim", "Table": "sim", "WipingTask": "sim",
    "builtin_task": "sim",
    "run_sweep": "sensitivity", "SweepSettings": "sensitivity",
    "SweepResult": "sensitivity", "identify_friction": "identification",
    "FrictionFit": "identification", "design_excitation": "identification",
    "adapt_coulomb": "identification",
    "View": "viz", "save_run_html": "viz",
    "PairEstimator": "sensors.pair", "PairGeometry": "sensors.pair",
    "CompliantSensor": "sensors.flange", "PointSurfaceDetector": "sensors.flange",
    "design_large_sensor": "sensors.flange",
    "ForcePlate": "sensors.ft", "compare_with_sensor": "sensors.ft",
    "identify_tool_load": "sensors.ft",
    "StewartPlatform": "sensors.stewart", "estimate_stewart_wrench": "sensors.stewart",
    "shell_contact": "sensors.stewart",
}


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'forceobs' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "CompliantSensor",
    "ConvergenceError",
    "CoulombViscous",
    "DescriptionError",
    "Dynamics",
    "ForcePlate",
    "ForceobsError",
    "ForceobsWarning",
    "FrameNotFound",
    "FrictionFit",
    "FrictionModel",
    "InvalidParameter",
    "JointLog",
    "LogError",
    "MomentumObserver",
    "PRESETS",
    "PairEstimator",
    "PairGeometry",
    "PointSurfaceDetector",
    "Robot",
    "RobotDescription",
    "RobotModelError",
    "StewartPlatform",
    "SweepResult",
    "SweepSettings",
    "Table",
    "UnknownRobot",
    "View",
    "WipingTask",
    "WrenchEstimate",
    "WrenchEstimator",
    "__version__",
    "adapt_coulomb",
    "available_robots",
    "builtin_task",
    "compare_with_sensor",
    "design_excitation",
    "design_large_sensor",
    "estimate_stewart_wrench",
    "estimate_wrench",
    "identify_friction",
    "identify_tool_load",
    "load_friction",
    "load_log",
    "load_robot",
    "momentum_residual",
    "run_sweep",
    "save_run_html",
    "shell_contact",
    "simulate",
    "simulate_reference",
]
