"""forceobs: model-based force observers on Pinocchio.

Estimate the forces a robot feels from its own model and joint signals, measure how far the
estimate can be trusted when the model is wrong, and show it in the browser. The top level is
the arm observer and the contact API (docs/api.md, which also gives the naming rules); the
sensor estimators, simulator, identification, sweeps and view are in the subpackages.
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
from forceobs.friction.presets import load_friction
from forceobs.io.log import JointLog, load_log
from forceobs.model.description import RobotDescription
from forceobs.model.dynamics import Dynamics
from forceobs.model.robot import Robot, available_robots, load_robot
from forceobs.observers import (
    MomentumObserver,
    WrenchEstimate,
    WrenchEstimator,
    estimate_residual,
    estimate_wrench,
)
from forceobs.version import __version__

#: Public names of the heavier parts, imported on first use (``forceobs.simulate`` loads the
#: simulator, ``forceobs.View`` loads Meshcat, the contact API numba and scipy) so that
#: ``import forceobs`` stays light.
_LAZY = {
    "ContactDetector": "observers.contact", "ContactLocalizer": "observers.contact",
    "detect_contact": "observers.contact", "localize_contact": "observers.contact",
    "simulate": "sim",
    "run_sweep": "sensitivity", "SweepSettings": "sensitivity", "SweepResult": "sensitivity",
    "identify_friction": "identification", "FrictionFit": "identification",
    "View": "viz", "save_run_html": "viz",
}

#: Names the top level had before 0.2, and where they are now. Asking for one is an
#: AttributeError that says so (no alias: one name per function).
MOVED = {
    "momentum_residual": "forceobs.estimate_residual",
    "PRESETS": "forceobs.friction.PRESETS",
    "simulate_reference": "forceobs.sim.simulate_reference",
    "Table": "forceobs.sim.Table", "WipingTask": "forceobs.sim.WipingTask",
    "builtin_task": "forceobs.sim.builtin_task",
    "design_excitation": "forceobs.identification.design_excitation",
    "adapt_coulomb": "forceobs.identification.adapt_coulomb",
    "PairEstimator": "forceobs.sensors.pair.PairEstimator",
    "PairGeometry": "forceobs.sensors.pair.PairGeometry",
    "CompliantSensor": "forceobs.sensors.flange.CompliantSensor",
    "PointSurfaceDetector": "forceobs.sensors.flange.PointSurfaceDetector",
    "design_large_sensor": "forceobs.sensors.flange.design_large_sensor",
    "ForcePlate": "forceobs.sensors.ft.ForcePlate",
    "compare_with_sensor": "forceobs.sensors.ft.compare_with_sensor",
    "identify_tool_load": "forceobs.sensors.ft.identify_tool_load",
    "StewartPlatform": "forceobs.sensors.stewart.StewartPlatform",
    "estimate_stewart_wrench": "forceobs.sensors.stewart.estimate_stewart_wrench",
    "shell_contact": "forceobs.sensors.stewart.estimate_shell_contact",
}


def __getattr__(name: str) -> object:
    module = _LAZY.get(name)
    if module is None:
        if name in MOVED:
            raise AttributeError(f"forceobs.{name} is now {MOVED[name]} (see CHANGELOG.md)")
        raise AttributeError(f"module 'forceobs' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "ContactDetector",
    "ContactLocalizer",
    "ConvergenceError",
    "CoulombViscous",
    "DescriptionError",
    "Dynamics",
    "ForceobsError",
    "ForceobsWarning",
    "FrameNotFound",
    "FrictionFit",
    "FrictionModel",
    "InvalidParameter",
    "JointLog",
    "LogError",
    "MomentumObserver",
    "Robot",
    "RobotDescription",
    "RobotModelError",
    "SweepResult",
    "SweepSettings",
    "UnknownRobot",
    "View",
    "WrenchEstimate",
    "WrenchEstimator",
    "__version__",
    "available_robots",
    "detect_contact",
    "estimate_residual",
    "estimate_wrench",
    "identify_friction",
    "load_friction",
    "load_log",
    "load_robot",
    "localize_contact",
    "run_sweep",
    "save_run_html",
    "simulate",
]
