"""The sensor rigs' simulators: ground truth for the estimators in :mod:`forceobs.sensors`."""

from forceobs.sim.rigs.flange import (
    SCENARIOS,
    VARIANTS,
    FlangeRun,
    FlangeSimConfig,
    default_robot,
    default_sensor,
    drift_table,
    run_experiment,
    simulate_flange,
)
from forceobs.sim.rigs.pair_rig import load_stage, mount_tool, rig_accelerations
from forceobs.sim.rigs.stewart import LegParameters, PneumaticLegs, simulate_legs

__all__ = [
    "FlangeRun",
    "FlangeSimConfig",
    "LegParameters",
    "PneumaticLegs",
    "SCENARIOS",
    "VARIANTS",
    "default_robot",
    "default_sensor",
    "drift_table",
    "load_stage",
    "mount_tool",
    "rig_accelerations",
    "run_experiment",
    "simulate_flange",
    "simulate_legs",
]
