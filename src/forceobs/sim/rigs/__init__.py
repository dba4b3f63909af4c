"""The sensor rigs' simulators, ground truth for the estimators in :mod:`forceobs.sensors`: the
pair stage and mounted tool, the flange pressing experiment. (The Stewart platform's pneumatic
legs are part of its sensor model: :mod:`forceobs.sensors.stewart.pneumatic`.)"""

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

__all__ = [
    "FlangeRun",
    "FlangeSimConfig",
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
]
