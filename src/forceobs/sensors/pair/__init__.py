"""Cylindrical-pair contact-state estimator (paper 000): which contact a sleeve on the robot and
a shaft on a stage are in, from a wrist F/T sensor, and which correction lowers the forces.

Modules: :mod:`.model` (geometry, forward model), :mod:`.static` (eq. 1-14), :mod:`.dynamic`
(eq. 15-36), :mod:`.bands` (tolerance bands), :mod:`.estimator` (the estimator, Table 1 actions),
:mod:`.stream` (its per-sample code). The rig and its simulation: :mod:`forceobs.sim.rigs`;
the paper's figures: :mod:`forceobs.demos.pair_evaluation`. See docs/pair.md.
"""

from forceobs.sensors.pair.bands import PairBands, calibrate_bands
from forceobs.sensors.pair.estimator import (
    ACTIONS,
    ENVIRONMENTS,
    STATES,
    PairEstimate,
    PairEstimator,
    classify_d,
    classify_forces,
    controller_actions,
    estimate_pair,
)
from forceobs.sensors.pair.model import PairGeometry, ft_reading, sensor_rotation, state_reading

__all__ = [
    "ACTIONS",
    "ENVIRONMENTS",
    "STATES",
    "PairBands",
    "PairEstimate",
    "PairEstimator",
    "PairGeometry",
    "calibrate_bands",
    "classify_d",
    "classify_forces",
    "controller_actions",
    "estimate_pair",
    "ft_reading",
    "sensor_rotation",
    "state_reading",
]
